"""The one scene query: closest hit, occlusion and hit resolution for every ray of every integrator and sensor.

``make_scene_query(features)`` returns a :class:`SceneQuery` of three ``@wp.func``, the same signatures
whatever the scene calls for, with the ray's time always an argument::

    intersect(scene, o, d, t_max, time) -> Hit              closest hit with 0 <= t < t_max (obj == -1: none)
    occluded(scene, o, d, t_max, time, light) -> bool       anything on the ray? (shadow rays toward light row
                                                            ``light``; -1: an emitter, the dome or no light)
    resolve(scene, hit, o, d, time) -> Surface              world position, normals, material and ids of a hit

What the scene calls for is composed here, under ``wp.static``, and nowhere else:

- **Fast paths** of a static scene (runtime flags the upload sets: ``geom.single_mesh``, one mesh object
  and no top level; ``geom.flat_mesh``, static meshes flattened into one world-space BVH) in front of the
  top-level ``wp.Bvh`` over object bounds.  Either fast path traces a 4-wide BVH of the same triangles
  instead of ``wp.mesh_query_ray`` when the upload built one (``geom.wide_on``: accel.wide_bvh.wide_allowed;
  the same hits, tests/test_wide_bvh.py).  The per-object tests of the top-level loop (live scenes, instancing,
  motion, light links) trace a prototype's own 4-wide BVH likewise (``geom.proto_wide_on[proto]``,
  upload.attach_proto_wide: prototypes of at least accel.wide_bvh.WIDE_OBJECT_MIN_TRIANGLES triangles).
- **Motion** (``timed``: ``Features.timed``): every object where it is at ``time`` (its motion keys; a deforming
  mesh's points blended at ``time``: device.motion), the top-level boxes sweeping the motion, hits
  resolved where the object is then.  Without it, ``time`` is ignored and the code is the static scene's
  (no motion table is read): a static scene keeps its kernel and its images bit for bit.
- **Cut-outs** (opacity below ``opacityThreshold``): a runtime flag of the scene read by the per-object
  tests (device.traverse.object_closest_hit / object_occludes).
- **Shadow links** (``shadow_links``: ``Features.light_linking``): a shadow ray toward a light whose
  ``collection:shadowLink`` leaves objects out passes through them, at the ray's time like every other
  blocker.

There is one loop over the top level (``make_object_loop``), generated for closest hits and for any hit.
Kernels that are not built per render Features (the ray-cast API, tests) use :data:`STATIC_QUERY`.

Next to it, the **packet entry** of a static scene: four coherent rays (accel.device.wide_packet.coherent) traced
together.  ``packet_closest`` (``packet_scene``: one wide BVH, or a top level without cut-outs) gives each ray the
Hit ``intersect`` gives it (t bit for bit; the same object and triangle but in ties at shared edges and vertices
or coincident surfaces, tests/stability/test_wide_bvh.py): on a fast path with a wide BVH (``packet_ready``)
through ``packet_intersect`` / ``packet_hit``; through the top level (warp_rt.live's envs, instancing) by walking
it once for the four (wide_packet.packet_objects), testing the small objects ray by ray and tracing each wide
object once for the rays that enter it (packet_traverse16, each ray within its own closest hit so far).  The
camera kernel's and the AOV-only kernel's 2x2 pixel tiles (integrators.shell) and the lidar's sub-rays
(sensors.lidar.kernels) use it; the ray-cast API (accel.device.cast) uses packet_traverse on its single mesh.
"""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import warp as wp

from ...motion.device import deform_hit, object_world_to_object, resolve_moving_surface
from .wide_bvh import fast_any, fast_closest, soa_normal, soa_point
from .wide_packet import packet_normals_to_world, packet_objects, packet_soa_normals, packet_traverse16
from .traverse import flat_normal_to_object, object_closest_hit, object_occludes, resolve_surface
from ...device.types import OBJ_MESH, Hit, SceneData, Surface

#: Bits per float of a light-link bitset (integers below 2^24 are exact in float32; lights.linking builds them).
LINK_BITS_PER_WORD = 24
_LINK_BITS = wp.constant(LINK_BITS_PER_WORD)


