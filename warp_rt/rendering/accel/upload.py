"""Host -> device: the geometry of a Scene (prototype meshes, the object table, bounds, the top-level BVH).

One ``wp.Mesh`` per prototype: placements reference it by index and carry only a
matrix, so 1,000 instances of a mesh cost one copy of its triangles plus a
1,000-row table.  Object rows are the drawn mesh placements, then the analytic shapes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..device.constants import SCENE_ENTRY_SHIFT_DIAGONALS
from ..device.types import OBJ_MESH, SceneBox, SceneData
from ...core.motion_keys import swept_bounds
from ...core.scene import Scene, shape_local_bounds, transform_bounds
from ..arrays import device_array
from .bounds import pad_object_bounds
from .padded_mesh import make_padded_mesh
from ..materials.textures import cutout_inputs


@dataclass(eq=False)
class Geometry:
    """What the other builders and DeviceScene need from the geometry upload."""

    meshes: list  # wp.Mesh per prototype (None for empty prototypes)
    bvh: wp.Bvh  # top-level BVH over the object rows
    inst_rows: np.ndarray  # [n_mesh] the drawn instance rows (object rows 0..n_mesh-1)
    n_shape: int  # analytic shapes, object rows n_mesh..n_mesh+n_shape-1
    memory_bytes: int  # device memory of the geometry tables (meshes, BVH rows, normals)
    single_mesh: int = 0  # 1: one non-empty mesh object, no shapes, no cut-outs (traversal may skip the top level)
    flat: "FlatMesh | None" = None  # every mesh object's triangles in one world-space BVH (flat_world_mesh)

    @property
    def num_objects(self) -> int:
        return len(self.inst_rows) + self.n_shape


def uniform_materials(material_parts: list[np.ndarray]) -> np.ndarray:
    """[P] int32: prototype p's material when every one of its triangles has it (``material_parts[p]``: its
    triangles' materials), else -1 (mixed, or no triangles: the resolve reads the triangle's row of tri_material,
    traverse.resolve_surface_at).  At least one entry (no prototypes: [-1])."""
    out = [int(m[0]) if len(m) and bool(np.all(m == m[0])) else -1 for m in material_parts]
    return np.array(out or [-1], np.int32)


def single_mesh_object(kinds: np.ndarray, protos: np.ndarray, mesh_ids: list, alpha_cutouts: int) -> int:
    """1 when the scene's only object is a non-empty mesh without cut-outs, else 0.

    Traversal then queries that mesh directly instead of going through the one-leaf top-level BVH
    (1.45x the rays per second on a 300k-triangle mesh, ``tools/bench_traversal_levers.py``).
    """
    if len(kinds) != 1 or int(kinds[0]) != int(OBJ_MESH) or alpha_cutouts:
        return 0
    return int(int(mesh_ids[int(protos[0])]) != 0)


#: A flattened world-space copy is built only when it stores at most this many times the scene's
#: prototype triangles (or FLAT_MIN_TRIANGLES, whichever is more): it duplicates the geometry, and
#: instancing exists to avoid exactly that.
FLAT_MAX_EXPANSION = 2.0
FLAT_MIN_TRIANGLES = 65536
#: ... and at most this many triangles in all (memory: ~160 bytes per triangle with the padded BVH).
FLAT_MAX_TRIANGLES = 2_000_000
#: ... and only while world coordinates stay within this many diagonals of the smallest object:
#: float32 world vertices far from the origin lose the precision an object-space test keeps.
FLAT_MAX_OFFSET_DIAGONALS = 1024.0
#: ... and within this distance of the origin, far below float32's 3.4e38: points and transforms that fit
#: float32 can still place a world vertex beyond it (fuzz finding 10), where its object frame keeps it.
FLAT_MAX_WORLD_COORDINATE = 1.0e30


@dataclass(eq=False)
class FlatMesh:
    """The mesh objects' triangles in world space, one padded BVH (``SceneData.geom.flat_mesh``)."""

    padded: object  # upload.padded_mesh.PaddedMesh
    faces: np.ndarray  # [T, 2] int32: (object row, triangle of its prototype) per world triangle
    points: np.ndarray | None = None  # [V, 3] float32 world vertices (the wide BVH is built from them)
    tris: np.ndarray | None = None  # [T, 3] int32


