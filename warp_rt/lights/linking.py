"""Light linking and shadow linking (UsdLux ``collection:lightLink`` / ``collection:shadowLink``).

UsdLux LightAPI: ``lightLink`` names the geometry a light illuminates, ``shadowLink`` the
geometry that casts its shadows; both are ``Usd.CollectionAPI`` instances whose
``includeRoot`` defaults to true, so an unauthored link includes everything.  The importer
(``warp_rt.usd.light_links.resolve_links``: pxr, no Warp) evaluates each collection with
``Usd.CollectionAPI.ComputeMembershipQuery`` on every placed instance's prim path
(``Scene.instance_paths``; a PointInstancer's instances share its path) and stores on the
light the instance ids it leaves out (``Light.unlit_instances``, ``Light.shadowless_instances``).

Device (compiled only when ``Features.light_linking``): one bitset per non-default link over
instance ids, 24 bits per float after the IES profiles in ``SceneData.light.ies_table`` (bit set =
left out; see ``link_tables``), its offset in ``LightData.link_row`` / ``shadow_row`` (-1:
links everything).  Next-event estimation and the lights a BSDF ray meets skip receivers a light
does not illuminate (``light_illuminates``); a light's shadow rays pass through blockers
outside its shadow link (``make_shadow_occluded``).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..device.traverse import object_occludes
from ..device.types import SceneData

#: Bits per float of a link bitset: integers below 2^24 are exact in float32.
BITS_PER_WORD = 24


def link_tables(lights: list, num_instance_ids: int, first: int) -> tuple[np.ndarray, list[int], list[int]]:
    """Host: (bitsets [R * W] float32, link offset per light, shadow offset per light).

    ``lights`` are the light-table lights (no dome), ``num_instance_ids`` one more than the
    largest instance id, ``first`` the index the table will start at in ``SceneData.light.ies_table``
    (it follows the IES profiles: one float table keeps SceneData from growing).  Only non-empty sets get a row of W = ceil(ids / 24)
    floats; bit i of the row (float i // 24 holds bits as an exact integer) is set when
    instance id i is left out.  Offsets are -1 for the default link.
    """
    words = max(1, (int(num_instance_ids) + BITS_PER_WORD - 1) // BITS_PER_WORD)
    rows: list[np.ndarray] = []
    link_row, shadow_row = [], []
    for light in lights:
        for ids, index in ((getattr(light, "unlit_instances", frozenset()), link_row),
                           (getattr(light, "shadowless_instances", frozenset()), shadow_row)):
            if not ids:
                index.append(-1)
                continue
            bits = np.zeros(words, np.int64)
            for iid in ids:
                if 0 <= iid < BITS_PER_WORD * words:
                    bits[iid // BITS_PER_WORD] |= 1 << (iid % BITS_PER_WORD)
            index.append(first + len(rows) * words)
            rows.append(bits.astype(np.float32))
    table = np.concatenate(rows) if rows else np.zeros(0, np.float32)
    return table, link_row, shadow_row


def has_links(lights) -> bool:
    """Host: any light with a non-default light or shadow link (Features.light_linking)."""
    return any(getattr(l, "unlit_instances", None) or getattr(l, "shadowless_instances", None) for l in lights)


@wp.func
def left_out(scene: wp.ref[SceneData], row: int, obj: int) -> bool:
    """Whether the object row ``obj``'s instance is left out by the bitset at ``row`` (-1: nothing is)."""
    if row < 0 or obj < 0:
        return False
    iid = int(scene.geom.obj_instance_id[obj])
    word = int(scene.light.ies_table[row + iid // 24])
    return ((word >> (iid % 24)) & 1) != 0


@wp.func
def light_illuminates(scene: wp.ref[SceneData], k: int, obj: int) -> bool:
    """Whether UsdLux light row k lights the object row ``obj`` (-1 for k or obj: yes)."""
    if k < 0:
        return True
    return not left_out(scene, scene.light.lights[k].link_row, obj)


@wp.func
def occluded_except(scene: wp.ref[SceneData], row: int, o: wp.vec3, d: wp.vec3, t_max: float) -> bool:
    """As traverse.scene_occluded, ignoring the objects bitset row ``row`` leaves out."""
    query = wp.bvh_query_ray(scene.geom.bvh, o, d)
    i = int(0)
    while wp.bvh_query_next(query, i, t_max):
        if left_out(scene, row, i):
            continue
        m = scene.geom.obj_world_to_object[i]
        if object_occludes(scene, i, wp.transform_point(m, o), wp.transform_vector(m, d), t_max):
            return True
    return False


def make_shadow_occluded(features):
    """``shadow_occluded(scene, k, o, d, t_max, time) -> bool``: a shadow ray toward light row k (-1: an
    emitter/dome) at the camera sample's ``time``.

    Without ``features.light_linking`` it is the timed traversal's occlusion test
    (``device.motion.make_timed_traversal``: ``scene_occluded`` for a static scene); with it, blockers
    outside light k's shadow link are ignored (those rays are tested in the render-time pose).
    """
    from ..device.motion import make_timed_traversal

    linking = bool(getattr(features, "light_linking", False))
    _, occluded = make_timed_traversal(features)

    @wp.func
    def shadow_occluded(scene: wp.ref[SceneData], k: int, o: wp.vec3, d: wp.vec3, t_max: float, time: float) -> bool:
        if wp.static(linking):
            if k >= 0:
                row = scene.light.lights[k].shadow_row
                if row >= 0:
                    return occluded_except(scene, row, o, d, t_max)
        return occluded(scene, o, d, t_max, time)

    return shadow_occluded
