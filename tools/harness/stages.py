"""Stage builders the benchmarks share: host warp_rt Scenes and rays, no USD (warp_rt imported lazily)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

#: Amplitude of :func:`bumpy_sphere`'s radial bumps (fraction of the radius): the BVH sees a non-trivial surface.
BUMP_AMPLITUDE = 0.03


def bumpy_sphere(target_triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """A bumpy UV sphere of radius ~1 with close to ``target_triangles`` triangles, shared vertices.

    ``n`` latitude bands and ``2n`` longitudes give ``4 n (n - 1)`` triangles (fans at the poles,
    two triangles per quad elsewhere), counter-clockwise seen from outside.

    Returns:
        points [V, 3] float32, triangles [T, 3] int32.
    """
    n = max(3, round((1.0 + math.sqrt(1.0 + target_triangles)) / 2.0))
    n_lon = 2 * n
    theta = np.pi * np.arange(1, n) / n  # interior rings, from the north pole (+Y)
    phi = 2.0 * np.pi * np.arange(n_lon) / n_lon
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    r = 1.0 + BUMP_AMPLITUDE * np.sin(7.0 * th) * np.cos(5.0 * ph)
    ring = np.stack([r * np.sin(th) * np.cos(ph), r * np.cos(th), -r * np.sin(th) * np.sin(ph)], -1)
    points = np.concatenate([[[0.0, 1.0, 0.0]], ring.reshape(-1, 3), [[0.0, -1.0, 0.0]]])
    south = len(points) - 1

    def vid(k: np.ndarray, j: np.ndarray) -> np.ndarray:  # ring k in [0, n-2], longitude j
        return 1 + k * n_lon + j % n_lon

    j = np.arange(n_lon)
    north_cap = np.stack([np.zeros(n_lon, int), vid(0, j), vid(0, j + 1)], -1)
    south_cap = np.stack([np.full(n_lon, south), vid(n - 2, j + 1), vid(n - 2, j)], -1)
    k, jj = (a.ravel() for a in np.meshgrid(np.arange(n - 2), j, indexing="ij"))
    a, b, c, d = vid(k, jj), vid(k + 1, jj), vid(k + 1, jj + 1), vid(k, jj + 1)
    triangles = np.concatenate([north_cap, np.stack([a, b, c], -1), np.stack([a, c, d], -1), south_cap]).astype(np.int32)
    p = points[triangles]  # flip any triangle whose normal points toward the centre (star-shaped mesh)
    inward = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p.mean(1)) < 0
    triangles[inward] = triangles[inward][:, [0, 2, 1]]
    return points.astype(np.float32), np.ascontiguousarray(triangles)


def pinhole_rays(width: int, height: int, eye_distance: float = 3.0,
                 vertical_fov_deg: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre rays of a pinhole camera at (0, 0, ``eye_distance``) looking down -Z, +Y up, row-major.

    Pixel (i, j) maps to camera-space (sx, sy, -1) as in warp_rt.core.camera_model.

    Returns:
        origins [W*H, 3] float32, unit directions [W*H, 3] float32.
    """
    half_y = math.tan(math.radians(vertical_fov_deg) / 2.0)
    half_x = half_y * width / height
    sx = -half_x + (np.arange(width) + 0.5) / width * 2.0 * half_x
    sy = half_y - (np.arange(height) + 0.5) / height * 2.0 * half_y
    gx, gy = np.meshgrid(sx, sy)  # [H, W]
    dirs = np.stack([gx, gy, -np.ones_like(gx)], -1).reshape(-1, 3)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    origins = np.broadcast_to([0.0, 0.0, eye_distance], dirs.shape)
    return np.ascontiguousarray(origins, np.float32), np.ascontiguousarray(dirs, np.float32)


