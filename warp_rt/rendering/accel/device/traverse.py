"""Scene traversal: closest hit, any hit (shadow rays), surface resolution, ray offsets.

Two levels: a top-level ``wp.Bvh`` over object bounds in world space, then per
object either Warp's own mesh BVH (``wp.mesh_query_ray``, a watertight test; the
BVH is padded, warp_rt.rendering.accel.padded_mesh; camera rays from afar start at the scene's
box, ``enter_scene``) in the object's frame, or, for a prototype of at least
accel.wide_bvh.WIDE_OBJECT_MIN_TRIANGLES triangles on the CPU, a 4-wide BVH of the same padded
triangles (``geom.proto_wide``, device.wide_bvh's native traversal: the same hits), or a
closed-form analytic shape.  A world
ray is carried into an object's frame without normalising its direction, so ``t``
means the same in both frames.  A static scene of a few mesh objects and no analytic shapes
has their triangles flattened into one world-space BVH as well (``scene.geom.flat_mesh``,
upload.geometry.flat_world_mesh): closest hits and shadow rays then make one query, and the
hit is reported in the object's terms (row, prototype triangle, object-space normal) as
before; the top level stays for the traversals that work per object (motion, light links).

Opacity textures with ``opacityThreshold`` (UsdPreviewSurface cut-outs): when the scene
has any (``scene.alpha_cutouts``, a uniform flag set by the builder), mesh candidates
are re-queried past every hit whose opacity is below the threshold, for closest hits
and shadow rays alike.  Scenes without such materials take the plain path.
"""

from __future__ import annotations

import warp as wp

from ...camera.device.camera import CameraRay
from ...device.constants import (
    RAY_OFFSET_ABSOLUTE,
    RAY_OFFSET_RELATIVE,
    SCENE_ENTRY_BACKOFF_DISTANCE,
    SCENE_ENTRY_BACKOFF_SIZE,
    SLAB_EXIT_WIDENING,
)
from .shapes import ray_shape
from .wide_bvh import WideHit, wide_any_hit, wide_closest_hit
from ...materials.device.textures import binding_value
from ...device.types import OBJ_MESH, Hit, SceneBox, SceneData, Surface

_OFFSET_REL = wp.constant(RAY_OFFSET_RELATIVE)
_OFFSET_ABS = wp.constant(RAY_OFFSET_ABSOLUTE)
_ENTRY_BACKOFF_SIZE = wp.constant(SCENE_ENTRY_BACKOFF_SIZE)
_ENTRY_BACKOFF_DISTANCE = wp.constant(SCENE_ENTRY_BACKOFF_DISTANCE)
_SLAB_EXIT_WIDENING = wp.constant(SLAB_EXIT_WIDENING)
#: Cut-out surfaces a ray may pass inside one mesh before the rest of it is treated as missed
#: (foliage cards stack a few layers; the bound keeps a pathological mesh from looping long).
MAX_CUTOUT_LAYERS = 64
_MAX_CUTOUT_LAYERS = wp.constant(MAX_CUTOUT_LAYERS)


@wp.func
def _max_abs(v: wp.vec3) -> float:
    return wp.max(wp.max(wp.abs(v[0]), wp.abs(v[1])), wp.abs(v[2]))


