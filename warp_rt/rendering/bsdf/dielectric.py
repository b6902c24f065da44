"""The dielectric layer (weight ``1 - opacity``) and the coloured clearcoat: one home for their physics.

Lobes, each compiled only when a used material needs it (warp_rt.rendering.features):

* smooth dielectric (always, with ``Features.refraction``): Fresnel reflection or Snell
  refraction, delta lobes;
* rough dielectric (``Features.rough_transmission``, roughness >= MIRROR_ROUGHNESS):
  GGX microfacet reflection and refraction after B. Walter, S. Marschner, H. Li,
  K. Torrance, "Microfacet Models for Refraction through Rough Surfaces", EGSR 2007,
  with visible-normal sampling (warp_rt.rendering.bsdf.microfacet.ggx_sample_vndf) and the exact
  (or Schlick) Fresnel of the microfacet picking reflection or refraction; the
  estimator weight is G2 / G1 (Fresnel cancels against its own choice).  Like the smooth
  layer, transported radiance is not scaled by 1/eta^2 (the two agree as roughness -> 0);
* thin-walled (``Features.thin_walled``): a sheet with two parallel interfaces, light
  goes straight through (no bend).  With R the single-interface Fresnel at the incident
  angle and tau the sheet's one-pass transmittance (transmission_color), incoherent
  inter-reflections give R2 = R + (1 - R)^2 R tau^2 / (1 - R^2 tau^2) and
  T2 = (1 - R)^2 tau / (1 - R^2 tau^2) (R2 + T2 <= 1); the sheet is smooth;
* absorption (``Features.absorption``): Beer-Lambert exp(-sigma_a d) along a segment
  inside a solid dielectric, sigma_a = -ln(transmission_color) / transmission_depth
  (standard_surface / OpenPBR / OmniGlass ``depth``); with transmission_depth = 0 the
  colour tints each refraction at the surface instead;
* coloured clearcoat: lives with the coat in warp_rt.rendering.bsdf.opaque (``Features.coat_color``):
  coat_IOR sets the coat's F0 =
  ((ior - 1) / (ior + 1))^2 (``coat_f0`` here fills the table), and light reaching the base
  crosses the coat twice, tinted by coat_color each time ((1 - cc) + cc coat_color^2).

Hand-written because the lobes run inside Warp kernels; the formulas follow pbrt-v4
(``DielectricBxDF``, ``ThinDielectricBxDF``) and Mitsuba 3 (``roughdielectric``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import warp as wp

from .microfacet import (
    fresnel_dielectric_exact,
    fresnel_schlick_dielectric,
    ggx_d,
    ggx_g1,
    ggx_g2,
    ggx_sample_vndf,
    reflect,
    refract,
    roughness_to_alpha,
)
from ..device.frame import basis_from_normal, to_local, to_world
from ..device.types import MaterialData
from ..features import Features
from .flags import FLAG_DELTA_REFLECTION, FLAG_DELTA_TRANSMISSION, FLAG_GLOSSY, FLAG_GLOSSY_TRANSMISSION
from .sample import BSDFEval, BSDFSample, DeltaLobes

#: Roughness below which the dielectric (and the GGX lobe) counts as a mirror (alpha < 1e-4).
MIRROR_ROUGHNESS = 0.01

#: Smallest transmission_color channel turned into an absorption coefficient (ln(1e-6) ~ -13.8).
MIN_TRANSMISSION = 1.0e-6


# --- host: material table values -------------------------------------------------------


def coat_f0(coat_ior: float) -> float:
    """Clearcoat normal-incidence reflectance ((ior - 1) / (ior + 1))^2, never exactly 0 (0 means the default)."""
    ior = max(float(coat_ior), 1.0)
    return max(((ior - 1.0) / (ior + 1.0)) ** 2, 1.0e-12)


def absorption_coefficient(
    color: tuple[float, float, float], depth: float, thin_walled: bool = False
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(sigma_a [1/scene unit], surface tint) for transmission_color reached at ``depth``.

    depth > 0 on a solid: Beer-Lambert, sigma_a = -ln(color) / depth and no surface tint.
    depth = 0 or a thin wall: no volume; the colour tints the light at each crossing.
    """
    c = tuple(min(max(float(x), 0.0), 1.0) for x in color)
    if depth > 0.0 and not thin_walled:
        return tuple(-math.log(max(x, MIN_TRANSMISSION)) / float(depth) for x in c), (1.0, 1.0, 1.0)
    return (0.0, 0.0, 0.0), c


# --- device ------------------------------------------------------------------------------

#: |eta - 1| below which an interface is index-matched (no reflection, no bend).
_ETA_MATCHED = wp.constant(1.0e-5)

