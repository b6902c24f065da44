"""BSDF building blocks against float64 references, known answers and statistical tests.

* Fresnel vs an independent float64 s/p-polarised implementation (R and T).
* Snell's law and the law of reflection on random directions.
* GGX: normalisation of D, Lambda/G1/G2 vs textbook forms, chi-square
  goodness-of-fit of VNDF sampling against its pdf (as Mitsuba's test suite does),
  white-furnace albedos (known answer 1 - ln 2 at alpha = 1, normal incidence).
* UsdPreviewSurface: float64 re-implementation, exact Lambert, metals, energy bounds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from warp_rt.rendering.bsdf import opaque
from warp_rt.rendering.bsdf.flags import FLAG_DIFFUSE, FLAG_GLOSSY
from warp_rt.rendering.bsdf import microfacet as bsdf
from warp_rt.rendering.device.frame import basis_from_normal, to_local, to_world
from warp_rt.rendering.materials.device.ggx_albedo import (
    B_UP_TABLE,
    schlick_weight_albedo_bound,
    schlick_weight_albedo_bound_avg,
)
from warp_rt.rendering.device.types import MaterialData

wp.config.quiet = True
wp.set_module_options({"enable_backward": False})
DEV = "cpu"
LOBES = wp.constant(int(FLAG_DIFFUSE) | int(FLAG_GLOSSY))  # every lobe of the opaque layer


# --- kernels --------------------------------------------------------------------------


@wp.kernel
def k_frame(
    n: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    frames: wp.array(dtype=wp.mat33),
    local: wp.array(dtype=wp.vec3),
    back: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    f = basis_from_normal(n[i])
    frames[i] = f
    local[i] = to_local(f, v[i])
    back[i] = to_world(f, local[i])


@wp.kernel
def k_fresnel(
    cos_i: wp.array(dtype=float),
    eta: wp.array(dtype=float),
    exact: wp.array(dtype=float),
    schlick: wp.array(dtype=float),
    f0: wp.array(dtype=float),
):
    i = wp.tid()
    exact[i] = bsdf.fresnel_dielectric_exact(cos_i[i], eta[i])
    schlick[i] = bsdf.fresnel_schlick_dielectric(cos_i[i], eta[i])
    f0[i] = bsdf.f0_from_ior(eta[i])


@wp.kernel
def k_snell(
    wi: wp.array(dtype=wp.vec3),
    n: wp.array(dtype=wp.vec3),
    eta: float,
    refr: wp.array(dtype=wp.vec4),
    refl: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    t = bsdf.refract(wi[i], n[i], eta)
    refr[i] = wp.vec4(t.wt[0], t.wt[1], t.wt[2], float(t.valid))
    refl[i] = bsdf.reflect(wi[i], n[i])


@wp.kernel
def k_ggx_terms(
    w: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    alpha: wp.array(dtype=float),
    d: wp.array(dtype=float),
    lam: wp.array(dtype=float),
    g1: wp.array(dtype=float),
    g2: wp.array(dtype=float),
):
    i = wp.tid()
    d[i] = bsdf.ggx_d(w[i], alpha[i])
    lam[i] = bsdf.ggx_lambda(w[i], alpha[i])
    g1[i] = bsdf.ggx_g1(w[i], alpha[i])
    g2[i] = bsdf.ggx_g2(w[i], v[i], alpha[i])


@wp.kernel
def k_vndf_reflect(
    wo: wp.vec3, alpha: float, u: wp.array(dtype=wp.vec2), wi: wp.array(dtype=wp.vec3), h: wp.array(dtype=wp.vec3)
):
    i = wp.tid()
    m = bsdf.ggx_sample_vndf(wo, alpha, u[i][0], u[i][1])
    h[i] = m
    wi[i] = bsdf.reflect(wo, m)


@wp.kernel
def k_vndf_pdf(wo: wp.vec3, alpha: float, wi: wp.array(dtype=wp.vec3), pdf: wp.array(dtype=float)):
    i = wp.tid()
    pdf[i] = bsdf.ggx_pdf_vndf_reflect(wo, wi[i], alpha)


@wp.kernel
def k_sample_reflection(
    wo: wp.vec3,
    n: wp.vec3,
    alpha: float,
    mat: MaterialData,
    u: wp.array(dtype=wp.vec2),
    out: wp.array(dtype=wp.vec4),
    ratio: wp.array(dtype=float),
):
    """Sample by VNDF; also preview_eval / pdf at the sample (equal to the weight for F = 1)."""
    i = wp.tid()
    g = bsdf.ggx_sample_reflection(wo, n, alpha, u[i][0], u[i][1])
    out[i] = wp.vec4(g.wi[0], g.wi[1], g.wi[2], g.weight)
    wi = g.wi
    frame = basis_from_normal(n)
    p = bsdf.ggx_pdf_vndf_reflect(to_local(frame, wo), to_local(frame, wi), alpha)
    r = float(0.0)  # noqa: UP018 - Warp: float() declares a mutable local
    if p > 0.0:
        r = opaque.FULL.eval(mat, n, wo, wi, LOBES)[0] / p
    ratio[i] = r


@wp.kernel
def k_preview_eval(
    mat: MaterialData,
    n: wp.array(dtype=wp.vec3),
    wo: wp.array(dtype=wp.vec3),
    wi: wp.array(dtype=wp.vec3),
    f: wp.array(dtype=wp.vec3),
    pdf: wp.array(dtype=float),
):
    i = wp.tid()
    f[i] = opaque.FULL.eval(mat, n[i], wo[i], wi[i], LOBES)
    pdf[i] = opaque.FULL.pdf(mat, n[i], wo[i], wi[i])


@wp.kernel
def k_preview_sample(
    mat: MaterialData,
    n: wp.vec3,
    wo: wp.vec3,
    u: wp.array(dtype=wp.vec3),
    wi: wp.array(dtype=wp.vec3),
    pdf: wp.array(dtype=float),
    weight: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    s = opaque.FULL.sample(mat, n, wo, u[i][0], u[i][1], u[i][2])
    wi[i] = s.wi
    pdf[i] = wp.where(s.flags != 0, s.pdf, 0.0)
    w = wp.vec3(0.0, 0.0, 0.0)
    if s.flags != 0:
        # eval / pdf at the sample equals the sampler's weight (checked here, returned from eval)
        w = opaque.FULL.eval(mat, n, wo, s.wi, LOBES) / s.pdf
    weight[i] = w


@wp.kernel
def k_material(mat: MaterialData, out: wp.array(dtype=wp.vec3), f90: wp.array(dtype=float)):
    out[0] = bsdf.preview_f0(mat)
    out[1] = bsdf.preview_diffuse(mat)
    f90[0] = bsdf.preview_f90(out[0])


@wp.kernel
def k_bound(mu: wp.array(dtype=float), r: wp.array(dtype=float), b: wp.array(dtype=float), avg: wp.array(dtype=float)):
    i = wp.tid()
    b[i] = schlick_weight_albedo_bound(mu[i], r[i])
    avg[i] = schlick_weight_albedo_bound_avg(r[i])


# --- host helpers -----------------------------------------------------------------------


def arr(x, dtype):
    return wp.array(np.ascontiguousarray(x, np.float32), dtype=dtype, device=DEV)


def out(n, dtype):
    return wp.zeros(n, dtype=dtype, device=DEV)


def make_mat(
    diffuse=(0.18, 0.18, 0.18),
    specular=(0.0, 0.0, 0.0),
    spec_workflow=False,
    metallic=0.0,
    roughness=0.5,
    clearcoat=0.0,
    clearcoat_roughness=0.01,
    ior=1.5,
) -> MaterialData:
    m = MaterialData()
    m.diffuse = wp.vec3(*diffuse)
    m.emissive = wp.vec3(0.0, 0.0, 0.0)
    m.specular = wp.vec3(*specular)
    m.use_specular_workflow = int(spec_workflow)
    m.metallic = metallic
    m.roughness = roughness
    m.clearcoat = clearcoat
    m.clearcoat_roughness = clearcoat_roughness
    m.opacity = 1.0
    m.opacity_threshold = 0.0
    m.ior = ior
    return m


def unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def dir_at(cos_theta, phi=0.0):
    s = math.sqrt(max(0.0, 1.0 - cos_theta * cos_theta))
    return np.array([s * math.cos(phi), s * math.sin(phi), cos_theta])


def random_hemisphere(rng, n, normal=None):
    v = unit(rng.normal(size=(n, 3)))
    if normal is None:
        v[:, 2] = np.abs(v[:, 2])
        return v
    s = np.sign(np.einsum("ij,ij->i", v, normal))
    return v * s[:, None]


def chi2_sf(x: float, dof: int) -> float:
    """Survival function of the chi-square distribution: Q(dof/2, x/2) (Numerical Recipes gammq)."""
    a, z = 0.5 * dof, 0.5 * x
    if z <= 0.0:
        return 1.0
    gln = math.lgamma(a)
    if z < a + 1.0:  # series for P
        term = total = 1.0 / a
        ap = a
        for _ in range(10000):
            ap += 1.0
            term *= z / ap
            total += term
            if abs(term) < abs(total) * 1e-15:
                break
        return 1.0 - total * math.exp(-z + a * math.log(z) - gln)
    b = z + 1.0 - a  # continued fraction for Q (modified Lentz)
    c = 1.0 / 1e-300
    d = 1.0 / b
    h = d
    for i in range(1, 10000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = 1e-300 if abs(d) < 1e-300 else d
        c = b + an / c
        c = 1e-300 if abs(c) < 1e-300 else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return math.exp(-z + a * math.log(z) - gln) * h


# --- float64 references ---------------------------------------------------------------------


def ref_fresnel(cos_i, n1, n2):
    """Unpolarised R and T of light going from index n1 to n2 (s and p Fresnel equations)."""
    cos_i = np.asarray(cos_i, np.float64)
    sin_t = n1 / n2 * np.sqrt(np.maximum(0.0, 1.0 - cos_i**2))
    tir = sin_t >= 1.0
    cos_t = np.sqrt(np.maximum(0.0, 1.0 - sin_t**2))
    rs = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t)
    rp = (n2 * cos_i - n1 * cos_t) / (n2 * cos_i + n1 * cos_t)
    ts = 2 * n1 * cos_i / (n1 * cos_i + n2 * cos_t)
    tp = 2 * n1 * cos_i / (n2 * cos_i + n1 * cos_t)
    k = (n2 * cos_t) / (n1 * cos_i)  # power ratio of the transmitted beam
    r = np.where(tir, 1.0, 0.5 * (rs**2 + rp**2))
    t = np.where(tir, 0.0, 0.5 * k * (ts**2 + tp**2))
    return r, t


def ref_d(cos_h, alpha):
    """Textbook GGX D = 1 / (pi a^2 cos^4 (1 + tan^2 / a^2)^2)."""
    c2 = cos_h**2
    tan2 = (1.0 - c2) / c2
    return np.where(cos_h > 0, 1.0 / (np.pi * alpha**2 * c2**2 * (1.0 + tan2 / alpha**2) ** 2), 0.0)


def ref_lambda(cos_w, alpha):
    c2 = cos_w**2
    return 0.5 * (-1.0 + np.sqrt(1.0 + alpha**2 * (1.0 - c2) / c2))


def ref_bup(mu, r):
    """Bilinear interpolation of the bound table, written independently of ggx_albedo.py."""
    n_mu, n_r = B_UP_TABLE.shape
    x = np.clip(mu, 0, 1) * (n_mu - 1)
    y = np.clip(r, 0, 1) * (n_r - 1)
    i = np.minimum(np.floor(x).astype(int), n_mu - 2)
    j = np.minimum(np.floor(y).astype(int), n_r - 2)
    tx, ty = x - i, y - j
    t = B_UP_TABLE
    return (t[i, j] * (1 - ty) + t[i, j + 1] * ty) * (1 - tx) + (t[i + 1, j] * (1 - ty) + t[i + 1, j + 1] * ty) * tx


def ref_bup_avg(r):
    mu = np.linspace(0.0, 1.0, 20001)
    vals = ref_bup(mu, np.full_like(mu, r)) * 2 * mu
    return float(np.sum((vals[1:] + vals[:-1]) * 0.5 * np.diff(mu)))


def ref_preview(m: dict, n, wo, wi):
    """float64 UsdPreviewSurface f * cos_i, from the formulas in bsdf.py's docstring (arrays [N, 3])."""
    co, ci = np.einsum("ij,ij->i", n, wo), np.einsum("ij,ij->i", n, wi)
    h = unit(wo + wi)
    ch, oh = np.einsum("ij,ij->i", n, h), np.einsum("ij,ij->i", wo, h)
    w5 = (1 - np.clip(oh, 0, 1)) ** 5

    def lobe(r):
        a = max(min(max(r, 0), 1) ** 2, 1e-4)
        g2 = 1.0 / (1.0 + ref_lambda(co, a) + ref_lambda(ci, a))
        return ref_d(ch, a) * g2 / (4 * co)

    def bound(f0m, f90, mu, r):
        return f0m + (f90 - f0m) * ref_bup(mu, np.full_like(mu, r))

    if m["spec_workflow"]:
        f0 = np.clip(np.array(m["specular"], np.float64), 0, 1)
        diffuse = np.array(m["diffuse"], np.float64)
    else:
        met = m["metallic"]
        f0 = np.clip(((m["ior"] - 1) / (m["ior"] + 1)) ** 2 * (1 - met) + np.array(m["diffuse"]) * met, 0, 1)
        diffuse = np.array(m["diffuse"], np.float64) * (1 - met)
    f90 = min(max(50 * 0.33 * f0.sum(), 0.0), 1.0)
    r = m["roughness"]
    spec = (f0[None, :] + (f90 - f0[None, :]) * w5[:, None]) * lobe(r)[:, None]
    f0m = f0.max()
    norm = 1.0 - (f0m + (f90 - f0m) * ref_bup_avg(r))
    kd = (1 - bound(f0m, f90, co, r)) * (1 - bound(f0m, f90, ci, r)) / norm if norm > 1e-6 else 0.0 * co
    base = spec + diffuse[None, :] * (kd * ci / np.pi)[:, None]
    cc = m["clearcoat"]
    if cc > 0:
        rc = m["clearcoat_roughness"]
        coat = (0.04 + 0.96 * w5) * lobe(rc)
        t = (1 - cc * bound(0.04, 1.0, co, rc)) * (1 - cc * bound(0.04, 1.0, ci, rc))
        base = base * t[:, None] + (cc * coat)[:, None]
    return np.where(((co > 0) & (ci > 0))[:, None], base, 0.0)