@wp.func
def scene_entry(box: SceneBox, o: wp.vec3, d: wp.vec3, t_max: float) -> float:
    """Ray parameter from which to trace a ray whose origin may be far away; -1: it misses the scene.

    0 for origins within the near box (the scene's box grown by SCENE_ENTRY_SHIFT_DIAGONALS of its
    diagonal: a few comparisons); a farther origin is moved to just before the scene's box (backed
    off by more than the rounding of the entry point), so the BVH slab tests run with origins near
    the box, where the padding of their boxes (upload.bounds, upload.padded_mesh) makes them
    conservative.  Branch-free slabs (a zero direction component becomes 1e-30, as in Warp's own
    traversal) with Ize's widened exit.
    """
    if (o[0] >= box.near_lower[0] and o[0] <= box.near_upper[0] and o[1] >= box.near_lower[1]
            and o[1] <= box.near_upper[1] and o[2] >= box.near_lower[2] and o[2] <= box.near_upper[2]):
        return 0.0
    inv = wp.cw_div(wp.vec3(1.0), wp.vec3(wp.where(d[0] == 0.0, 1.0e-30, d[0]), wp.where(d[1] == 0.0, 1.0e-30, d[1]),
                                          wp.where(d[2] == 0.0, 1.0e-30, d[2])))
    t1 = wp.cw_mul(box.lower - o, inv)
    t2 = wp.cw_mul(box.upper - o, inv)
    t_near = wp.max(wp.max(wp.max(wp.min(t1[0], t2[0]), wp.min(t1[1], t2[1])), wp.min(t1[2], t2[2])), 0.0)
    t_far = wp.min(wp.min(wp.max(t1[0], t2[0]), wp.max(t1[1], t2[1])), wp.max(t1[2], t2[2])) * _SLAB_EXIT_WIDENING
    if t_near > wp.min(t_far, t_max):
        return -1.0
    length = wp.length(d)
    back = _ENTRY_BACKOFF_SIZE * box.size + _ENTRY_BACKOFF_DISTANCE * (t_near * length + _max_abs(o))
    return wp.max(t_near - back / length, 0.0)


@wp.func
def enter_scene(box: SceneBox, ray: CameraRay) -> CameraRay:
    """A camera ray from afar started just before the scene's box (scene_entry): o, t_near and t_max
    move together, so distances from the eye (t_near + t) are unchanged.  Camera rays see no UsdLux
    light (lights have no camera visibility), only what lies in the box, so nothing is skipped.
    Ray recordings (warp-rt rays) start such a camera segment at the box too.

    Secondary rays start on surfaces, inside the box, and need no entry.  The entry test stays out
    of the scene query's intersect (device.query): a bigger intersect is no longer inlined and copies SceneData at every
    call (10% of a ray cast, tools/bench_watertight.py).
    """
    t0 = wp.max(scene_entry(box, ray.o, ray.d, ray.t_max), 0.0)
    r = ray
    if t0 > 0.0:
        r.o = ray.o + t0 * ray.d
        r.t_near = ray.t_near + t0
        r.t_max = ray.t_max - t0
    return r


@wp.func
def cut_away(scene: wp.ref[SceneData], proto: int, tri: int, u: float, v: float) -> bool:
    """Whether the textured opacity at barycentrics (u, v) of a triangle is below its opacityThreshold.

    The lookup uses the base mip level (bilinear): presence must not depend on distance.
    """
    mat = scene.geom.tri_material[tri]
    row = scene.tex.mat_cutout_binding[mat]
    if row < 0:
        return False
    b = scene.tex.tex_bindings[row]
    s = Surface()
    s.has_uv = scene.tex.proto_has_uvs[proto]
    if s.has_uv != 0:
        s.uv = (u * scene.tex.corner_uvs[3 * tri] + v * scene.tex.corner_uvs[3 * tri + 1]
                + (1.0 - u - v) * scene.tex.corner_uvs[3 * tri + 2])
    value = binding_value(scene, s, b)
    return value[b.channel] < scene.mat.materials[mat].opacity_threshold


