"""BSDF building blocks: Fresnel, Snell, GGX microfacets and the UsdPreviewSurface inputs (F0, F90, albedo).

The lobes themselves, generated per Features, are in warp_rt.rendering.bsdf (opaque.py evaluates the
model below; layered.py mixes it with the dielectric layer).

Conventions: float32; every direction is a unit vector pointing AWAY from the
surface (``wo`` toward the viewer / where the ray came from, ``wi`` toward the
light); ``n`` is the unit shading normal on the side of ``wo``.  GGX functions
named ``ggx_*`` work in the local frame where n = +Z (see frame.py).  Roughness r
is the UsdPreviewSurface input and alpha = r^2 (UsdPreviewSurface spec), clamped
below to ALPHA_MIN.

References:
    * Fresnel: M. Pharr, W. Jakob, G. Humphreys, "Physically Based Rendering", 4th
      ed. (pbrt-v4), sec. 9.3 (FrDielectric) and 9.3.2 (Refract).
    * C. Schlick, "An Inexpensive BRDF Model for Physically-based Rendering", CGF 1994.
    * GGX: B. Walter, S. Marschner, H. Li, K. Torrance, "Microfacet Models for
      Refraction through Rough Surfaces", EGSR 2007; E. Heitz, "Understanding the
      Masking-Shadowing Function in Microfacet-Based BRDFs", JCGT 3(2), 2014
      (height-correlated Smith G2).
    * VNDF sampling: J. Dupuy, A. Benyoub, "Sampling Visible GGX Normals with
      Spherical Caps", HPG 2023 (same distribution as E. Heitz, "Sampling the GGX
      Distribution of Visible Normals", JCGT 7(4), 2018).
    * F90 rule: R. Guy, M. Agopian, "Physically Based Rendering in Filament",
      section 4.4.4 (specular occlusion of very low F0).
    * Diffuse/specular coupling: C. Kelemen, L. Szirmay-Kalos, "A Microfacet Based
      Coupled Specular-Matte BRDF Model with Importance Sampling", Eurographics 2001
      short papers; clearcoat transmission as in A. Weidlich, A. Wilkie,
      "Arbitrarily Layered Micro-Facet Surfaces", GRAPHITE 2007.

The UsdPreviewSurface model (warp_rt.rendering.bsdf.opaque ``eval``), energy conserving by construction:

    f cos_i = T(wo, wi) * [ spec + kd(wo, wi) * diffuse / pi * cos_i ] + cc * coat

    spec = F(wo.h) D G2 / (4 cos_o)           Schlick F(f0, f90) on the half vector
    coat = Fc(wo.h) Dc G2c / (4 cos_o)        F0 = CLEARCOAT_F0, clearcoatRoughness
    kd   = (1 - Es(cos_o)) (1 - Es(cos_i)) / (1 - avg Es)
    T    = (1 - cc Ec(cos_o)) (1 - cc Ec(cos_i))

where Es >= the specular lobe's directional albedo and Ec >= the coat's (upper
bounds f0 + (f90 - f0) B_up from ggx_albedo.py; avg is the cosine-weighted
hemispherical mean).  With kd, the diffuse albedo is exactly
diffuse * (1 - Es(cos_o)), so spec + diffuse reflect at most Es + (1 - Es) = 1 for
diffuse <= 1 (Kelemen & Szirmay-Kalos); the base under the coat receives at most
1 - cc Ec(cos_o) of the light, so the total is <= 1 as well.  kd and T are
symmetric in wo and wi (reciprocal).

Why not simpler rules: diffuse times (1 - max F(wo.h)) reflects up to 1.07 for a
smooth white plastic at 66 deg and 1.31 at 86 deg, roughness 0.3 (float64
quadrature); a bound from (1 - cos_o)^5 alone, ignoring roughness, leaves a rough
dielectric's diffuse ~30 % too dark at 80 deg.  Measured albedos (tests/rendering/bsdf/test_bsdf.py):
white plastic 0.97-1.0 for view angles up to 80 deg; with clearcoat ~0.9 (light
crosses the coat twice; inter-reflections under the coat are not modelled).
"""

from __future__ import annotations

import warp as wp

from ..device.frame import basis_from_normal, to_local, to_world
from ..materials.device.ggx_albedo import schlick_weight_albedo_bound, schlick_weight_albedo_bound_avg
from ..device.types import MaterialData

