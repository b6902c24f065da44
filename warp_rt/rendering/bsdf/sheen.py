"""Sheen (fuzz) lobe: Charlie sheen (A. Estevez, C. Kulla, "Production Friendly Microfacet Sheen
BRDF", SIGGRAPH 2017 course) with the visibility of D. Neubelt, M. Pettineo ("Crafting a
Next-Gen Material Pipeline for The Order: 1886", 2013), as in MaterialX's ``sheen_bsdf``
(genglsl mx_sheen_bsdf: the roughness is the lobe's r directly) and Filament:

    D(h) = (2 + 1/r) sin(theta_h)^(1/r) / (2 pi),   V = 1 / (4 (cos_i + cos_o - cos_i cos_o)),
    f_sheen cos_i = sheen sheen_color D V cos_i,    r = max(sheen_roughness, SHEEN_ROUGHNESS_MIN).

Energy against the base (under the clearcoat, above the specular + diffuse base): the base is
scaled by 1 - S with S = max(sheen sheen_color) E_max(r) / max(1, E_max(r)), E_max the largest
directional albedo of the unit-colour lobe over all view angles (float64 quadrature on the
host, ``charlie_albedo_max``), and the lobe by 1 / max(1, E_max): sheen + base reflect at most
S + (1 - S) = 1 at every angle (a constant scale keeps the sum reciprocal; conservative at the
angles where E < E_max).  Sampled by the diffuse lobe's cosine hemisphere (the lobe is broad;
warp_rt.rendering.bsdf.microfacet adds its weight to the diffuse selection probability).

Hand-written (the lobe runs inside Warp kernels); the table value is computed per material
when the scene is uploaded (cached per roughness).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import warp as wp

#: Smallest Charlie roughness r (sheen_roughness 0 would make 1/r infinite).
SHEEN_ROUGHNESS_MIN = 0.01

_PI = wp.constant(3.14159265358979)
_R_MIN = wp.constant(SHEEN_ROUGHNESS_MIN)


def _charlie_fcos_np(mu_o: float, mu_i: np.ndarray, cos_h: np.ndarray, r: float) -> np.ndarray:
    inv = 1.0 / r
    sin_h = np.sqrt(np.maximum(0.0, 1.0 - cos_h * cos_h))
    d = (2.0 + inv) * np.power(sin_h, inv) / (2.0 * math.pi)
    v = 1.0 / (4.0 * (mu_i + mu_o - mu_i * mu_o))
    return d * v * mu_i


@functools.lru_cache(maxsize=256)
def charlie_albedo_max(sheen_roughness: float, n: int = 160) -> float:
    """max over view angles of the directional albedo of the unit-colour sheen lobe (float64 quadrature, +1 %)."""
    r = max(float(sheen_roughness), SHEEN_ROUGHNESS_MIN)
    mu = (np.arange(n) + 0.5) / n
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * math.pi
    mm, pp = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1.0 - mm * mm)
    wi = np.stack([s * np.cos(pp), s * np.sin(pp), mm], -1)
    best = 0.0
    for mu_o in np.concatenate([[0.005, 0.01, 0.02], np.linspace(0.05, 1.0, 20)]):
        wo = np.array([math.sqrt(1 - mu_o * mu_o), 0.0, mu_o])
        h = wi + wo
        h /= np.linalg.norm(h, axis=-1, keepdims=True)
        e = float(_charlie_fcos_np(mu_o, mm, h[..., 2], r).sum() / n * (2 * math.pi / (2 * n)))
        best = max(best, e)
    return best * 1.01


def sheen_rows(sheen: float, color: tuple[float, float, float], roughness: float) -> tuple[tuple, float, float]:
    """(lobe colour, base loss S, r) of the MaterialData table for a sheen of weight ``sheen``."""
    s = min(max(float(sheen), 0.0), 1.0)
    c = tuple(min(max(float(x), 0.0), 1.0) * s for x in color)
    r = max(min(float(roughness), 1.0), SHEEN_ROUGHNESS_MIN)
    if max(c) <= 0.0:
        return (0.0, 0.0, 0.0), 0.0, r
    e = charlie_albedo_max(round(r, 4))
    norm = max(1.0, e)
    return tuple(x / norm for x in c), min(max(c) * e / norm, 1.0), r


@wp.func
def sheen_fcos(cos_h: float, cos_o: float, cos_i: float, roughness: float) -> float:
    """Unit-colour Charlie sheen f * cos_i (0 below the surface)."""
    if cos_o <= 0.0 or cos_i <= 0.0:
        return 0.0
    r = wp.max(roughness, _R_MIN)
    inv = 1.0 / r
    sin_h = wp.sqrt(wp.max(0.0, 1.0 - cos_h * cos_h))
    d = (2.0 + inv) * wp.pow(sin_h, inv) / (2.0 * _PI)
    v = 1.0 / (4.0 * (cos_i + cos_o - cos_i * cos_o))
    return d * v * cos_i