@wp.func
def mesh_hit_cutouts(scene: wp.ref[SceneData], i: int, oo: wp.vec3, dd: wp.vec3, t_max: float) -> Hit:
    """Closest hit in object i's mesh (object-space ray) that is not cut away (``obj == -1``: none)."""
    hit = Hit()
    hit.obj = -1
    hit.t = t_max
    proto = scene.geom.obj_proto[i]
    mesh = scene.geom.proto_mesh[proto]
    inv_len = 1.0 / wp.length(dd)
    t0 = float(0.0)
    layer = int(0)
    while layer < _MAX_CUTOUT_LAYERS:
        q = wp.mesh_query_ray(mesh, oo + t0 * dd, dd, t_max - t0)
        if not q.result:
            return hit
        tri = scene.geom.proto_tri_offset[proto] + q.face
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
def flat_normal_to_object(m_object_to_world: wp.mat44, n_world: wp.vec3) -> wp.vec3:
    """The object-space normal that normal_to_world maps back to a flat-mesh hit's world normal:
    transpose(M) n (M = object_to_world), times sign(det M) because a mirroring placement
    turns the world triangle's winding (its cross product) against the transformed normal."""
    n = wp.vec3(
        m_object_to_world[0, 0] * n_world[0] + m_object_to_world[1, 0] * n_world[1] + m_object_to_world[2, 0] * n_world[2],
        m_object_to_world[0, 1] * n_world[0] + m_object_to_world[1, 1] * n_world[1] + m_object_to_world[2, 1] * n_world[2],
        m_object_to_world[0, 2] * n_world[0] + m_object_to_world[1, 2] * n_world[1] + m_object_to_world[2, 2] * n_world[2],
    )
    c0 = wp.vec3(m_object_to_world[0, 0], m_object_to_world[1, 0], m_object_to_world[2, 0])
    c1 = wp.vec3(m_object_to_world[0, 1], m_object_to_world[1, 1], m_object_to_world[2, 1])
    c2 = wp.vec3(m_object_to_world[0, 2], m_object_to_world[1, 2], m_object_to_world[2, 2])
    if wp.dot(wp.cross(c0, c1), c2) < 0.0:
        n = -n
    return n


@wp.func
def object_closest_hit(scene: wp.ref[SceneData], i: int, oo: wp.vec3, dd: wp.vec3, t_max: float) -> Hit:
    """Closest hit in object row i with 0 <= t < t_max (``obj == -1``: none), the ray (oo, dd) already in the
    object's frame: the per-object test of the scene query's closest-hit loop (device.query);
    object_occludes is its shadow-ray twin."""
    kind = scene.geom.obj_kind[i]
    if kind == OBJ_MESH and scene.tex.alpha_cutouts != 0:
        return mesh_hit_cutouts(scene, i, oo, dd, t_max)
    hit = Hit()
    hit.t = t_max
    hit.obj = -1
    hit.face = -1
    if kind == OBJ_MESH:
        proto = scene.geom.obj_proto[i]
        q = WideHit()
        if scene.geom.proto_wide_on[proto] != 0:  # a large prototype: its 4-wide BVH (the same hits)
            q = wide_closest_hit(scene.geom.proto_wide[proto], oo, dd, t_max)
        else:
            mq = wp.mesh_query_ray(scene.geom.proto_mesh[proto], oo, dd, t_max)
            q.result = mq.result
            q.t = mq.t
            q.u = mq.u
            q.v = mq.v
            q.face = mq.face
            q.normal = mq.normal
        if q.result and q.t < t_max:
            hit.t = q.t
            hit.obj = i
            hit.face = q.face
            hit.u = q.u
            hit.v = q.v
            hit.n_obj = q.normal
    else:
        r = ray_shape(kind, oo, dd, scene.geom.obj_params[i], t_max)
        if r[0] < t_max:
            hit.t = r[0]
            hit.obj = i
            hit.n_obj = wp.vec3(r[1], r[2], r[3])
    return hit


