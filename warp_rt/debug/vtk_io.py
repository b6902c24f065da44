"""Recorded rays and the scene as VTK data (pyvista), and the ``.vtm`` file ParaView opens.

Everything is in world space [scene units].  The 3D view (:mod:`warp_rt.debug.view`)
draws these same objects; ``save_vtm`` writes them as one MultiBlock:

    rays     PolyData, one line cell per segment; cell arrays kind, depth, sample, flags,
             instance_id, pixel (index into the recorded pixels), weight [3],
             contribution [3], rgb [3] uint8 (the view's colour; untick "Map Scalars"
             in ParaView to see it); field data ``kind_names``.
    hits     PolyData points at the segment ends that hit a surface; point arrays
             normal [3] (shading normal, facing the incoming ray), instance_id, kind, depth.
    scene    MultiBlock: one PolyData per mesh placement (prototype points moved by
             object_to_world) and per analytic shape; cell arrays rgb (material diffuse
             colour) and instance_id.
    lights   MultiBlock of light glyphs (outlines, markers, arrows).
    camera   PolyData lines: the render camera's frustum.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import SettingsError
from ..core.scene import LightKind, Projection, Scene, ShapeKind
from .trace import FLAG_BLOCKED, FLAG_MISS, LIGHT_KINDS, SEGMENT_KINDS, RayRecords

if TYPE_CHECKING:
    import pyvista as pv

#: Colour of each segment kind (sRGB 0..255), fixed so that pictures compare.
#: Saturated hues far apart from each other and from the dark background.
KIND_COLORS: dict[str, tuple[int, int, int]] = {
    "camera": (0, 200, 255),  # cyan
    "shadow": (255, 220, 0),  # yellow
    "reflection": (255, 0, 255),  # magenta
    "refraction": (0, 255, 0),  # green
    "glossy": (255, 128, 0),  # orange
    "diffuse": (150, 90, 255),  # violet
    "light_sample": (255, 90, 90),  # salmon
}
#: Blocked shadow / light-sample rays are drawn in their kind's colour times this.
BLOCKED_SHADE = 0.35
#: Triangles of scene meshes drawn at most (the rest are skipped evenly; the view notes it).
MAX_TRIANGLES_SHOWN = 200_000
#: Above this many mesh placements, the placements of each prototype are merged into one block.
MAX_PLACEMENT_BLOCKS = 256
#: Size of light markers and arrows, as a fraction of the scene's bounds diagonal.
GLYPH_SCALE = 0.03
#: The frustum is drawn this fraction of the way from the camera to the scene's centre (a small
#: pyramid at the camera: it shows where the camera is without hiding the scene).
FRUSTUM_DEPTH_FRACTION = 0.25
#: ... and at least this fraction of the scene's bounds diagonal (a camera inside or past the scene).
MIN_FRUSTUM_DEPTH = 0.1
#: Tessellation of analytic spheres / cylinders / disks drawn for the view (segments per turn).
CIRCLE_RESOLUTION = 48


def kind_rgb(kind: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """[N, 3] uint8 colour per segment: its kind's colour, darker when blocked."""
    table = np.array([KIND_COLORS[name] for name in SEGMENT_KINDS], np.float64)
    rgb = table[np.asarray(kind, np.int64)]
    blocked = (np.asarray(flags) & FLAG_BLOCKED) != 0
    rgb[blocked] *= BLOCKED_SHADE
    return np.round(rgb).astype(np.uint8)


def _pv():
    import pyvista as pv

    return pv


def rays_polydata(records: RayRecords) -> pv.PolyData:
    """All recorded segments as line cells (2 points each) with their data as cell arrays."""
    pv = _pv()
    seg = records.concatenated()
    n = len(seg["kind"])
    points = np.empty((2 * n, 3), np.float64)
    points[0::2] = seg["origin"]
    points[1::2] = seg["end"]
    lines = np.column_stack([np.full(n, 2), 2 * np.arange(n), 2 * np.arange(n) + 1]).ravel()
    poly = pv.PolyData(points, lines=lines) if n else pv.PolyData()
    if n:
        poly.cell_data["kind"] = seg["kind"].astype(np.int32)
        poly.cell_data["depth"] = seg["depth"].astype(np.int32)
        poly.cell_data["sample"] = seg["sample"].astype(np.int32)
        poly.cell_data["flags"] = seg["flags"].astype(np.int32)
        poly.cell_data["instance_id"] = seg["instance_id"].astype(np.uint32)
        poly.cell_data["pixel"] = seg["pixel_index"].astype(np.int32)
        poly.cell_data["weight"] = seg["weight"].astype(np.float32)
        poly.cell_data["contribution"] = seg["contribution"].astype(np.float32)
        poly.cell_data["rgb"] = kind_rgb(seg["kind"], seg["flags"])
    poly.field_data["kind_names"] = np.array(SEGMENT_KINDS)
    return poly


