"""Shared pieces of the stability suite: materials, closed meshes, lights, and the checked render.

``render`` is the only way the suite renders: it asserts the invariants of issue 6
case 7 on every image (no NaN or Inf in any output, no negative radiance, distances
+inf exactly on misses) and, by default, that one and two worker threads give the
same image bit for bit.
"""

from __future__ import annotations

import numpy as np
from scene_builders import translate

import warp_rt
from warp_rt.core.scene import Light, LightKind, Material, MeshPrototype

#: Image size of most stability renders [px]: tiny (the suite runs in CI on two cores),
#: large enough that analytic masks have interior pixels.
SIZE = 24

WHITE = Material(path="/white", diffuse_color=(1.0, 1.0, 1.0), use_specular_workflow=True,
                 specular_color=(0.0, 0.0, 0.0), roughness=1.0)
BLACK = Material(path="/black", diffuse_color=(0.0, 0.0, 0.0), use_specular_workflow=True,
                 specular_color=(0.0, 0.0, 0.0), roughness=1.0)
MIRROR = Material(path="/mirror", diffuse_color=(1.0, 1.0, 1.0), metallic=1.0, roughness=0.0)
EMIT_WHITE = Material(path="/emit", diffuse_color=(0.0, 0.0, 0.0), emissive_color=(1.0, 1.0, 1.0),
                      use_specular_workflow=True, specular_color=(0.0, 0.0, 0.0), roughness=1.0)


def glass(ior: float = 1.5, path: str = "/glass") -> Material:
    """A clear dielectric: opacity 0, black diffuse, no opaque specular lobe."""
    return Material(path=path, diffuse_color=(0.0, 0.0, 0.0), use_specular_workflow=True,
                    specular_color=(0.0, 0.0, 0.0), roughness=0.0, opacity=0.0, ior=ior)