@wp.func
def object_occludes(scene: wp.ref[SceneData], i: int, oo: wp.vec3, dd: wp.vec3, t_max: float) -> bool:
    """Whether object row i has anything on the ray with 0 <= t < t_max, the ray (oo, dd) already in the
    object's frame: the per-object test of the scene query's any-hit loop (device.query), shadow links and
    motion included."""
    kind = scene.geom.obj_kind[i]
    if kind == OBJ_MESH and scene.tex.alpha_cutouts != 0:
        return mesh_hit_cutouts(scene, i, oo, dd, t_max).obj >= 0
    if kind == OBJ_MESH:
        proto = scene.geom.obj_proto[i]
        if scene.geom.proto_wide_on[proto] != 0:
            return wide_any_hit(scene.geom.proto_wide[proto], oo, dd, t_max).result
        return wp.mesh_query_ray_anyhit(scene.geom.proto_mesh[proto], oo, dd, t_max)
    r = ray_shape(kind, oo, dd, scene.geom.obj_params[i], t_max)
    return r[0] < t_max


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
def surface_uv_frame(scene: wp.ref[SceneData], surf: Surface, proto: int, hit: Hit) -> Surface:
    """surf with uv (interpolated st), dpdu, dpdv (world-space triangle derivatives) and has_uv set."""
    s = surf
    tri = s.tri
    w = 1.0 - hit.u - hit.v
    t0 = scene.tex.corner_uvs[3 * tri]
    t1 = scene.tex.corner_uvs[3 * tri + 1]
    t2 = scene.tex.corner_uvs[3 * tri + 2]
    s.uv = hit.u * t0 + hit.v * t1 + w * t2
    mesh = wp.mesh_get(scene.geom.proto_mesh[proto])
    p0 = mesh.points[mesh.indices[3 * hit.face]]
    p1 = mesh.points[mesh.indices[3 * hit.face + 1]]
    p2 = mesh.points[mesh.indices[3 * hit.face + 2]]
    m = scene.geom.obj_object_to_world[s.obj]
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
def hit_extent(scene: wp.ref[SceneData], hit: Hit, p_obj: wp.vec3) -> float:
    """World-space size that bounds the rounding of an intersection test for a ray starting at the hit.

    A triangle test (Warp's watertight Woop test) works with the vertices relative to the
    ray's origin, so a ray leaving the surface has an error in t of a few ulps of the
    largest |vertex - origin|: the triangle's extent around the hit, not the hit's own
    magnitude (a 2000-unit floor re-hits itself from 1e-6 above it).  Analytic shapes are
    solved in units of their size (spheres, cylinders); a plane's t = -z / d_z is exact.
    """
    i = hit.obj
    m = scene.geom.obj_object_to_world[i]
    kind = scene.geom.obj_kind[i]
    if kind == OBJ_MESH:
        mesh = wp.mesh_get(scene.geom.proto_mesh[scene.geom.obj_proto[i]])
        e0 = _max_abs(wp.transform_vector(m, mesh.points[mesh.indices[3 * hit.face]] - p_obj))
        e1 = _max_abs(wp.transform_vector(m, mesh.points[mesh.indices[3 * hit.face + 1]] - p_obj))
        e2 = _max_abs(wp.transform_vector(m, mesh.points[mesh.indices[3 * hit.face + 2]] - p_obj))
        return wp.max(wp.max(e0, e1), e2)
    if kind == 3:  # plane
        return 0.0
    params = scene.geom.obj_params[i]
    size = wp.max(params[0], 0.5 * params[1])
    scale = wp.max(wp.max(wp.length(wp.vec3(m[0, 0], m[1, 0], m[2, 0])), wp.length(wp.vec3(m[0, 1], m[1, 1], m[2, 1]))),
                   wp.length(wp.vec3(m[0, 2], m[1, 2], m[2, 2])))
    return size * scale


@wp.func
def hit_point_object(scene: wp.ref[SceneData], hit: Hit, o: wp.vec3, d: wp.vec3) -> wp.vec3:
    """The hit in the object's frame (see hit_point)."""
    i = hit.obj
    kind = scene.geom.obj_kind[i]
    if kind == OBJ_MESH:
        mesh = wp.mesh_get(scene.geom.proto_mesh[scene.geom.obj_proto[i]])
        p0 = mesh.points[mesh.indices[3 * hit.face]]
        p1 = mesh.points[mesh.indices[3 * hit.face + 1]]
        p2 = mesh.points[mesh.indices[3 * hit.face + 2]]
        return hit.u * p0 + hit.v * p1 + (1.0 - hit.u - hit.v) * p2
    w2o = scene.geom.obj_world_to_object[i]
    oo = wp.transform_point(w2o, o)
    dd = wp.transform_vector(w2o, d)
    return project_to_shape(kind, oo + hit.t * dd, scene.geom.obj_params[i], hit.n_obj)


