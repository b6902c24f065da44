"""Scene (host data) -> DeviceScene (Warp meshes, top-level BVH, tables).

One ``wp.Mesh`` per prototype: placements reference it by index and carry only a
matrix, so 1,000 instances of a mesh cost one copy of its triangles plus a
1,000-row table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

import dataclasses

from ..lights.hits import light_hit_tables
from ..lights.shaping import ies_table, shaping_row_values
from ..scene import PRIMVAR_TEXTURE, LightKind, MeshPrototype, Scene, shape_local_bounds, transform_bounds
from ..motion_keys import swept_bounds
from .bounds import pad_object_bounds
from .motion import deform_rows, motion_rows, upload_motion
from .constants import SCENE_ENTRY_SHIFT_DIAGONALS
from .padded_mesh import make_padded_mesh
from .texture_atlas import env_distribution, env_mean_radiance, pack_atlas
from .types import (
    OBJ_MESH,
    TEXTURE_INPUTS,
    EmitterData,
    LightData,
    MaterialData,
    SceneBox,
    SceneData,
    TexBindingData,
    TexLevelData,
    TextureData,
)


@dataclass(eq=False)
class DeviceScene:
    """Device-resident scene.  Keeps every Warp object alive as long as ``data`` is used."""

    data: SceneData
    device: str
    meshes: list  # wp.Mesh per prototype (None for empty prototypes)
    bvh: wp.Bvh
    keep: list  # every array referenced by ``data``
    num_objects: int
    memory_bytes: int  # device memory of the geometry tables (meshes, BVH rows, normals)
    texture_bytes: int = 0  # device memory of the texture atlas (all mip levels), bindings and dome CDFs
    camera_keys: dict | None = None  # camera path -> (first, count) rows of data.motion (moving cameras)


def _array(values: np.ndarray, dtype, device: str, keep: list, min_rows: int = 1) -> wp.array:
    """A device array; empty tables get one zero row so kernels never see a null array."""
    values = np.asarray(values)
    if values.shape[0] < min_rows:
        values = np.zeros((min_rows,) + values.shape[1:], dtype=values.dtype)
    arr = wp.array(values, dtype=dtype, device=device)
    keep.append(arr)
    return arr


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


def material_rows(scene: Scene) -> list:
    """Material table as MaterialData rows.

    With opacityThreshold > 0, opacity is presence only (the spec's cut-out mode):
    surfaces that remain are opaque.
    """
    rows = []
    for mat in scene.materials:
        m = MaterialData()
        m.diffuse = wp.vec3(*mat.diffuse_color)
        m.emissive = wp.vec3(*mat.emissive_color)
        m.specular = wp.vec3(*mat.specular_color)
        m.use_specular_workflow = int(mat.use_specular_workflow)
        m.metallic = float(mat.metallic)
        m.roughness = float(mat.roughness)
        m.clearcoat = float(mat.clearcoat)
        m.clearcoat_roughness = float(mat.clearcoat_roughness)
        m.opacity = 1.0 if mat.opacity_threshold > 0.0 else float(mat.opacity)
        m.opacity_threshold = float(mat.opacity_threshold)
        m.ior = float(mat.ior)
        m.occlusion = float(mat.occlusion)
        lobe_rows(m, mat)
        rows.append(m)
    return rows


def lobe_rows(m, mat) -> None:
    """The MaterialData fields of the lobes beyond UsdPreviewSurface (zero = neutral; warp_rt.bsdf.dielectric)."""
    from ..bsdf.dielectric import absorption_coefficient, coat_f0
    from ..bsdf.sheen import sheen_rows

    m.coat_absorb = wp.vec3(*(1.0 - min(max(float(c), 0.0), 1.0) for c in mat.coat_color))
    m.coat_f0 = coat_f0(mat.coat_ior)
    m.thin_walled = int(bool(mat.thin_walled))
    m.rough_transmission = int(bool(mat.rough_transmission))
    sigma, surface_tint = absorption_coefficient(mat.transmission_color, mat.transmission_depth, mat.thin_walled)
    m.sigma_a = wp.vec3(*sigma)
    m.trans_absorb = wp.vec3(*(1.0 - c for c in surface_tint))
    colour, loss, r = sheen_rows(mat.sheen, mat.sheen_color, mat.sheen_roughness)
    m.sheen = wp.vec3(*colour)
    m.sheen_loss = float(loss)
    m.sheen_roughness = float(r)
    m.diffuse_roughness = min(max(float(mat.diffuse_roughness), 0.0), 1.0)  # EON (warp_rt.bsdf.oren_nayar)


def light_rows(scene: Scene) -> list:
    """Light table (all lights except the DomeLight, which becomes the background)."""
    rows = []
    for light in scene.lights:
        if light.kind == LightKind.DOME:
            continue
        m = np.asarray(light.object_to_world, np.float64)
        row = LightData()
        row.kind = int(light.kind)
        row.position = wp.vec3(*m[:3, 3])
        row.axis_x = wp.vec3(*m[:3, 0])
        row.axis_y = wp.vec3(*m[:3, 1])
        row.axis_z = wp.vec3(*m[:3, 2])
        row.radiance = wp.vec3(*light.radiance)
        row.radius = float(light.radius)
        row.width = float(light.width)
        row.height = float(light.height)
        row.length = float(light.length)
        row.angle = math.radians(float(light.angle))
        row.texture = int(light.texture)
        for name, value in shaping_row_values(light.shaping).items():
            setattr(row, name, wp.vec3(*value) if name == "focus_tint" else value)
        row.ies_first = -1
        rows.append(row)
    return rows


def background_radiance(scene: Scene) -> tuple[float, float, float]:
    """The DomeLights' summed radiance (a textured dome counts with its solid-angle mean), else black."""
    total = np.zeros(3)
    for light in scene.lights:
        if light.kind == LightKind.DOME:
            factor = env_mean_radiance(scene.textures[light.texture].pixels) if light.texture >= 0 else 1.0
            total += np.asarray(light.radiance, np.float64) * factor
    return tuple(float(x) for x in total)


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


def emissive_ranks(scene: Scene) -> list[np.ndarray]:
    """Per prototype: [T] int32 rank of each triangle among its emissive triangles, -1 if not emissive."""
    emissive = np.array([m.is_emissive for m in scene.materials], dtype=bool)
    ranks = []
    for proto in scene.prototypes:
        is_em = emissive[np.asarray(proto.triangle_materials, np.int64)] if proto.num_triangles else np.zeros(0, bool)
        rank = np.full(proto.num_triangles, -1, np.int32)
        rank[is_em] = np.arange(int(is_em.sum()), dtype=np.int32)
        ranks.append(rank)
    return ranks


def emitter_rows(scene: Scene, inst_rows: np.ndarray, ranks: list[np.ndarray]) -> tuple[list, np.ndarray, np.ndarray]:
    """Emissive triangles of every drawn placement, in world space, and their selection CDF by power.

    Rows are laid out per placement in triangle order, so the emitter row of a hit is
    ``obj_emitter_base[obj] + tri_emitter_rank[triangle]``.  Only emissive triangles
    are copied (a light fixture is small next to the scene).  Degenerate triangles keep
    their row with zero power, so they are never chosen.

    Returns:
        rows (EmitterData list), cdf [E] float32, obj_emitter_base [len(inst_rows)] int32 (-1: none).
    """
    rows, power = [], []
    base = np.full(len(inst_rows), -1, np.int32)
    for j, i in enumerate(inst_rows):
        p = int(scene.instances.prototype[i])
        proto, rank = scene.prototypes[p], ranks[p]
        sel = np.nonzero(rank >= 0)[0]
        if len(sel) == 0:
            continue
        base[j] = len(rows)
        m = scene.instances.object_to_world[i]
        pts = proto.points.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
        for t in sel:
            a, b, c = pts[proto.triangles[t]]
            cross = np.cross(b - a, c - a)
            area = 0.5 * np.linalg.norm(cross)
            mat = scene.materials[int(proto.triangle_materials[t])]
            row = EmitterData()
            row.v0, row.e1, row.e2 = wp.vec3(*a), wp.vec3(*(b - a)), wp.vec3(*(c - a))
            row.normal = wp.vec3(*(cross / (2.0 * area))) if area > 0.0 else wp.vec3(0.0, 0.0, 1.0)
            row.area = float(area)
            row.radiance = wp.vec3(*mat.emissive_color)
            row.double_sided = int(proto.double_sided)
            rows.append(row)
            power.append(area * np.mean(mat.emissive_color) * (2.0 if proto.double_sided else 1.0))
    cdf = np.cumsum(power, dtype=np.float64)
    if len(cdf) and cdf[-1] > 0.0:
        cdf /= cdf[-1]
    return rows, cdf.astype(np.float32), base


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
    MESH_BVH_REACH_CAP of its own diagonals (warp_rt.device.padded_mesh.bvh_pad).
    """
    reach = np.zeros(num_protos, np.float64)
    if len(obj_protos):
        scale = np.linalg.norm(w2o[:, :3, :3].reshape(len(w2o), -1), axis=1)
        np.maximum.at(reach, obj_protos, scale * scene_size)
    return reach


def build_device_scene(scene: Scene, device: str = "cpu") -> DeviceScene:
    """Upload a Scene: prototype meshes, object table, top-level BVH, materials, lights."""
    keep: list = []
    memory = 0
    scene = without_cut_outs(scene)
    ranks = emissive_ranks(scene)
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

    lowers, uppers = [], []
    motion = scene.motion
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
    for i in range(n_shape):
        lo, hi = shape_local_bounds(int(shapes.kind[i]), shapes.params[i])
        if motion is not None and i in motion.shapes:
            lo, hi = swept_bounds(lo, hi, motion.shapes[i])
        else:
            lo, hi = transform_bounds(lo, hi, shapes.object_to_world[i])
        lowers.append(lo)
        uppers.append(hi)
    lo, hi, scene_lo, scene_hi, scene_size = pad_object_bounds(np.array(lowers, np.float64), np.array(uppers, np.float64))
    reach = prototype_reach(len(scene.prototypes), protos[:n_mesh], w2o[:n_mesh], scene_size)

    # --- prototypes: one wp.Mesh each, triangle tables concatenated ---------------
    meshes, mesh_ids, tri_offsets, has_normals = [], [], [], []
    normals_parts, material_parts = [], []
    offset = 0
    for proto in scene.prototypes:
        tri_offsets.append(offset)
        tris = np.ascontiguousarray(proto.triangles, np.int32)
        if tris.shape[0] == 0:
            meshes.append(None)
            mesh_ids.append(0)
            has_normals.append(0)
            continue
        padded = make_padded_mesh(proto.points, tris, device, reach[len(meshes)])
        keep += [padded.points, padded.indices]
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

    bvh_lo = _array(lo, wp.vec3, device, keep)
    bvh_hi = _array(hi, wp.vec3, device, keep)
    bvh = wp.Bvh(bvh_lo, bvh_hi)
    memory += 8 * 64 * max(len(lo), 1)  # object rows + top-level nodes (estimate)

    data = SceneData()
    data.bvh = bvh.id
    data.box = scene_box(scene_lo, scene_hi, scene_size)
    data.obj_kind = _array(kinds, int, device, keep)
    data.obj_proto = _array(protos, int, device, keep)
    data.obj_world_to_object = _array(w2o.astype(np.float32), wp.mat44, device, keep)
    data.obj_params = _array(params, wp.vec4, device, keep)
    data.obj_material = _array(obj_material, int, device, keep)
    data.obj_double_sided = _array(double_sided, int, device, keep)
    data.obj_instance_id = _array(instance_id, wp.uint32, device, keep)
    data.obj_semantic_id = _array(semantic_id, wp.uint32, device, keep)
    data.proto_mesh = _array(np.array(mesh_ids, np.uint64).reshape(-1), wp.uint64, device, keep)
    data.proto_tri_offset = _array(np.array(tri_offsets, np.int32).reshape(-1), int, device, keep)
    data.proto_has_normals = _array(np.array(has_normals, np.int32).reshape(-1), int, device, keep)
    data.corner_normals = _array(corner_normals, wp.vec3, device, keep)
    data.tri_material = _array(tri_material, int, device, keep)
    mats = material_rows(scene)
    data.materials = wp.array(mats, dtype=MaterialData, device=device)
    lights = light_rows(scene)
    table, ies_firsts = ies_table([l for l in scene.lights if l.kind != LightKind.DOME])
    for row, first in zip(lights, ies_firsts):
        row.ies_first = first
    data.ies_table = _array(table, float, device, keep)
    lo, hi, rows, unbounded = light_hit_tables([l for l in scene.lights if l.kind != LightKind.DOME])
    data.num_bounded_lights = len(rows)
    data.light_bvh_rows = _array(rows, int, device, keep)
    data.num_unbounded_lights = len(unbounded)
    data.unbounded_lights = _array(unbounded, int, device, keep)
    data.light_bvh = wp.uint64(0)
    if len(rows):
        light_bvh = wp.Bvh(_array(lo, wp.vec3, device, keep), _array(hi, wp.vec3, device, keep))
        keep.append(light_bvh)
        data.light_bvh = light_bvh.id
    data.num_lights = len(lights)
    data.lights = wp.array(lights or [LightData()], dtype=LightData, device=device)
    emitters, cdf, emitter_base = emitter_rows(scene, inst_rows, ranks)
    data.obj_emitter_base = _array(np.concatenate([emitter_base, np.full(n_shape, -1, np.int32)]), int, device, keep)
    data.tri_emitter_rank = _array(np.concatenate(ranks) if ranks else np.zeros(1, np.int32), int, device, keep)
    data.num_emitters = len(emitters)
    data.emitters = wp.array(emitters or [EmitterData()], dtype=EmitterData, device=device)
    data.emitter_cdf = _array(cdf, float, device, keep)
    keep += [data.materials, data.lights, data.emitters]
    data.background = wp.vec3(*background_radiance(scene))
    data.obj_object_to_world = _array(o2w.astype(np.float32), wp.mat44, device, keep)
    tex_bytes = build_textures(scene, data, device, keep)
    table, camera_keys = motion_rows(motion, inst_rows, n_shape, [c.path for c in scene.cameras])
    data.motion = upload_motion(table, device, keep, deform_rows(motion, scene.prototypes, device, keep))
    return DeviceScene(data, device, meshes, bvh, keep, n_mesh + n_shape, int(memory), tex_bytes, camera_keys)


def corner_primvar_rows(scene: Scene) -> np.ndarray | None:
    """[3 * T_total, 4] float32 primvar-reader values at every triangle corner, None when no mesh has any."""
    if not any(p.corner_primvars is not None for p in scene.prototypes):
        return None
    parts = [np.asarray(p.corner_primvars if p.corner_primvars is not None else np.zeros((p.num_triangles, 3, 4)),
                        np.float32).reshape(-1, 4) for p in scene.prototypes if p.num_triangles]
    return np.concatenate(parts)


def binding_rows(scene: Scene) -> tuple[list, np.ndarray, np.ndarray]:
    """TexBindingData rows grouped by material, with per-material first row and count."""
    rows, first, count = [], [], []
    for mat in scene.materials:
        first.append(len(rows))
        count.append(len(mat.texture_inputs))
        for b in mat.texture_inputs:
            r = TexBindingData()
            r.input = TEXTURE_INPUTS.index(b.input)
            r.texture = int(b.texture)
            r.channel = int(b.channels[0])
            r.count = len(b.channels)
            r.wrap_s, r.wrap_t = int(b.wrap_s), int(b.wrap_t)
            r.scale, r.bias, r.fallback = wp.vec4(*b.scale), wp.vec4(*b.bias), wp.vec4(*b.fallback)
            r.xf_s, r.xf_t = wp.vec3(*b.transform[0]), wp.vec3(*b.transform[1])
            r.st_fallback = wp.vec2(*b.st_fallback)
            r.det = abs(b.transform[0][0] * b.transform[1][1] - b.transform[0][1] * b.transform[1][0])
            rows.append(r)
    return rows, np.array(first, np.int32), np.array(count, np.int32)


def dome_rotation(m: np.ndarray) -> np.ndarray:
    """[3, 3] nearest orthogonal matrix to a DomeLight's linear part (scale and shear removed)."""
    u, _, vt = np.linalg.svd(np.asarray(m, np.float64)[:3, :3])
    return u @ vt


def build_textures(scene: Scene, data: SceneData, device: str, keep: list) -> int:
    """Fill the texture and environment fields of ``data``; returns their device bytes.

    Scenes without textures get one-row placeholders (a few bytes) and ``num_textures`` 0.
    """
    textured_protos = [int(p.corner_uvs is not None) for p in scene.prototypes]
    uv_parts = []
    for proto in scene.prototypes:
        if proto.num_triangles == 0:
            continue
        uvs = proto.corner_uvs if proto.corner_uvs is not None else np.zeros((proto.num_triangles, 3, 2))
        uv_parts.append(np.asarray(uvs, np.float32).reshape(-1, 2))
    has_bindings = any(m.texture_inputs for m in scene.materials)
    corner_uvs = np.concatenate(uv_parts) if (uv_parts and has_bindings) else np.zeros((1, 2), np.float32)
    data.proto_has_uvs = _array(np.array(textured_protos if has_bindings else [0] * len(scene.prototypes),
                                         np.int32).reshape(-1), int, device, keep)
    data.corner_uvs = _array(corner_uvs, wp.vec2, device, keep)
    corner_primvars = corner_primvar_rows(scene)
    data.has_corner_primvars = int(corner_primvars is not None)
    corner_primvars = corner_primvars if corner_primvars is not None else np.zeros((1, 4), np.float32)
    data.corner_primvars = _array(corner_primvars, wp.vec4, device, keep)

    atlas = pack_atlas(scene.textures)
    data.num_textures = len(scene.textures)
    data.tex_pixels = _array(atlas.pixels, float, device, keep)
    tex_rows = []
    for first, levels, channels, width, height in atlas.textures:
        t = TextureData()
        t.first_level, t.num_levels, t.channels, t.width, t.height = (int(first), int(levels), int(channels),
                                                                      int(width), int(height))
        tex_rows.append(t)
    level_rows = []
    for offset, width, height in atlas.levels:
        lv = TexLevelData()
        lv.offset, lv.width, lv.height = int(offset), int(width), int(height)
        level_rows.append(lv)
    data.textures = wp.array(tex_rows or [TextureData()], dtype=TextureData, device=device)
    data.tex_levels = wp.array(level_rows or [TexLevelData()], dtype=TexLevelData, device=device)
    rows, first, count = binding_rows(scene)
    data.tex_bindings = wp.array(rows or [TexBindingData()], dtype=TexBindingData, device=device)
    data.mat_tex_first = _array(first, int, device, keep)
    data.mat_tex_count = _array(count, int, device, keep)
    keep += [data.textures, data.tex_levels, data.tex_bindings]
    nbytes = atlas.nbytes + 64 * len(rows) + corner_uvs.nbytes + corner_primvars.nbytes

    # --- environment: constant domes, and the first textured dome with its sampling CDFs ----------
    const = np.zeros(3)
    dome = None
    for light in scene.lights:
        if light.kind != LightKind.DOME:
            continue
        if light.texture >= 0 and dome is None:
            dome = light
        else:
            const += np.asarray(light.radiance, np.float64) * (
                env_mean_radiance(scene.textures[light.texture].pixels) if light.texture >= 0 else 1.0)
    data.env_const = wp.vec3(*const)
    data.env_texture = -1
    data.env_width = data.env_height = 0
    marg, cond = np.zeros(1, np.float32), np.zeros(1, np.float32)
    rot = np.eye(3)
    if dome is not None:
        tex = scene.textures[dome.texture]
        rot = dome_rotation(dome.object_to_world)
        data.env_texture = int(dome.texture)
        data.env_radiance = wp.vec3(*dome.radiance)
        dist = env_distribution(tex.pixels)
        if dist is not None:
            marg, cond = dist[0], dist[1].reshape(-1)
            data.env_width, data.env_height = tex.width, tex.height
    data.env_light_to_world = wp.mat33(*rot.astype(np.float32).reshape(-1))
    data.env_world_to_light = wp.mat33(*rot.T.astype(np.float32).reshape(-1))
    data.env_marginal_cdf = _array(marg, float, device, keep)
    data.env_conditional_cdf = _array(cond, float, device, keep)

    # --- opacity textures with opacityThreshold: checked during traversal -----------------------
    cutout = np.full(len(scene.materials), -1, np.int32)
    for m, mat in enumerate(scene.materials):
        if mat.opacity_threshold > 0.0:
            for k, b in enumerate(mat.texture_inputs):
                if b.input == "opacity" and b.texture != PRIMVAR_TEXTURE:
                    cutout[m] = int(first[m]) + k
    data.alpha_cutouts = int((cutout >= 0).any())
    data.mat_cutout_binding = _array(cutout, int, device, keep)
    return int(nbytes + marg.nbytes + cond.nbytes)