MAT_DEFAULTS = {
    "diffuse": (0.18, 0.18, 0.18),
    "specular": (0.0, 0.0, 0.0),
    "spec_workflow": False,
    "metallic": 0.0,
    "roughness": 0.5,
    "clearcoat": 0.0,
    "clearcoat_roughness": 0.01,
    "ior": 1.5,
}


def eval_preview(m: dict, n, wo, wi):
    count = len(wo)
    f, pdf = out(count, wp.vec3), out(count, float)
    n = np.broadcast_to(n, wo.shape)
    wp.launch(
        k_preview_eval,
        count,
        [make_mat(**m), arr(n, wp.vec3), arr(wo, wp.vec3), arr(wi, wp.vec3), f, pdf],
        device=DEV,
    )
    return f.numpy().astype(np.float64), pdf.numpy().astype(np.float64)


# --- frame -------------------------------------------------------------------------------------


def test_frame_is_orthonormal_right_handed_and_invertible():
    rng = np.random.default_rng(1)
    special = unit([[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, 1, 0], [1e-4, 0, -1], [0, -1e-7, -1], [0.3, 0.4, -0.0]])
    n = np.concatenate([special, unit(rng.normal(size=(200, 3)))])
    v = rng.normal(size=n.shape)
    frames, local, back = out(len(n), wp.mat33), out(len(n), wp.vec3), out(len(n), wp.vec3)
    wp.launch(k_frame, len(n), [arr(n, wp.vec3), arr(v, wp.vec3), frames, local, back], device=DEV)
    f = frames.numpy().astype(np.float64)
    eye = np.einsum("kij,klj->kil", f, f)
    np.testing.assert_allclose(eye, np.broadcast_to(np.eye(3), eye.shape), atol=2e-6)
    np.testing.assert_allclose(np.linalg.det(f), 1.0, atol=2e-6)
    np.testing.assert_allclose(f[:, 2], n, atol=1e-7)  # third row is the normal
    np.testing.assert_allclose(local.numpy()[:, 2], np.einsum("ij,ij->i", n, v), atol=1e-5)
    np.testing.assert_allclose(back.numpy(), v, atol=1e-5)


