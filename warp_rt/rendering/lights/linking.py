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
outside its shadow link (the scene query's ``occluded``, warp_rt.rendering.accel.device.query, at the ray's time).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..accel.device.query import LINK_BITS_PER_WORD, left_out
from ..device.types import SceneData

#: Bits per float of a link bitset: integers below 2^24 are exact in float32 (read by device.query.left_out).
BITS_PER_WORD = LINK_BITS_PER_WORD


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
def light_illuminates(scene: wp.ref[SceneData], k: int, obj: int) -> bool:
    """Whether UsdLux light row k lights the object row ``obj`` (-1 for k or obj: yes)."""
    if k < 0:
        return True
    return not left_out(scene, scene.light.lights[k].link_row, obj)
