"""Scene traversal: closest hit, any hit (shadow rays), surface resolution, ray offsets.

Two levels: a top-level ``wp.Bvh`` over object bounds in world space, then per
object either Warp's own mesh BVH (``wp.mesh_query_ray``, a watertight test; the BVH
is padded, warp_rt.device.padded_mesh, and far origins start at the scene's box,
``scene_entry``) in the object's frame, or a closed-form analytic shape.  A world ray is carried into
an object's frame without normalising its direction, so ``t`` means the same in
both frames.

Opacity textures with ``opacityThreshold`` (UsdPreviewSurface cut-outs): when the scene
has any (``scene.alpha_cutouts``, a uniform flag set by the builder), mesh candidates
are re-queried past every hit whose opacity is below the threshold, for closest hits
and shadow rays alike.  Scenes without such materials take the plain path.
"""

from __future__ import annotations

import warp as wp

from .constants import (
    SCENE_ENTRY_BACKOFF_DISTANCE,
    SCENE_ENTRY_BACKOFF_SIZE,
    SCENE_ENTRY_SHIFT_DIAGONALS,
    RAY_OFFSET_ABSOLUTE,
    RAY_OFFSET_RELATIVE,
    SLAB_EXIT_WIDENING,
)
from .intersect import ray_shape
from .textures import binding_value
from .types import OBJ_MESH, Hit, SceneData, Surface

_OFFSET_REL = wp.constant(RAY_OFFSET_RELATIVE)
_OFFSET_ABS = wp.constant(RAY_OFFSET_ABSOLUTE)
_ENTRY_BACKOFF_SIZE = wp.constant(SCENE_ENTRY_BACKOFF_SIZE)
_ENTRY_BACKOFF_DISTANCE = wp.constant(SCENE_ENTRY_BACKOFF_DISTANCE)
_ENTRY_SHIFT_DIAGONALS = wp.constant(SCENE_ENTRY_SHIFT_DIAGONALS)
_SLAB_EXIT_WIDENING = wp.constant(SLAB_EXIT_WIDENING)
#: Cut-out surfaces a ray may pass inside one mesh before the rest of it is treated as missed
#: (foliage cards stack a few layers; the bound keeps a pathological mesh from looping long).
MAX_CUTOUT_LAYERS = 64
_MAX_CUTOUT_LAYERS = wp.constant(MAX_CUTOUT_LAYERS)


@wp.func
def _max_abs(v: wp.vec3) -> float:
    return wp.max(wp.max(wp.abs(v[0]), wp.abs(v[1])), wp.abs(v[2]))


@wp.func
def _slab(lo: float, hi: float, o: float, d: float, span: wp.vec2) -> wp.vec2:
    """span = (t_near, t_far) narrowed by one axis of a box; t_near > t_far once the ray misses.

    The exit is widened by 1 + 2 gamma_3 (Ize 2013): rounding never rejects a touched box.
    A direction component of exactly 0 keeps the span when the origin lies in the slab.
    """
    if d == 0.0:
        if o < lo or o > hi:
            return wp.vec2(1.0, 0.0)
        return span
    inv = 1.0 / d
    t1 = (lo - o) * inv
    t2 = (hi - o) * inv
    return wp.vec2(wp.max(span[0], wp.min(t1, t2)), wp.min(span[1], wp.max(t1, t2) * _SLAB_EXIT_WIDENING))


@wp.func
def _box_span(lo: wp.vec3, hi: wp.vec3, o: wp.vec3, d: wp.vec3, t_max: float) -> wp.vec2:
    """(t_near, t_far) of the ray within a box, clipped to [0, t_max]; t_near > t_far: missed."""
    span = wp.vec2(0.0, t_max)
    span = _slab(lo[0], hi[0], o[0], d[0], span)
    span = _slab(lo[1], hi[1], o[1], d[1], span)
    return _slab(lo[2], hi[2], o[2], d[2], span)


