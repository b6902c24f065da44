"""The opaque layer (weight ``opacity``): UsdPreviewSurface's lobes and their additions, per Features.

    f cos_i = T(wo, wi) tint * [ spec + kd(wo, wi) * diffuse_f * cos_i ] (1 - sheen_loss) + sheen
              + cc * coat

(the model and its energy argument: warp_rt.rendering.bsdf.microfacet's module docstring).  Lobes:

* diffuse (``BSDFFlags.DIFFUSE``): Lambert, or with ``Features.oren_nayar`` and a material's
  diffuse_roughness > 0 the energy-preserving Oren-Nayar lobe (warp_rt.rendering.bsdf.oren_nayar);
* sheen (``Features.sheen``, DIFFUSE: sampled with the diffuse lobe's cosine hemisphere;
  warp_rt.rendering.bsdf.sheen);
* GGX specular and clearcoat (``GLOSSY``, or ``DELTA_REFLECTION`` for a sample of a lobe
  with roughness < MIRROR_ROUGHNESS: still a GGX of alpha >= ALPHA_MIN with a finite pdf);
* coloured coat (``Features.coat_color``): coat_IOR's F0 and the coat_color tint of the light
  reaching the base ((1 - cc) + cc coat_color^2); off: the UsdPreviewSurface coat (F0 0.04, clear).

Each switch is compiled only when a used material needs it; ``make_opaque_lobes(features)``
returns the generated ``eval``, ``pdf``, ``sample`` and ``lobe_probabilities``.  ``FULL``
is the instance with every lobe compiled (tests, tools).
"""

from __future__ import annotations

from typing import NamedTuple

import warp as wp

from .microfacet import (
    CLEARCOAT_F0,
    KD_NORM_MIN,
    albedo_bound_avg,
    basis_from_normal,
    ggx_pdf_vndf_reflect,
    ggx_reflection_fcos,
    ggx_sample_reflection,
    ggx_sample_vndf,
    len2,
    max3,
    preview_diffuse,
    preview_f0,
    preview_f90,
    preview_specular_albedo_bound,
    reflect,
    roughness_to_alpha,
    schlick_weight,
    fresnel_schlick,
)
from ..device.frame import to_local, to_world
from ..device.types import MaterialData
from ..features import Features
from .flags import FLAG_DELTA_REFLECTION, FLAG_DIFFUSE, FLAG_GLOSSY, MIRROR_ROUGHNESS
from .oren_nayar import eon_f
from .sample import BSDFSample
from .sheen import sheen_fcos


_CLEARCOAT_F0 = wp.constant(CLEARCOAT_F0)
_KD_NORM_MIN = wp.constant(KD_NORM_MIN)
_INV_PI = wp.constant(0.318309886183791)
_PI = wp.constant(3.14159265358979)
_MIRROR = wp.constant(MIRROR_ROUGHNESS)
_LOBES_ALL = wp.constant(int(FLAG_DIFFUSE) | int(FLAG_GLOSSY))


class OpaqueLobes(NamedTuple):
    """The generated device functions of the opaque layer (see make_opaque_lobes)."""

    eval: object  # (mat, n, wo, wi, lobes) -> vec3 f cos_i, lobes a BSDFFlags mask (DIFFUSE, GLOSSY)
    pdf: object  # (mat, n, wo, wi) -> float, the density of ``sample``
    sample: object  # (mat, n, wo, u_lobe, u1, u2) -> BSDFSample (weight eval / pdf, pdf, flags)
    lobe_probabilities: object  # (mat, cos_o) -> vec3 (diffuse + sheen, specular, clearcoat)


@wp.func
def cosine_hemisphere(u1: float, u2: float) -> wp.vec3:
    """Cosine-weighted local direction: Shirley-Chiu concentric disk lifted to the hemisphere."""
    sx = 2.0 * u1 - 1.0
    sy = 2.0 * u2 - 1.0
    if sx == 0.0 and sy == 0.0:
        return wp.vec3(0.0, 0.0, 1.0)
    r = float(0.0)  # noqa: UP018 - Warp: float() declares a mutable local
    theta = float(0.0)  # noqa: UP018
    if wp.abs(sx) > wp.abs(sy):
        r = sx
        theta = 0.25 * _PI * (sy / sx)
    else:
        r = sy
        theta = 0.5 * _PI - 0.25 * _PI * (sx / sy)
    x = r * wp.cos(theta)
    y = r * wp.sin(theta)
    return wp.vec3(x, y, wp.sqrt(wp.max(0.0, 1.0 - x * x - y * y)))