class SceneQuery(NamedTuple):
    """The three ``@wp.func`` of one scene query (see the module docstring for their signatures), and the
    switches they were compiled with."""

    intersect: Any
    occluded: Any
    resolve: Any
    timed: bool
    shadow_links: bool


@wp.func
def left_out(scene: wp.ref[SceneData], row: int, obj: int) -> bool:
    """Whether the object row ``obj``'s instance is left out by the link bitset at ``row`` (-1: nothing is).

    The bitsets (lights.linking.link_tables) follow the IES profiles in ``scene.light.ies_table``.
    """
    if row < 0 or obj < 0:
        return False
    iid = int(scene.geom.obj_instance_id[obj])
    word = int(scene.light.ies_table[row + iid // _LINK_BITS])
    return ((word >> (iid % _LINK_BITS)) & 1) != 0


@functools.cache
def make_object_ops(timed: bool):
    """``(world_to_object, closest, blocks)`` of one object row at a time: the per-object part of the loop."""

    @wp.func(inline=True)
    def world_to_object(scene: wp.ref[SceneData], i: int, time: float) -> wp.mat44:
        if wp.static(timed):
            return object_world_to_object(scene, i, time)
        return scene.geom.obj_world_to_object[i]

    @wp.func(inline=True)
    def deforming(scene: wp.ref[SceneData], i: int) -> bool:
        proto = scene.geom.obj_proto[i]
        return scene.geom.obj_kind[i] == OBJ_MESH and scene.motion.proto_deform_bvh[wp.max(proto, 0)] != wp.uint64(0)

    @wp.func(inline=True)
    def closest(scene: wp.ref[SceneData], i: int, oo: wp.vec3, dd: wp.vec3, t_max: float, time: float) -> Hit:
        if wp.static(timed):
            if deforming(scene, i):
                return deform_hit(scene, i, scene.geom.obj_proto[i], oo, dd, t_max, time)
        return object_closest_hit(scene, i, oo, dd, t_max)

    @wp.func(inline=True)
    def blocks(scene: wp.ref[SceneData], i: int, oo: wp.vec3, dd: wp.vec3, t_max: float, time: float) -> bool:
        if wp.static(timed):
            if deforming(scene, i):
                return deform_hit(scene, i, scene.geom.obj_proto[i], oo, dd, t_max, time).obj >= 0
        return object_occludes(scene, i, oo, dd, t_max)

    return world_to_object, closest, blocks


@functools.cache
def make_object_loop(timed: bool, any_hit: bool, links: bool):
    """The loop over the top-level BVH: ``loop(scene, o, d, t_max, time, skip_row) -> Hit``.

    Closest hit (``any_hit`` False) or the first blocker found (``hit.obj >= 0``: occluded); with
    ``links``, objects the link bitset at ``skip_row`` leaves out are passed through (-1: none).
    The world ray is carried into each object's frame without normalising its direction, so t means
    the same in both frames.
    """
    world_to_object, closest, blocks = make_object_ops(timed)

    @wp.func  # not forced inline: LLVM's choice (one copy per call site of intersect was compile time, section 4c)
    def object_loop(scene: wp.ref[SceneData], o: wp.vec3, d: wp.vec3, t_max: float, time: float,
                    skip_row: int) -> Hit:
        hit = Hit()
        hit.t = t_max
        hit.obj = -1
        hit.face = -1
        query = wp.bvh_query_ray(scene.geom.bvh, o, d)
        i = int(0)
        while wp.bvh_query_next(query, i, hit.t):
            if wp.static(links):
                if left_out(scene, skip_row, i):
                    continue
            m = world_to_object(scene, i, time)
            oo = wp.transform_point(m, o)
            dd = wp.transform_vector(m, d)
            if wp.static(any_hit):
                if blocks(scene, i, oo, dd, t_max, time):
                    hit.obj = i
                    return hit
            else:
                h = closest(scene, i, oo, dd, hit.t, time)
                if h.obj >= 0 and h.t < hit.t:
                    hit = h
        return hit

    return object_loop


@functools.cache
def make_query_funcs(timed: bool, links: bool) -> SceneQuery:
    """The scene query compiled with motion (``timed``) and shadow links (``links``) or without."""
    static = not timed
    closest_loop = make_object_loop(timed, False, False)
    any_loop = make_object_loop(timed, True, links)

    @wp.func  # not forced inline (nor occluded): in the path kernel (threshold 2000) one copy serves its 3 call sites
    def intersect(scene: wp.ref[SceneData], o: wp.vec3, d: wp.vec3, t_max: float, time: float) -> Hit:
        """Closest hit with 0 <= t < t_max (``hit.obj == -1`` on a miss) at ``time``."""
        if wp.static(static):
            if scene.geom.single_mesh != 0:  # one mesh object: its own BVH is the whole scene (no top level)
                hit = Hit()
                hit.t = t_max
                hit.obj = -1
                hit.face = -1
                m = scene.geom.obj_world_to_object[0]
                q = fast_closest(scene.geom.wide_on, scene.geom.wide, scene.geom.proto_mesh[scene.geom.obj_proto[0]],
                                 wp.transform_point(m, o), wp.transform_vector(m, d), t_max)
                if q.result and q.t < t_max:
                    hit.t = q.t
                    hit.obj = 0
                    hit.face = q.face
                    hit.u = q.u
                    hit.v = q.v
                    hit.n_obj = q.normal
                return hit
            if scene.geom.flat_mesh != wp.uint64(0):  # static mesh objects, flattened into one world-space BVH
                hit = Hit()
                hit.t = t_max
                hit.obj = -1
                hit.face = -1
                q = fast_closest(scene.geom.wide_on, scene.geom.wide, scene.geom.flat_mesh, o, d, t_max)
                if q.result and q.t < t_max:
                    of = scene.geom.flat_faces[q.face]
                    hit.t = q.t
                    hit.obj = of[0]
                    hit.face = of[1]
                    hit.u = q.u
                    hit.v = q.v
                    hit.n_obj = flat_normal_to_object(scene.geom.obj_object_to_world[of[0]], q.normal)
                return hit
        return closest_loop(scene, o, d, t_max, time, -1)

    @wp.func  # as intersect (docs/performance-levers.md, section 4c: 0.89x its compile, the same render)
    def occluded(scene: wp.ref[SceneData], o: wp.vec3, d: wp.vec3, t_max: float, time: float, light: int) -> bool:
        """True when anything lies on the ray with 0 <= t < t_max at ``time`` (shadow rays toward light row
        ``light``: its shadow link's left-out blockers are passed through; -1 for no UsdLux light)."""
        row = int(-1)
        if wp.static(links):
            if light >= 0:
                row = scene.light.lights[light].shadow_row
        if wp.static(static):
            if row < 0:  # the fast paths hold every object: none may be skipped
                if scene.geom.single_mesh != 0:
                    m = scene.geom.obj_world_to_object[0]
                    return fast_any(scene.geom.wide_on, scene.geom.wide, scene.geom.proto_mesh[scene.geom.obj_proto[0]],
                                    wp.transform_point(m, o), wp.transform_vector(m, d), t_max)
                if scene.geom.flat_mesh != wp.uint64(0):
                    return fast_any(scene.geom.wide_on, scene.geom.wide, scene.geom.flat_mesh, o, d, t_max)
        return any_loop(scene, o, d, t_max, time, row).obj >= 0

    @wp.func(inline=True)
    def resolve(scene: wp.ref[SceneData], hit: Hit, o: wp.vec3, d: wp.vec3, time: float) -> Surface:
        """World-space position, normals, material and ids of a hit (``hit.obj >= 0``) where its object is at
        ``time``."""
        if wp.static(timed):
            return resolve_moving_surface(scene, hit, o, d, time)
        return resolve_surface(scene, hit, o, d)

    return SceneQuery(intersect, occluded, resolve, timed, links)


#: The static closest-hit loop over the top level (the packets' fallback for a packet entering many objects).
_CLOSEST_LOOP = make_object_loop(False, False, False)


@wp.func
def packet_ready(scene: wp.ref[SceneData]) -> bool:
    """Whether a static scene's intersect is one wide BVH (``geom.wide_on`` and the single-mesh or flat-mesh fast
    path), so that ``packet_intersect`` gives its hits.  CPU only (no wide BVH is built on CUDA)."""
    return scene.geom.wide_on != 0 and (scene.geom.single_mesh != 0 or scene.geom.flat_mesh != wp.uint64(0))


@wp.func(inline=False)
def packet_intersect(scene: wp.ref[SceneData], o0: wp.vec3, d0: wp.vec3, o1: wp.vec3, d1: wp.vec3, o2: wp.vec3,
                     d2: wp.vec3, o3: wp.vec3, d3: wp.vec3, t_max: wp.vec4) -> wp.mat44:
    """Four world rays (origins o0..o3, directions d0..d3, ray k's hits with 0 <= t < t_max[k]) through the wide BVH
    of a ``packet_ready`` static scene as one packet (accel.device.wide_packet.packet_traverse); row k of the result
    is ray k's (t, u, v, leaf triangle), read out by ``packet_hit``."""
    if scene.geom.single_mesh != 0:  # intersect's single-mesh path: the rays in the mesh's frame
        m = scene.geom.obj_world_to_object[0]
        o0 = wp.transform_point(m, o0)
        d0 = wp.transform_vector(m, d0)
        o1 = wp.transform_point(m, o1)
        d1 = wp.transform_vector(m, d1)
        o2 = wp.transform_point(m, o2)
        d2 = wp.transform_vector(m, d2)
        o3 = wp.transform_point(m, o3)
        d3 = wp.transform_vector(m, d3)
    w = scene.geom.wide
    return packet_traverse16(w.boxes, w.children, w.tri_face, w.tri_soa, o0, d0, o1, d1, o2, d2, o3, d3, t_max)


@wp.func
def packet_hit(scene: wp.ref[SceneData], r: wp.mat44, k: int, t_max: float) -> Hit:
    """Ray k's Hit of ``packet_intersect``'s result ``r`` (its ``t_max``): the one ``intersect`` gives that ray."""
    return packet_hit_normal(scene, r, k, t_max, soa_normal(scene.geom.wide, wp.max(int(r[k, 3]), 0)))


@wp.func
def packet_hit_normal(scene: wp.ref[SceneData], r: wp.mat44, k: int, t_max: float, n: wp.vec3) -> Hit:
    """packet_hit with its triangle's soa_normal ``n`` given (wide_packet.packet_soa_normals: the four at once)."""
    hit = Hit()
    hit.t = t_max
    hit.obj = -1
    hit.face = -1
    j = int(r[k, 3])
    if j >= 0 and r[k, 0] < t_max:
        w = scene.geom.wide
        hit.t = r[k, 0]
        hit.u = r[k, 1]
        hit.v = r[k, 2]
        if scene.geom.single_mesh != 0:
            hit.obj = 0
            hit.face = w.tri_face[j]
            hit.n_obj = n
        else:  # the flat mesh: its triangle's object and face, the normal in the object's frame
            of = scene.geom.flat_faces[w.tri_face[j]]
            hit.obj = of[0]
            hit.face = of[1]
            hit.n_obj = flat_normal_to_object(scene.geom.obj_object_to_world[of[0]], n)
    return hit


#: A packet lane's t_max that leaves its ray out (a lane past a group's last ray, a ray left out of an object's
#: packet): below the root's entry distance (-1), so the ray is never in (accel.device.wide_packet), and no hit
#: has t below it: the lane's Hit is a miss.
LANE_OFF = wp.constant(-2.0)


@wp.struct
class PacketHits:
    """The Hits of a packet's four rays (``packet_closest``), ray k's in ``h<k>``; with ``geometry`` 1 (a single-mesh
    packet), hit k's object-space point (traverse.hit_point_object's, bit for bit) in ``p<k>`` and its world-space
    geometric normal (traverse.normal_to_world's of its n_obj) in ``n<k>``, for traverse.resolve_surface_at (0: not
    set; neither is meaningful for a miss)."""

    h0: Hit
    h1: Hit
    h2: Hit
    h3: Hit
    p0: wp.vec3
    p1: wp.vec3
    p2: wp.vec3
    p3: wp.vec3
    n0: wp.vec3
    n1: wp.vec3
    n2: wp.vec3
    n3: wp.vec3
    geometry: int


@wp.func
def packet_scene(scene: wp.ref[SceneData]) -> bool:
    """Whether ``packet_closest`` gives a static scene's closest hits: ``packet_ready`` (one wide BVH), or a
    top-level scene without cut-outs (the per-object tests are then wide BVHs, ``wp.mesh_query_ray`` and analytic
    shapes, the static intersect's own).  CPU only, as packet_ready."""
    if packet_ready(scene):
        return True
    return scene.geom.single_mesh == 0 and scene.geom.flat_mesh == wp.uint64(0) and scene.tex.alpha_cutouts == 0


@wp.func
def _wide_object(scene: wp.ref[SceneData], i: int) -> bool:
    """Whether object row ``i`` is a mesh traced through its prototype's wide BVH."""
    return scene.geom.obj_kind[i] == OBJ_MESH and scene.geom.proto_wide_on[scene.geom.obj_proto[i]] != 0


@wp.func
def _closer(scene: wp.ref[SceneData], i: int, m: wp.mat44, o: wp.vec3, d: wp.vec3, h: Hit) -> Hit:
    """``h`` or object row i's hit of the world ray (o, d) (world_to_object ``m``) when nearer: the per-ray
    loop's step."""
    g = object_closest_hit(scene, i, wp.transform_point(m, o), wp.transform_vector(m, d), h.t)
    if g.obj >= 0 and g.t < h.t:
        return g
    return h


@wp.func
def _object_hit(scene: wp.ref[SceneData], i: int, r: wp.mat44, k: int, lanes: int, h: Hit) -> Hit:
    """Ray k's Hit after object row ``i``'s packet ``r`` (packet_traverse16's rows): ``h`` unless ray k was in the
    packet (bit k of ``lanes``) and met a triangle nearer than ``h``."""
    j = int(r[k, 3])
    if ((lanes >> k) & 1) == 0 or j < 0 or not (r[k, 0] < h.t):
        return h
    w = scene.geom.proto_wide[scene.geom.obj_proto[i]]
    out = Hit()
    out.t = r[k, 0]
    out.obj = i
    out.face = w.tri_face[j]
    out.u = r[k, 1]
    out.v = r[k, 2]
    out.n_obj = soa_normal(w, j)
    return out


@wp.func
def _lane_o(m: wp.mat44, lanes: int, k: int, o: wp.vec3, of: wp.vec3) -> wp.vec3:
    """Ray k's origin in the object's frame, or, left out of the packet, the packet's first ray's (``of``): the
    left-out lanes then share the packet's axes (_lane_d likewise)."""
    return wp.transform_point(m, wp.where(((lanes >> k) & 1) != 0, o, of))


@wp.func
def _lane_d(m: wp.mat44, lanes: int, k: int, d: wp.vec3, df: wp.vec3) -> wp.vec3:
    return wp.transform_vector(m, wp.where(((lanes >> k) & 1) != 0, d, df))


@wp.func
def _lane_t(lanes: int, k: int, h: Hit) -> float:
    return wp.where(((lanes >> k) & 1) != 0, h.t, LANE_OFF)


@wp.func
def _miss(t_max: float) -> Hit:
    h = Hit()
    h.t = t_max
    h.obj = -1
    h.face = -1
    return h


@wp.func(inline=False)
def _top_level_packet(scene: wp.ref[SceneData], o0: wp.vec3, d0: wp.vec3, o1: wp.vec3, d1: wp.vec3, o2: wp.vec3,
                      d2: wp.vec3, o3: wp.vec3, d3: wp.vec3, t_max: wp.vec4) -> PacketHits:
    """``packet_closest`` of a top-level scene: the top level walked once for the four rays
    (wide_packet.packet_objects: each object any of them enters, with the rays that do); the objects without a wide
    BVH tested ray by ray, then each wide object traced once, through packet_traverse16 by the rays that entered
    it (each within its closest hit so far), or by the single-ray object test when one ray did.  Each ray's closest
    hit is the minimum over the objects it enters, whatever the order: t, object and triangle the static
    intersect's (but in ties).  A packet entering more than wide_packet.PACKET_OBJECTS objects goes ray by ray."""
    out = PacketHits()
    objs = packet_objects(scene.geom.bvh, o0, d0, o1, d1, o2, d2, o3, d3, t_max)
    n = objs[0]
    if n < 0:  # many objects: the per-ray loop
        out.h0 = _CLOSEST_LOOP(scene, o0, d0, t_max[0], 0.0, -1)
        out.h1 = _CLOSEST_LOOP(scene, o1, d1, t_max[1], 0.0, -1)
        out.h2 = _CLOSEST_LOOP(scene, o2, d2, t_max[2], 0.0, -1)
        out.h3 = _CLOSEST_LOOP(scene, o3, d3, t_max[3], 0.0, -1)
        return out
    out.h0 = _miss(t_max[0])
    out.h1 = _miss(t_max[1])
    out.h2 = _miss(t_max[2])
    out.h3 = _miss(t_max[3])
    for e in range(n):  # the small objects, analytic shapes: ray by ray
        i = objs[1 + 2 * e]
        if _wide_object(scene, i):
            continue
        lanes = objs[2 + 2 * e]
        m = scene.geom.obj_world_to_object[i]
        if (lanes & 1) != 0:
            out.h0 = _closer(scene, i, m, o0, d0, out.h0)
        if (lanes & 2) != 0:
            out.h1 = _closer(scene, i, m, o1, d1, out.h1)
        if (lanes & 4) != 0:
            out.h2 = _closer(scene, i, m, o2, d2, out.h2)
        if (lanes & 8) != 0:
            out.h3 = _closer(scene, i, m, o3, d3, out.h3)
    for e in range(n):  # the wide objects, within the rays' closest hits so far
        i = objs[1 + 2 * e]
        if not _wide_object(scene, i):
            continue
        lanes = objs[2 + 2 * e]
        m = scene.geom.obj_world_to_object[i]
        if lanes == 1 or lanes == 2 or lanes == 4 or lanes == 8:  # one ray: the single-ray test
            if lanes == 1:
                out.h0 = _closer(scene, i, m, o0, d0, out.h0)
            elif lanes == 2:
                out.h1 = _closer(scene, i, m, o1, d1, out.h1)
            elif lanes == 4:
                out.h2 = _closer(scene, i, m, o2, d2, out.h2)
            else:
                out.h3 = _closer(scene, i, m, o3, d3, out.h3)
            continue
        of = o0  # the first ray in the packet: the left-out lanes' stand-in
        df = d0
        if (lanes & 1) == 0:
            of = o1
            df = d1
            if (lanes & 2) == 0:
                of = o2
                df = d2
        w = scene.geom.proto_wide[scene.geom.obj_proto[i]]
        tm = wp.vec4(_lane_t(lanes, 0, out.h0), _lane_t(lanes, 1, out.h1), _lane_t(lanes, 2, out.h2),
                     _lane_t(lanes, 3, out.h3))
        r = packet_traverse16(w.boxes, w.children, w.tri_face, w.tri_soa, _lane_o(m, lanes, 0, o0, of),
                              _lane_d(m, lanes, 0, d0, df), _lane_o(m, lanes, 1, o1, of), _lane_d(m, lanes, 1, d1, df),
                              _lane_o(m, lanes, 2, o2, of), _lane_d(m, lanes, 2, d2, df), _lane_o(m, lanes, 3, o3, of),
                              _lane_d(m, lanes, 3, d3, df), tm)
        out.h0 = _object_hit(scene, i, r, 0, lanes, out.h0)
        out.h1 = _object_hit(scene, i, r, 1, lanes, out.h1)
        out.h2 = _object_hit(scene, i, r, 2, lanes, out.h2)
        out.h3 = _object_hit(scene, i, r, 3, lanes, out.h3)
    return out


@wp.func
def _wide_packet_hits(scene: wp.ref[SceneData], p: wp.mat44, no: wp.mat44, t_max: wp.vec4) -> PacketHits:
    """The Hits of ``packet_intersect``'s result ``p`` (``no``: its triangles' soa normals, packet_soa_normals)."""
    out = PacketHits()
    out.h0 = packet_hit_normal(scene, p, 0, t_max[0], wp.vec3(no[0, 0], no[0, 1], no[0, 2]))
    out.h1 = packet_hit_normal(scene, p, 1, t_max[1], wp.vec3(no[1, 0], no[1, 1], no[1, 2]))
    out.h2 = packet_hit_normal(scene, p, 2, t_max[2], wp.vec3(no[2, 0], no[2, 1], no[2, 2]))
    out.h3 = packet_hit_normal(scene, p, 3, t_max[3], wp.vec3(no[3, 0], no[3, 1], no[3, 2]))
    return out


@wp.func
def packet_closest(scene: wp.ref[SceneData], o0: wp.vec3, d0: wp.vec3, o1: wp.vec3, d1: wp.vec3, o2: wp.vec3,
                   d2: wp.vec3, o3: wp.vec3, d3: wp.vec3, t_max: wp.vec4) -> PacketHits:
    """The static intersect of four coherent world rays (ray k's hits with 0 <= t < t_max[k]) as one packet, for a
    ``packet_scene``: one wide BVH (packet_intersect, the four triangles' normals at once, packet_hit_normal) or the
    top level, whose wide objects the rays that enter them trace together.  Each ray's Hit is the one ``intersect``
    gives it: t bit for bit, the same object and triangle but in ties (a shared edge or vertex, coincident surfaces
    of two objects).  No geometry (``geometry`` 0: packet_closest_geometry gives it)."""
    if packet_ready(scene):
        p = packet_intersect(scene, o0, d0, o1, d1, o2, d2, o3, d3, t_max)
        return _wide_packet_hits(scene, p, packet_soa_normals(scene.geom.wide.tri_soa, p), t_max)
    return _top_level_packet(scene, o0, d0, o1, d1, o2, d2, o3, d3, t_max)


@wp.func
def packet_closest_geometry(scene: wp.ref[SceneData], o0: wp.vec3, d0: wp.vec3, o1: wp.vec3, d1: wp.vec3,
                            o2: wp.vec3, d2: wp.vec3, o3: wp.vec3, d3: wp.vec3, t_max: wp.vec4) -> PacketHits:
    """packet_closest, and for a single-mesh packet (``geometry`` 1) each hit's object-space point and world-space
    geometric normal (PacketHits), from the leaf slots' vertices the traversal just loaded, the normals four at once
    (packet_normals_to_world): what traverse.resolve_surface_at takes, so that the resolve gathers nothing from the
    mesh (the raycast tile kernel, integrators.shell.PACKET_GEOMETRY)."""
    if packet_ready(scene):
        p = packet_intersect(scene, o0, d0, o1, d1, o2, d2, o3, d3, t_max)
        w = scene.geom.wide
        no = packet_soa_normals(w.tri_soa, p)
        out = _wide_packet_hits(scene, p, no, t_max)
        if scene.geom.single_mesh != 0:  # a miss's row: slot 0's (not meaningful)
            out.geometry = 1
            n = packet_normals_to_world(no, scene.geom.obj_world_to_object[0])
            out.n0 = wp.vec3(n[0, 0], n[0, 1], n[0, 2])
            out.n1 = wp.vec3(n[1, 0], n[1, 1], n[1, 2])
            out.n2 = wp.vec3(n[2, 0], n[2, 1], n[2, 2])
            out.n3 = wp.vec3(n[3, 0], n[3, 1], n[3, 2])
            out.p0 = soa_point(w, wp.max(int(p[0, 3]), 0), p[0, 1], p[0, 2])
            out.p1 = soa_point(w, wp.max(int(p[1, 3]), 0), p[1, 1], p[1, 2])
            out.p2 = soa_point(w, wp.max(int(p[2, 3]), 0), p[2, 1], p[2, 2])
            out.p3 = soa_point(w, wp.max(int(p[3, 3]), 0), p[3, 1], p[3, 2])
        return out
    return _top_level_packet(scene, o0, d0, o1, d1, o2, d2, o3, d3, t_max)


def make_scene_query(features: Any = None, timed: bool = False, shadow_links: bool = False) -> SceneQuery:
    """The scene query compiled for ``features``: anything with the render Features' ``timed`` and
    ``light_linking`` switches (a sensor's features may lack them: off), or None and the switches given
    as keywords.  Cached: equal switches give the same functions (and kernels built on them)."""
    if features is not None:
        timed = getattr(features, "timed", False)
        shadow_links = getattr(features, "light_linking", False)
    return make_query_funcs(bool(timed), bool(shadow_links))


#: The query of a static scene without light links (the ray-cast API, kernels not built per Features).
STATIC_QUERY = make_scene_query()