#: Smallest GGX alpha (= roughness 0.01, the clearcoatRoughness default).  Roughness 0
#: is a delta lobe: D and the VNDF pdf would divide by alpha^2 = 0 (NaN/inf).  At
#: 1e-4 the lobe is 1e-4 rad wide (below what a float32 direction resolves) while
#: alpha^2 = 1e-8 and D(n) = 1 / (pi alpha^2) ~ 3e7 stay far inside float32 range.
ALPHA_MIN = 1.0e-4

#: Normal-incidence reflectance of the clearcoat: a polyurethane-like coat of
#: index 1.5, the UsdPreviewSurface convention (the spec gives the coat no ior input).
CLEARCOAT_F0 = 0.04

#: Filament's F90 rule: f90 = saturate(dot(f0, 50 * 0.33)).  Reflectance below
#: 2 % (no real material) is treated as "no specular at all": then the Schlick edge
#: term vanishes too, so the spec's "specularColor = 0" material is pure Lambert.
F90_FROM_F0_SCALE = 50.0 * 0.33

#: Below this, 1 - avg(Es) means "the specular lobe takes everything" (f0 = 1):
#: kd is set to 0 instead of 0 / 0.
KD_NORM_MIN = 1.0e-6

_ALPHA_MIN = wp.constant(ALPHA_MIN)
_CLEARCOAT_F0 = wp.constant(CLEARCOAT_F0)
_F90_SCALE = wp.constant(F90_FROM_F0_SCALE)
_KD_NORM_MIN = wp.constant(KD_NORM_MIN)
_PI = wp.constant(3.14159265358979)
_INV_PI = wp.constant(0.318309886183791)


# --- Fresnel ------------------------------------------------------------------------


@wp.func
def f0_from_ior(ior: float) -> float:
    """Normal-incidence reflectance ((ior - 1) / (ior + 1))^2 of a dielectric in vacuum."""
    r = (ior - 1.0) / (ior + 1.0)
    return r * r


@wp.func
def fresnel_dielectric_exact(cos_i: float, eta: float) -> float:
    """Unpolarised Fresnel reflectance of a smooth dielectric interface.

    Args:
        cos_i: cosine of the incident angle against the normal on the OUTSIDE; a
            negative value means the ray arrives from inside (then eta is inverted).
        eta: n_t / n_i = inside index / outside index.

    Returns:
        R in [0, 1]; 1 under total internal reflection; exactly 0 for eta = 1 (an
        index-matched interface is invisible, even at grazing incidence where the
        general formula is 0 / 0).
    """
    if eta == 1.0:
        return 0.0
    c = wp.clamp(cos_i, -1.0, 1.0)
    e = eta
    if c < 0.0:
        e = 1.0 / e
        c = -c
    sin2_i = wp.max(0.0, 1.0 - c * c)
    sin2_t = sin2_i / (e * e)
    if sin2_t >= 1.0:
        return 1.0
    cos_t = wp.sqrt(wp.max(0.0, 1.0 - sin2_t))
    r_parl = (e * c - cos_t) / (e * c + cos_t)
    r_perp = (c - e * cos_t) / (c + e * cos_t)
    return 0.5 * (r_parl * r_parl + r_perp * r_perp)


@wp.func
def schlick_weight(cos_theta: float) -> float:
    """(1 - cos)^5 with cos clamped to [0, 1]."""
    m = 1.0 - wp.clamp(cos_theta, 0.0, 1.0)
    m2 = m * m
    return m2 * m2 * m


@wp.func
def fresnel_schlick(cos_i: float, f0: wp.vec3, f90: float) -> wp.vec3:
    """Schlick's approximation f0 + (f90 - f0) (1 - cos_i)^5, per channel."""
    return f0 + (wp.vec3(f90, f90, f90) - f0) * schlick_weight(cos_i)