# --- Fresnel ---------------------------------------------------------------------------------


def fresnel(cos_i, eta):
    cos_i = np.asarray(cos_i, np.float32)
    eta = np.broadcast_to(np.asarray(eta, np.float32), cos_i.shape)
    e, s, f0 = out(len(cos_i), float), out(len(cos_i), float), out(len(cos_i), float)
    wp.launch(k_fresnel, len(cos_i), [arr(cos_i, float), arr(eta, float), e, s, f0], device=DEV)
    return e.numpy().astype(np.float64), s.numpy().astype(np.float64), f0.numpy().astype(np.float64)


def test_fresnel_normal_incidence():
    iors = np.array([1.0, 1.2, 1.33, 1.5, 2.0, 2.42])
    expected = ((1.0 - iors) / (1.0 + iors)) ** 2
    for cos in (1.0, -1.0):  # entering and leaving
        exact, schlick, f0 = fresnel(np.full(len(iors), cos), iors)
        np.testing.assert_allclose(exact, expected, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(schlick, expected, rtol=1e-6, atol=1e-9)  # Schlick is exact at 0 deg
        np.testing.assert_allclose(f0, expected, rtol=1e-6, atol=1e-9)
    assert exact[0] == 0.0 and abs(exact[3] - 0.04) < 1e-7


@pytest.mark.parametrize("ior", [1.33, 1.5, 2.42])
def test_fresnel_matches_polarised_float64_reference(ior):
    theta = np.linspace(0.0, np.pi / 2 * 0.999, 50)
    cos32 = np.cos(theta).astype(np.float32).astype(np.float64)
    for sign, n1, n2 in ((1.0, 1.0, ior), (-1.0, ior, 1.0)):  # entering, leaving
        exact, _, _ = fresnel(sign * cos32, np.full(50, ior))
        r_ref, t_ref = ref_fresnel(cos32, n1, n2)
        np.testing.assert_allclose(r_ref + t_ref, 1.0, atol=1e-12)  # the reference conserves energy
        np.testing.assert_allclose(exact, r_ref, atol=3e-6)
        np.testing.assert_allclose(1.0 - exact, t_ref, atol=3e-6)  # R + T = 1 with an independent T


@pytest.mark.parametrize("ior", [1.33, 1.5, 2.42])
def test_total_internal_reflection_starts_at_critical_angle(ior):
    theta_c = math.asin(1.0 / ior)
    delta = 2e-6  # rad: ~20 float32 ulps of cos at these angles
    cos = -np.cos([theta_c + delta, theta_c - delta, theta_c + 0.1, theta_c - 0.1])  # leaving
    exact, schlick, _ = fresnel(cos, np.full(4, ior))
    assert exact[0] == 1.0 and exact[2] == 1.0
    assert exact[1] < 1.0 and exact[3] < 1.0
    assert schlick[0] == 1.0 and schlick[2] == 1.0
    assert schlick[1] < 1.0 and schlick[3] < 1.0
    # refraction from inside: valid just below the critical angle, TIR just above
    n = np.array([[0.0, 0.0, 1.0]] * 2)
    wi = np.stack([dir_at(math.cos(theta_c + delta)), dir_at(math.cos(theta_c - delta))])
    refr, _ = snell(wi, n, 1.0 / ior)
    assert refr[0, 3] == 0.0 and refr[1, 3] == 1.0


def test_schlick_tracks_exact_for_glass():
    cos = np.cos(np.linspace(0.0, np.pi / 2, 400))
    for sign in (1.0, -1.0):
        exact, schlick, _ = fresnel(sign * cos, np.full(len(cos), 1.5))
        err = np.abs(schlick - exact)
        assert err.max() < 0.05, err.max()
        assert err[0] < 1e-7


def test_index_matched_interface_is_invisible():
    cos = np.cos(np.linspace(0.0, np.pi / 2, 50))
    for sign in (1.0, -1.0):
        exact, schlick, _ = fresnel(sign * cos, np.ones(50))
        assert np.all(exact == 0.0) and np.all(schlick == 0.0)
    rng = np.random.default_rng(2)
    n = unit(rng.normal(size=(20, 3)))
    wi = random_hemisphere(rng, 20, n)
    refr, _ = snell(wi, n, 1.0)
    assert np.all(refr[:, 3] == 1.0)
    np.testing.assert_allclose(refr[:, :3], -wi, atol=1e-6)


# --- Snell ---------------------------------------------------------------------------------------


def snell(wi, n, eta):
    refr, refl = out(len(wi), wp.vec4), out(len(wi), wp.vec3)
    wp.launch(k_snell, len(wi), [arr(wi, wp.vec3), arr(n, wp.vec3), float(eta), refr, refl], device=DEV)
    return refr.numpy().astype(np.float64), refl.numpy().astype(np.float64)


@pytest.mark.parametrize("eta", [1.5, 1.33, 1.0 / 1.5])
def test_refraction_obeys_snell_and_is_coplanar(eta):
    rng = np.random.default_rng(3)
    n = unit(rng.normal(size=(20, 3)))
    wi = random_hemisphere(rng, 20, n)
    refr, _ = snell(wi, n, eta)
    cos_i = np.einsum("ij,ij->i", wi, n)
    sin_i = np.sqrt(1 - cos_i**2)
    tir = sin_i / eta >= 1.0
    np.testing.assert_array_equal(refr[:, 3] == 0.0, tir)
    ok = ~tir
    if eta < 1.0:
        assert tir.any() and ok.any()
    wt = refr[ok, :3]
    np.testing.assert_allclose(np.linalg.norm(wt, axis=1), 1.0, atol=2e-6)
    cos_t = -np.einsum("ij,ij->i", wt, n[ok])
    assert np.all(cos_t > 0)  # into the far side
    np.testing.assert_allclose(1.0 * sin_i[ok], eta * np.sqrt(np.maximum(0, 1 - cos_t**2)), atol=2e-6)
    np.testing.assert_allclose(np.einsum("ij,ij->i", wt, np.cross(wi[ok], n[ok])), 0.0, atol=2e-6)
    tan_i = wi[ok] - cos_i[ok, None] * n[ok]  # tangential parts point opposite ways
    tan_t = wt + cos_t[:, None] * n[ok]
    assert np.all(np.einsum("ij,ij->i", tan_i, tan_t) <= 1e-7)


def test_reflection_law():
    rng = np.random.default_rng(4)
    n = unit(rng.normal(size=(20, 3)))
    wi = random_hemisphere(rng, 20, n)
    _, wr = snell(wi, n, 1.5)
    np.testing.assert_allclose(np.linalg.norm(wr, axis=1), 1.0, atol=2e-6)
    np.testing.assert_allclose(np.einsum("ij,ij->i", wr, n), np.einsum("ij,ij->i", wi, n), atol=2e-6)
    np.testing.assert_allclose(np.cross(wr + wi, n), 0.0, atol=3e-6)  # mirror about n, same plane


# --- GGX ----------------------------------------------------------------------------------------


def ggx_terms(w, v, alpha):
    count = len(w)
    alpha = np.broadcast_to(np.asarray(alpha, np.float32), (count,))
    d, lam, g1, g2 = (out(count, float) for _ in range(4))
    wp.launch(k_ggx_terms, count, [arr(w, wp.vec3), arr(v, wp.vec3), arr(alpha, float), d, lam, g1, g2], device=DEV)
    return tuple(x.numpy().astype(np.float64) for x in (d, lam, g1, g2))


@pytest.mark.parametrize("alpha", [0.05, 0.3, 1.0])
def test_ggx_d_is_normalised(alpha):
    m = 40000
    theta = (np.arange(m) + 0.5) / m * (np.pi / 2)
    phi = np.random.default_rng(5).uniform(0, 2 * np.pi, m)  # D is isotropic: any phi
    h = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)
    d, _, _, _ = ggx_terms(h, h, alpha)
    integral = 2 * np.pi * np.sum(d * np.cos(theta) * np.sin(theta)) * (np.pi / 2 / m)
    assert abs(integral - 1.0) < 1e-3, integral
    assert abs(d[0] / (1.0 / (np.pi * alpha**2)) - 1.0) < 1e-3  # D(n) = 1 / (pi alpha^2)


