"""The ray-cast kernel of ``warp_rt.rendering.raycast_api``: closest hits of arbitrary rays through the renderer's traversal."""

from __future__ import annotations

import warp as wp

from .query import STATIC_QUERY, packet_hit, packet_intersect
from .wide_packet import coherent
from .traverse import normal_to_world, scene_entry
from ...device.types import Hit, SceneData

_intersect = STATIC_QUERY.intersect


@wp.func
def cast_one(scenes: wp.array(dtype=SceneData), i: int, origins: wp.array(dtype=wp.vec3), dirs: wp.array(dtype=wp.vec3),
             t_out: wp.array(dtype=float), prim_out: wp.array(dtype=int), normal_out: wp.array(dtype=wp.vec3)):
    """The closest hit of ray ``i`` through the scene query, written out (cast_kernel's body)."""
    o = origins[i]
    d = dirs[i]
    # rays from afar start just before the scene's box (see traverse.enter_scene), t counted from o
    t0 = _entry(scenes, o, d)
    write_hit(scenes, i, _intersect(scenes[0], o + t0 * d, d, 1.0e30, 0.0), t0, t_out, prim_out, normal_out)


@wp.func
def _entry(scenes: wp.array(dtype=SceneData), o: wp.vec3, d: wp.vec3) -> float:
    """The distance along the ray (o, d) to just before the scene's box, 0 from inside (traverse.scene_entry)."""
    return wp.max(scene_entry(scenes[0].geom.box, o, d, 1.0e30), 0.0)


@wp.func
def write_hit(scenes: wp.array(dtype=SceneData), i: int, hit: Hit, t0: float, t_out: wp.array(dtype=float),
              prim_out: wp.array(dtype=int), normal_out: wp.array(dtype=wp.vec3)):
    """Ray ``i``'s hit (its t counted from the ray's entry ``t0``) written out: t (inf on a miss), triangle, world
    normal."""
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


@wp.kernel(enable_backward=False)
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
    t0 = wp.vec4(_entry(scenes, origins[i0], dirs[i0]), _entry(scenes, origins[i1], dirs[i1]),
                 _entry(scenes, origins[i2], dirs[i2]), _entry(scenes, origins[i3], dirs[i3]))
    r = packet_intersect(scenes[0], origins[i0] + t0[0] * dirs[i0], dirs[i0], origins[i1] + t0[1] * dirs[i1], dirs[i1],
                         origins[i2] + t0[2] * dirs[i2], dirs[i2], origins[i3] + t0[3] * dirs[i3], dirs[i3],
                         wp.vec4(1.0e30))
    for k in range(4):
        if 4 * p + k < n:
            write_hit(scenes, 4 * p + k, packet_hit(scenes[0], r, k, 1.0e30), t0[k], t_out, prim_out, normal_out)