def translate(x: float, y: float, z: float) -> np.ndarray:
    """4x4 translation matrix (column vectors)."""
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def mesh_prototype(path: str, points: np.ndarray, triangles: np.ndarray):
    """A single-material ``MeshPrototype`` (no corner normals, one-sided)."""
    from warp_rt.core.scene import MeshPrototype

    return MeshPrototype(path, np.asarray(points, np.float32), np.asarray(triangles, np.int32), None,
                         np.zeros(len(triangles), np.int32), False)


def quad_prototype(size: float, path: str = "/Floor"):
    """A ``size`` x ``size`` floor in the y = 0 plane, centred on the origin."""
    h = 0.5 * size
    points = np.array([[-h, 0, -h], [h, 0, -h], [h, 0, h], [-h, 0, h]], np.float32)
    return mesh_prototype(path, points, np.array([[0, 2, 1], [0, 3, 2]], np.int32))


def pinhole_camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), vertical_fov_deg: float = 40.0, aspect: float = 1.0,
                   clipping_range=(0.01, 1.0e5), path: str = "/Camera"):
    """A perspective ``Camera`` at ``eye`` looking at ``target`` (+Y up) with that vertical field of view [deg]."""
    from warp_rt.core.camera_model import look_at
    from warp_rt.core.scene import Camera, Projection

    aperture = 20.955
    focal = aperture / (2.0 * math.tan(math.radians(vertical_fov_deg) / 2.0))
    return Camera(path, look_at(eye, target), Projection.PERSPECTIVE, focal, aperture * aspect, aperture, 0.0, 0.0,
                  tuple(clipping_range))


def instances_scene(prototypes: Sequence, placements: Sequence[tuple[int, np.ndarray]], lights: Sequence = (),
                    cameras: Sequence = (), source: str = "<tools>", **fields: Any):
    """A host Scene of mesh instances (``placements``: (prototype index, 4x4 object-to-world)), no analytic shapes.

    Extra ``fields`` (e.g. ``render_resolution``) go to ``Scene``.
    """
    from warp_rt.core.scene import AnalyticShapes, Instances, Material, Scene, StageMetrics, WarningLog

    n = len(placements)
    inst = Instances(np.array([i for i, _ in placements], np.int32).reshape(n),
                     np.array([m for _, m in placements], np.float64).reshape(n, 4, 4),
                     np.arange(1, n + 1, dtype=np.uint32), np.zeros(n, np.uint32))
    return Scene(source=source, time=0.0, metrics=StageMetrics(1.0, "Y"), materials=(Material(),),
                 prototypes=tuple(prototypes), instances=inst, shapes=AnalyticShapes.empty(), lights=tuple(lights),
                 cameras=tuple(cameras or (pinhole_camera(),)), semantic_labels=("",),
                 instance_paths={i + 1: (f"/Mesh{i}", -1) for i in range(n)}, warnings=WarningLog(), **fields)


def grid_placements(count: int, spacing: float = 2.5) -> tuple[list[tuple[int, np.ndarray]], int]:
    """``count`` instances of prototype 0 on a square grid in the z = 0 plane, and the grid's side."""
    side = math.ceil(math.sqrt(count))
    return [(0, translate(spacing * (i % side), spacing * (i // side), 0.0)) for i in range(count)], side


def sphere_lights(count: int, total_radiance: float, height: float | tuple[float, float] = 2.0, spread: float = 4.0,
                  radius: float = 0.05, seed: int = 1) -> list:
    """``count`` small SphereLights over the y = 0 floor: x, z uniform in [-spread, spread], radiance shared.

    ``height`` is one y for all, or a (low, high) range drawn per light after the x, z positions.
    """
    from warp_rt.core.scene import Light, LightKind

    rng = np.random.default_rng(seed)
    xz = rng.uniform(-spread, spread, (count, 2))
    ys = rng.uniform(*height, count) if isinstance(height, tuple) else np.full(count, float(height))
    return [Light(f"/Light{i}", LightKind.SPHERE, translate(x, y, z), (total_radiance / count,) * 3, radius=radius)
            for i, ((x, z), y) in enumerate(zip(xz, ys))]
