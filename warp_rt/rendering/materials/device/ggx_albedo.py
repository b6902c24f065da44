"""Upper bound on the Schlick-weighted directional albedo of the GGX reflection lobe.

For a GGX lobe with Schlick Fresnel F = f0 + (f90 - f0) (1 - wo.h)^5 on the half
vector and height-correlated Smith G2, the directional albedo splits as

    a(mu_o) = f0 * A(mu_o, r) + f90 * B(mu_o, r),
    A + B = E(mu_o, r) <= 1   (the Fresnel-free albedo, < 1 from shadowing),
    B(mu_o, r) = int (1 - wo.h)^5 D G2 / (4 mu_o) d(wi)

("split-sum" / DFG terms: B. Karis, "Real Shading in Unreal Engine 4", SIGGRAPH
2013 course; C. Kulla and A. Conty, "Revisiting Physically Based Shading at
Imageworks", SIGGRAPH 2017 course), with r the UsdPreviewSurface roughness
(alpha = max(r^2, ALPHA_MIN)).  Hence, for f90 >= f0,

    a(mu_o) <= f0 + (f90 - f0) * B(mu_o, r)  <=  f0 + (f90 - f0) * B_up(mu_o, r),

and bsdf.py uses that bound to hand to the diffuse base (and through a clearcoat)
only the energy the specular lobe cannot have taken.  ``B_up`` is a bilinear
table over (mu_o, r) on BOUND_N_MU x BOUND_N_R nodes, built by ``build_table``:
B is integrated in float64 on a 129 x 65 grid (8 x 4 points per table cell, a
128 x 128 midpoint rule over the VNDF sample square), each cell's four nodes are
raised by the cell's largest excess of B over the interpolant (so the bilinear
interpolant is above B at every grid point), and BOUND_MARGIN is added.

The simpler closed-form bound B <= (1 - mu_o)^5 (+ 0.003) holds too, but is tight
only for smooth surfaces: at roughness 0.65 and mu_o = 0.19 it is 0.35 where B is
0.055, which would darken every rough dielectric's diffuse at grazing angles.  The
table is loosest (by up to ~0.04) near mu_o -> 0 with r < 0.15, where B changes
from the smooth to the rough regime within one cell.

The literals are generated on the host by :mod:`warp_rt.rendering.materials.ggx_albedo`:
``python -m warp_rt.rendering.materials.ggx_albedo`` (about 30 s) prints both tables.
"""

from __future__ import annotations

import numpy as np
import warp as wp

#: Table nodes along mu_o = cos(theta_o) in [0, 1] and along roughness r in [0, 1].
BOUND_N_MU = 17
BOUND_N_R = 17

