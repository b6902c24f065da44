"""A BSDF sample with its Monte Carlo weight, for the path tracer.

warp_rt.device.bsdf.preview_sample draws from the UsdPreviewSurface lobe mixture
and returns the mixture's pdf; this wraps it with the estimator's weight
f(wo, wi) cos(wi) / pdf so the integrator multiplies its throughput once.
"""

from __future__ import annotations

import warp as wp

from .bsdf import preview_eval, preview_sample
from .types import MaterialData


@wp.struct
class BsdfSample:
    wi: wp.vec3  # sampled direction (world, unit), away from the surface
    weight: wp.vec3  # f(wo, wi) cos(wi) / pdf
    pdf: float  # solid-angle density of wi under the lobe mixture (0: no sample)


@wp.func
def preview_sample_weighted(
    mat: MaterialData, n: wp.vec3, wo: wp.vec3, u_lobe: float, u1: float, u2: float
) -> BsdfSample:
    out = BsdfSample()
    s = preview_sample(mat, n, wo, u_lobe, u1, u2)
    out.wi = wp.vec3(s[0], s[1], s[2])
    out.pdf = s[3]
    if s[3] > 0.0:
        out.weight = preview_eval(mat, n, wo, out.wi) / s[3]
    return out