def hit_mask(kind: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """[N] bool: segments whose end is a surface hit (not a miss, not a ray to a light)."""
    return ((np.asarray(flags) & FLAG_MISS) == 0) & ~np.isin(kind, LIGHT_KINDS)


def hits_polydata(records: RayRecords) -> pv.PolyData:
    """The surface hits (segment ends) as points with their shading normals."""
    pv = _pv()
    seg = records.concatenated()
    keep = hit_mask(seg["kind"], seg["flags"])
    poly = pv.PolyData(seg["end"][keep].astype(np.float64)) if keep.any() else pv.PolyData()
    if keep.any():
        poly.point_data["normal"] = seg["normal"][keep].astype(np.float32)
        poly.point_data["instance_id"] = seg["instance_id"][keep].astype(np.uint32)
        poly.point_data["kind"] = seg["kind"][keep].astype(np.int32)
        poly.point_data["depth"] = seg["depth"][keep].astype(np.int32)
    return poly


def _transform_points(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    """[N, 3] points under a [4, 4] column-convention matrix."""
    return np.asarray(p, np.float64) @ m[:3, :3].T + m[:3, 3]


def _material_rgb(scene: Scene, material: np.ndarray) -> np.ndarray:
    """[T, 3] uint8 display colour (diffuse colour, gamma 2.2 for the screen) per triangle."""
    table = np.array([m.diffuse_color for m in scene.materials], np.float64).reshape(-1, 3)
    rgb = np.clip(table[np.clip(material, 0, len(table) - 1)], 0.0, 1.0) ** (1.0 / 2.2)
    return np.round(255.0 * rgb).astype(np.uint8)


def _triangle_stride(scene: Scene, max_triangles: int) -> int:
    total = scene.num_instanced_triangles
    return max(1, math.ceil(total / max_triangles)) if max_triangles > 0 else 1


def scene_meshes(scene: Scene, max_triangles: int = MAX_TRIANGLES_SHOWN) -> tuple[list, str | None]:
    """One PolyData per mesh placement (world space), and a note when triangles were skipped.

    Above ``max_triangles`` rendered triangles, every k-th triangle is kept (k the
    smallest stride that fits).  Above ``MAX_PLACEMENT_BLOCKS`` placements, the
    placements of each prototype are merged into one PolyData.

    Returns:
        ([(name, PolyData)], note or None).
    """
    pv = _pv()
    stride = _triangle_stride(scene, max_triangles)
    inst = scene.instances
    merge = len(inst) > MAX_PLACEMENT_BLOCKS
    parts: dict[str, list] = {}
    for i in range(len(inst)):
        proto = scene.prototypes[int(inst.prototype[i])]
        tris = np.asarray(proto.triangles, np.int64)[::stride]
        if not len(tris):
            continue
        pts = _transform_points(inst.object_to_world[i], proto.points)
        iid = int(inst.instance_id[i])
        path, index = scene.instance_paths.get(iid, (proto.path, -1))
        name = f"{proto.path} (merged placements)" if merge else (f"{path}[{index}]" if index >= 0 else path)
        if not merge and name in parts:
            name = f"{name} #{i}"
        parts.setdefault(name, []).append((pts, tris, np.asarray(proto.triangle_materials)[::stride], iid))
    out = []
    for name, pieces in parts.items():
        offsets = np.cumsum([0] + [len(p[0]) for p in pieces[:-1]])
        pts = np.concatenate([p[0] for p in pieces])
        tris = np.concatenate([p[1] + off for p, off in zip(pieces, offsets)])
        faces = np.column_stack([np.full(len(tris), 3), tris]).ravel()
        poly = pv.PolyData(pts, faces=faces)
        poly.cell_data["rgb"] = _material_rgb(scene, np.concatenate([p[2] for p in pieces]))
        poly.cell_data["instance_id"] = np.concatenate(
            [np.full(len(p[1]), p[3], np.uint32) for p in pieces])
        out.append((name, poly))
    note = None
    if stride > 1:
        note = (f"meshes: showing every {stride}th triangle "
                f"({scene.num_instanced_triangles} rendered, cap {max_triangles})")
    return out, note


def shape_meshes(scene: Scene) -> list:
    """The analytic shapes tessellated for display: [(prim path, PolyData)] in world space."""
    pv = _pv()
    shapes = scene.shapes
    out = []
    for i in range(len(shapes)):
        kind = int(shapes.kind[i])
        a, b = float(shapes.params[i][0]), float(shapes.params[i][1])
        if kind == ShapeKind.SPHERE:
            mesh = pv.Sphere(radius=a, theta_resolution=CIRCLE_RESOLUTION, phi_resolution=CIRCLE_RESOLUTION // 2)
        elif kind == ShapeKind.CYLINDER:
            mesh = pv.Cylinder(direction=(0.0, 0.0, 1.0), radius=a, height=b, resolution=CIRCLE_RESOLUTION)
        elif kind == ShapeKind.PLANE:
            mesh = pv.Plane(direction=(0.0, 0.0, 1.0), i_size=a, j_size=b, i_resolution=1, j_resolution=1)
        else:
            continue
        mesh = mesh.triangulate().transform(np.asarray(shapes.object_to_world[i], np.float64), inplace=False)
        mesh.cell_data["rgb"] = _material_rgb(scene, np.full(mesh.n_cells, int(shapes.material[i])))
        mesh.cell_data["instance_id"] = np.full(mesh.n_cells, int(shapes.instance_id[i]), np.uint32)
        out.append((shapes.path[i], mesh))
    return out


def _polyline(points: np.ndarray, closed: bool) -> pv.PolyData:
    pv = _pv()
    idx = list(range(len(points))) + ([0] if closed else [])
    return pv.PolyData(np.asarray(points, np.float64), lines=np.array([len(idx), *idx]))


def _circle(radius: float, axis: int = 2) -> np.ndarray:
    """[CIRCLE_RESOLUTION, 3] points of a circle about the origin, normal to local ``axis``."""
    t = np.linspace(0.0, 2.0 * np.pi, CIRCLE_RESOLUTION, endpoint=False)
    u, v = radius * np.cos(t), radius * np.sin(t)
    cols = [c for c in range(3) if c != axis]
    p = np.zeros((len(t), 3))
    p[:, cols[0]], p[:, cols[1]] = u, v
    return p


def light_glyphs(scene: Scene, size: float) -> tuple[list, list[str]]:
    """Markers for the lights, in world space, and notes for lights that are not drawn.

    POINT: a small sphere; SPHERE: its sphere; RECT / DISK: their outline plus an arrow
    along the emission direction (local -Z); CYLINDER: its cylinder (axis local X);
    DISTANT: an arrow pointing along the light's direction toward the scene.
    DOME lights surround everything and are only noted.

    Args:
        size: marker size [scene units].
    """
    pv = _pv()
    lo, hi = scene.bounds()
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), size)
    out, notes = [], []
    for light in scene.lights:
        m = np.asarray(light.object_to_world, np.float64)
        pos = m[:3, 3]
        emit = m[:3, :3] @ np.array([0.0, 0.0, -1.0])
        emit = emit / max(float(np.linalg.norm(emit)), np.finfo(np.float64).tiny)
        kind = LightKind(light.kind)
        parts = []
        if kind == LightKind.POINT:
            parts.append(pv.Sphere(radius=0.5 * size, center=pos))
        elif kind == LightKind.SPHERE:
            parts.append(pv.Sphere(radius=light.radius, theta_resolution=24, phi_resolution=12).transform(
                m, inplace=False))
        elif kind in (LightKind.RECT, LightKind.DISK):
            if kind == LightKind.RECT:
                w, h = 0.5 * light.width, 0.5 * light.height
                local = np.array([[-w, -h, 0.0], [w, -h, 0.0], [w, h, 0.0], [-w, h, 0.0]])
            else:
                local = _circle(light.radius)
            parts.append(_polyline(_transform_points(m, local), closed=True))
            parts.append(pv.Arrow(start=pos, direction=emit, scale=3.0 * size))
        elif kind == LightKind.CYLINDER:
            parts.append(pv.Cylinder(direction=(1.0, 0.0, 0.0), radius=light.radius, height=light.length,
                                     resolution=24, capping=False).transform(m, inplace=False))
        elif kind == LightKind.DISTANT:
            start = centre - emit * (1.2 * radius)
            parts.append(pv.Arrow(start=start, direction=emit, scale=0.4 * radius))
        else:
            notes.append(f"{light.path}: dome light (the environment), not drawn")
            continue
        mesh = parts[0] if len(parts) == 1 else parts[0].merge(parts[1:])
        out.append((light.path, mesh))
    return out, notes


def frustum_polydata(records: RayRecords, depth: float | None = None) -> pv.PolyData:
    """The render camera's frustum as lines: apex (or near rectangle) to the image rectangle.

    Args:
        depth: distance of the far rectangle from the camera [scene units]; None: half
            the scene's bounds diagonal (``scene_depth`` gives a better one from the scene).
    """
    model = records.camera
    c2w = np.asarray(model.camera_to_world, np.float64)
    xmin, xmax, ymin, ymax = model.window
    if depth is None:
        depth = 0.5 * records.scene_radius
    window = np.array([[xmin, ymax], [xmax, ymax], [xmax, ymin], [xmin, ymin]])  # image TL, TR, BR, BL
    if model.projection == Projection.PERSPECTIVE:
        far = np.column_stack([window * depth, np.full(4, -depth)])
        near = np.zeros((1, 3))
    else:
        far = np.column_stack([window, np.full(4, -depth)])
        near = np.column_stack([window, np.zeros(4)])
    # an "up" tick above the top edge of the image rectangle
    top_mid = 0.5 * (far[0] + far[1])
    tick = top_mid + np.array([0.0, 0.15 * (far[0][1] - far[3][1]), 0.0])
    local = np.vstack([near, far, [tick]])
    pts = _transform_points(c2w, local)
    n_near = len(near)
    f = [n_near + k for k in range(4)]
    lines = []
    for k in range(4):
        lines += [2, (k if n_near == 4 else 0), f[k]]
        lines += [2, f[k], f[(k + 1) % 4]]
        if n_near == 4:
            lines += [2, k, (k + 1) % 4]
    t = len(local) - 1
    lines += [2, f[0], t, 2, t, f[1]]
    return _pv().PolyData(pts, lines=np.array(lines))


def scene_depth(records: RayRecords, scene: Scene) -> float:
    """Frustum depth [scene units]: a fraction of the distance from the camera to the scene's centre."""
    lo, hi = scene.bounds()
    centre = 0.5 * (lo + hi)
    along = float(np.dot(centre - records.camera.position, records.camera.forward))
    return FRUSTUM_DEPTH_FRACTION * max(along, MIN_FRUSTUM_DEPTH * records.scene_radius, np.finfo(np.float32).eps)


def build_multiblock(records: RayRecords, scene: Scene, max_triangles: int = MAX_TRIANGLES_SHOWN) -> pv.MultiBlock:
    """Rays, hits, scene meshes and shapes, lights and the camera frustum as one MultiBlock."""
    pv = _pv()
    root = pv.MultiBlock()
    root["rays"] = rays_polydata(records)
    root["hits"] = hits_polydata(records)
    geometry = pv.MultiBlock()
    meshes, _ = scene_meshes(scene, max_triangles)
    for name, poly in meshes + shape_meshes(scene):
        geometry[name] = poly
    root["scene"] = geometry
    lights = pv.MultiBlock()
    for name, poly in light_glyphs(scene, GLYPH_SCALE * records.scene_radius)[0]:
        lights[name] = poly
    root["lights"] = lights
    root["camera"] = frustum_polydata(records, scene_depth(records, scene))
    return root


def check_vtm_path(path: str) -> Path:
    """``path`` as a Path; SettingsError unless it ends in .vtm in an existing folder."""
    target = Path(path)
    if target.suffix.lower() != ".vtm":
        raise SettingsError(f"--save {path}: the file must end in .vtm (a VTK MultiBlock ParaView opens)")
    if not target.parent.is_dir():
        raise SettingsError(f"--save {path}: folder {target.parent} does not exist")
    return target


def save_vtm(path: str, records: RayRecords, scene: Scene, max_triangles: int = MAX_TRIANGLES_SHOWN) -> list[str]:
    """Write the MultiBlock to ``path`` (``.vtm`` plus a folder of ``.vtp`` files) for ParaView.

    Returns:
        The files written (the .vtm first).

    Raises:
        SettingsError: ``path`` does not end in .vtm or its folder does not exist.
    """
    target = check_vtm_path(path)
    block = build_multiblock(records, scene, max_triangles)
    block.save(str(target))
    folder = target.with_suffix("")
    extra = sorted(str(p) for p in folder.rglob("*") if p.is_file()) if folder.is_dir() else []
    return [str(target)] + extra
