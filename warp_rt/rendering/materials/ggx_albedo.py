"""Host generator of the GGX Schlick-weight albedo bound table that ``warp_rt.rendering.materials.device.ggx_albedo`` embeds.

The bound, its derivation and its margin are described in :mod:`warp_rt.rendering.materials.device.ggx_albedo`.
Run ``python -m warp_rt.rendering.materials.ggx_albedo`` (about 30 s) to print ``B_UP_TABLE`` and ``B_UP_AVG``;
``tests/rendering/bsdf/test_bsdf.py`` checks that the literals are this module's output.
"""

from __future__ import annotations

import numpy as np

from .device.ggx_albedo import BOUND_N_MU, BOUND_N_R

#: Added to every node after fitting: covers the generator's quadrature error
#: (its 128^2 midpoint rule changes B by < 3e-4 from 64^2 to 256^2) and the
#: variation of B between the 129 x 65 points the interpolant was checked at.
#: Costs the diffuse base at most 0.2 % of its energy.
BOUND_MARGIN = 0.002

#: Lower limit of GGX alpha, shared with bsdf.ALPHA_MIN (see there for the reason).
ALPHA_MIN = 1.0e-4

def _vndf_np(wo: np.ndarray, alpha: float, u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """Spherical-cap VNDF sampling (Dupuy & Benyoub 2023) in float64; wo is [3], u1, u2 [N]."""
    ws = np.array([wo[0] * alpha, wo[1] * alpha, wo[2]])
    ws /= np.linalg.norm(ws)
    phi = 2.0 * np.pi * u1
    z = (1.0 - u2) * (1.0 + ws[2]) - ws[2]
    st = np.sqrt(np.clip(1.0 - z * z, 0.0, 1.0))
    hs = np.stack([st * np.cos(phi), st * np.sin(phi), z], -1) + ws
    h = np.stack([hs[:, 0] * alpha, hs[:, 1] * alpha, hs[:, 2]], -1)
    return h / np.linalg.norm(h, axis=-1, keepdims=True)


def schlick_albedo_terms(mu_o: float, roughness: float, n_quad: int = 128) -> tuple[float, float]:
    """(E, B) of the GGX lobe at cos(theta_o) = mu_o, by a midpoint rule on the VNDF square.

    E = int D G2 / (4 mu_o) d(wi) and B = the same weighted by (1 - wo.h)^5; the
    integrand over the sample square is G2 / G1(wo) (times the Schlick weight).
    """
    alpha = max(roughness * roughness, ALPHA_MIN)
    mu = max(mu_o, 1.0e-4)
    wo = np.array([np.sqrt(1.0 - mu * mu), 0.0, mu])
    u = (np.arange(n_quad) + 0.5) / n_quad
    u1, u2 = (g.ravel() for g in np.meshgrid(u, u, indexing="ij"))
    h = _vndf_np(wo, alpha, u1, u2)
    c = h @ wo
    zi = 2.0 * c * h[:, 2] - wo[2]
    a2 = alpha * alpha
    s_o = np.sqrt(a2 + (1.0 - a2) * mu * mu)
    zi_c = np.maximum(zi, 0.0)
    s_i = np.sqrt(a2 + (1.0 - a2) * zi_c * zi_c)
    g1 = 2.0 * mu / (mu + s_o)
    g2 = np.where(zi > 0.0, 2.0 * mu * zi_c / (zi_c * s_o + mu * s_i + 1e-300), 0.0)
    w = g2 / g1
    return float(w.mean()), float((w * (1.0 - np.clip(c, 0.0, 1.0)) ** 5).mean())


def _bilinear(table: np.ndarray, mu: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of a node table at the outer product of mu [M] and r [R]."""
    n_mu, n_r = table.shape
    x = np.clip(mu, 0.0, 1.0) * (n_mu - 1)
    y = np.clip(r, 0.0, 1.0) * (n_r - 1)
    i = np.minimum(x.astype(int), n_mu - 2)
    j = np.minimum(y.astype(int), n_r - 2)
    tx = (x - i)[:, None]
    ty = (y - j)[None, :]
    ii, jj = i[:, None], j[None, :]
    return (
        table[ii, jj] * (1 - tx) * (1 - ty)
        + table[ii + 1, jj] * tx * (1 - ty)
        + table[ii, jj + 1] * (1 - tx) * ty
        + table[ii + 1, jj + 1] * tx * ty
    )


def build_table(sub_mu: int = 8, sub_r: int = 4, n_quad: int = 128) -> np.ndarray:
    """Node table whose bilinear interpolant bounds B from above (see module docstring).

    B is checked on a uniform grid of ``sub_mu`` x ``sub_r`` points per cell plus
    extra points near mu = 0 and r = 0, where B changes fastest (at grazing angles
    the lobe goes from "smooth" to "rough" as alpha passes mu_o).
    """
    extra_mu = [5e-4, 1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3]
    extra_r = [0.005, 0.01, 0.02, 0.03, 0.04, 0.05]
    mus = np.unique(np.concatenate([np.linspace(0.0, 1.0, (BOUND_N_MU - 1) * sub_mu + 1), extra_mu]))
    rs = np.unique(np.concatenate([np.linspace(0.0, 1.0, (BOUND_N_R - 1) * sub_r + 1), extra_r]))
    b = np.array([[schlick_albedo_terms(m, r, n_quad)[1] for r in rs] for m in mus])
    table = _bilinear(b, np.linspace(0, 1, BOUND_N_MU), np.linspace(0, 1, BOUND_N_R)) * 0.0
    for i, m in enumerate(np.linspace(0.0, 1.0, BOUND_N_MU)):
        for j, r in enumerate(np.linspace(0.0, 1.0, BOUND_N_R)):
            table[i, j] = b[np.argmin(np.abs(mus - m)), np.argmin(np.abs(rs - r))]
    cell_i = np.minimum((mus * (BOUND_N_MU - 1)).astype(int), BOUND_N_MU - 2)
    cell_j = np.minimum((rs * (BOUND_N_R - 1)).astype(int), BOUND_N_R - 2)
    for _ in range(100):
        excess = b - _bilinear(table, mus, rs)
        if excess.max() <= 0.0:
            break
        raise_by = np.zeros_like(table)
        for i in range(BOUND_N_MU - 1):
            for j in range(BOUND_N_R - 1):
                v = excess[np.ix_(cell_i == i, cell_j == j)].max()
                if v > 0.0:  # lifting all four nodes by v lifts the whole cell by v
                    raise_by[i : i + 2, j : j + 2] = np.maximum(raise_by[i : i + 2, j : j + 2], v)
        table = np.minimum(table + raise_by, 1.0)  # B <= E <= 1
    table = np.minimum(table + BOUND_MARGIN, 1.0)
    return np.ceil(table * 1e5) / 1e5


def row_averages(table: np.ndarray) -> np.ndarray:
    """int_0^1 B_up(mu, r_j) 2 mu dmu for each roughness node, exactly (piecewise-linear B_up)."""
    n_mu = table.shape[0]
    h = 1.0 / (n_mu - 1)
    avg = np.zeros(table.shape[1])
    for k in range(n_mu - 1):
        m0, m1 = k * h, (k + 1) * h
        v0, v1 = table[k], table[k + 1]
        # int_{m0}^{m1} 2 mu (v0 + (v1 - v0)(mu - m0)/h) dmu, Simpson (exact for this quadratic)
        f_mid = (m0 + m1) * (v0 + v1) * 0.5  # 2 mu L(mu) at the midpoint
        avg += h / 6.0 * (2.0 * m0 * v0 + 4.0 * f_mid + 2.0 * m1 * v1)
    return avg


def row_averages_f32(table: np.ndarray) -> np.ndarray:
    """row_averages rounded down to float32 (the device's B_UP_AVG)."""
    return np.nextafter(row_averages(table).astype(np.float32), np.float32(0.0))


if __name__ == "__main__":  # pragma: no cover - offline generator
    t = build_table()
    print("B_UP_TABLE")
    for row in t:
        print("    " + " ".join(f"{v:.5f}," for v in row))
    print("B_UP_AVG")
    print("    " + ", ".join(repr(float(v)) for v in row_averages_f32(t)))