def test_ggx_masking_matches_textbook_forms():
    rng = np.random.default_rng(6)
    w = random_hemisphere(rng, 500)
    v = random_hemisphere(rng, 500)
    alpha = rng.uniform(0.01, 1.0, 500)
    d, lam, g1, g2 = ggx_terms(w, v, alpha)
    np.testing.assert_allclose(d, ref_d(w[:, 2], alpha), rtol=2e-5)
    lam_ref = ref_lambda(w[:, 2], alpha)
    np.testing.assert_allclose(lam, lam_ref, rtol=2e-5, atol=1e-7)
    np.testing.assert_allclose(g1, 1.0 / (1.0 + lam_ref), rtol=2e-5)
    g2_ref = 1.0 / (1.0 + lam_ref + ref_lambda(v[:, 2], alpha))
    np.testing.assert_allclose(g2, g2_ref, rtol=2e-5)
    # height-correlated G2 lies between the separable product and min(G1o, G1i)
    g1v = 1.0 / (1.0 + ref_lambda(v[:, 2], alpha))
    assert np.all(g2 >= g1 * g1v * (1 - 1e-5)) and np.all(g2 <= np.minimum(g1, g1v) * (1 + 1e-5))
    # below the surface: no masking function, no microfacet density
    below = w * np.array([1, 1, -1])
    d, lam_b, g1, g2 = ggx_terms(below, v, alpha)
    assert np.all(d == 0) and np.all(g1 == 0) and np.all(g2 == 0)
    np.testing.assert_allclose(lam_b, lam, rtol=1e-6)  # Lambda is even in cos
    # exactly grazing: Lambda = inf, nothing visible
    _, lam_h, g1_h, _ = ggx_terms(unit([[1.0, 0.0, 0.0]]), unit([[0.0, 0.0, 1.0]]), 0.5)
    assert lam_h[0] == np.inf and g1_h[0] == 0.0


