"""Motion blur on the device: per-ray transforms from keys, shutter times, the moving-scene traversal.

The device copy of ``warp_rt.core.motion_keys.interpolate`` (translation and stretch linear, rotation
by shorter-arc slerp, nlerp for nearly equal keys so 0- and 180-degree keys give no NaN) and of
``warp_rt.core.shutter.sample_time``.  Only kernels compiled with the ``timed`` feature
call these, through the one scene query (warp_rt.rendering.accel.device.query) and the camera shell; a static scene's
query reads no motion table and keeps the camera's own matrix.
"""

from __future__ import annotations

import warp as wp

from ..camera.device.camera import CameraRay
from ..device.constants import RAY_OFFSET_ABSOLUTE, RAY_OFFSET_RELATIVE
from ..accel.device.traverse import normal_to_world, resolve_surface
from ..device.types import OBJ_MESH, CameraData, EmitterData, Hit, LightData, MotionData, SceneData, Surface

_OFFSET_REL = wp.constant(RAY_OFFSET_RELATIVE)
_OFFSET_ABS = wp.constant(RAY_OFFSET_ABSOLUTE)

SCAN_TOP_TO_BOTTOM = wp.constant(1)
SCAN_BOTTOM_TO_TOP = wp.constant(2)
SCAN_LEFT_TO_RIGHT = wp.constant(3)
SCAN_RIGHT_TO_LEFT = wp.constant(4)


@wp.func
def key_slerp(q0: wp.quat, q1: wp.quat, a: float) -> wp.quat:
    """Shorter-arc slerp; normalised lerp when the keys nearly coincide."""
    d = wp.dot(q0, q1)
    q = q1
    if d < 0.0:
        q = -q1
        d = -d
    if d > 0.9995:
        return wp.normalize(q0 + a * (q - q0))
    theta = wp.acos(wp.min(d, 1.0))
    s = wp.sin(theta)
    return (wp.sin((1.0 - a) * theta) / s) * q0 + (wp.sin(a * theta) / s) * q


@wp.func
def key_compose(t: wp.vec3, q: wp.quat, s: wp.mat33) -> wp.mat44:
    a = wp.quat_to_matrix(q) * s
    return wp.mat44(a[0, 0], a[0, 1], a[0, 2], t[0],
                    a[1, 0], a[1, 1], a[1, 2], t[1],
                    a[2, 0], a[2, 1], a[2, 2], t[2],
                    0.0, 0.0, 0.0, 1.0)


@wp.func
def key_transform(md: MotionData, first: int, count: int, time: float) -> wp.mat44:
    """Object-to-world at ``time`` from keys [first, first + count) (clamped to the first/last key)."""
    last = first + count - 1
    if time <= md.key_time[first]:
        return key_compose(md.key_translation[first], md.key_rotation[first], md.key_stretch[first])
    if time >= md.key_time[last]:
        return key_compose(md.key_translation[last], md.key_rotation[last], md.key_stretch[last])
    lo = first
    hi = last
    while hi - lo > 1:  # binary search: key_time[lo] <= time < key_time[hi]
        mid = (lo + hi) // 2
        if md.key_time[mid] <= time:
            lo = mid
        else:
            hi = mid
    dt = md.key_time[hi] - md.key_time[lo]
    a = wp.where(dt > 0.0, (time - md.key_time[lo]) / dt, 0.0)
    a = wp.clamp(a, 0.0, 1.0)
    t = (1.0 - a) * md.key_translation[lo] + a * md.key_translation[hi]
    s = (1.0 - a) * md.key_stretch[lo] + a * md.key_stretch[hi]
    return key_compose(t, key_slerp(md.key_rotation[lo], md.key_rotation[hi], a), s)


@wp.func
def shutter_time(cam: CameraData, x: int, y: int, u: float) -> float:
    """Time [time codes from the render time] of a sample with uniform u at pixel (x, y)."""
    line = int(0)
    if cam.scan_order == SCAN_TOP_TO_BOTTOM:
        line = y
    elif cam.scan_order == SCAN_BOTTOM_TO_TOP:
        line = cam.height - 1 - y
    elif cam.scan_order == SCAN_LEFT_TO_RIGHT:
        line = x
    elif cam.scan_order == SCAN_RIGHT_TO_LEFT:
        line = cam.width - 1 - x
    uu = wp.where(cam.blur != 0, u, 0.5)
    return cam.shutter_open + float(line) * cam.line_time + uu * cam.exposure


@wp.func
def camera_at(scene: wp.ref[SceneData], cam: CameraData, time: float) -> CameraData:
    """The camera with its camera_to_world at ``time`` (itself when static)."""
    c = cam
    if cam.key_first >= 0:
        c.camera_to_world = key_transform(scene.motion, cam.key_first, cam.key_count, time)
    return c