@wp.func
def scene_entry(scene: SceneData, o: wp.vec3, d: wp.vec3, t_max: float) -> float:
    """Ray parameter from which to trace the scene; -1: the ray misses the scene's box before t_max.

    0 for origins inside the box or within SCENE_ENTRY_SHIFT_DIAGONALS of it; a farther origin is
    moved to just before the box (backed off by more than the rounding of the entry point), so the
    BVH slab tests run with origins near the box, where the padding of their boxes
    (device.bounds, device.padded_mesh) makes them conservative.
    """
    span = _box_span(scene.scene_lower, scene.scene_upper, o, d, t_max)
    if span[0] > span[1]:
        return -1.0
    if span[0] <= 0.0:
        return 0.0
    size = scene.scene_size
    length = wp.length(d)
    travel = span[0] * length
    if travel <= _ENTRY_SHIFT_DIAGONALS * size:
        return 0.0
    back = _ENTRY_BACKOFF_SIZE * size + _ENTRY_BACKOFF_DISTANCE * (travel + _max_abs(o))
    return wp.max(span[0] - back / length, 0.0)


@wp.func
def prototype_box_hit(scene: SceneData, proto: int, oo: wp.vec3, dd: wp.vec3, t_max: float) -> bool:
    """Whether an object-space ray meets a prototype's padded bounds before t_max (a conservative cull:
    an instance's world box, which the top level tested, is looser when it is rotated)."""
    span = _box_span(scene.proto_lower[proto], scene.proto_upper[proto], oo, dd, t_max)
    return span[0] <= span[1]


@wp.func
def cut_away(scene: SceneData, proto: int, tri: int, u: float, v: float) -> bool:
    """Whether the textured opacity at barycentrics (u, v) of a triangle is below its opacityThreshold.

    The lookup uses the base mip level (bilinear): presence must not depend on distance.
    """
    mat = scene.tri_material[tri]
    row = scene.mat_cutout_binding[mat]
    if row < 0:
        return False
    b = scene.tex_bindings[row]
    s = Surface()
    s.has_uv = scene.proto_has_uvs[proto]
    if s.has_uv != 0:
        s.uv = (u * scene.corner_uvs[3 * tri] + v * scene.corner_uvs[3 * tri + 1]
                + (1.0 - u - v) * scene.corner_uvs[3 * tri + 2])
    value = binding_value(scene, s, b)
    return value[b.channel] < scene.materials[mat].opacity_threshold


@wp.func
def mesh_hit_cutouts(scene: SceneData, i: int, oo: wp.vec3, dd: wp.vec3, t_max: float) -> Hit:
    """Closest hit in object i's mesh (object-space ray) that is not cut away (``obj == -1``: none)."""
    hit = Hit()
    hit.obj = -1
    hit.t = t_max
    proto = scene.obj_proto[i]
    mesh = scene.proto_mesh[proto]
    inv_len = 1.0 / wp.length(dd)
    if not prototype_box_hit(scene, proto, oo, dd, t_max):
        return hit
    t0 = float(0.0)
    layer = int(0)
    while layer < _MAX_CUTOUT_LAYERS:
        q = wp.mesh_query_ray(mesh, oo + t0 * dd, dd, t_max - t0)
        if not q.result:
            return hit
        tri = scene.proto_tri_offset[proto] + q.face
        if not cut_away(scene, proto, tri, q.u, q.v):
            hit.t = t0 + q.t
            hit.obj = i
            hit.face = q.face
            hit.u = q.u
            hit.v = q.v
            hit.n_obj = q.normal
            return hit
        p = oo + (t0 + q.t) * dd  # step just past the cut-away surface
        mag = wp.max(wp.max(wp.abs(p[0]), wp.abs(p[1])), wp.abs(p[2]))
        t0 = t0 + q.t + (_OFFSET_ABS + _OFFSET_REL * mag) * inv_len
        layer += 1
    return hit


@wp.func
def scene_intersect(scene: SceneData, o: wp.vec3, d: wp.vec3, t_max: float) -> Hit:
    """Closest hit with 0 <= t < t_max (``hit.obj == -1`` on a miss)."""
    hit = Hit()
    hit.t = t_max
    hit.obj = -1
    hit.face = -1
    t_start = scene_entry(scene, o, d, t_max)
    if t_start < 0.0:
        return hit
    # a far origin: trace from just before the scene's box (t_start = 0 leaves o as it is)
    hit = scene_intersect_near(scene, o + t_start * d, d, t_max - t_start)
    if hit.obj >= 0:
        hit.t = hit.t + t_start
    else:
        hit.t = t_max
    return hit