def test_alpha_zero_is_clamped_not_nan():
    w = unit([[0.0, 0.0, 1.0], [0.3, 0.0, 1.0], [1.0, 0.0, 1e-3]])
    d, lam, g1, g2 = ggx_terms(w, w, 0.0)
    for x in (d, lam, g1, g2):
        assert np.all(np.isfinite(x))
    np.testing.assert_allclose(d[0], 1.0 / (np.pi * bsdf.ALPHA_MIN**2), rtol=1e-4)
    wi, h = vndf_reflect(w[1], 0.0, np.random.default_rng(7).random((100, 2)))
    assert np.all(np.isfinite(wi)) and np.all(np.isfinite(h))
    np.testing.assert_allclose(h, np.broadcast_to([0, 0, 1], h.shape), atol=1e-3)  # a mirror


def vndf_reflect(wo, alpha, u):
    wi, h = out(len(u), wp.vec3), out(len(u), wp.vec3)
    wp.launch(k_vndf_reflect, len(u), [wp.vec3(*wo), float(alpha), arr(u, wp.vec2), wi, h], device=DEV)
    return wi.numpy().astype(np.float64), h.numpy().astype(np.float64)


def vndf_pdf(wo, alpha, wi):
    pdf = out(len(wi), float)
    wp.launch(k_vndf_pdf, len(wi), [wp.vec3(*wo), float(alpha), arr(wi, wp.vec3), pdf], device=DEV)
    return pdf.numpy().astype(np.float64)


N_COS, N_PHI = 10, 20
GL_BLOCKS, GL_ORDER = 8, 3  # per cell and axis: composite Gauss-Legendre for the expected counts


def cell_integrals(pdf_fn) -> np.ndarray:
    """Integral of a solid-angle pdf over each (cos theta, phi) cell of the upper hemisphere [N_COS, N_PHI]."""
    x, w = np.polynomial.legendre.leggauss(GL_ORDER)

    def nodes(n_cells, lo, hi):
        edges = np.linspace(lo, hi, n_cells * GL_BLOCKS + 1)
        a, b = edges[:-1, None], edges[1:, None]
        return ((a + b) / 2 + (b - a) / 2 * x).ravel(), ((b - a) / 2 * w).ravel()

    c, wc = nodes(N_COS, 0.0, 1.0)
    p, wphi = nodes(N_PHI, 0.0, 2 * np.pi)
    cc, pp = np.meshgrid(c, p, indexing="ij")
    s = np.sqrt(np.maximum(0.0, 1 - cc**2))
    dirs = np.stack([s * np.cos(pp), s * np.sin(pp), cc], -1).reshape(-1, 3)
    vals = pdf_fn(dirs).reshape(cc.shape) * wc[:, None] * wphi[None, :]
    k = GL_BLOCKS * GL_ORDER
    return vals.reshape(N_COS, k, N_PHI, k).sum(axis=(1, 3))


def chi2_pvalue(wi: np.ndarray, valid: np.ndarray, cells: np.ndarray) -> float:
    """Pearson test of samples (upper-hemisphere cells + one 'discarded' bin) against expectations."""
    count = len(wi)
    up = valid & (wi[:, 2] > 0)
    ci = np.minimum((wi[up, 2] * N_COS).astype(int), N_COS - 1)
    pj = np.minimum((np.mod(np.arctan2(wi[up, 1], wi[up, 0]), 2 * np.pi) / (2 * np.pi) * N_PHI).astype(int), N_PHI - 1)
    observed = np.bincount(ci * N_PHI + pj, minlength=N_COS * N_PHI).astype(np.float64)
    expected = cells.ravel() * count
    observed = np.append(observed, count - up.sum())
    expected = np.append(expected, max(count - expected.sum(), 0.0))
    keep = expected >= 5.0  # pool low-expectation cells into one, as Mitsuba's ChiSquareTest does
    obs = np.append(observed[keep], observed[~keep].sum())
    exp = np.append(expected[keep], expected[~keep].sum())
    if exp[-1] < 5.0:  # the pooled bin itself must be usable, else merge it into the largest
        big = np.argmax(exp[:-1])
        obs[big] += obs[-1]
        exp[big] += exp[-1]
        obs, exp = obs[:-1], exp[:-1]
    stat = float(np.sum((obs - exp) ** 2 / exp))
    return chi2_sf(stat, len(exp) - 1)


