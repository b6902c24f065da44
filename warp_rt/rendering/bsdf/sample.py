"""The sample struct every BSDF sampler of warp_rt.rendering.bsdf returns."""

from __future__ import annotations

import warp as wp


@wp.struct
class BSDFSample:
    """One sampled direction of the layered BSDF.

    ``weight`` is f(wo, wi) |cos(wi)| / pdf (for delta lobes: the lobe's reflectance
    or transmittance over its selection probability); ``pdf`` the solid-angle density
    of the opaque mixture times ``opacity`` (0 for delta lobes; for the dielectric layer's
    glossy lobes the density within that layer, which the integrators do not use for MIS);
    ``flags`` a BSDFFlags value (0: no sample, the path ends).
    """

    wi: wp.vec3  # world, unit
    weight: wp.vec3
    pdf: float
    flags: int


@wp.struct
class BSDFEval:
    """The BSDF at a pair of directions: what next-event estimation needs.

    ``f`` is f(wo, wi) |cos(wi)| [1/sr] of the lobes asked for (layer weights included);
    ``pdf`` the solid-angle density with which the layered ``sample`` returns wi (all non-delta
    lobes of both layers, whatever lobes were asked for: the MIS weight of BSDF sampling).
    """

    f: wp.vec3
    pdf: float


@wp.struct
class DeltaLobes:
    """The delta lobes of a surface, each with its full weight (no selection): Whitted's split.

    ``reflect_weight`` sums the opaque mirror (roughness < MIRROR_ROUGHNESS) and the smooth
    dielectric's Fresnel reflection, both along ``reflect_dir``; ``transmit_weight`` the
    dielectric's refraction (or a thin wall's straight pass) along ``transmit_dir``.
    ``flags``: DELTA_REFLECTION and/or DELTA_TRANSMISSION where the weight is > 0.
    """

    reflect_dir: wp.vec3
    reflect_weight: wp.vec3
    transmit_dir: wp.vec3
    transmit_weight: wp.vec3
    flags: int
