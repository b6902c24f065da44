"""The UsdLux lights a ray meets: a BVH over the lights' world boxes instead of a loop over all of them.

A BSDF-sampled ray (path, reference) or a reflection ray (whitted) collects the radiance of
every light it passes before its surface hit (lights are not occluders, as in
each kind's ``intersect``).  Testing every light made each bounce O(n) in the number of
lights (tools/bench_light_scaling.py: 15.8x the 1-light time per sample at 1000 lights); the
lights with a finite surface are now found through a Warp BVH over their world boxes
(``bvh_query_ray``: O(log n) plus the lights actually crossed), and only the unbounded ones
(DistantLights with an angle, hit at DISTANT_DISTANCE) are looped over.  Delta lights
(points, angle-0 distant lights) are never hit and are in neither set.

The NEE choice among lights is uniform (O(1) choice and pdf: ``sampler.py``); emissive
triangles are chosen by a binary search of their power CDF.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..device.types import SceneData
from ..features import Features
from ...core.motion_keys import TransformKeys, swept_bounds
from ...core.scene import Light, LightKind
from .linking import light_illuminates
from .registry import MODULE_OF, dispatch_for, is_delta_light

#: Boxes are grown by this fraction of their largest side (flat rect/disk boxes get a thickness).
BOX_PAD = 1.0e-3


def light_world_box(light: Light, keys: TransformKeys | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """World AABB (lower [3], upper [3]) of a light's emitting surface, None for unbounded/delta lights.

    ``keys``: the light's motion over the shutter (``SceneMotion.lights``): the box covers all of it
    (``motion_keys.swept_bounds``).
    """
    if is_delta_light(light) or light.kind in (LightKind.DISTANT, LightKind.DOME):
        return None
    module = MODULE_OF.get(light.kind)
    half = None if module is None or not hasattr(module, "local_half_extent") else module.local_half_extent(light)
    if half is None:
        return None
    half = np.asarray(half, np.float64)
    if keys is not None:
        lo, hi = swept_bounds(-half, half, keys)
        centre, extent = 0.5 * (lo + hi), 0.5 * (hi - lo)
    else:
        m = np.asarray(light.object_to_world, np.float64)
        centre = m[:3, 3]
        extent = np.abs(m[:3, :3]) @ half  # half sizes of the transformed box
    pad = BOX_PAD * float(extent.max()) + 1.0e-6 * (1.0 + float(np.abs(centre).max()))
    return centre - extent - pad, centre + extent + pad


def light_hit_tables(lights: list[Light], light_keys: dict | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lowers [B, 3], uppers [B, 3], rows [B], unbounded rows [U]) for the device light table ``lights``
    (``light_keys``: path -> TransformKeys of the moving ones)."""
    lowers, uppers, rows, unbounded = [], [], [], []
    for k, light in enumerate(lights):
        box = light_world_box(light, (light_keys or {}).get(light.path))
        if box is not None:
            lowers.append(box[0])
            uppers.append(box[1])
            rows.append(k)
        elif light.kind == LightKind.DISTANT and not is_delta_light(light):
            unbounded.append(k)
    return (np.asarray(lowers, np.float32).reshape(-1, 3), np.asarray(uppers, np.float32).reshape(-1, 3),
            np.asarray(rows, np.int32), np.asarray(unbounded, np.int32))


def make_lights_met(features: Features, light_hit_pdf=None):
    """``lights_met(scene, o, d, t_hit, prev_p, prev_pdf, receiver, time) -> vec3``: radiance of the lights
    along o + t d, at the camera sample's ``time`` (moving lights posed then: the BVH's boxes cover their motion).

    Only t <= t_hit counts.  ``receiver`` is the object row the segment leaves (-1: none);
    with ``Features.light_linking`` lights that do not illuminate it are skipped
    (warp_rt.rendering.lights.linking).  Each light's radiance is weighted by the power heuristic against ``light_hit_pdf``
    (the sampler's full pdf toward it from ``prev_p``) when ``prev_pdf`` > 0 (a
    BSDF-sampled segment); ``prev_pdf`` = 0 (or no ``light_hit_pdf``) gives weight 1.
    """
    from ..device.sampling import power_heuristic

    light_le = dispatch_for(features).le
    with_mis = light_hit_pdf is not None
    linking = bool(features.light_linking)

    @wp.func
    def one_light(scene: wp.ref[SceneData], k: int, o: wp.vec3, d: wp.vec3, t_hit: float, prev_p: wp.vec3,
                  prev_pdf: float, receiver: int, time: float) -> wp.vec3:
        if wp.static(linking):
            if not light_illuminates(scene, k, receiver):
                return wp.vec3(0.0, 0.0, 0.0)
        le = light_le(scene, k, o, d, t_hit, time).le
        # a hit has radiance (t <= t_hit); an escaping ray meets a wide DistantLight at t_hit = t_max
        if wp.max(le) > 0.0:
            if wp.static(with_mis):
                if prev_pdf > 0.0:
                    le = le * power_heuristic(prev_pdf, light_hit_pdf(scene, k, prev_p, d, time))
        return le

    @wp.func
    def lights_met(scene: wp.ref[SceneData], o: wp.vec3, d: wp.vec3, t_hit: float, prev_p: wp.vec3,
                   prev_pdf: float, receiver: int, time: float) -> wp.vec3:
        total = wp.vec3(0.0, 0.0, 0.0)
        if scene.light.num_bounded_lights > 0:
            query = wp.bvh_query_ray(scene.light.light_bvh, o, d)
            i = int(0)
            while wp.bvh_query_next(query, i):
                total = total + one_light(scene, scene.light.light_bvh_rows[i], o, d, t_hit, prev_p, prev_pdf, receiver,
                                          time)
        for j in range(scene.light.num_unbounded_lights):
            total = total + one_light(scene, scene.light.unbounded_lights[j], o, d, t_hit, prev_p, prev_pdf, receiver,
                                      time)
        return total

    return lights_met
