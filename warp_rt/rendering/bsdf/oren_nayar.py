"""Rough diffuse lobe: the energy-preserving Oren-Nayar model (EON) of OpenPBR 1.1.

J. Portsmouth, P. Kutz, S. Hill, "EON: A practical energy-preserving rough diffuse BRDF",
JCGT 14(1), 2025 (arXiv:2410.18026), the diffuse lobe of OpenPBR 1.1 and of MaterialX's
``oren_nayar_diffuse_bsdf`` with energy compensation.  With albedo rho, roughness r in [0, 1]
(``diffuse_roughness``, standard_surface / OpenPBR ``base_diffuse_roughness`` / OmniSurface),
mu_i, mu_o the cosines and s = wi.wo - mu_i mu_o:

    f_ss = rho / pi * A (1 + r s / t),   t = max(mu_i, mu_o) if s > 0 else 1   (Fujii's FON)
    A    = 1 / (1 + c1 r),   c1 = 1/2 - 2 / (3 pi),   c2 = 2/3 - 28 / (15 pi)
    E(mu) = A + r A / pi * G(mu)  (FON directional albedo, exact), avg E = A (1 + c2 r)
    f_ms = rho_ms / pi * (1 - E(mu_o)) (1 - E(mu_i)) / (1 - avg E),
    rho_ms = rho^2 avg E / (1 - rho (1 - avg E))
    f = f_ss + f_ms

so a white (rho = 1) lobe reflects exactly 1 at every view angle, and r = 0 is Lambert (A = 1,
E = 1, f_ms = 0).  The exact E_FON (the paper's stable form of G) is used, not its fit.
Sampled by the diffuse lobe's cosine hemisphere (the paper's CLTC sampling is not used:
cosine sampling is unbiased, only a little noisier at high roughness).

Hand-written because it runs inside Warp kernels; ``eon_fcos_np`` is an independent float64
transcription for the tests.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

#: Fujii's FON constants (Portsmouth et al. 2025, Listing 1).
FON_C1 = 0.5 - 2.0 / (3.0 * math.pi)
FON_C2 = 2.0 / 3.0 - 28.0 / (15.0 * math.pi)
#: Smallest 1 - E kept in the multiple-scattering term (E -> 1 at r -> 0: 0 / 0).
EON_EPS = 1.0e-7

_C1 = wp.constant(FON_C1)
_C2 = wp.constant(FON_C2)
_EPS = wp.constant(EON_EPS)
_PI = wp.constant(math.pi)


@wp.func
def fon_albedo(mu: float, r: float) -> float:
    """E_FON(mu): directional albedo of the unit-albedo FON lobe (exact, stable form of G)."""
    a = 1.0 / (1.0 + _C1 * r)
    m = wp.clamp(mu, 0.0, 1.0)
    si = wp.sqrt(wp.max(0.0, 1.0 - m * m))
    g = si * (wp.acos(m) - si * m) + (2.0 / 3.0) * (si * m * (1.0 + si + si * si) / (1.0 + si) - si)
    return a + (r * a / _PI) * g


@wp.func
def eon_f(rho: wp.vec3, r: float, cos_o: float, cos_i: float, cos_oi: float) -> wp.vec3:
    """EON BRDF value f [1/sr] (no cosine) for albedo ``rho``, roughness r; cos_oi = wo . wi."""
    if cos_o <= 0.0 or cos_i <= 0.0:
        return wp.vec3(0.0, 0.0, 0.0)
    s = cos_oi - cos_i * cos_o
    s_over_t = s
    if s > 0.0:
        s_over_t = s / wp.max(cos_i, cos_o)
    a = 1.0 / (1.0 + _C1 * r)
    f = rho * (a * (1.0 + r * s_over_t) / _PI)
    avg = a * (1.0 + _C2 * r)
    one = wp.vec3(1.0, 1.0, 1.0)
    if 1.0 - avg > _EPS:
        rho_ms = wp.cw_div(wp.cw_mul(rho, rho) * avg, one - rho * (1.0 - avg))
        e_o = fon_albedo(cos_o, r)
        e_i = fon_albedo(cos_i, r)
        f = f + rho_ms * (wp.max(_EPS, 1.0 - e_o) * wp.max(_EPS, 1.0 - e_i) / ((1.0 - avg) * _PI))
    return f


# --- host (float64, independent transcription for tests) ----------------------------------


def fon_albedo_np(mu: np.ndarray, r: float) -> np.ndarray:
    """E_FON by its original (unstable near mu = 0) form, float64."""
    mu = np.clip(np.asarray(mu, dtype=np.float64), 1e-12, 1.0)
    a = 1.0 / (1.0 + FON_C1 * r)
    si = np.sqrt(1.0 - mu * mu)
    g = si * (np.arccos(mu) - si * mu) + (2.0 / 3.0) * ((si / mu) * (1.0 - si ** 3) - si)
    return a + r * a / math.pi * g


def eon_fcos_np(rho: float, r: float, wo: np.ndarray, wi: np.ndarray) -> np.ndarray:
    """f cos_i of the EON lobe for local directions (n = +Z), float64; wi shape [..., 3]."""
    mu_o, mu_i = wo[..., 2], wi[..., 2]
    s = np.sum(wo * wi, axis=-1) - mu_o * mu_i
    st = np.where(s > 0.0, s / np.maximum(np.maximum(mu_i, mu_o), 1e-300), s)
    a = 1.0 / (1.0 + FON_C1 * r)
    f = rho / math.pi * a * (1.0 + r * st)
    avg = a * (1.0 + FON_C2 * r)
    if 1.0 - avg > 0.0:
        rho_ms = rho * rho * avg / (1.0 - rho * (1.0 - avg))
        f = f + rho_ms / math.pi * (1.0 - fon_albedo_np(mu_o, r)) * (1.0 - fon_albedo_np(mu_i, r)) / (1.0 - avg)
    return np.where((mu_o > 0) & (mu_i > 0), f * mu_i, 0.0)