@wp.func
def scene_intersect_near(scene: SceneData, o: wp.vec3, d: wp.vec3, t_max: float) -> Hit:
    """scene_intersect for an origin in or near the scene's box."""
    hit = Hit()
    hit.t = t_max
    hit.obj = -1
    hit.face = -1
    query = wp.bvh_query_ray(scene.bvh, o, d)
    i = int(0)
    while wp.bvh_query_next(query, i, hit.t):
        m = scene.obj_world_to_object[i]
        oo = wp.transform_point(m, o)
        dd = wp.transform_vector(m, d)
        kind = scene.obj_kind[i]
        if kind == OBJ_MESH and scene.alpha_cutouts != 0:
            h = mesh_hit_cutouts(scene, i, oo, dd, hit.t)
            if h.obj >= 0 and h.t < hit.t:
                hit = h
        elif kind == OBJ_MESH:
            proto = scene.obj_proto[i]
            if prototype_box_hit(scene, proto, oo, dd, hit.t):
                q = wp.mesh_query_ray(scene.proto_mesh[proto], oo, dd, hit.t)
                if q.result and q.t < hit.t:
                    hit.t = q.t
                    hit.obj = i
                    hit.face = q.face
                    hit.u = q.u
                    hit.v = q.v
                    hit.n_obj = q.normal
        else:
            r = ray_shape(kind, oo, dd, scene.obj_params[i], hit.t)
            if r[0] < hit.t:
                hit.t = r[0]
                hit.obj = i
                hit.face = -1
                hit.n_obj = wp.vec3(r[1], r[2], r[3])
    return hit


@wp.func
def scene_occluded(scene: SceneData, o: wp.vec3, d: wp.vec3, t_max: float) -> bool:
    """True when anything lies on the ray with 0 <= t < t_max (shadow rays)."""
    t_start = scene_entry(scene, o, d, t_max)
    if t_start < 0.0:
        return False
    return scene_occluded_near(scene, o + t_start * d, d, t_max - t_start)


@wp.func
def scene_occluded_near(scene: SceneData, o: wp.vec3, d: wp.vec3, t_max: float) -> bool:
    """scene_occluded for an origin in or near the scene's box."""
    query = wp.bvh_query_ray(scene.bvh, o, d)
    i = int(0)
    while wp.bvh_query_next(query, i, t_max):
        m = scene.obj_world_to_object[i]
        oo = wp.transform_point(m, o)
        dd = wp.transform_vector(m, d)
        kind = scene.obj_kind[i]
        if kind == OBJ_MESH and scene.alpha_cutouts != 0:
            if mesh_hit_cutouts(scene, i, oo, dd, t_max).obj >= 0:
                return True
        elif kind == OBJ_MESH:
            proto = scene.obj_proto[i]
            if prototype_box_hit(scene, proto, oo, dd, t_max):
                if wp.mesh_query_ray_anyhit(scene.proto_mesh[proto], oo, dd, t_max):
                    return True
        else:
            r = ray_shape(kind, oo, dd, scene.obj_params[i], t_max)
            if r[0] < t_max:
                return True
    return False


@wp.func
def normal_to_world(m_world_to_object: wp.mat44, n_obj: wp.vec3) -> wp.vec3:
    """Normals transform by the inverse transpose of object_to_world = transpose(world_to_object)."""
    n = wp.vec3(
        m_world_to_object[0, 0] * n_obj[0] + m_world_to_object[1, 0] * n_obj[1] + m_world_to_object[2, 0] * n_obj[2],
        m_world_to_object[0, 1] * n_obj[0] + m_world_to_object[1, 1] * n_obj[1] + m_world_to_object[2, 1] * n_obj[2],
        m_world_to_object[0, 2] * n_obj[0] + m_world_to_object[1, 2] * n_obj[1] + m_world_to_object[2, 2] * n_obj[2],
    )
    return wp.normalize(n)


@wp.func
def surface_uv_frame(scene: SceneData, surf: Surface, proto: int, hit: Hit) -> Surface:
    """surf with uv (interpolated st), dpdu, dpdv (world-space triangle derivatives) and has_uv set."""
    s = surf
    tri = s.tri
    w = 1.0 - hit.u - hit.v
    t0 = scene.corner_uvs[3 * tri]
    t1 = scene.corner_uvs[3 * tri + 1]
    t2 = scene.corner_uvs[3 * tri + 2]
    s.uv = hit.u * t0 + hit.v * t1 + w * t2
    mesh = wp.mesh_get(scene.proto_mesh[proto])
    p0 = mesh.points[mesh.indices[3 * hit.face]]
    p1 = mesh.points[mesh.indices[3 * hit.face + 1]]
    p2 = mesh.points[mesh.indices[3 * hit.face + 2]]
    m = scene.obj_object_to_world[s.obj]
    dp1 = wp.transform_vector(m, p0 - p2)
    dp2 = wp.transform_vector(m, p1 - p2)
    duv1 = t0 - t2
    duv2 = t1 - t2
    det = duv1[0] * duv2[1] - duv1[1] * duv2[0]
    if det != 0.0:
        inv = 1.0 / det
        s.dpdu = (duv2[1] * dp1 - duv1[1] * dp2) * inv
        s.dpdv = (duv1[0] * dp2 - duv2[0] * dp1) * inv
    else:  # degenerate uv triangle: any frame in the plane (no mip footprint, flat normal map)
        s.dpdu = wp.vec3(0.0, 0.0, 0.0)
        s.dpdv = wp.vec3(0.0, 0.0, 0.0)
    s.has_uv = 1
    return s


