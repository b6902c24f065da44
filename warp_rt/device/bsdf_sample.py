"""Sampling the opaque UsdPreviewSurface lobes as one mixture, for the path tracer.

The opaque BSDF (warp_rt.device.bsdf.preview_eval) is Lambert diffuse plus a GGX
specular lobe plus a GGX clearcoat lobe.  One lobe is chosen with probability
proportional to an estimate of its reflectance toward ``wo``; the direction it
samples is then weighted by the full BSDF over the mixture pdf (the one-sample
"balance heuristic" estimator), so the estimate is unbiased whichever lobe is
picked, and ``preview_pdf`` returns exactly the density ``preview_sample`` draws from
(tested by a chi-square test in tests/test_bsdf_sample.py).
"""

from __future__ import annotations

import warp as wp

from .bsdf import (
    ALPHA_MIN,
    fresnel_schlick,
    ggx_pdf_vndf_reflect,
    ggx_sample_vndf,
    preview_diffuse,
    preview_eval,
    preview_f0,
    preview_f90,
)
from .frame import basis_from_normal, to_local, to_world
from .types import MaterialData

#: Normal-incidence reflectance of the clearcoat layer (ior 1.5), as the spec fixes it.
CLEARCOAT_F0 = 0.04


@wp.struct
class BsdfSample:
    wi: wp.vec3  # sampled direction (world, unit), away from the surface
    weight: wp.vec3  # f(wo, wi) cos(wi) / pdf
    pdf: float  # solid-angle density of wi under the mixture (0: no sample)


@wp.func
def _lum(c: wp.vec3) -> float:
    return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]


@wp.func
def lobe_weights(mat: MaterialData, cos_o: float) -> wp.vec3:
    """Selection probabilities (diffuse, specular, clearcoat), summing to 1 (or all 0)."""
    f0 = preview_f0(mat)
    f90 = preview_f90(f0)
    wd = _lum(preview_diffuse(mat))
    ws = _lum(fresnel_schlick(cos_o, f0, f90))
    cc = wp.vec3(CLEARCOAT_F0, CLEARCOAT_F0, CLEARCOAT_F0)
    wc = mat.clearcoat * _lum(fresnel_schlick(cos_o, cc, 1.0))
    total = wd + ws + wc
    if total <= 0.0:
        return wp.vec3(0.0, 0.0, 0.0)
    return wp.vec3(wd, ws, wc) / total


@wp.func
def _alpha(roughness: float) -> float:
    return wp.max(roughness * roughness, ALPHA_MIN)


@wp.func
def preview_pdf(mat: MaterialData, n: wp.vec3, wo: wp.vec3, wi: wp.vec3) -> float:
    """Solid-angle density with which preview_sample returns wi (n faces wo)."""
    cos_o = wp.dot(n, wo)
    cos_i = wp.dot(n, wi)
    if cos_o <= 0.0 or cos_i <= 0.0:
        return 0.0
    w = lobe_weights(mat, cos_o)
    frame = basis_from_normal(n)
    wo_l = to_local(frame, wo)
    wi_l = to_local(frame, wi)
    pdf = w[0] * cos_i / wp.pi
    if w[1] > 0.0:
        pdf = pdf + w[1] * ggx_pdf_vndf_reflect(wo_l, wi_l, _alpha(mat.roughness))
    if w[2] > 0.0:
        pdf = pdf + w[2] * ggx_pdf_vndf_reflect(wo_l, wi_l, _alpha(mat.clearcoat_roughness))
    return pdf


@wp.func
def preview_value(mat: MaterialData, n: wp.vec3, wo: wp.vec3, wi: wp.vec3) -> wp.vec3:
    """f(wo, wi) cos(wi) of the opaque lobes (warp_rt.device.bsdf.preview_eval)."""
    return preview_eval(mat, n, wo, wi)


@wp.func
def preview_sample(mat: MaterialData, n: wp.vec3, wo: wp.vec3, u_lobe: float, u1: float, u2: float) -> BsdfSample:
    """Draw wi from the lobe mixture; weight = f cos / pdf under the mixture."""
    out = BsdfSample()
    out.pdf = 0.0
    cos_o = wp.dot(n, wo)
    if cos_o <= 0.0:
        return out
    w = lobe_weights(mat, cos_o)
    if w[0] + w[1] + w[2] <= 0.0:
        return out
    frame = basis_from_normal(n)
    wo_l = to_local(frame, wo)
    wi_l = wp.vec3(0.0, 0.0, 1.0)
    if u_lobe < w[0]:
        # cosine-weighted hemisphere (Malley's method on a concentric disk)
        r = wp.sqrt(u1)
        phi = 2.0 * wp.pi * u2
        wi_l = wp.vec3(r * wp.cos(phi), r * wp.sin(phi), wp.sqrt(wp.max(0.0, 1.0 - u1)))
    else:
        alpha = _alpha(mat.roughness)
        if u_lobe >= w[0] + w[1]:
            alpha = _alpha(mat.clearcoat_roughness)
        h = ggx_sample_vndf(wo_l, alpha, u1, u2)
        wi_l = 2.0 * wp.dot(wo_l, h) * h - wo_l
    if wi_l[2] <= 0.0:
        return out
    wi = wp.normalize(to_world(frame, wi_l))
    pdf = preview_pdf(mat, n, wo, wi)
    if pdf <= 0.0:
        return out
    out.wi = wi
    out.pdf = pdf
    out.weight = preview_eval(mat, n, wo, wi) / pdf
    return out