@wp.func
def fresnel_schlick_dielectric(cos_i: float, eta: float) -> float:
    """Schlick's approximation of ``fresnel_dielectric_exact`` (same arguments).

    Schlick's formula is the reflectance seen from the optically thinner side.  When
    the ray is in the denser medium (effective eta < 1) it is evaluated with the
    refracted cosine, i.e. the angle on the thinner side (R is reciprocal), so it
    rises continuously to 1 at the critical angle; beyond it the result is 1 (TIR).
    The grazing value follows ``preview_f90``'s rule, clamp(50 * 0.33 * 3 f0, 0, 1):
    1 for every ior >= 1.334 (water and up), fading to 0 as eta -> 1, so an
    index-matched interface reflects nothing instead of Schlick's (1 - cos)^5.
    """
    c = wp.clamp(cos_i, -1.0, 1.0)
    e = eta
    if c < 0.0:
        e = 1.0 / e
        c = -c
    r = (e - 1.0) / (e + 1.0)
    f0 = r * r
    if e < 1.0:
        sin2_t = wp.max(0.0, 1.0 - c * c) / (e * e)
        if sin2_t >= 1.0:
            return 1.0
        c = wp.sqrt(1.0 - sin2_t)
    f90 = wp.clamp(3.0 * _F90_SCALE * f0, 0.0, 1.0)
    return f0 + (f90 - f0) * schlick_weight(c)


# --- Snell --------------------------------------------------------------------------


@wp.func
def reflect(wi: wp.vec3, n: wp.vec3) -> wp.vec3:
    """Mirror image of ``wi`` about ``n`` (both unit; the result points away from the surface)."""
    return 2.0 * wp.dot(wi, n) * n - wi


@wp.struct
class Refraction:
    """A refracted direction by Snell's law, or none (total internal reflection)."""

    wt: wp.vec3  # unit, pointing into the far side (zero under TIR)
    valid: int  # 1: refracted; 0: total internal reflection


@wp.func
def refract(wi: wp.vec3, n: wp.vec3, eta: float) -> Refraction:
    """Refracted direction by Snell's law: sin(theta_t) = sin(theta_i) / eta.

    Args:
        wi: unit direction pointing away from the surface, toward where the ray came from.
        n: unit normal on the same side as ``wi``.
        eta: n_t / n_i (index on the far side over the index on wi's side).

    Returns:
        ``Refraction`` with unit ``wt`` pointing into the far side and valid = 1, or
        valid = 0 (wt = 0) under total internal reflection.
    """
    out = Refraction()
    out.valid = 0
    cos_i = wp.dot(n, wi)
    sin2_i = wp.max(0.0, 1.0 - cos_i * cos_i)
    sin2_t = sin2_i / (eta * eta)
    if sin2_t >= 1.0:
        return out
    cos_t = wp.sqrt(1.0 - sin2_t)
    out.wt = -wi / eta + (cos_i / eta - cos_t) * n
    out.valid = 1
    return out


# --- GGX (Trowbridge-Reitz), isotropic ------------------------------------------------


@wp.func
def roughness_to_alpha(roughness: float) -> float:
    """alpha = roughness^2 (roughness clamped to [0, 1]), at least ALPHA_MIN."""
    r = wp.clamp(roughness, 0.0, 1.0)
    return wp.max(r * r, _ALPHA_MIN)


@wp.func
def _ggx_d_cs(cos_h: float, sin2_h: float, alpha: float) -> float:
    """D from cos and sin^2 of the half vector's angle to n (sin^2 passed for accuracy)."""
    if cos_h <= 0.0:
        return 0.0
    a2 = alpha * alpha
    t = sin2_h / a2 + cos_h * cos_h  # = cos^4 (1 + tan^2 / alpha^2) / cos^2, stably
    return 1.0 / (_PI * a2 * t * t)


@wp.func
def _ggx_s(cos_w: float, sin2_w: float, alpha: float) -> float:
    """sqrt(alpha^2 sin^2 + cos^2): |cos| sqrt(1 + alpha^2 tan^2), without dividing."""
    return wp.sqrt(alpha * alpha * sin2_w + cos_w * cos_w)


@wp.func
def _ggx_g1_cs(cos_w: float, sin2_w: float, alpha: float) -> float:
    """Smith masking 1 / (1 + Lambda) = 2 cos / (cos + s); 0 below the surface."""
    if cos_w <= 0.0:
        return 0.0
    return 2.0 * cos_w / (cos_w + _ggx_s(cos_w, sin2_w, alpha))


@wp.func
def _ggx_g2_cs(cos_o: float, sin2_o: float, cos_i: float, sin2_i: float, alpha: float) -> float:
    """Height-correlated 1 / (1 + Lambda_o + Lambda_i) = 2 co ci / (ci s_o + co s_i)."""
    if cos_o <= 0.0 or cos_i <= 0.0:
        return 0.0
    s_o = _ggx_s(cos_o, sin2_o, alpha)
    s_i = _ggx_s(cos_i, sin2_i, alpha)
    return 2.0 * cos_o * cos_i / (cos_i * s_o + cos_o * s_i)