# fmt: off
#: B_up[i_mu, j_r] at mu = i / 16, r = j / 16 (row-major), rounded up to 1e-5.
B_UP_TABLE = np.array([
    0.99575, 1.00000, 0.80760, 0.64360, 0.51210, 0.40366, 0.31618, 0.24762, 0.19493, 0.15495, 0.12481, 0.10216, 0.08515, 0.07233, 0.06263, 0.05523, 0.04956,
    0.82972, 0.82514, 0.69053, 0.55599, 0.43977, 0.34289, 0.26591, 0.20613, 0.15989, 0.12489, 0.09848, 0.07861, 0.06368, 0.05234, 0.04366, 0.03695, 0.03169,
    0.51725, 0.52451, 0.50797, 0.45440, 0.37017, 0.28704, 0.22072, 0.16959, 0.13045, 0.10080, 0.07856, 0.06188, 0.04936, 0.03990, 0.03269, 0.02713, 0.02280,
    0.35657, 0.35909, 0.35452, 0.33216, 0.28544, 0.22935, 0.17844, 0.13699, 0.10496, 0.08063, 0.06237, 0.04871, 0.03847, 0.03076, 0.02491, 0.02043, 0.01697,
    0.23948, 0.24053, 0.23939, 0.22986, 0.20794, 0.17419, 0.13862, 0.10774, 0.08283, 0.06361, 0.04906, 0.03814, 0.02995, 0.02380, 0.01915, 0.01560, 0.01288,
    0.15566, 0.15630, 0.15606, 0.15281, 0.14313, 0.12529, 0.10337, 0.08199, 0.06381, 0.04929, 0.03810, 0.02962, 0.02323, 0.01843, 0.01480, 0.01204, 0.00994,
    0.09739, 0.09775, 0.09808, 0.09735, 0.09374, 0.08572, 0.07362, 0.06015, 0.04779, 0.03740, 0.02915, 0.02278, 0.01793, 0.01426, 0.01148, 0.00938, 0.00778,
    0.05832, 0.05834, 0.05879, 0.05924, 0.05862, 0.05576, 0.05005, 0.04250, 0.03468, 0.02772, 0.02192, 0.01731, 0.01375, 0.01102, 0.00895, 0.00738, 0.00618,
    0.03326, 0.03328, 0.03366, 0.03438, 0.03496, 0.03453, 0.03251, 0.02882, 0.02440, 0.02003, 0.01619, 0.01301, 0.01049, 0.00853, 0.00702, 0.00587, 0.00499,
    0.01803, 0.01805, 0.01836, 0.01896, 0.01986, 0.02047, 0.02020, 0.01882, 0.01663, 0.01413, 0.01176, 0.00969, 0.00797, 0.00661, 0.00555, 0.00474, 0.00411,
    0.00942, 0.00943, 0.00966, 0.01011, 0.01088, 0.01169, 0.01210, 0.01189, 0.01103, 0.00979, 0.00843, 0.00717, 0.00607, 0.00517, 0.00445, 0.00389, 0.00346,
    0.00499, 0.00499, 0.00512, 0.00544, 0.00592, 0.00661, 0.00716, 0.00739, 0.00721, 0.00670, 0.00603, 0.00531, 0.00466, 0.00410, 0.00364, 0.00327, 0.00298,
    0.00298, 0.00298, 0.00306, 0.00328, 0.00352, 0.00394, 0.00438, 0.00468, 0.00477, 0.00464, 0.00436, 0.00400, 0.00365, 0.00332, 0.00305, 0.00282, 0.00264,
    0.00224, 0.00224, 0.00226, 0.00236, 0.00248, 0.00270, 0.00296, 0.00319, 0.00332, 0.00334, 0.00326, 0.00312, 0.00295, 0.00278, 0.00263, 0.00250, 0.00239,
    0.00204, 0.00204, 0.00204, 0.00209, 0.00213, 0.00222, 0.00233, 0.00245, 0.00255, 0.00260, 0.00259, 0.00255, 0.00249, 0.00241, 0.00234, 0.00228, 0.00222,
    0.00201, 0.00201, 0.00201, 0.00203, 0.00204, 0.00206, 0.00209, 0.00214, 0.00218, 0.00221, 0.00222, 0.00222, 0.00221, 0.00218, 0.00216, 0.00213, 0.00211,
    0.00200, 0.00201, 0.00201, 0.00202, 0.00202, 0.00202, 0.00202, 0.00203, 0.00203, 0.00204, 0.00205, 0.00205, 0.00205, 0.00205, 0.00205, 0.00204, 0.00204,
], dtype=np.float64).reshape(BOUND_N_MU, BOUND_N_R)
#: int_0^1 B_up(mu, r_j) 2 mu dmu at each roughness node (upload.ggx_albedo.row_averages, exact for the
#: piecewise-linear B_up), rounded down to float32 so the normalisation in bsdf.py never uses more than
#: the true average.
B_UP_AVG = np.array([
    0.05113581568002701, 0.051357898861169815, 0.04976948723196983, 0.046898432075977325, 0.04238307103514671, 0.0368000753223896,
    0.03102531097829342, 0.025600949302315712, 0.020837577059864998, 0.016852928325533867, 0.013632030226290226, 0.011086366139352322,
    0.009106326848268509, 0.007574478629976511, 0.006398411002010107, 0.005491601303219795, 0.004791952669620514,
], dtype=np.float32)
# fmt: on


# --- device side -------------------------------------------------------------------

_N_MU = wp.constant(BOUND_N_MU)
_N_R = wp.constant(BOUND_N_R)
_TABLE = wp.constant(wp.types.vector(length=BOUND_N_MU * BOUND_N_R, dtype=wp.float32)(*B_UP_TABLE.ravel().tolist()))
_AVG = wp.constant(wp.types.vector(length=BOUND_N_R, dtype=wp.float32)(*B_UP_AVG.tolist()))


@wp.func
def schlick_weight_albedo_bound(cos_o: float, roughness: float) -> float:
    """B_up(mu_o, r) >= B: the albedo of the (1 - wo.h)^5 part of a GGX lobe.

    Args:
        cos_o: cosine between the outgoing direction and the normal (clamped to [0, 1]).
        roughness: UsdPreviewSurface roughness (clamped to [0, 1]).
    """
    table = _TABLE
    x = wp.clamp(cos_o, 0.0, 1.0) * float(_N_MU - 1)
    y = wp.clamp(roughness, 0.0, 1.0) * float(_N_R - 1)
    i = wp.min(int(x), _N_MU - 2)
    j = wp.min(int(y), _N_R - 2)
    tx = x - float(i)
    ty = y - float(j)
    k = i * _N_R + j
    b0 = table[k] * (1.0 - ty) + table[k + 1] * ty
    b1 = table[k + _N_R] * (1.0 - ty) + table[k + _N_R + 1] * ty
    return b0 * (1.0 - tx) + b1 * tx


@wp.func
def schlick_weight_albedo_bound_avg(roughness: float) -> float:
    """Cosine-weighted hemispherical average of ``schlick_weight_albedo_bound``: int B_up 2 mu dmu."""
    avg = _AVG
    y = wp.clamp(roughness, 0.0, 1.0) * float(_N_R - 1)
    j = wp.min(int(y), _N_R - 2)
    ty = y - float(j)
    return avg[j] * (1.0 - ty) + avg[j + 1] * ty