@wp.func
def light_at(scene: wp.ref[SceneData], light: LightData, time: float) -> LightData:
    """The light row with its frame at ``time`` (itself when static): the columns of its object_to_world
    at that time, as ``upload.emitters.light_rows`` makes them from the render-time matrix."""
    out = light
    if light.key_first >= 0:
        m = key_transform(scene.motion, light.key_first, light.key_count, time)
        out.position = wp.vec3(m[0, 3], m[1, 3], m[2, 3])
        out.axis_x = wp.vec3(m[0, 0], m[1, 0], m[2, 0])
        out.axis_y = wp.vec3(m[0, 1], m[1, 1], m[2, 1])
        out.axis_z = wp.vec3(m[0, 2], m[1, 2], m[2, 2])
    return out


@wp.func
def emitter_at(scene: wp.ref[SceneData], em: EmitterData, time: float) -> EmitterData:
    """An emissive triangle's row where its object is at ``time`` (itself when the object is static): the
    render-time world triangle carried by key_transform(time) * world_to_object(render time); area and
    normal recomputed as ``upload.emitters.emitter_rows`` makes them (the unit cross of the world edges)."""
    first = scene.motion.obj_key_first[em.obj]
    if first < 0:
        return em
    m = key_transform(scene.motion, first, scene.motion.obj_key_count[em.obj], time) * \
        scene.geom.obj_world_to_object[em.obj]
    out = em
    out.v0 = wp.transform_point(m, em.v0)
    out.e1 = wp.transform_vector(m, em.e1)
    out.e2 = wp.transform_vector(m, em.e2)
    c = wp.cross(out.e1, out.e2)
    out.area = 0.5 * wp.length(c)
    out.normal = wp.normalize(c)
    return out


@wp.func
def object_world_to_object(scene: wp.ref[SceneData], i: int, time: float) -> wp.mat44:
    first = scene.motion.obj_key_first[i]
    if first < 0:
        return scene.geom.obj_world_to_object[i]
    return wp.inverse(key_transform(scene.motion, first, scene.motion.obj_key_count[i], time))


@wp.func
def deform_vertex(md: MotionData, proto: int, j: int, k: int, a: float) -> wp.vec3:
    base = md.proto_deform_point_first[proto] + j
    n = md.proto_deform_num_points[proto]
    p0 = md.deform_points[base + k * n]
    if a <= 0.0:
        return p0
    return (1.0 - a) * p0 + a * md.deform_points[base + (k + 1) * n]


@wp.func
def deform_key(md: MotionData, proto: int, time: float) -> wp.vec2:
    """(key k as a float, blend a): the points at ``time`` are (1 - a) key k + a key k + 1 (clamped)."""
    first = md.proto_deform_time_first[proto]
    count = md.proto_deform_time_count[proto]
    k = int(0)
    a = float(0.0)
    if time >= md.deform_time[first + count - 1]:
        k = count - 1
    elif time > md.deform_time[first]:
        while k < count - 2 and md.deform_time[first + k + 1] <= time:
            k += 1
        dt = md.deform_time[first + k + 1] - md.deform_time[first + k]
        a = wp.clamp(wp.where(dt > 0.0, (time - md.deform_time[first + k]) / dt, 0.0), 0.0, 1.0)
    return wp.vec2(float(k), a)


@wp.func
def deform_hit(scene: wp.ref[SceneData], i: int, proto: int, oo: wp.vec3, dd: wp.vec3, t_max: float, time: float) -> Hit:
    """Closest hit (object space) in a deforming prototype at ``time``: its triangle BVH (boxes over all
    keys), then Moller-Trumbore on the vertices blended at ``time``; Warp's barycentric convention
    (p = u p0 + v p1 + (1 - u - v) p2) and normal (p1 - p0) x (p2 - p0)."""
    md = scene.motion
    hit = Hit()
    hit.obj = -1
    hit.t = t_max
    ka = deform_key(md, proto, time)
    k = int(ka[0])
    a = ka[1]
    tri0 = md.proto_deform_tri_first[proto]
    query = wp.bvh_query_ray(md.proto_deform_bvh[proto], oo, dd)
    f = int(0)
    while wp.bvh_query_next(query, f, hit.t):
        p0 = deform_vertex(md, proto, md.deform_tris[tri0 + 3 * f], k, a)
        p1 = deform_vertex(md, proto, md.deform_tris[tri0 + 3 * f + 1], k, a)
        p2 = deform_vertex(md, proto, md.deform_tris[tri0 + 3 * f + 2], k, a)
        e1 = p1 - p0
        e2 = p2 - p0
        pv = wp.cross(dd, e2)
        det = wp.dot(e1, pv)
        if det != 0.0:
            inv = 1.0 / det
            tv = oo - p0
            b1 = wp.dot(tv, pv) * inv
            qv = wp.cross(tv, e1)
            b2 = wp.dot(dd, qv) * inv
            t = wp.dot(e2, qv) * inv
            if b1 >= 0.0 and b2 >= 0.0 and b1 + b2 <= 1.0 and t >= 0.0 and t < hit.t:
                hit.t = t
                hit.obj = i
                hit.face = f
                hit.u = 1.0 - b1 - b2
                hit.v = b1
                hit.n_obj = wp.normalize(wp.cross(e1, e2))
    return hit