@wp.func
def _sin2_local(w: wp.vec3) -> float:
    return w[0] * w[0] + w[1] * w[1]


@wp.func
def ggx_d(h_local: wp.vec3, alpha: float) -> float:
    """GGX normal distribution D(h) [1/sr] for a unit half vector in the local frame.

    Normalised so that int D(h) cos(theta_h) dh = 1 over the hemisphere; 0 for h.z <= 0.
    ``alpha`` is clamped below to ALPHA_MIN.
    """
    return _ggx_d_cs(h_local[2], _sin2_local(h_local), wp.max(alpha, _ALPHA_MIN))


@wp.func
def ggx_lambda(w_local: wp.vec3, alpha: float) -> float:
    """Smith Lambda(w) = (sqrt(1 + alpha^2 tan^2) - 1) / 2, written without cancellation.

    Depends on |w.z| only (even in the hemisphere); +inf at exactly grazing w.z = 0.
    """
    a = wp.max(alpha, _ALPHA_MIN)
    z = wp.abs(w_local[2])
    sin2 = _sin2_local(w_local)
    if z == 0.0:
        return wp.inf
    s = _ggx_s(z, sin2, a)
    return a * a * sin2 / (2.0 * z * (s + z))


@wp.func
def ggx_g1(w_local: wp.vec3, alpha: float) -> float:
    """Smith masking G1(w) = 1 / (1 + Lambda(w)) for w above the surface, else 0."""
    return _ggx_g1_cs(w_local[2], _sin2_local(w_local), wp.max(alpha, _ALPHA_MIN))


@wp.func
def ggx_g2(wo_local: wp.vec3, wi_local: wp.vec3, alpha: float) -> float:
    """Height-correlated Smith masking-shadowing G2 = 1 / (1 + Lambda_o + Lambda_i); 0 if either is below."""
    return _ggx_g2_cs(wo_local[2], _sin2_local(wo_local), wi_local[2], _sin2_local(wi_local), wp.max(alpha, _ALPHA_MIN))


@wp.func
def ggx_sample_vndf(wo_local: wp.vec3, alpha: float, u1: float, u2: float) -> wp.vec3:
    """Half vector h drawn with density D_wo(h) = G1(wo) max(0, wo.h) D(h) / wo.z.

    Spherical-cap method (Dupuy & Benyoub 2023): stretch wo to the alpha = 1
    configuration, sample the cap of the unit sphere z >= -wo_std.z uniformly,
    add wo_std and unstretch.  Requires wo_local.z > 0; (u1, u2) in [0, 1)^2.
    """
    a = wp.max(alpha, _ALPHA_MIN)
    wo_std = wp.normalize(wp.vec3(a * wo_local[0], a * wo_local[1], wo_local[2]))
    phi = 2.0 * _PI * u1
    z = (1.0 - u2) * (1.0 + wo_std[2]) - wo_std[2]
    sin_t = wp.sqrt(wp.clamp(1.0 - z * z, 0.0, 1.0))
    h_std = wp.vec3(sin_t * wp.cos(phi), sin_t * wp.sin(phi), z) + wo_std
    return wp.normalize(wp.vec3(a * h_std[0], a * h_std[1], h_std[2]))


@wp.func
def ggx_pdf_vndf_reflect(wo_local: wp.vec3, wi_local: wp.vec3, alpha: float) -> float:
    """Solid-angle density of wi = reflect(wo, h), h ~ ggx_sample_vndf: D_wo(h) / (4 |wo.h|).

    Equals G1(wo) D(h) / (4 wo.z).  Returns 0 when wo or wi is below the surface:
    reflections the sampler sends below are discarded (they carry weight 0), so
    this density integrates to the fraction of samples kept.
    """
    if wo_local[2] <= 0.0 or wi_local[2] <= 0.0:
        return 0.0
    a = wp.max(alpha, _ALPHA_MIN)
    h = wp.normalize(wo_local + wi_local)
    g1 = _ggx_g1_cs(wo_local[2], _sin2_local(wo_local), a)
    return g1 * _ggx_d_cs(h[2], _sin2_local(h), a) / (4.0 * wo_local[2])


@wp.struct
class GGXReflection:
    """A VNDF-sampled GGX reflection and its Fresnel-free estimator weight."""

    wi: wp.vec3  # world, unit (zero when wo is below the surface)
    weight: float  # G2(wo, wi) / G1(wo) = f_spec cos_i / pdf for F = 1; 0: below the surface