@wp.func
def beer_lambert(mat: MaterialData, distance: float) -> wp.vec3:
    """exp(-sigma_a d): transmittance of ``distance`` scene units inside the material."""
    return wp.vec3(wp.exp(-mat.sigma_a[0] * distance), wp.exp(-mat.sigma_a[1] * distance),
                   wp.exp(-mat.sigma_a[2] * distance))


@wp.struct
class ThinSheet:
    """Reflectance and transmittance of a thin wall (two interfaces, inter-reflections summed)."""

    r: wp.vec3
    t: wp.vec3
    r_single: float  # one interface's Fresnel reflectance (for choosing a branch)


@wp.func
def thin_sheet(cos_i: float, ior: float, tau: wp.vec3, schlick: int) -> ThinSheet:
    """R2, T2 of a sheet of index ``ior`` in vacuum at incidence cos_i with one-pass transmittance tau."""
    out = ThinSheet()
    r = float(0.0)
    if schlick != 0:
        r = fresnel_schlick_dielectric(wp.abs(cos_i), ior)
    else:
        r = fresnel_dielectric_exact(wp.abs(cos_i), ior)
    out.r_single = r
    one = wp.vec3(1.0, 1.0, 1.0)
    tau2 = wp.cw_mul(tau, tau)
    denom = one - r * r * tau2
    t = (1.0 - r) * (1.0 - r)
    out.r = one * r + wp.cw_div(t * r * tau2, denom)
    out.t = wp.cw_div(t * tau, denom)
    if r >= 1.0:
        out.r = one
        out.t = wp.vec3(0.0, 0.0, 0.0)
    return out


@wp.func
def thin_sheet_reflect_probability(r: float) -> float:
    """Probability of sampling the reflection of a clear thin sheet: 2 R / (1 + R)."""
    return 2.0 * r / (1.0 + r)


@wp.func
def rough_dielectric_pdf(wo: wp.vec3, wi: wp.vec3, alpha: float, eta: float, schlick: int) -> float:
    """Solid-angle density of ``rough_dielectric_sample`` (local frame, n = +Z on wo's side; eta = n_t / n_i).

    Reflection: F(wo.h) D_wo(h) / (4 wo.h); refraction: (1 - F) D_wo(h) |wi.h| / (wi.h + wo.h / eta)^2,
    h the (generalised) half vector, D_wo the visible-normal density G1(wo) (wo.h) D(h) / wo.z.
    """
    if wo[2] <= 0.0 or wi[2] == 0.0:
        return 0.0
    reflecting = wi[2] > 0.0
    if not reflecting and wp.abs(eta - 1.0) < _ETA_MATCHED:
        return 0.0  # index-matched: straight through, a delta (rough_dielectric_sample)
    h = wo + wi
    if not reflecting:
        h = wo + wi * eta
    if wp.length(h) == 0.0:
        return 0.0
    h = wp.normalize(h)
    if h[2] < 0.0:
        h = -h
    cos_oh = wp.dot(wo, h)
    cos_ih = wp.dot(wi, h)
    if cos_oh <= 0.0:
        return 0.0
    fr = float(0.0)
    if schlick != 0:
        fr = fresnel_schlick_dielectric(cos_oh, eta)
    else:
        fr = fresnel_dielectric_exact(cos_oh, eta)
    d_vis = ggx_g1(wo, alpha) * cos_oh * ggx_d(h, alpha) / wo[2]
    if reflecting:
        if cos_ih <= 0.0:
            return 0.0
        return fr * d_vis / (4.0 * cos_oh)
    if cos_ih >= 0.0:
        return 0.0
    denom = cos_ih + cos_oh / eta
    return (1.0 - fr) * d_vis * wp.abs(cos_ih) / (denom * denom)


@wp.func
def rough_dielectric_fcos(wo: wp.vec3, wi: wp.vec3, alpha: float, eta: float, schlick: int) -> float:
    """f(wo, wi) |cos_i| of the rough interface (local frame, n = +Z on wo's side; eta = n_t / n_i).

    Reflection F D G2 / (4 cos_o); refraction (1 - F) D G2 |wi.h| (wo.h) / (cos_o (wi.h + wo.h / eta)^2),
    written as rough_dielectric_pdf x G2 / G1(wo), the sampler's weight (Walter et al. 2007, eq. 21
    without the 1 / eta^2 radiance scaling, like the smooth layer).
    """
    p = rough_dielectric_pdf(wo, wi, alpha, eta, schlick)
    if p <= 0.0:
        return 0.0
    wi_m = wp.vec3(wi[0], wi[1], wp.abs(wi[2]))  # masking depends on |cos| only
    return p * ggx_g2(wo, wi_m, alpha) / ggx_g1(wo, alpha)