def test_chi2_survival_function():
    assert abs(chi2_sf(3.0, 2) - math.exp(-1.5)) < 1e-12  # dof 2: exp(-x/2)
    assert abs(chi2_sf(3.841458820694124, 1) - 0.05) < 1e-9
    assert abs(chi2_sf(124.342, 100) - 0.05) < 1e-4  # tables: 95th percentile, 100 dof


@pytest.mark.parametrize("alpha", [0.1, 0.5, 1.0])
@pytest.mark.parametrize("theta_deg", [30.0, 70.0])
def test_vndf_reflection_matches_pdf_chi2(alpha, theta_deg):
    wo = dir_at(math.cos(math.radians(theta_deg)), phi=0.4)
    u = np.random.default_rng(int(alpha * 100 + theta_deg)).random((200_000, 2))
    wi, _ = vndf_reflect(wo, alpha, u)
    cells = cell_integrals(lambda d: vndf_pdf(wo, alpha, d))
    assert cells.sum() <= 1.0 + 1e-3
    p = chi2_pvalue(wi, np.ones(len(wi), bool), cells)
    assert p > 0.01, p
    # the test has power: a pdf with 10 % wider alpha is rejected
    wrong = cell_integrals(lambda d: vndf_pdf(wo, alpha * 1.1, d))
    assert chi2_pvalue(wi, np.ones(len(wi), bool), wrong) < 1e-3


def sample_reflection(wo, n, alpha, u, mat=None):
    mat = mat or make_mat(specular=(1, 1, 1), spec_workflow=True, diffuse=(0, 0, 0), roughness=math.sqrt(alpha))
    s, ratio = out(len(u), wp.vec4), out(len(u), float)
    wp.launch(
        k_sample_reflection,
        len(u),
        [wp.vec3(*wo), wp.vec3(*n), float(alpha), mat, arr(u, wp.vec2), s, ratio],
        device=DEV,
    )
    return s.numpy().astype(np.float64), ratio.numpy().astype(np.float64)


def ref_spec_albedo(cos_o, alpha, n=1500):
    """float64 quadrature of D G2 / (4 cos_o) over the hemisphere (textbook D and Lambda)."""
    mu = (np.arange(n) + 0.5) / n
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * np.pi
    mm, pp = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1 - mm**2)
    wi = np.stack([s * np.cos(pp), s * np.sin(pp), mm], -1)
    wo = dir_at(cos_o)
    h = unit(wi + wo)
    g2 = 1.0 / (1.0 + ref_lambda(cos_o, alpha) + ref_lambda(mm, alpha))
    f = ref_d(h[..., 2], alpha) * g2 / (4 * cos_o)
    return float(f.sum() / n * (2 * np.pi / (2 * n)))


ROUGHNESS = [0.0, 0.1, 0.3, 0.6, 1.0]
COS_O = [1.0, 0.7, 0.4, 0.15, 0.05]


def test_white_furnace_specular_lobe():
    """F = 1: the GGX lobe's albedo E = E[G2 / G1] never exceeds 1 and matches float64 quadrature."""
    rng = np.random.default_rng(8)
    n_w = unit([0.2, -0.5, 0.8])  # a tilted normal exercises the frame
    t_w = unit(np.cross(n_w, [1.0, 0.0, 0.0]))
    b_w = np.cross(n_w, t_w)
    albedo = {}
    for r in ROUGHNESS:
        alpha = max(r * r, bsdf.ALPHA_MIN)
        for c in COS_O:
            wo = dir_at(c, 0.7)
            wo_w = wo[0] * t_w + wo[1] * b_w + wo[2] * n_w
            s, ratio = sample_reflection(wo_w, n_w, alpha, rng.random((40_000, 2)))
            w = s[:, 3]
            assert w.max() <= 1.0 + 1e-5 and w.min() >= 0.0
            e, sigma = w.mean(), w.std() / math.sqrt(len(w))
            assert e <= 1.0 + 1e-6
            kept = w > 0
            # preview_eval / pdf (specular workflow, F = 1) equals the sampler's weight.  At
            # alpha = ALPHA_MIN the lobe is 1e-4 rad wide and float32 rounding of h (~3e-7
            # rad) moves D by up to ~1 % between the world and local-frame evaluations (0.03 %
            # at alpha = 0.01).
            if r >= 0.3:
                np.testing.assert_allclose(ratio[kept], w[kept], rtol=2e-4, atol=2e-5)
            elif r >= 0.1:
                np.testing.assert_allclose(ratio[kept], w[kept], rtol=1e-3, atol=2e-5)
            else:
                np.testing.assert_allclose(ratio[kept], w[kept], rtol=3e-2)
                assert abs(ratio.mean() - e) < 1e-3
            assert np.all(ratio[~kept] == 0.0)
            albedo[r, c] = (e, sigma)
    for c in COS_O:
        assert albedo[0.0, c][0] > 0.999  # a mirror loses nothing
    e, sigma = albedo[1.0, 1.0]
    assert abs(e - (1.0 - math.log(2.0))) < 4 * sigma + 1e-4  # closed form at alpha = 1, normal incidence
    for r in (0.6, 1.0):
        for c in (0.7, 0.15):
            e, sigma = albedo[r, c]
            ref = ref_spec_albedo(c, r * r)
            assert abs(e - ref) < 4 * sigma + 2e-3, (r, c, e, ref)


# --- UsdPreviewSurface ---------------------------------------------------------------------------


def material_props(**kw):
    vecs, f90 = out(2, wp.vec3), out(1, float)
    wp.launch(k_material, 1, [make_mat(**kw), vecs, f90], device=DEV)
    v = vecs.numpy().astype(np.float64)
    return v[0], v[1], float(f90.numpy()[0])