def frame_with_z(z, origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """[4, 4] rigid frame whose local +Z is the unit vector along ``z``, placed at ``origin``."""
    z = np.asarray(z, np.float64)
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, origin
    return m


def distant_light(to_light, irradiance: float, angle: float = 0.0, path: str = "/Sun") -> Light:
    """A DistantLight shining from direction ``to_light`` (it travels along -to_light), irradiance E."""
    return Light(path, LightKind.DISTANT, frame_with_z(to_light), (irradiance,) * 3, angle=angle)


def dome(radiance: float, path: str = "/Dome") -> Light:
    return Light(path, LightKind.DOME, np.eye(4), (radiance,) * 3)


def box_prototype(lo, hi, material: int = 0, path: str = "/Box", subdivisions: int = 1,
                  inward: bool = False, double_sided: bool = False) -> MeshPrototype:
    """A closed axis-aligned box [lo, hi] of shared vertices, each face an n x n grid of quads.

    Every edge and vertex is shared by its neighbouring triangles (an indexed, closed,
    2-manifold mesh), so rays through edges and vertices test watertightness.

    Args:
        lo, hi: opposite corners [3].
        subdivisions: quads per face edge (n): 12 n^2 triangles.
        inward: wind the triangles so the normals point into the box.
    """
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    n = subdivisions
    index: dict[tuple[int, int, int], int] = {}
    points: list[np.ndarray] = []
    triangles: list[tuple[int, int, int]] = []

    def vertex(i: int, j: int, k: int) -> int:
        key = (i, j, k)
        if key not in index:
            index[key] = len(points)
            points.append(lo + (hi - lo) * np.array([i, j, k], np.float64) / n)
        return index[key]

    for axis in range(3):
        u_axis, v_axis = (axis + 1) % 3, (axis + 2) % 3
        for side in (0, n):
            for a in range(n):
                for b in range(n):
                    corners = []
                    for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        ijk = [0, 0, 0]
                        ijk[axis], ijk[u_axis], ijk[v_axis] = side, a + du, b + dv
                        corners.append(vertex(*ijk))
                    # (u, v, axis) is right-handed: CCW in (u, v) faces +axis
                    if (side == n) == inward:
                        corners = corners[::-1]
                    triangles.append((corners[0], corners[1], corners[2]))
                    triangles.append((corners[0], corners[2], corners[3]))
    tris = np.array(triangles, np.int32)
    return MeshPrototype(path, np.array(points, np.float32), tris, None, np.full(len(tris), material, np.int32),
                         double_sided)


def uv_sphere_prototype(radius: float, segments: int = 24, rings: int = 12, material: int = 0,
                        path: str = "/MeshSphere") -> MeshPrototype:
    """A closed, indexed UV sphere (poles shared), outward CCW."""
    points = [(0.0, 0.0, -radius)]
    for r in range(1, rings):
        theta = np.pi * r / rings - 0.5 * np.pi
        for s in range(segments):
            phi = 2.0 * np.pi * s / segments
            points.append((radius * np.cos(theta) * np.cos(phi), radius * np.cos(theta) * np.sin(phi),
                           radius * np.sin(theta)))
    points.append((0.0, 0.0, radius))
    top = len(points) - 1

    def ring(r: int, s: int) -> int:
        return 1 + (r - 1) * segments + s % segments

    tris = []
    for s in range(segments):
        tris.append((0, ring(1, s + 1), ring(1, s)))
        tris.append((top, ring(rings - 1, s), ring(rings - 1, s + 1)))
    for r in range(1, rings - 1):
        for s in range(segments):
            a, b, c, d = ring(r, s), ring(r, s + 1), ring(r + 1, s + 1), ring(r + 1, s)
            tris.append((a, b, c))
            tris.append((a, c, d))
    tris = np.array(tris, np.int32)
    return MeshPrototype(path, np.array(points, np.float32), tris, None, np.full(len(tris), material, np.int32))


def scaled(m: np.ndarray, scale: float, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The placement m seen in a world scaled by ``scale`` about the origin, then moved by ``offset``."""
    s = np.diag([scale, scale, scale, 1.0])
    return translate(*offset) @ s @ m


def check_invariants(film: warp_rt.Film, what: str = "") -> None:
    """Case 7: every output finite (distances +inf exactly on misses), radiance non-negative."""
    beauty = film.beauty
    assert np.all(np.isfinite(beauty)), f"{what}: NaN/Inf in beauty"
    assert beauty[..., :3].min() >= 0.0, f"{what}: negative radiance {beauty[..., :3].min()}"
    assert np.all((beauty[..., 3] >= 0.0) & (beauty[..., 3] <= 1.0)), f"{what}: alpha outside [0, 1]"
    hit = film.aovs.get("instance_id")
    for name, arr in film.aovs.items():
        if arr.dtype.kind != "f":
            continue
        assert not np.isnan(arr).any(), f"{what}: NaN in AOV {name}"
        if name.startswith("distance"):
            if hit is not None:
                assert np.all(np.isfinite(arr[hit > 0])), f"{what}: {name} not finite on a hit"
                assert np.all(np.isposinf(arr[hit == 0])), f"{what}: {name} not +inf on a miss"
        else:
            assert np.all(np.isfinite(arr)), f"{what}: Inf in AOV {name}"


def render(scene, check_threads: bool = True, **kw) -> warp_rt.Film:
    """Render with RenderSettings(**kw) (tiny defaults), assert the case 7 invariants, return the Film.

    With ``check_threads`` the image is rendered with 1 and with 2 threads and every
    output must be identical.
    """
    kw.setdefault("width", SIZE)
    kw.setdefault("height", SIZE)
    kw.setdefault("aovs", ())
    kw.pop("threads", None)
    film = warp_rt.render(scene, warp_rt.RenderSettings(threads=1, **kw))
    what = f"{kw.get('integrator', 'raycast')}"
    check_invariants(film, what)
    if check_threads:
        other = warp_rt.render(scene, warp_rt.RenderSettings(threads=2, **kw))
        np.testing.assert_array_equal(film.beauty, other.beauty, err_msg=f"{what}: threads 1 vs 2 differ")
        for name in film.aovs:
            np.testing.assert_array_equal(film.aovs[name], other.aovs[name], err_msg=f"{what}: AOV {name}")
    return film