@wp.func
def rough_dielectric_sample(
    n: wp.vec3, wo: wp.vec3, alpha: float, eta: float, schlick: int, u_lobe: float, u1: float, u2: float
) -> BSDFSample:
    """GGX reflection or refraction through a rough interface (Walter et al. 2007, VNDF sampling).

    ``n``: unit normal on wo's side; ``eta`` = index beyond n / index on wo's side.
    weight = G2(wo, wi) / G1(wo); pdf = rough_dielectric_pdf; flags GLOSSY or GLOSSY_TRANSMISSION,
    0 when the sampled direction lands on the wrong side (no sample).
    """
    out = BSDFSample()
    out.flags = 0
    if wp.abs(eta - 1.0) < _ETA_MATCHED:
        # an index-matched interface is invisible (Fresnel 0, no bend): the generalised half
        # vector wo + eta wi degenerates, so pass straight through as a delta lobe
        out.wi = -wo
        out.weight = wp.vec3(1.0, 1.0, 1.0)
        out.pdf = 0.0
        out.flags = FLAG_DELTA_TRANSMISSION
        return out
    frame = basis_from_normal(n)
    wo_l = to_local(frame, wo)
    if wo_l[2] <= 0.0:
        return out
    h = ggx_sample_vndf(wo_l, alpha, u1, u2)
    cos_oh = wp.dot(wo_l, h)
    if cos_oh <= 0.0:
        return out
    fr = float(0.0)
    if schlick != 0:
        fr = fresnel_schlick_dielectric(cos_oh, eta)
    else:
        fr = fresnel_dielectric_exact(cos_oh, eta)
    t = refract(wo_l, h, eta)
    wi_l = wp.vec3(0.0, 0.0, 1.0)
    flag = int(0)
    if t.valid == 0 or u_lobe < fr:
        wi_l = reflect(wo_l, h)
        if wi_l[2] <= 0.0:
            return out
        flag = FLAG_GLOSSY
        out.weight = wp.vec3(1.0, 1.0, 1.0) * (ggx_g2(wo_l, wi_l, alpha) / ggx_g1(wo_l, alpha))
    else:
        wi_l = wp.normalize(t.wt)
        if wi_l[2] >= 0.0:
            return out
        flag = FLAG_GLOSSY_TRANSMISSION
        wi_m = wp.vec3(wi_l[0], wi_l[1], -wi_l[2])  # masking depends on |cos| only
        out.weight = wp.vec3(1.0, 1.0, 1.0) * (ggx_g2(wo_l, wi_m, alpha) / ggx_g1(wo_l, alpha))
    out.wi = to_world(frame, wi_l)
    out.pdf = rough_dielectric_pdf(wo_l, wi_l, alpha, eta, schlick)
    out.flags = flag
    return out


class DielectricLayer(NamedTuple):
    """The generated device functions of the dielectric layer (see make_dielectric_layer)."""

    sample: object  # (mat, front, n, wo, u_lobe, u1, u2) -> BSDFSample
    eval: object  # (mat, front, n, wo, wi) -> BSDFEval of the rough (non-delta) lobes, 0 when smooth
    rough: object  # (mat) -> int: 1 when the material's layer is the rough GGX interface
    delta: object  # (mat, front, n, wo) -> DeltaLobes of the smooth solid or thin wall (weight 1 layer)