def make_opaque_lobes(features: Features) -> OpaqueLobes:
    """The opaque layer's eval / pdf / sample with only the lobes ``features`` calls for."""
    f = features

    @wp.func
    def coat_f0(mat: MaterialData) -> float:
        if wp.static(f.coat_color):  # coat_IOR (0 in the table: the default index 1.5)
            return wp.where(mat.coat_f0 > 0.0, mat.coat_f0, _CLEARCOAT_F0)
        return _CLEARCOAT_F0

    @wp.func
    def lobe_probabilities(mat: MaterialData, cos_o: float) -> wp.vec3:
        """(diffuse + sheen, specular, clearcoat) selection probabilities ~ each lobe's albedo bound at wo."""
        es = float(0.0)  # without Features.specular every material has F0 = F90 = 0 and no clearcoat, which make
        ec = float(0.0)  # es and ec exactly 0 (f0 + (f90 - f0) B = 0 + 0 B; 0 x bound): the same bits, not computed
        if wp.static(f.specular):
            f0 = preview_f0(mat)
            f90 = preview_f90(f0)
            es = preview_specular_albedo_bound(max3(f0), f90, cos_o, mat.roughness)
            cc = wp.clamp(mat.clearcoat, 0.0, 1.0)
            c_f0 = coat_f0(mat)
            cc_f90 = preview_f90(wp.vec3(c_f0, c_f0, c_f0))
            ec = cc * preview_specular_albedo_bound(c_f0, cc_f90, cos_o, mat.clearcoat_roughness)
        t = 1.0 - ec
        wd = (1.0 - es) * wp.max(max3(preview_diffuse(mat)), 0.0)
        if wp.static(f.sheen):  # the sheen lobe (broad) is sampled with the diffuse lobe's cosine hemisphere
            wd = wd + max3(mat.sheen)
        w = wp.vec3(t * wd, t * es, ec)
        total = w[0] + w[1] + w[2]
        if total <= 0.0:
            return wp.vec3(0.0, 0.0, 0.0)
        return w / total

    @wp.func
    def opaque_eval(mat: MaterialData, n: wp.vec3, wo: wp.vec3, wi: wp.vec3, lobes: int) -> wp.vec3:
        """f(wo, wi) cos_i [1/sr] of the lobes in ``lobes`` (opacity not applied); 0 below the surface."""
        cos_o = wp.dot(n, wo)
        cos_i = wp.dot(n, wi)
        if cos_o <= 0.0 or cos_i <= 0.0:
            return wp.vec3(0.0, 0.0, 0.0)
        h = wp.normalize(wo + wi)
        cos_h = wp.dot(n, h)
        glossy = (lobes & FLAG_GLOSSY) != 0
        diffuse = (lobes & FLAG_DIFFUSE) != 0

        # base: Schlick-GGX specular over a coupled diffuse lobe
        base = wp.vec3(0.0, 0.0, 0.0)
        # Without Features.specular (F0 = F90 = 0, no clearcoat on every material) the specular lobe is
        # Fresnel 0 times a finite GGX term, +0, and the diffuse coupling kd is (1 - 0)(1 - 0) / (1 - 0) = 1:
        # both are then taken as these constants, the same bits without the table look-ups.
        kd = float(1.0)  # noqa: UP018 - Warp: float() declares a mutable local
        if wp.static(f.specular):
            sin2_o = len2(wp.cross(n, wo))
            sin2_i = len2(wp.cross(n, wi))
            sin2_h = len2(wp.cross(n, h))
            wo_h = wp.dot(wo, h)
            f0 = preview_f0(mat)
            f90 = preview_f90(f0)
            f0_max = max3(f0)
            rough = wp.clamp(mat.roughness, 0.0, 1.0)
            if glossy:
                base = fresnel_schlick(wo_h, f0, f90) * ggx_reflection_fcos(
                    cos_h, sin2_h, cos_o, sin2_o, cos_i, sin2_i, roughness_to_alpha(rough)
                )
            if diffuse:
                norm = 1.0 - albedo_bound_avg(f0_max, f90, rough)
                kd = 0.0
                if norm > _KD_NORM_MIN:
                    es_o = preview_specular_albedo_bound(f0_max, f90, cos_o, rough)
                    es_i = preview_specular_albedo_bound(f0_max, f90, cos_i, rough)
                    kd = (1.0 - es_o) * (1.0 - es_i) / norm
        if diffuse:
            rough_diffuse = int(0)
            if wp.static(f.oren_nayar):
                if mat.diffuse_roughness > 0.0:  # EON (warp_rt.rendering.bsdf.oren_nayar); 0: exactly Lambert below
                    rough_diffuse = 1
                    base = base + eon_f(preview_diffuse(mat), wp.clamp(mat.diffuse_roughness, 0.0, 1.0), cos_o,
                                        cos_i, wp.dot(wo, wi)) * (kd * cos_i)
            if rough_diffuse == 0:
                base = base + preview_diffuse(mat) * (kd * cos_i * _INV_PI)
        if wp.static(f.sheen):
            if max3(mat.sheen) > 0.0:  # sheen over the base (warp_rt.rendering.bsdf.sheen)
                base = base * (1.0 - mat.sheen_loss)
                if diffuse:
                    base = base + mat.sheen * sheen_fcos(cos_h, cos_o, cos_i, mat.sheen_roughness)

        # clearcoat layered on top
        if wp.static(f.specular):  # no clearcoat otherwise (it turns Features.specular on)
            cc = wp.clamp(mat.clearcoat, 0.0, 1.0)
            if cc <= 0.0:
                return base
            cc_rough = wp.clamp(mat.clearcoat_roughness, 0.0, 1.0)
            c_f0 = coat_f0(mat)
            cc_f90 = preview_f90(wp.vec3(c_f0, c_f0, c_f0))
            ec_o = preview_specular_albedo_bound(c_f0, cc_f90, cos_o, cc_rough)
            ec_i = preview_specular_albedo_bound(c_f0, cc_f90, cos_i, cc_rough)
            t = (1.0 - cc * ec_o) * (1.0 - cc * ec_i)
            under = base * t
            if wp.static(f.coat_color):  # light reaching the base crosses the coat twice
                c = wp.vec3(1.0, 1.0, 1.0) - mat.coat_absorb
                under = wp.cw_mul(under, wp.vec3(1.0 - cc, 1.0 - cc, 1.0 - cc) + cc * wp.cw_mul(c, c))
            if glossy:
                fc = c_f0 + (cc_f90 - c_f0) * schlick_weight(wo_h)
                coat = fc * ggx_reflection_fcos(cos_h, sin2_h, cos_o, sin2_o, cos_i, sin2_i, roughness_to_alpha(cc_rough))
                under = under + wp.vec3(cc * coat, cc * coat, cc * coat)
            return under
        return base

    @wp.func
    def opaque_pdf(mat: MaterialData, n: wp.vec3, wo: wp.vec3, wi: wp.vec3) -> float:
        """Solid-angle density with which ``opaque_sample`` returns ``wi`` (0 below the surface)."""
        cos_o = wp.dot(n, wo)
        cos_i = wp.dot(n, wi)
        if cos_o <= 0.0 or cos_i <= 0.0:
            return 0.0
        p = lobe_probabilities(mat, cos_o)
        pdf = p[0] * cos_i * _INV_PI
        if wp.static(not f.specular):  # p[1] = p[2] = 0 (lobe_probabilities)
            return pdf
        frame = basis_from_normal(n)
        wo_l = to_local(frame, wo)
        wi_l = to_local(frame, wi)
        if p[1] > 0.0:
            pdf += p[1] * ggx_pdf_vndf_reflect(wo_l, wi_l, roughness_to_alpha(mat.roughness))
        if p[2] > 0.0:
            pdf += p[2] * ggx_pdf_vndf_reflect(wo_l, wi_l, roughness_to_alpha(mat.clearcoat_roughness))
        return pdf

    @wp.func
    def opaque_sample(mat: MaterialData, n: wp.vec3, wo: wp.vec3, u_lobe: float, u1: float, u2: float) -> BSDFSample:
        """One lobe by ``u_lobe``, then its own sampler with (u1, u2); pdf = opaque_pdf (one-sample MIS).

        weight = opaque_eval / pdf; flags 0 (no sample) when wo is below the surface, the material
        is black or a reflection is sent below.
        """
        out = BSDFSample()
        out.flags = 0
        cos_o = wp.dot(n, wo)
        if cos_o <= 0.0:
            return out
        p = lobe_probabilities(mat, cos_o)
        if p[0] + p[1] + p[2] <= 0.0:
            return out
        frame = basis_from_normal(n)
        wi_l = wp.vec3(0.0, 0.0, 1.0)
        flag = int(FLAG_DIFFUSE)
        if u_lobe < p[0]:
            wi_l = cosine_hemisphere(u1, u2)
        else:
            r = mat.roughness
            if u_lobe >= p[0] + p[1]:
                r = mat.clearcoat_roughness
            flag = wp.where(r < _MIRROR, int(FLAG_DELTA_REFLECTION), int(FLAG_GLOSSY))
            wo_l = to_local(frame, wo)
            wi_l = reflect(wo_l, ggx_sample_vndf(wo_l, roughness_to_alpha(r), u1, u2))
        wi = to_world(frame, wi_l)
        out.wi = wi
        if wi_l[2] <= 0.0:
            return out
        pdf = opaque_pdf(mat, n, wo, wi)
        if pdf <= 0.0:
            return out
        out.pdf = pdf
        out.weight = opaque_eval(mat, n, wo, wi, _LOBES_ALL) / pdf
        if max3(out.weight) > 0.0:
            out.flags = flag
        return out

    return OpaqueLobes(eval=opaque_eval, pdf=opaque_pdf, sample=opaque_sample, lobe_probabilities=lobe_probabilities)