def test_preview_f0_f90_and_diffuse():
    f0, diffuse, f90 = material_props(diffuse=(0.8, 0.4, 0.2), metallic=0.0, ior=1.5)
    np.testing.assert_allclose(f0, 0.04, rtol=1e-6)
    np.testing.assert_allclose(diffuse, (0.8, 0.4, 0.2), rtol=1e-6)
    assert f90 == 1.0
    f0, diffuse, f90 = material_props(diffuse=(0.8, 0.4, 0.2), metallic=0.25, ior=2.0)
    np.testing.assert_allclose(f0, 0.75 / 9 + 0.25 * np.array([0.8, 0.4, 0.2]), rtol=1e-6)
    np.testing.assert_allclose(diffuse, 0.75 * np.array([0.8, 0.4, 0.2]), rtol=1e-6)
    f0, diffuse, f90 = material_props(diffuse=(0.8, 0.4, 0.2), specular=(0.3, 0.2, 0.1), spec_workflow=True)
    np.testing.assert_allclose(f0, (0.3, 0.2, 0.1), rtol=1e-6)
    np.testing.assert_allclose(diffuse, (0.8, 0.4, 0.2), rtol=1e-6)
    f0, _, f90 = material_props(specular=(0.0, 0.0, 0.0), spec_workflow=True)
    assert np.all(f0 == 0.0) and f90 == 0.0
    _, _, f90 = material_props(specular=(0.01, 0.0, 0.0), spec_workflow=True)
    assert abs(f90 - 0.165) < 1e-6  # 50 * 0.33 * 0.01


def test_preview_eval_matches_float64_reference():
    rng = np.random.default_rng(9)
    for k in range(24):
        m = dict(MAT_DEFAULTS)
        m["spec_workflow"] = bool(k % 2)
        m["diffuse"] = tuple(rng.uniform(0, 1, 3))
        m["specular"] = tuple(rng.uniform(0, 1, 3) * (k % 3 != 0))
        m["metallic"] = float(rng.choice([0.0, 1.0, rng.uniform()]))
        m["roughness"] = float(rng.choice([0.0, 1.0, rng.uniform(0.1, 1.0)]))
        m["clearcoat"] = float(rng.choice([0.0, 1.0, rng.uniform()]))
        m["clearcoat_roughness"] = float(rng.uniform(0.05, 1.0))
        m["ior"] = float(rng.uniform(1.1, 2.5))
        n = unit(rng.normal(size=(1, 3)))
        wo = random_hemisphere(rng, 300, np.broadcast_to(n, (300, 3)))
        wi = rng.normal(size=(300, 3))
        wi = unit(wi)  # some below the surface
        got, _ = eval_preview(m, n, wo, wi)
        ref = ref_preview(m, np.broadcast_to(n, wo.shape), wo, wi)
        np.testing.assert_allclose(got, ref, rtol=2e-4, atol=1e-6, err_msg=str(m))
        below = np.einsum("ij,ij->i", wi, np.broadcast_to(n, wi.shape)) <= 0
        assert below.any() and np.all(got[below] == 0.0)


def test_specular_color_zero_is_exactly_lambert():
    rng = np.random.default_rng(10)
    m = dict(MAT_DEFAULTS, spec_workflow=True, specular=(0.0, 0.0, 0.0), diffuse=(0.8, 0.5, 0.2), roughness=0.3)
    n = unit([[0.1, 0.2, 0.9]])
    wo = random_hemisphere(rng, 500, np.broadcast_to(n, (500, 3)))
    wi = random_hemisphere(rng, 500, np.broadcast_to(n, (500, 3)))
    got, pdf = eval_preview(m, n, wo, wi)
    cos_i = wi.astype(np.float32).astype(np.float64) @ n[0].astype(np.float32).astype(np.float64)
    # exact up to the float32 rounding of cos_i (atol: ~1 ulp of a unit dot product / pi)
    np.testing.assert_allclose(got, np.array(m["diffuse"]) * (cos_i / np.pi)[:, None], rtol=1e-6, atol=3e-8)
    np.testing.assert_allclose(pdf, cos_i / np.pi, rtol=1e-6, atol=3e-8)  # only the diffuse lobe is sampled
    # albedo: midpoint quadrature over (cos theta, phi), independent of any sampler
    q = 200
    mu = (np.arange(q) + 0.5) / q
    ph = (np.arange(2 * q) + 0.5) / (2 * q) * 2 * np.pi
    mm, pp = (g.ravel() for g in np.meshgrid(mu, ph, indexing="ij"))
    s = np.sqrt(1 - mm**2)
    wi_q = np.stack([s * np.cos(pp), s * np.sin(pp), mm], -1)
    wo_q = np.broadcast_to(dir_at(0.6), wi_q.shape)
    f, _ = eval_preview(m, np.array([[0, 0, 1.0]]), wo_q, wi_q)
    albedo = f.sum(axis=0) / q * (np.pi / q)
    np.testing.assert_allclose(albedo, m["diffuse"], rtol=1e-5)


def test_metal_is_coloured_specular_without_diffuse():
    rng = np.random.default_rng(11)
    m = dict(MAT_DEFAULTS, diffuse=(1.0, 0.0, 0.0), metallic=1.0, roughness=0.4)
    f0, diffuse, _ = material_props(**m)
    np.testing.assert_array_equal(diffuse, 0.0)
    np.testing.assert_allclose(f0, (1.0, 0.0, 0.0))
    n = np.array([[0.0, 0.0, 1.0]])
    wo = random_hemisphere(rng, 400)
    wi = random_hemisphere(rng, 400)
    got, _ = eval_preview(m, n, wo, wi)
    h = unit(wo + wi)
    w5 = (1 - np.einsum("ij,ij->i", wo, h)) ** 5
    a = 0.16
    spec = ref_d(h[:, 2], a) / (1 + ref_lambda(wo[:, 2], a) + ref_lambda(wi[:, 2], a)) / (4 * wo[:, 2])
    np.testing.assert_allclose(got[:, 0], spec, rtol=2e-4)  # F = 1 in red: the pure GGX lobe
    np.testing.assert_allclose(got[:, 1], spec * w5, rtol=2e-4, atol=1e-9)  # only the Schlick edge
    np.testing.assert_array_equal(got[:, 1], got[:, 2])
    near_normal = (wo[:, 2] > 0.8) & (wi[:, 2] > 0.8)
    assert np.all(got[near_normal, 1] < 1e-3 * got[near_normal, 0])  # red where it matters