@wp.func
def _max_abs(v: wp.vec3) -> float:
    return wp.max(wp.max(wp.abs(v[0]), wp.abs(v[1])), wp.abs(v[2]))


@wp.func
def resolve_moving_surface(scene: wp.ref[SceneData], hit: Hit, o: wp.vec3, d: wp.vec3, time: float) -> Surface:
    """traverse.resolve_surface for a hit of the timed scene query (device.query) at ``time``: the surface where the
    object is at ``time`` (position, normals, tangents), so shadow rays and bounces leave it there.

    A rigidly moving object is resolved in the render-time scene (the ray carried there by
    rest_pose_transfer, so the hit, t and barycentrics stay valid) and the result carried back by
    the inverse map (points and tangents by it, normals by its inverse transpose).  A deforming mesh
    gets its point and geometric normal from the vertices blended at ``time`` (deform_hit's normal);
    its shading normal is the render-time one, kept on the geometric normal's side.
    """
    x = rest_pose_transfer(scene, hit, time)  # world at time -> world at the render time
    s = resolve_surface(scene, hit, wp.transform_point(x, o), wp.transform_vector(x, d))
    i = hit.obj
    xi = wp.inverse(x)
    s.p = wp.transform_point(xi, s.p)
    s.ng = normal_to_world(x, s.ng)  # inverse transpose of xi = transpose of x
    s.ns = normal_to_world(x, s.ns)
    s.dpdu = wp.transform_vector(xi, s.dpdu)
    s.dpdv = wp.transform_vector(xi, s.dpdv)
    proto = scene.geom.obj_proto[i]
    if scene.geom.obj_kind[i] == OBJ_MESH and scene.motion.proto_deform_bvh[wp.max(proto, 0)] != wp.uint64(0):
        md = scene.motion
        ka = deform_key(md, proto, time)
        k = int(ka[0])
        a = ka[1]
        tri0 = md.proto_deform_tri_first[proto]
        p0 = deform_vertex(md, proto, md.deform_tris[tri0 + 3 * hit.face], k, a)
        p1 = deform_vertex(md, proto, md.deform_tris[tri0 + 3 * hit.face + 1], k, a)
        p2 = deform_vertex(md, proto, md.deform_tris[tri0 + 3 * hit.face + 2], k, a)
        w2o = object_world_to_object(scene, i, time)
        s.p = wp.transform_point(wp.inverse(w2o), hit.u * p0 + hit.v * p1 + (1.0 - hit.u - hit.v) * p2)
        s.ng = normal_to_world(w2o, hit.n_obj)
        if wp.dot(s.ns, s.ng) < 0.0:
            s.ns = -s.ns
        extent = wp.max(wp.max(wp.length(p1 - p0), wp.length(p2 - p0)), wp.length(p2 - p1))
        s.offset = wp.max(s.offset, _OFFSET_ABS + _OFFSET_REL * extent)
    s.offset = wp.max(s.offset, _OFFSET_ABS + _OFFSET_REL * _max_abs(s.p))
    s.front = wp.where(wp.dot(d, s.ng) < 0.0, 1, 0)
    s.cos_view = wp.abs(wp.dot(wp.normalize(d), s.ng))
    return s


@wp.func
def rest_pose_transfer(scene: wp.ref[SceneData], hit: Hit, time: float) -> wp.mat44:
    """World-to-world map carrying the hit object's pose at ``time`` to its pose at the render time.

    The ray keeps its object-space origin and direction (``hit`` stays valid, t included), so
    ``resolve_surface`` (which uses the render-time matrices) sees a consistent hit.  The shell applies
    it to the camera ray and camera for the AOVs and denoiser guides (render-time ground truth);
    shading and the integrators' own rays happen at the sample's time (resolve_moving_surface).
    Identity for a miss, a static object or a deforming mesh (shaded on its render-time triangle).
    """
    m = wp.identity(n=4, dtype=float)
    if hit.obj >= 0:
        i = hit.obj
        if scene.motion.obj_key_first[i] >= 0:
            m = scene.geom.obj_object_to_world[i] * object_world_to_object(scene, i, time)
    return m


@wp.func
def transfer_ray(ray: CameraRay, m: wp.mat44) -> CameraRay:
    r = ray
    r.o = wp.transform_point(m, ray.o)
    r.d = wp.transform_vector(m, ray.d)
    return r


@wp.func
def transfer_camera(cam: CameraData, m: wp.mat44) -> CameraData:
    c = cam
    c.camera_to_world = m * cam.camera_to_world
    return c
