"""The ray-cast kernel of ``warp_rt.rendering.raycast_api``: closest hits of arbitrary rays through the renderer's traversal."""

from __future__ import annotations

import warp as wp

from .query import STATIC_QUERY
from .traverse import normal_to_world, scene_entry
from ...device.types import SceneData

_intersect = STATIC_QUERY.intersect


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
    i = wp.tid() + start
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