@wp.func
def ggx_sample_reflection(wo_world: wp.vec3, n: wp.vec3, alpha: float, u1: float, u2: float) -> GGXReflection:
    """Reflected direction by VNDF sampling, with the estimator weight (Fresnel excluded).

    weight = G2(wo, wi) / G1(wo); 0 when wi falls below the surface (or wo is below it, then wi = 0).
    """
    out = GGXReflection()
    frame = basis_from_normal(n)
    wo = to_local(frame, wo_world)
    if wo[2] <= 0.0:
        return out
    a = wp.max(alpha, _ALPHA_MIN)
    h = ggx_sample_vndf(wo, a, u1, u2)
    wi = reflect(wo, h)
    out.wi = to_world(frame, wi)
    if wi[2] <= 0.0:
        return out
    s2o = _sin2_local(wo)
    out.weight = _ggx_g2_cs(wo[2], s2o, wi[2], _sin2_local(wi), a) / _ggx_g1_cs(wo[2], s2o, a)
    return out


# --- UsdPreviewSurface --------------------------------------------------------------


@wp.func
def max3(v: wp.vec3) -> float:
    return wp.max(v[0], wp.max(v[1], v[2]))


@wp.func
def preview_f0(mat: MaterialData) -> wp.vec3:
    """Normal-incidence specular reflectance, clamped to [0, 1] per channel.

    Metallic workflow: mix(f0_from_ior(ior), diffuseColor, metallic).
    Specular workflow: specularColor.
    """
    f0 = mat.specular
    if mat.use_specular_workflow == 0:
        d = f0_from_ior(mat.ior)
        m = wp.clamp(mat.metallic, 0.0, 1.0)
        f0 = wp.vec3(d, d, d) * (1.0 - m) + mat.diffuse * m
    return wp.vec3(wp.clamp(f0[0], 0.0, 1.0), wp.clamp(f0[1], 0.0, 1.0), wp.clamp(f0[2], 0.0, 1.0))


@wp.func
def preview_f90(f0: wp.vec3) -> float:
    """Grazing reflectance clamp(50 * 0.33 * (f0.x + f0.y + f0.z), 0, 1) (Filament).

    The spec asks for a white edge (F90 = 1).  This rule gives 1 for every real
    material (f0 >= 0.02 in any channel) but 0 for f0 = 0, so that "specularColor
    = 0" means no specular lobe at all (pure Lambert) instead of a white rim.
    """
    return wp.clamp(_F90_SCALE * (f0[0] + f0[1] + f0[2]), 0.0, 1.0)


@wp.func
def preview_diffuse(mat: MaterialData) -> wp.vec3:
    """Lambertian albedo: diffuseColor, times (1 - metallic) in the metallic workflow."""
    if mat.use_specular_workflow == 0:
        return mat.diffuse * (1.0 - wp.clamp(mat.metallic, 0.0, 1.0))
    return mat.diffuse


@wp.func
def preview_specular_albedo_bound(f0_max: float, f90: float, cos_o: float, roughness: float) -> float:
    """Upper bound Es(cos_o) >= directional albedo of a Schlick-GGX lobe (any channel <= f0_max).

    Es = f0 + (f90 - f0) B_up(cos_o, roughness); valid for f90 >= f0_max, which
    preview_f90 guarantees.  Also the lobe-selection weight of warp_rt.rendering.bsdf.opaque's sampler.
    """
    return f0_max + (f90 - f0_max) * schlick_weight_albedo_bound(cos_o, roughness)


@wp.func
def albedo_bound_avg(f0_max: float, f90: float, roughness: float) -> float:
    """Cosine-weighted hemispherical mean of ``preview_specular_albedo_bound``."""
    return f0_max + (f90 - f0_max) * schlick_weight_albedo_bound_avg(roughness)


@wp.func
def ggx_reflection_fcos(
    cos_h: float, sin2_h: float, cos_o: float, sin2_o: float, cos_i: float, sin2_i: float, alpha: float
) -> float:
    """Fresnel-free GGX reflection f * cos_i = D G2 / (4 cos_o)."""
    return _ggx_d_cs(cos_h, sin2_h, alpha) * _ggx_g2_cs(cos_o, sin2_o, cos_i, sin2_i, alpha) / (4.0 * cos_o)


@wp.func
def len2(v: wp.vec3) -> float:
    return wp.dot(v, v)