@wp.func
def hit_point(scene: wp.ref[SceneData], hit: Hit, o: wp.vec3, d: wp.vec3) -> wp.vec3:
    """World position of a hit, computed in the object's frame and carried to the world.

    ``o + t d`` would carry the rounding of the ray's origin and length (a camera
    1e4 units away puts ~1e-3 of error into every hit point, more than a ray offset
    scaled to the hit point's own coordinates).  Instead: meshes interpolate the
    triangle's vertices with the hit's barycentrics, analytic shapes project the
    object-space hit onto their surface, so the error is a few ulps of the object's
    own coordinates and of the world position (Wächter & Binder, Ray Tracing Gems ch. 6).
    """
    return wp.transform_point(scene.geom.obj_object_to_world[hit.obj], hit_point_object(scene, hit, o, d))


@wp.func(inline=True)  # forced: hot in every integrator, whatever the inline threshold (rendering.compile_flags)
def resolve_surface(scene: wp.ref[SceneData], hit: Hit, o: wp.vec3, d: wp.vec3) -> Surface:
    """World-space position, normals, material and ids of a hit (``hit.obj >= 0``)."""
    return resolve_surface_at(scene, hit, hit_point_object(scene, hit, o, d),
                              normal_to_world(scene.geom.obj_world_to_object[hit.obj], hit.n_obj), d)


@wp.func(inline=True)  # forced, as resolve_surface
def resolve_surface_at(scene: wp.ref[SceneData], hit: Hit, p_obj: wp.vec3, ng: wp.vec3, d: wp.vec3) -> Surface:
    """resolve_surface of a hit whose object-space point ``p_obj`` (hit_point_object's) and world-space geometric
    normal ``ng`` (normal_to_world's of ``hit.n_obj``) the caller has: a packet's single-mesh hits come with both,
    computed from the leaf slots the traversal just loaded (accel.device.query.packet_closest)."""
    s = Surface()
    i = hit.obj
    m = scene.geom.obj_world_to_object[i]
    s.p = wp.transform_point(scene.geom.obj_object_to_world[i], p_obj)
    s.offset = _OFFSET_ABS + _OFFSET_REL * wp.max(_max_abs(s.p), hit_extent(scene, hit, p_obj))
    s.ng = ng
    s.ns = s.ng
    s.front = wp.where(wp.dot(d, s.ng) < 0.0, 1, 0)
    s.instance_id = scene.geom.obj_instance_id[i]
    s.semantic_id = scene.geom.obj_semantic_id[i]
    s.double_sided = scene.geom.obj_double_sided[i]
    s.obj = i
    s.tri = -1
    s.cos_view = wp.abs(wp.dot(wp.normalize(d), s.ng))
    if scene.geom.obj_kind[i] == OBJ_MESH:
        proto = scene.geom.obj_proto[i]
        tri = scene.geom.proto_tri_offset[proto] + hit.face
        s.tri = tri
        s.material = scene.geom.proto_material[proto]  # one material for the prototype: no per-triangle row
        if s.material < 0:
            s.material = scene.geom.tri_material[tri]
        if scene.tex.proto_has_uvs[proto] != 0:
            s = surface_uv_frame(scene, s, proto, hit)
        if scene.tex.has_corner_primvars != 0:
            s.primvar = (hit.u * scene.tex.corner_primvars[3 * tri] + hit.v * scene.tex.corner_primvars[3 * tri + 1]
                         + (1.0 - hit.u - hit.v) * scene.tex.corner_primvars[3 * tri + 2])
        if scene.geom.proto_has_normals[proto] != 0:
            w = 1.0 - hit.u - hit.v
            n_obj = (
                hit.u * scene.geom.corner_normals[3 * tri]
                + hit.v * scene.geom.corner_normals[3 * tri + 1]
                + w * scene.geom.corner_normals[3 * tri + 2]
            )
            ns = normal_to_world(m, n_obj)
            # Authored normals may disagree with the winding: keep ns on ng's side.
            if wp.dot(ns, s.ng) < 0.0:
                ns = -ns
            if wp.length_sq(ns) > 0.0:
                s.ns = ns
    else:
        s.material = scene.geom.obj_material[i]
    return s


@wp.func
def offset_ray_origin(p: wp.vec3, ng: wp.vec3, toward: wp.vec3) -> wp.vec3:
    """Move p off its surface along +-ng, to the side of ``toward``, by a magnitude-scaled amount.

    See warp_rt.rendering.device.constants for the reasoning.  Integrators use ``spawn_ray_origin``,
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