@wp.func
def project_to_shape(kind: int, p: wp.vec3, params: wp.vec4, n_obj: wp.vec3) -> wp.vec3:
    """An object-space point near an analytic shape's hit, moved onto the surface it hit.

    ``n_obj`` is the normal the intersection routine returned (it tells a cylinder's
    side from its caps).  The result is known to ~ulp(radius), whatever the ray's length.
    """
    if kind == 1:  # sphere: radially onto |p| = r
        length = wp.length(p)
        if length > 0.0:
            return p * (params[0] / length)
        return p
    if kind == 2:
        if n_obj[2] == 0.0:  # side: radially in xy onto the radius
            rho = wp.sqrt(p[0] * p[0] + p[1] * p[1])
            if rho > 0.0:
                k = params[0] / rho
                return wp.vec3(p[0] * k, p[1] * k, p[2])
            return p
        return wp.vec3(p[0], p[1], wp.where(n_obj[2] > 0.0, 0.5 * params[1], -0.5 * params[1]))
    return wp.vec3(p[0], p[1], 0.0)  # plane z = 0


@wp.func
def hit_extent(scene: SceneData, hit: Hit, p_obj: wp.vec3) -> float:
    """World-space size that bounds the rounding of an intersection test for a ray starting at the hit.

    A triangle test (Warp's watertight Woop test) works with the vertices relative to the
    ray's origin, so a ray leaving the surface has an error in t of a few ulps of the
    largest |vertex - origin|: the triangle's extent around the hit, not the hit's own
    magnitude (a 2000-unit floor re-hits itself from 1e-6 above it).  Analytic shapes are
    solved in units of their size (spheres, cylinders); a plane's t = -z / d_z is exact.
    """
    i = hit.obj
    m = scene.obj_object_to_world[i]
    kind = scene.obj_kind[i]
    if kind == OBJ_MESH:
        mesh = wp.mesh_get(scene.proto_mesh[scene.obj_proto[i]])
        e0 = _max_abs(wp.transform_vector(m, mesh.points[mesh.indices[3 * hit.face]] - p_obj))
        e1 = _max_abs(wp.transform_vector(m, mesh.points[mesh.indices[3 * hit.face + 1]] - p_obj))
        e2 = _max_abs(wp.transform_vector(m, mesh.points[mesh.indices[3 * hit.face + 2]] - p_obj))
        return wp.max(wp.max(e0, e1), e2)
    if kind == 3:  # plane
        return 0.0
    params = scene.obj_params[i]
    size = wp.max(params[0], 0.5 * params[1])
    scale = wp.max(wp.max(wp.length(wp.vec3(m[0, 0], m[1, 0], m[2, 0])), wp.length(wp.vec3(m[0, 1], m[1, 1], m[2, 1]))),
                   wp.length(wp.vec3(m[0, 2], m[1, 2], m[2, 2])))
    return size * scale


@wp.func
def hit_point_object(scene: SceneData, hit: Hit, o: wp.vec3, d: wp.vec3) -> wp.vec3:
    """The hit in the object's frame (see hit_point)."""
    i = hit.obj
    kind = scene.obj_kind[i]
    if kind == OBJ_MESH:
        mesh = wp.mesh_get(scene.proto_mesh[scene.obj_proto[i]])
        p0 = mesh.points[mesh.indices[3 * hit.face]]
        p1 = mesh.points[mesh.indices[3 * hit.face + 1]]
        p2 = mesh.points[mesh.indices[3 * hit.face + 2]]
        return hit.u * p0 + hit.v * p1 + (1.0 - hit.u - hit.v) * p2
    w2o = scene.obj_world_to_object[i]
    oo = wp.transform_point(w2o, o)
    dd = wp.transform_vector(w2o, d)
    return project_to_shape(kind, oo + hit.t * dd, scene.obj_params[i], hit.n_obj)


