"""The ray-cast kernel of ``warp_rt.rendering.raycast_api``: closest hits of arbitrary rays through the renderer's traversal."""

from __future__ import annotations

import functools

import warp as wp

from .query import STATIC_QUERY
from .wide_bvh import soa_normal
from .wide_packet import coherent, packet_normals, packet_traverse, packet_traverse16
from .traverse import normal_to_world, scene_entry
from ...device.types import SceneData

_intersect = STATIC_QUERY.intersect


@wp.func
def cast_one(scenes: wp.array(dtype=SceneData), i: int, origins: wp.array(dtype=wp.vec3), dirs: wp.array(dtype=wp.vec3),
             t_out: wp.array(dtype=float), prim_out: wp.array(dtype=int), normal_out: wp.array(dtype=wp.vec3)):
    """The closest hit of ray ``i`` through the scene query, written out (cast_kernel's body)."""
    o = origins[i]
    d = dirs[i]
    # rays from afar start just before the scene's box (see traverse.enter_scene), t counted from o
    t0 = wp.max(scene_entry(scenes[0].geom.box, o, d, 1.0e30), 0.0)
    hit = _intersect(scenes[0], o + t0 * d, d, 1.0e30, 0.0)
    if hit.obj < 0:
        t_out[i] = float(wp.inf)
        prim_out[i] = -1
    else:
        t_out[i] = hit.t + t0
        prim_out[i] = hit.face
        normal_out[i] = normal_to_world(scenes[0].geom.obj_world_to_object[hit.obj], hit.n_obj)


@wp.kernel(enable_backward=False)
def cast_kernel(
    scenes: wp.array(dtype=SceneData),
    start: int,
    origins: wp.array(dtype=wp.vec3),
    dirs: wp.array(dtype=wp.vec3),
    t_out: wp.array(dtype=float),
    prim_out: wp.array(dtype=int),
    normal_out: wp.array(dtype=wp.vec3),
):
    """Launch with dim=(rays in the chunk,); ray index = tid + start.

    The scene comes as a one-element array (``DeviceScene.data_array()``) and is passed on as
    ``scenes[0]``: a struct kernel argument is copied into every thread (3 KB per ray here),
    an array element goes to the ``wp.ref`` functions by address (1.09-1.11x rays/s, one thread).
    """
    cast_one(scenes, wp.tid() + start, origins, dirs, t_out, prim_out, normal_out)


@wp.func
def _packet_lane(scenes: wp.array(dtype=SceneData), i: int, origins: wp.array(dtype=wp.vec3),
                 dirs: wp.array(dtype=wp.vec3)) -> wp.vec4:
    """Ray ``i`` moved to its scene entry and into the mesh's frame: (o', t0) packed as (x, y, z, t0)."""
    o = origins[i]
    d = dirs[i]
    t0 = wp.max(scene_entry(scenes[0].geom.box, o, d, 1.0e30), 0.0)
    oo = wp.transform_point(scenes[0].geom.obj_world_to_object[0], o + t0 * d)
    return wp.vec4(oo[0], oo[1], oo[2], t0)


@functools.cache
def make_cast_packet_kernel(p16: bool) -> wp.Kernel:
    """cast_packet_kernel (below) with its packets through device.wide_packet.packet_traverse16 (``p16``) or
    packet_traverse: the same results (raycast_api picks one by accel.wide_bvh.PACKET16)."""

    @wp.kernel(enable_backward=False, module="unique")
    def cast_packet_kernel(
        scenes: wp.array(dtype=SceneData),
        start: int,
        origins: wp.array(dtype=wp.vec3),
        dirs: wp.array(dtype=wp.vec3),
        t_out: wp.array(dtype=float),
        prim_out: wp.array(dtype=int),
        normal_out: wp.array(dtype=wp.vec3),
    ):
        """cast_kernel for a single-mesh scene with a wide BVH (``geom.single_mesh`` and ``geom.wide_on``: the
        host checks), four consecutive rays per thread traced as one packet (device.wide_packet) when they are
        coherent, else one at a time.  Launch with
        dim=(packets in the chunk,); rays 4 (tid + start) .. + 3, the last packet filled up with the last ray.

        The same answers as cast_kernel (t to the bit; the same triangle but in ties at shared edges and
        vertices, tests/stability/test_wide_bvh.py)."""
        p = wp.tid() + start
        n = origins.shape[0]
        i0 = wp.min(4 * p, n - 1)
        i1 = wp.min(4 * p + 1, n - 1)
        i2 = wp.min(4 * p + 2, n - 1)
        i3 = wp.min(4 * p + 3, n - 1)
        if not coherent(scenes[0].geom.box.size, origins[i0], dirs[i0], origins[i1], dirs[i1], origins[i2], dirs[i2],
                        origins[i3], dirs[i3]):
            for k in range(4):  # rays apart: a packet would visit the union of their paths; one at a time
                if 4 * p + k < n:
                    cast_one(scenes, 4 * p + k, origins, dirs, t_out, prim_out, normal_out)
            return
        w2o = scenes[0].geom.obj_world_to_object[0]
        a = _packet_lane(scenes, i0, origins, dirs)
        b = _packet_lane(scenes, i1, origins, dirs)
        c = _packet_lane(scenes, i2, origins, dirs)
        e = _packet_lane(scenes, i3, origins, dirs)
        m = scenes[0].geom.wide
        r = wp.mat44()
        if wp.static(p16):
            r = packet_traverse16(m.boxes, m.children, m.tri_face, m.tri_soa,
                                  wp.vec3(a[0], a[1], a[2]), wp.transform_vector(w2o, dirs[i0]),
                                  wp.vec3(b[0], b[1], b[2]), wp.transform_vector(w2o, dirs[i1]),
                                  wp.vec3(c[0], c[1], c[2]), wp.transform_vector(w2o, dirs[i2]),
                                  wp.vec3(e[0], e[1], e[2]), wp.transform_vector(w2o, dirs[i3]), wp.vec4(1.0e30))
        else:
            r = packet_traverse(m.boxes, m.children, m.tri_face, m.tri_soa,
                                wp.vec3(a[0], a[1], a[2]), wp.transform_vector(w2o, dirs[i0]),
                                wp.vec3(b[0], b[1], b[2]), wp.transform_vector(w2o, dirs[i1]),
                                wp.vec3(c[0], c[1], c[2]), wp.transform_vector(w2o, dirs[i2]),
                                wp.vec3(e[0], e[1], e[2]), wp.transform_vector(w2o, dirs[i3]), wp.vec4(1.0e30))
        t0s = wp.vec4(a[3], b[3], c[3], e[3])
        normals = wp.mat44()
        if wp.static(p16):
            normals = packet_normals(m.tri_soa, r, w2o)
        for k in range(4):
            i = 4 * p + k
            if i < n:
                j = int(r[k, 3])
                if j < 0 or r[k, 0] >= 1.0e30:
                    t_out[i] = float(wp.inf)
                    prim_out[i] = -1
                else:
                    t_out[i] = r[k, 0] + t0s[k]
                    prim_out[i] = m.tri_face[j]
                    if wp.static(p16):
                        normal_out[i] = wp.vec3(normals[k, 0], normals[k, 1], normals[k, 2])
                    else:
                        normal_out[i] = normal_to_world(w2o, soa_normal(m, j))

    return cast_packet_kernel