#: Every lobe compiled: for tests and tools that evaluate materials outside a scene's Features.
FULL = make_opaque_lobes(Features(specular=True, sheen=True, coat_color=True, oren_nayar=True))


@wp.func
def specular_sample(mat: MaterialData, n: wp.vec3, wo: wp.vec3, u1: float, u2: float) -> BSDFSample:
    """The GGX specular lobe alone, by visible normals: weight F(wo.h) G2 / G1, flags GLOSSY (0: none).

    For integrators that trace the specular lobe by its own rays (Whitted's glossy rays); pdf is the
    VNDF reflection density of this lobe alone.
    """
    out = BSDFSample()
    out.flags = 0
    alpha = roughness_to_alpha(mat.roughness)
    g = ggx_sample_reflection(wo, n, alpha, u1, u2)
    if g.weight <= 0.0:
        return out
    f0 = preview_f0(mat)
    h = wp.normalize(wo + g.wi)
    out.wi = g.wi
    out.weight = fresnel_schlick(wp.max(wp.dot(wo, h), 0.0), f0, preview_f90(f0)) * g.weight
    frame = basis_from_normal(n)
    out.pdf = ggx_pdf_vndf_reflect(to_local(frame, wo), to_local(frame, g.wi), alpha)
    out.flags = FLAG_GLOSSY
    return out


@wp.func
def mirror_reflectance(mat: MaterialData, n: wp.vec3, wo: wp.vec3) -> wp.vec3:
    """Reflectance of the specular lobe as a mirror (roughness < MIRROR_ROUGHNESS): Schlick F(cos_o)."""
    f0 = preview_f0(mat)
    return fresnel_schlick(wp.max(wp.dot(n, wo), 0.0), f0, preview_f90(f0))


@wp.func
def diffuse_albedo(mat: MaterialData, n: wp.vec3, wo: wp.vec3) -> wp.vec3:
    """Albedo of the coupled diffuse lobe at wo: diffuse (1 - Es(cos_o)) (the integral of kd's coupling)."""
    f0 = preview_f0(mat)
    es_o = preview_specular_albedo_bound(max3(f0), preview_f90(f0), wp.max(wp.dot(n, wo), 0.0),
                                         wp.clamp(mat.roughness, 0.0, 1.0))
    return preview_diffuse(mat) * (1.0 - es_o)