def flat_mesh_allowed(n_shape: int, obj_protos: np.ndarray, proto_tris: np.ndarray, motion,
                      lowers: np.ndarray, uppers: np.ndarray) -> bool:
    """Whether one world-space BVH may replace the two-level traversal (see flat_world_mesh)."""
    n = len(obj_protos)
    if n < 2 or n_shape:  # one object: single_mesh; analytic shapes stay in the top level
        return False
    if motion is not None and (motion.instances or motion.prototypes or motion.shapes):
        return False  # moving geometry: the timed traversal (device.motion) works per object
    flat = int(proto_tris[obj_protos].sum())
    stored = int(proto_tris[np.unique(obj_protos)].sum())
    if flat > max(FLAT_MAX_EXPANSION * stored, FLAT_MIN_TRIANGLES) or flat > FLAT_MAX_TRIANGLES:
        return False
    smallest = float(np.linalg.norm(uppers - lowers, axis=1).min())
    far = float(np.abs(np.concatenate([lowers, uppers])).max())
    return (np.isfinite(far) and far <= FLAT_MAX_WORLD_COORDINATE
            and far <= FLAT_MAX_OFFSET_DIAGONALS * max(smallest, 1e-30))


def flat_world_mesh(scene: Scene, obj_protos: np.ndarray, o2w: np.ndarray, device: str, reach: float) -> FlatMesh:
    """Every mesh object's triangles transformed to world space (float64, then float32) in one
    padded wp.Mesh, with each world triangle's (object row, prototype triangle).

    A scene of a few objects (the Cornell box: 8 objects, 36 triangles) spends much of a ray
    in the top level and in one ``mesh_query_ray`` set-up per object box the ray enters; one
    query of the flattened mesh returns the same hit (barycentrics are affine invariant, t is
    the world ray's) at 1.42x the rays per second there (tools/bench_traversal_levers.py).
    """
    pts, tris, faces = [], [], []
    base = 0
    for row, (p, m) in enumerate(zip(obj_protos, o2w)):
        proto = scene.prototypes[int(p)]
        v = np.asarray(proto.points, np.float64) @ m[:3, :3].T + m[:3, 3]
        pts.append(v)
        tris.append(np.asarray(proto.triangles, np.int64) + base)
        nt = len(proto.triangles)
        faces.append(np.stack([np.full(nt, row, np.int32), np.arange(nt, dtype=np.int32)], -1))
        base += len(v)
    points = np.concatenate(pts).astype(np.float32)
    all_tris = np.concatenate(tris).astype(np.int32)
    padded = make_padded_mesh(points, all_tris, device, reach)
    return FlatMesh(padded, np.concatenate(faces), points, all_tris)


def cut_out_materials(scene: Scene) -> np.ndarray:
    """[M] bool: materials whose constant opacity is below opacityThreshold (UsdPreviewSurface cut-outs).

    With constant inputs such a surface is absent everywhere, so its triangles and
    shapes are left out of the device scene: no ray ever needs to skip them.
    """
    return np.array([m.opacity_threshold > 0.0 and m.opacity < m.opacity_threshold and not m.textured("opacity")
                     for m in scene.materials])


def _without_cut_shapes(shapes, cut: np.ndarray):
    keep = ~cut[shapes.material.astype(np.int64)] if len(shapes) else np.zeros(0, bool)
    if keep.all():
        return shapes
    fields = {name: getattr(shapes, name)[keep] for name in
              ("kind", "object_to_world", "params", "material", "double_sided", "instance_id", "semantic_id")}
    return type(shapes)(**fields, path=tuple(p for p, k in zip(shapes.path, keep) if k))


def without_cut_outs(scene: Scene) -> Scene:
    """The scene with cut-out triangles and shapes removed (see cut_out_materials)."""
    cut = cut_out_materials(scene)
    if not cut.any():
        return scene
    protos = []
    for proto in scene.prototypes:
        present = ~cut[np.asarray(proto.triangle_materials, np.int64)]
        protos.append(dataclasses.replace(
            proto,
            triangles=proto.triangles[present],
            corner_normals=None if proto.corner_normals is None else proto.corner_normals[present],
            triangle_materials=proto.triangle_materials[present],
            corner_uvs=None if proto.corner_uvs is None else proto.corner_uvs[present],
            corner_primvars=None if proto.corner_primvars is None else proto.corner_primvars[present],
        ))
    return scene.replace(prototypes=tuple(protos), shapes=_without_cut_shapes(scene.shapes, cut))