def test_albedo_bound_table_bounds_warp_sampler_estimate():
    """B_up >= B, with B estimated by the warp VNDF sampler (independent of the numpy generator)."""
    rng = np.random.default_rng(12)
    pts = np.concatenate(
        [
            np.stack([rng.uniform(0, 1, 24), rng.uniform(0, 1, 24)], 1),
            np.stack([rng.uniform(0.002, 0.08, 8), rng.uniform(0, 0.15, 8)], 1),
        ]
    )
    mu_q, r_q = pts[:, 0].copy(), pts[:, 1].copy()
    b, _ = bound_lookup(mu_q, r_q)
    np.testing.assert_allclose(b, ref_bup(mu_q, r_q), atol=2e-6)
    excess = []
    for (mu, r), bu in zip(pts, b):
        wo = dir_at(mu, 1.1)
        s, _ = sample_reflection(wo, [0, 0, 1.0], max(r * r, bsdf.ALPHA_MIN), rng.random((20_000, 2)))
        h = unit(s[:, :3] + wo)
        sample = s[:, 3] * (1 - np.clip(h @ wo, 0, 1)) ** 5
        est, sigma = sample.mean(), sample.std() / math.sqrt(len(sample))
        assert bu >= est - 4 * sigma - 1e-4, (mu, r, bu, est)
        excess.append(bu - est)
    excess = np.array(excess)
    # tight (measured: median 0.0025, mean 0.0056, of which BOUND_MARGIN is 0.002; the
    # closed form (1 - mu)^5 exceeds B by 0.09 on average here), loosest but still useful
    # in the corner mu -> 0, r -> 0 (measured mean 0.04)
    assert np.median(excess[:24]) < 0.004 and excess[:24].mean() < 0.01 and excess[24:].mean() < 0.08
    closed_form_excess = (1 - pts[:24, 0]) ** 5 - (b[:24] - excess[:24])
    assert closed_form_excess.mean() > 10 * excess[:24].mean()


def bound_lookup(mu, r):
    b, avg = out(len(mu), float), out(len(mu), float)
    wp.launch(k_bound, len(mu), [arr(mu, float), arr(r, float), b, avg], device=DEV)
    return b.numpy().astype(np.float64), avg.numpy().astype(np.float64)


def test_albedo_bound_average_is_consistent():
    for r in (0.0, 0.05, 0.3, 0.55, 1.0):
        mu = (np.arange(4000) + 0.5) / 4000
        b, avg = bound_lookup(mu, np.full_like(mu, r))
        integral = np.sum(b * 2 * mu) / 4000
        assert avg[0] <= integral + 1e-6  # never more than the true mean: kd stays conservative
        assert abs(avg[0] - integral) < 2e-5


def furnace(m: dict, cos_o: float, count: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """Albedo of preview_eval by its own importance sampler: (mean RGB, standard error RGB)."""
    wo = dir_at(cos_o, 0.3)
    wi, pdf, weight = out(count, wp.vec3), out(count, float), out(count, wp.vec3)
    u = arr(rng.random((count, 3)), wp.vec3)
    wp.launch(k_preview_sample, count, [make_mat(**m), wp.vec3(0, 0, 1), wp.vec3(*wo), u, wi, pdf, weight], device=DEV)
    w = weight.numpy().astype(np.float64)
    assert np.all(np.isfinite(w))
    return w.mean(axis=0), w.std(axis=0) / math.sqrt(count)


FURNACE_MATERIALS = {
    "white lambert + white specular + coat": {
        "diffuse": (1, 1, 1),
        "specular": (1, 1, 1),
        "spec_workflow": True,
        "clearcoat": 1.0,
    },
    "white plastic + coat": {"diffuse": (1, 1, 1), "clearcoat": 1.0},
    "white plastic": {"diffuse": (1, 1, 1)},
    "white metal + coat": {"diffuse": (1, 1, 1), "metallic": 1.0, "clearcoat": 1.0},
}


@pytest.mark.parametrize("name", list(FURNACE_MATERIALS))
def test_preview_surface_never_creates_energy(name):
    rng = np.random.default_rng(13)
    for cc_rough in (0.01, 0.6):
        for r in ROUGHNESS:
            for c in COS_O:
                m = dict(MAT_DEFAULTS, **FURNACE_MATERIALS[name], roughness=r, clearcoat_roughness=cc_rough)
                mean, sigma = furnace(m, c, 8192, rng)
                assert np.all(mean <= 1.0 + 4 * sigma + 1e-4), (name, cc_rough, r, c, mean, sigma)
                if name == "white plastic" and c >= 0.15:
                    # and does not waste it: what the specular lobe leaves goes to the diffuse
                    assert np.all(mean >= 0.95), (r, c, mean)
        if name == "white plastic":
            break


def test_preview_sample_matches_preview_pdf_chi2():
    # lobes no narrower than alpha = 0.09: the cell integrals (24 x 24 Gauss-Legendre nodes per
    # cell) do not resolve alpha = 0.01, whose lobe is narrower than a node spacing
    m = dict(MAT_DEFAULTS, diffuse=(0.5, 0.5, 0.5), roughness=0.3, clearcoat=1.0, clearcoat_roughness=0.4)
    mat = make_mat(**m)
    for k, c in enumerate((0.9, 0.35)):
        wo = dir_at(c, 0.4)
        count = 200_000
        wi, pdf, weight = out(count, wp.vec3), out(count, float), out(count, wp.vec3)
        u = arr(np.random.default_rng(14 + k).random((count, 3)), wp.vec3)
        wp.launch(k_preview_sample, count, [mat, wp.vec3(0, 0, 1), wp.vec3(*wo), u, wi, pdf, weight], device=DEV)
        p = pdf.numpy()
        # the returned pdf is preview_pdf at the returned direction
        d = wi.numpy().astype(np.float64)
        _, pdf_check = eval_preview(m, np.array([[0, 0, 1.0]]), np.broadcast_to(wo, d.shape), d)
        np.testing.assert_allclose(p, pdf_check, rtol=1e-5, atol=1e-8)

        def pdf_fn(dirs, wo=wo):
            return eval_preview(m, np.array([[0, 0, 1.0]]), np.broadcast_to(wo, dirs.shape), dirs)[1]

        cells = cell_integrals(pdf_fn)
        pval = chi2_pvalue(d, p > 0, cells)
        assert pval > 0.01, (c, pval)