def make_dielectric_layer(features: Features) -> DielectricLayer:
    """The dielectric layer for ``features``: sample / eval / delta split (weights within the layer).

    ``n`` faces ``wo``; ``front`` (Surface.front) picks the side of a solid (entering: eta = ior).
    Smooth solids: Fresnel (exact or Schlick) chooses reflection or refraction, weight 1 (times the
    surface tint on refraction).  Thin walls and rough surfaces only where the features say so.
    """
    f = features
    schlick = wp.constant(1 if f.fresnel_schlick else 0)
    mirror_roughness = wp.constant(MIRROR_ROUGHNESS)

    @wp.func
    def surface_tint(mat: MaterialData) -> wp.vec3:
        tint = wp.vec3(1.0, 1.0, 1.0)
        if wp.static(f.absorption):
            tint = wp.vec3(1.0, 1.0, 1.0) - mat.trans_absorb
        return tint

    @wp.func
    def is_rough(mat: MaterialData) -> int:
        if wp.static(f.rough_transmission):
            if mat.roughness >= mirror_roughness and mat.rough_transmission != 0 and mat.thin_walled == 0:
                return 1
        return 0

    @wp.func
    def fresnel(cos_i: float, eta: float) -> float:
        if wp.static(f.fresnel_schlick):
            return fresnel_schlick_dielectric(cos_i, eta)
        return fresnel_dielectric_exact(cos_i, eta)

    @wp.func
    def dielectric_eval(mat: MaterialData, front: int, n: wp.vec3, wo: wp.vec3, wi: wp.vec3) -> BSDFEval:
        out = BSDFEval()
        if wp.static(f.rough_transmission):
            if is_rough(mat) != 0:
                eta = wp.where(front != 0, mat.ior, 1.0 / mat.ior)
                frame = basis_from_normal(n)
                wo_l = to_local(frame, wo)
                wi_l = to_local(frame, wi)
                alpha = roughness_to_alpha(mat.roughness)
                fc = rough_dielectric_fcos(wo_l, wi_l, alpha, eta, schlick)
                out.f = wp.vec3(fc, fc, fc)
                if wi_l[2] < 0.0:
                    out.f = wp.cw_mul(out.f, surface_tint(mat))
                out.pdf = rough_dielectric_pdf(wo_l, wi_l, alpha, eta, schlick)
        return out

    @wp.func
    def dielectric_delta(mat: MaterialData, front: int, n: wp.vec3, wo: wp.vec3) -> DeltaLobes:
        out = DeltaLobes()
        out.flags = 0
        cos_i = wp.dot(wo, n)
        tint = surface_tint(mat)
        out.reflect_dir = reflect(wo, n)
        thin = int(0)
        if wp.static(f.thin_walled):
            if mat.thin_walled != 0:
                thin = 1
                sheet = thin_sheet(cos_i, mat.ior, tint, schlick)
                out.reflect_weight = sheet.r
                out.transmit_weight = sheet.t
                out.transmit_dir = -wo  # two parallel interfaces: no bend
        if thin == 0:
            eta = wp.where(front != 0, mat.ior, 1.0 / mat.ior)  # n_transmitted / n_incident
            fr = fresnel(cos_i, eta)
            t = refract(wo, n, eta)
            if t.valid == 0:
                fr = 1.0  # total internal reflection
            out.reflect_weight = wp.vec3(fr, fr, fr)
            out.transmit_weight = tint * (1.0 - fr)
            out.transmit_dir = t.wt
        if wp.max(out.reflect_weight) > 0.0:
            out.flags = out.flags | FLAG_DELTA_REFLECTION
        if wp.max(out.transmit_weight) > 0.0:
            out.flags = out.flags | FLAG_DELTA_TRANSMISSION
        return out

    @wp.func
    def dielectric_sample(
        mat: MaterialData, front: int, n: wp.vec3, wo: wp.vec3, u_lobe: float, u1: float, u2: float
    ) -> BSDFSample:
        out = BSDFSample()
        out.flags = 0
        out.pdf = 0.0
        tint = surface_tint(mat)
        cos_i = wp.dot(wo, n)
        if wp.static(f.thin_walled):
            if mat.thin_walled != 0:
                sheet = thin_sheet(cos_i, mat.ior, tint, schlick)
                p_r = thin_sheet_reflect_probability(sheet.r_single)
                if u_lobe < p_r:
                    out.wi = reflect(wo, n)
                    out.weight = sheet.r / p_r
                    out.flags = FLAG_DELTA_REFLECTION
                else:
                    out.wi = -wo
                    out.weight = sheet.t / (1.0 - p_r)
                    out.flags = FLAG_DELTA_TRANSMISSION
                return out
        eta = wp.where(front != 0, mat.ior, 1.0 / mat.ior)  # n_transmitted / n_incident
        if wp.static(f.rough_transmission):
            if is_rough(mat) != 0:
                bs = rough_dielectric_sample(n, wo, roughness_to_alpha(mat.roughness), eta, schlick, u_lobe, u1, u2)
                if bs.flags == FLAG_GLOSSY_TRANSMISSION:
                    bs.weight = wp.cw_mul(bs.weight, tint)
                return bs
        fr = fresnel(cos_i, eta)
        t = refract(wo, n, eta)
        out.weight = wp.vec3(1.0, 1.0, 1.0)  # Fresnel picks the branch: its weight is 1
        if t.valid == 0 or u_lobe < fr:
            out.wi = reflect(wo, n)
            out.flags = FLAG_DELTA_REFLECTION
        else:
            out.wi = t.wt
            out.weight = tint
            out.flags = FLAG_DELTA_TRANSMISSION
        return out

    return DielectricLayer(sample=dielectric_sample, eval=dielectric_eval, rough=is_rough, delta=dielectric_delta)


def make_dielectric_sample(features: Features):
    """``dielectric_sample(mat, front, n, wo, u_lobe, u1, u2) -> BSDFSample`` (make_dielectric_layer(...).sample)."""
    return make_dielectric_layer(features).sample