def scene_box(lo: np.ndarray, hi: np.ndarray, size: float) -> SceneBox:
    """The union of the padded object boxes and the near box around it (traverse.scene_entry)."""
    box = SceneBox()
    box.lower = wp.vec3(*lo)
    box.upper = wp.vec3(*hi)
    box.size = size
    near = SCENE_ENTRY_SHIFT_DIAGONALS * size
    box.near_lower = wp.vec3(*(np.asarray(lo, np.float64) - near))
    box.near_upper = wp.vec3(*(np.asarray(hi, np.float64) + near))
    return box


def prototype_reach(num_protos: int, obj_protos: np.ndarray, w2o: np.ndarray, scene_size: float) -> np.ndarray:
    """[P] how far, in a prototype's own frame, a ray's origin can be from it: the scene's diagonal
    times the largest world-to-object scale (Frobenius bound) of its placements (0: not placed).

    Origins lie within a few scene diagonals of the scene's box (camera rays from afar start there,
    traverse.enter_scene); the prototype's BVH padding scales with this, capped at
    MESH_BVH_REACH_CAP of its own diagonals (warp_rt.rendering.accel.padded_mesh.bvh_pad).
    """
    reach = np.zeros(num_protos, np.float64)
    if len(obj_protos):
        scale = np.linalg.norm(w2o[:, :3, :3].reshape(len(w2o), -1), axis=1)
        np.maximum.at(reach, obj_protos, scale * scene_size)
    return reach