@wp.func
def hit_point(scene: SceneData, hit: Hit, o: wp.vec3, d: wp.vec3) -> wp.vec3:
    """World position of a hit, computed in the object's frame and carried to the world.

    ``o + t d`` would carry the rounding of the ray's origin and length (a camera
    1e4 units away puts ~1e-3 of error into every hit point, more than a ray offset
    scaled to the hit point's own coordinates).  Instead: meshes interpolate the
    triangle's vertices with the hit's barycentrics, analytic shapes project the
    object-space hit onto their surface, so the error is a few ulps of the object's
    own coordinates and of the world position (Wächter & Binder, Ray Tracing Gems ch. 6).
    """
    return wp.transform_point(scene.obj_object_to_world[hit.obj], hit_point_object(scene, hit, o, d))


@wp.func
def resolve_surface(scene: SceneData, hit: Hit, o: wp.vec3, d: wp.vec3) -> Surface:
    """World-space position, normals, material and ids of a hit (``hit.obj >= 0``)."""
    s = Surface()
    i = hit.obj
    m = scene.obj_world_to_object[i]
    p_obj = hit_point_object(scene, hit, o, d)
    s.p = wp.transform_point(scene.obj_object_to_world[i], p_obj)
    s.offset = _OFFSET_ABS + _OFFSET_REL * wp.max(_max_abs(s.p), hit_extent(scene, hit, p_obj))
    s.ng = normal_to_world(m, hit.n_obj)
    s.ns = s.ng
    s.front = wp.where(wp.dot(d, s.ng) < 0.0, 1, 0)
    s.instance_id = scene.obj_instance_id[i]
    s.semantic_id = scene.obj_semantic_id[i]
    s.double_sided = scene.obj_double_sided[i]
    s.obj = i
    s.tri = -1
    s.cos_view = wp.abs(wp.dot(wp.normalize(d), s.ng))
    if scene.obj_kind[i] == OBJ_MESH:
        proto = scene.obj_proto[i]
        tri = scene.proto_tri_offset[proto] + hit.face
        s.tri = tri
        s.material = scene.tri_material[tri]
        if scene.proto_has_uvs[proto] != 0:
            s = surface_uv_frame(scene, s, proto, hit)
        if scene.proto_has_normals[proto] != 0:
            w = 1.0 - hit.u - hit.v
            n_obj = (
                hit.u * scene.corner_normals[3 * tri]
                + hit.v * scene.corner_normals[3 * tri + 1]
                + w * scene.corner_normals[3 * tri + 2]
            )
            ns = normal_to_world(m, n_obj)
            # Authored normals may disagree with the winding: keep ns on ng's side.
            if wp.dot(ns, s.ng) < 0.0:
                ns = -ns
            if wp.length_sq(ns) > 0.0:
                s.ns = ns
    else:
        s.material = scene.obj_material[i]
    return s


@wp.func
def offset_ray_origin(p: wp.vec3, ng: wp.vec3, toward: wp.vec3) -> wp.vec3:
    """Move p off its surface along +-ng, to the side of ``toward``, by a magnitude-scaled amount.

    See warp_rt.device.constants for the reasoning.  Integrators use ``spawn_ray_origin``,
    whose offset also covers the extent of the triangle or shape that was hit.
    """
    mag = wp.max(wp.max(wp.abs(p[0]), wp.abs(p[1])), wp.abs(p[2]))
    eps = _OFFSET_ABS + _OFFSET_REL * mag
    side = wp.where(wp.dot(toward, ng) >= 0.0, 1.0, -1.0)
    return p + (side * eps) * ng


@wp.func
def spawn_ray_origin(s: Surface, toward: wp.vec3) -> wp.vec3:
    """Origin of a secondary ray leaving the surface s toward ``toward``: s.p moved by s.offset along
    +-ng to that side (s.offset from resolve_surface: the hit's magnitude and the extent of what it hit)."""
    side = wp.where(wp.dot(toward, s.ng) >= 0.0, 1.0, -1.0)
    return s.p + (side * s.offset) * s.ng


@wp.func
def face_forward(n: wp.vec3, d: wp.vec3) -> wp.vec3:
    """n flipped to face against the ray direction d."""
    return wp.where(wp.dot(n, d) > 0.0, -n, n)
