"""Lobe flags of a BSDF sample, as pbrt-v4's ``BxDFFlags`` and Mitsuba 3's ``BSDFFlags``."""

from __future__ import annotations

from enum import IntFlag

import warp as wp

#: Roughness below which a GGX sample counts as a mirror reflection (alpha < 1e-4): the lobes flag it
#: DELTA_REFLECTION, Features turns reflection rays on for it.
MIRROR_ROUGHNESS = 0.01


class BSDFFlags(IntFlag):
    """What kind of lobe produced a sample.  DELTA lobes have no meaningful pdf (MIS weight 1)."""

    DIFFUSE = 1  # Lambert reflection
    GLOSSY = 2  # GGX reflection with roughness >= MIRROR_ROUGHNESS (specular, clearcoat)
    DELTA_REFLECTION = 4  # a mirror: Fresnel reflection of the dielectric layer, or GGX below MIRROR_ROUGHNESS
    DELTA_TRANSMISSION = 8  # Snell refraction through the smooth dielectric layer (or straight through a thin wall)
    GLOSSY_TRANSMISSION = 16  # GGX refraction through a rough dielectric (Walter et al. 2007)


#: Device constants, derived from the enum (never restated).
FLAG_DIFFUSE = wp.constant(int(BSDFFlags.DIFFUSE))
FLAG_GLOSSY = wp.constant(int(BSDFFlags.GLOSSY))
FLAG_DELTA_REFLECTION = wp.constant(int(BSDFFlags.DELTA_REFLECTION))
FLAG_DELTA_TRANSMISSION = wp.constant(int(BSDFFlags.DELTA_TRANSMISSION))
FLAG_GLOSSY_TRANSMISSION = wp.constant(int(BSDFFlags.GLOSSY_TRANSMISSION))
FLAG_DELTA = wp.constant(int(BSDFFlags.DELTA_REFLECTION | BSDFFlags.DELTA_TRANSMISSION))