def object_bounds(scene: Scene, inst_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World boxes [n_obj, 3] (lower, upper) float64 of the object rows; a moving object's box covers
    its whole motion, a deforming prototype's every key."""
    inst, shapes, motion = scene.instances, scene.shapes, scene.motion
    lowers, uppers = [], []
    for row in inst_rows:
        proto = scene.prototypes[int(inst.prototype[row])]
        p_lo, p_hi = proto.points.min(0), proto.points.max(0)
        if motion is not None and int(inst.prototype[row]) in motion.prototypes:  # every key's vertices
            p_lo, p_hi = motion.prototypes[int(inst.prototype[row])].bounds()
        if motion is not None and int(row) in motion.instances:  # the box covers the whole motion
            lo, hi = swept_bounds(p_lo, p_hi, motion.instances[int(row)])
        else:
            lo, hi = transform_bounds(p_lo, p_hi, inst.object_to_world[row])
        lowers.append(lo)
        uppers.append(hi)
    for i in range(len(shapes)):
        lo, hi = shape_local_bounds(int(shapes.kind[i]), shapes.params[i])
        if motion is not None and i in motion.shapes:
            lo, hi = swept_bounds(lo, hi, motion.shapes[i])
        else:
            lo, hi = transform_bounds(lo, hi, shapes.object_to_world[i])
        lowers.append(lo)
        uppers.append(hi)
    return np.array(lowers, np.float64), np.array(uppers, np.float64)


def build_geometry(scene: Scene, data: SceneData, device: str, keep: list, flat_allowed: bool = True) -> Geometry:
    """Fill the object, prototype and top-level BVH fields of ``data`` (``scene`` without cut-outs); ``flat_allowed``
    False: no flattened world-space mesh (warp_rt.live)."""
    memory = 0
    # --- objects: mesh placements then analytic shapes ---------------------------
    inst, shapes = scene.instances, scene.shapes
    drawn = np.array([len(scene.prototypes[int(p)].triangles) > 0 for p in inst.prototype], dtype=bool)
    inst_rows = np.nonzero(drawn)[0]
    n_mesh, n_shape = len(inst_rows), len(shapes)
    kinds = np.concatenate([np.full(n_mesh, int(OBJ_MESH), np.int32), shapes.kind.astype(np.int32)])
    protos = np.concatenate([inst.prototype[inst_rows].astype(np.int32), np.full(n_shape, -1, np.int32)])
    o2w = np.concatenate([inst.object_to_world[inst_rows], shapes.object_to_world]).reshape(-1, 4, 4)
    w2o = np.linalg.inv(o2w) if len(o2w) else np.zeros((0, 4, 4))
    params = np.concatenate([np.zeros((n_mesh, 4), np.float32), shapes.params.astype(np.float32)])
    obj_material = np.concatenate([np.full(n_mesh, -1, np.int32), shapes.material.astype(np.int32)])
    double_sided = np.concatenate(
        [
            np.array([int(scene.prototypes[int(p)].double_sided) for p in inst.prototype[inst_rows]], np.int32),
            shapes.double_sided.astype(np.int32),
        ]
    )
    instance_id = np.concatenate([inst.instance_id[inst_rows], shapes.instance_id]).astype(np.uint32)
    semantic_id = np.concatenate([inst.semantic_id[inst_rows], shapes.semantic_id]).astype(np.uint32)

    lowers, uppers = object_bounds(scene, inst_rows)
    lo, hi, scene_lo, scene_hi, scene_size = pad_object_bounds(lowers, uppers)
    reach = prototype_reach(len(scene.prototypes), protos[:n_mesh], w2o[:n_mesh], scene_size)

    # --- prototypes: one wp.Mesh each, triangle tables concatenated ---------------
    meshes, mesh_ids, tri_offsets, has_normals, padded_meshes = [], [], [], [], []
    normals_parts, material_parts = [], []
    offset = 0
    for proto in scene.prototypes:
        tri_offsets.append(offset)
        tris = np.ascontiguousarray(proto.triangles, np.int32)
        if tris.shape[0] == 0:
            padded_meshes.append(None)
            meshes.append(None)
            mesh_ids.append(0)
            has_normals.append(0)
            continue
        padded = make_padded_mesh(proto.points, tris, device, reach[len(meshes)])
        keep += [padded.points, padded.indices]
        padded_meshes.append(padded)
        meshes.append(padded.mesh)
        mesh_ids.append(padded.mesh.id)
        memory += padded.points.capacity + padded.indices.capacity + 2 * 32 * tris.shape[0]  # + BVH nodes (estimate)
        if proto.corner_normals is not None:
            normals_parts.append(np.asarray(proto.corner_normals, np.float32).reshape(-1, 3))
            has_normals.append(1)
        else:
            normals_parts.append(np.zeros((3 * tris.shape[0], 3), np.float32))
            has_normals.append(0)
        material_parts.append(np.asarray(proto.triangle_materials, np.int32))
        offset += tris.shape[0]
    corner_normals = np.concatenate(normals_parts) if normals_parts else np.zeros((3, 3), np.float32)
    tri_material = np.concatenate(material_parts) if material_parts else np.zeros(1, np.int32)
    memory += corner_normals.nbytes + tri_material.nbytes

    bvh_lo = device_array(lo, wp.vec3, device, keep)
    bvh_hi = device_array(hi, wp.vec3, device, keep)
    bvh = wp.Bvh(bvh_lo, bvh_hi)
    memory += 8 * 64 * max(len(lo), 1)  # object rows + top-level nodes (estimate)

    data.geom.bvh = bvh.id
    data.geom.box = scene_box(scene_lo, scene_hi, scene_size)
    data.geom.obj_kind = device_array(kinds, int, device, keep)
    data.geom.obj_proto = device_array(protos, int, device, keep)
    data.geom.obj_world_to_object = device_array(w2o.astype(np.float32), wp.mat44, device, keep)
    data.geom.obj_object_to_world = device_array(o2w.astype(np.float32), wp.mat44, device, keep)
    data.geom.obj_params = device_array(params, wp.vec4, device, keep)
    data.geom.obj_material = device_array(obj_material, int, device, keep)
    data.geom.obj_double_sided = device_array(double_sided, int, device, keep)
    data.geom.obj_instance_id = device_array(instance_id, wp.uint32, device, keep)
    data.geom.obj_semantic_id = device_array(semantic_id, wp.uint32, device, keep)
    data.geom.proto_mesh = device_array(np.array(mesh_ids, np.uint64).reshape(-1), wp.uint64, device, keep)
    data.geom.proto_tri_offset = device_array(np.array(tri_offsets, np.int32).reshape(-1), int, device, keep)
    data.geom.proto_has_normals = device_array(np.array(has_normals, np.int32).reshape(-1), int, device, keep)
    data.geom.corner_normals = device_array(corner_normals, wp.vec3, device, keep)
    data.geom.tri_material = device_array(tri_material, int, device, keep)
    data.geom.proto_material = device_array(
        uniform_materials([np.asarray(p.triangle_materials, np.int32) for p in scene.prototypes]), int, device, keep)
    flat = None
    proto_tris = np.array([len(p.triangles) for p in scene.prototypes], np.int64)
    cutouts = int(bool(cutout_inputs(scene)))  # tested per candidate hit: no traversal shortcut
    if flat_allowed and not cutouts and flat_mesh_allowed(n_shape, protos[:n_mesh], proto_tris, scene.motion,
                                                          lowers[:n_mesh], uppers[:n_mesh]):
        flat = flat_world_mesh(scene, protos[:n_mesh], o2w[:n_mesh], device, scene_size)
        keep += [flat.padded.mesh, flat.padded.points, flat.padded.indices]  # the wp.Mesh too: kernels hold only its id
        memory += flat.padded.points.capacity + flat.padded.indices.capacity + 2 * 32 * len(flat.faces)
        data.geom.flat_mesh = flat.padded.mesh.id
        data.geom.flat_faces = device_array(flat.faces, wp.vec2i, device, keep)
    else:
        data.geom.flat_mesh = wp.uint64(0)
        data.geom.flat_faces = device_array(np.zeros((1, 2), np.int32), wp.vec2i, device, keep)
    single = single_mesh_object(kinds, protos, mesh_ids, cutouts)
    memory += attach_wide_bvh(data, scene, device, keep, single, protos, reach, flat, scene_size, padded_meshes)
    return Geometry(meshes, bvh, inst_rows, n_shape, int(memory), single, flat)


def _wide_bytes(wide) -> int:
    return sum(a.capacity for a in (wide.boxes, wide.children, wide.tri_face, wide.tri_soa))


def attach_proto_wide(data: SceneData, scene: Scene, device: str, keep: list, reach: np.ndarray,
                      padded_meshes: list) -> tuple[list, int]:
    """Build a wide BVH per prototype mesh of at least accel.wide_bvh.WIDE_OBJECT_MIN_TRIANGLES triangles (when
    wide_allowed) for the scene query's per-object tests, and set ``geom.proto_wide`` / ``geom.proto_wide_on``
    (0 rows keep ``wp.mesh_query_ray``); returns (the WideBvh or None per prototype, their device bytes)."""
    from ..device.types import WideMesh
    from .wide_bvh import WIDE_OBJECT_MIN_TRIANGLES, build_wide_bvh, wide_allowed, wide_struct

    wides: list = []
    for k, proto in enumerate(scene.prototypes):
        n = len(proto.triangles)
        ok = padded_meshes[k] is not None and n >= WIDE_OBJECT_MIN_TRIANGLES and wide_allowed(device, n)
        wides.append(build_wide_bvh(proto.points, proto.triangles, device, float(reach[k]), padded=padded_meshes[k])
                     if ok else None)
    keep += [w for w in wides if w is not None]
    structs = [wide_struct(w) if w is not None else WideMesh() for w in wides] or [WideMesh()]
    on = np.array([int(w is not None) for w in wides] or [0], np.int32)
    data.geom.proto_wide = wp.array(structs, dtype=WideMesh, device=device)
    data.geom.proto_wide_on = device_array(on, int, device, keep)
    keep.append(data.geom.proto_wide)
    return wides, sum(_wide_bytes(w) for w in wides if w is not None)


def attach_wide_bvh(data: SceneData, scene: Scene, device: str, keep: list, single: int, protos: np.ndarray,
                    reach: np.ndarray, flat: "FlatMesh | None", scene_size: float, padded_meshes: list) -> int:
    """Build the wide BVHs: one per large prototype (attach_proto_wide), and the fast path's (the single mesh's,
    that prototype's if it has one; else the flat mesh's) when accel.wide_bvh.wide_allowed says so, setting
    ``geom.wide_on``; returns their device bytes."""
    from .wide_bvh import build_wide_bvh, wide_allowed, wide_struct

    proto_wides, memory = attach_proto_wide(data, scene, device, keep, reach, padded_meshes)
    data.geom.wide_on = 0
    src = None
    if single:
        proto = scene.prototypes[int(protos[0])]
        src = (proto.points, proto.triangles, float(reach[int(protos[0])]), padded_meshes[int(protos[0])])
    elif flat is not None:
        src = (flat.points, flat.tris, scene_size, flat.padded)  # flat_world_mesh's reach
    if src is None or not wide_allowed(device, len(src[1])):
        return memory
    wide = proto_wides[int(protos[0])] if single else None
    if wide is None:
        wide = build_wide_bvh(src[0], src[1], device, src[2], padded=src[3])
        if wide is None:
            return memory
        keep.append(wide)
        memory += _wide_bytes(wide)
    data.geom.wide = wide_struct(wide)
    data.geom.wide_on = 1
    return memory
