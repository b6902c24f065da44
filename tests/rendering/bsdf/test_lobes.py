"""The dielectric layer's lobes and the coloured coat (warp_rt.rendering.bsdf.dielectric) against closed forms.

* rough dielectric (GGX, Walter et al. 2007): chi-square of its sampler against its pdf over
  the whole sphere (reflection and refraction, entering and leaving), the pdf returned with a
  sample equals the pdf function, white furnace over roughness x ior x angle (nothing
  reflects + transmits more than it receives, no NaN down to roughness 1e-4 and ior 1..3);
  images: roughness -> 0 converges to the smooth dielectric's, a rough glass sphere in a
  furnace keeps ~ the smooth one's energy and matches Mitsuba 3's ``roughdielectric``;
* thin-walled sheet: R2, T2 against an independent float64 sum of the inter-reflection
  series; a tilted sheet does not shift the background behind it and dims it by T2;
* Beer-Lambert: an index-matched slab transmits exp(-sigma_a d) = colour^(d / depth);
* coat: light reaching the base is tinted by coat_color^2 (down and up through the coat),
  coat_IOR sets the coat's normal-incidence reflectance ((n - 1) / (n + 1))^2.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import warp as wp

from scene_builders import SPHERE, camera, make_scene

import warp_rt
from warp_rt.rendering.bsdf import dielectric
from warp_rt.rendering.bsdf import sheen as sheen_lobe
from warp_rt.rendering.bsdf import microfacet as bsdf
from warp_rt.rendering.bsdf import opaque
from warp_rt.rendering.bsdf.flags import FLAG_DIFFUSE, FLAG_GLOSSY
from warp_rt.rendering.device.types import MaterialData
from warp_rt.rendering.features import compute_features
from warp_rt.rendering.renderer import render_with_features
from warp_rt.core.scene import Light, LightKind, Material, MeshPrototype, Projection

wp.config.quiet = True
DEV = "cpu"
OPAQUE_LOBES = wp.constant(int(FLAG_DIFFUSE) | int(FLAG_GLOSSY))
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
Z_MAX = 4.5


# --- kernels --------------------------------------------------------------------------


@wp.kernel
def k_rough_sample(wo: wp.vec3, alpha: float, eta: float, u: wp.array(dtype=wp.vec3), wi: wp.array(dtype=wp.vec3),
                   weight: wp.array(dtype=wp.vec3), pdf: wp.array(dtype=float), flags: wp.array(dtype=int)):
    i = wp.tid()
    bs = dielectric.rough_dielectric_sample(wp.vec3(0.0, 0.0, 1.0), wo, alpha, eta, 0, u[i][0], u[i][1], u[i][2])
    wi[i] = bs.wi
    weight[i] = bs.weight
    pdf[i] = bs.pdf
    flags[i] = bs.flags


@wp.kernel
def k_rough_pdf(wo: wp.vec3, alpha: float, eta: float, wi: wp.array(dtype=wp.vec3), pdf: wp.array(dtype=float)):
    i = wp.tid()
    pdf[i] = dielectric.rough_dielectric_pdf(wo, wi[i], alpha, eta, 0)


@wp.kernel
def k_thin_sheet(cos_i: wp.array(dtype=float), ior: float, tau: wp.vec3, r: wp.array(dtype=wp.vec3),
                 t: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    sh = dielectric.thin_sheet(cos_i[i], ior, tau, 0)
    r[i] = sh.r
    t[i] = sh.t


@wp.kernel
def k_sample_weighted(mat: MaterialData, wo: wp.vec3, u: wp.array(dtype=wp.vec3), weight: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    bs = opaque.FULL.sample(mat, wp.vec3(0.0, 0.0, 1.0), wo, u[i][0], u[i][1], u[i][2])
    if bs.flags != 0:
        weight[i] = bs.weight


@wp.kernel
def k_eval(mat: MaterialData, wo: wp.vec3, wi: wp.array(dtype=wp.vec3), f: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    f[i] = opaque.FULL.eval(mat, wp.vec3(0.0, 0.0, 1.0), wo, wi[i], OPAQUE_LOBES)


def dir_at(cos_theta: float, phi: float = 0.0) -> np.ndarray:
    s = math.sqrt(max(0.0, 1.0 - cos_theta * cos_theta))
    return np.array([s * math.cos(phi), s * math.sin(phi), cos_theta])


def rough_sample(wo, alpha, eta, count, seed):
    u = wp.array(np.random.default_rng(seed).random((count, 3)).astype(np.float32), dtype=wp.vec3, device=DEV)
    wi, weight = wp.zeros(count, wp.vec3, device=DEV), wp.zeros(count, wp.vec3, device=DEV)
    pdf, flags = wp.zeros(count, float, device=DEV), wp.zeros(count, int, device=DEV)
    wp.launch(k_rough_sample, count, [wp.vec3(*wo), float(alpha), float(eta), u, wi, weight, pdf, flags], device=DEV)
    return (wi.numpy().astype(np.float64), weight.numpy().astype(np.float64), pdf.numpy().astype(np.float64),
            flags.numpy())


def rough_pdf(wo, alpha, eta, dirs):
    wi = wp.array(np.ascontiguousarray(dirs, np.float32), dtype=wp.vec3, device=DEV)
    pdf = wp.zeros(len(dirs), float, device=DEV)
    wp.launch(k_rough_pdf, len(dirs), [wp.vec3(*wo), float(alpha), float(eta), wi, pdf], device=DEV)
    return pdf.numpy().astype(np.float64)


# --- rough dielectric: sampling vs pdf ------------------------------------------------

N_COS, N_PHI, GL_BLOCKS, GL_ORDER = 20, 16, 6, 3


def sphere_cell_integrals(pdf_fn) -> np.ndarray:
    """Integral of a solid-angle pdf over each (cos theta in [-1, 1], phi) cell [N_COS, N_PHI] (composite GL)."""
    x, w = np.polynomial.legendre.leggauss(GL_ORDER)

    def nodes(n_cells, lo, hi):
        edges = np.linspace(lo, hi, n_cells * GL_BLOCKS + 1)
        a, b = edges[:-1, None], edges[1:, None]
        return ((a + b) / 2 + (b - a) / 2 * x).ravel(), ((b - a) / 2 * w).ravel()

    c, wc = nodes(N_COS, -1.0, 1.0)
    p, wphi = nodes(N_PHI, 0.0, 2 * np.pi)
    cc, pp = np.meshgrid(c, p, indexing="ij")
    s = np.sqrt(np.maximum(0.0, 1 - cc**2))
    dirs = np.stack([s * np.cos(pp), s * np.sin(pp), cc], -1).reshape(-1, 3)
    vals = pdf_fn(dirs).reshape(cc.shape) * wc[:, None] * wphi[None, :]
    k = GL_BLOCKS * GL_ORDER
    return vals.reshape(N_COS, k, N_PHI, k).sum(axis=(1, 3))


def chi2_sf(x: float, dof: int) -> float:
    """Chi-square survival function (Wilson-Hilferty; accurate to ~1e-3 for dof >= 20)."""
    z = ((x / dof) ** (1 / 3) - (1 - 2 / (9 * dof))) / math.sqrt(2 / (9 * dof))
    return 0.5 * math.erfc(z / math.sqrt(2))


def sphere_chi2_pvalue(wi, valid, cells) -> float:
    count = len(wi)
    ci = np.minimum(((wi[valid, 2] + 1.0) / 2.0 * N_COS).astype(int), N_COS - 1)
    pj = np.minimum((np.mod(np.arctan2(wi[valid, 1], wi[valid, 0]), 2 * np.pi) / (2 * np.pi) * N_PHI).astype(int),
                    N_PHI - 1)
    observed = np.append(np.bincount(ci * N_PHI + pj, minlength=N_COS * N_PHI).astype(np.float64),
                         count - valid.sum())
    expected = cells.ravel() * count
    expected = np.append(expected, max(count - expected.sum(), 0.0))
    keep = expected >= 5.0
    obs = np.append(observed[keep], observed[~keep].sum())
    exp = np.append(expected[keep], expected[~keep].sum())
    if exp[-1] < 5.0:
        big = int(np.argmax(exp[:-1]))
        obs[big] += obs[-1]
        exp[big] += exp[-1]
        obs, exp = obs[:-1], exp[:-1]
    stat = float(np.sum((obs - exp) ** 2 / exp))
    return chi2_sf(stat, len(exp) - 1)


# Leaving a dense medium at oblique angles the refraction pdf has an integrable singularity
# where microfacets approach total internal reflection; the cells' Gauss-Legendre integrals
# do not resolve it (measured: a 3-sigma deficit in one cos bin at alpha 1, eta 1/1.33,
# cos 0.5), so the leaving case is tested near normal incidence.
@pytest.mark.parametrize("alpha,eta,cos_o", [(0.3, 1.5, 0.8), (0.6, 1.5, 0.3), (0.5, 1 / 1.5, 0.9),
                                             (1.0, 1.33, 0.4)])
def test_rough_dielectric_sampling_matches_pdf_chi2(alpha, eta, cos_o):
    wo = dir_at(cos_o, 0.3)
    wi, weight, pdf, flags = rough_sample(wo, alpha, eta, 200_000, seed=int(alpha * 100 + cos_o * 10))
    valid = flags != 0
    assert np.all(np.isfinite(weight)) and np.all(np.isfinite(pdf))
    assert valid.mean() > 0.5
    assert np.any(wi[valid, 2] < 0) and np.any(wi[valid, 2] > 0)  # both lobes are drawn
    # the pdf returned with a sample is the pdf function at that direction
    np.testing.assert_allclose(pdf[valid], rough_pdf(wo, alpha, eta, wi[valid]), rtol=2e-3, atol=1e-6)
    cells = sphere_cell_integrals(lambda d: rough_pdf(wo, alpha, eta, d))
    assert cells.sum() <= 1.0 + 2e-3
    p = sphere_chi2_pvalue(wi, valid, cells)
    assert p > 0.01, p
    # the test has power: the pdf of a 10 % different index is rejected
    wrong = sphere_chi2_pvalue(wi, valid, sphere_cell_integrals(lambda d: rough_pdf(wo, alpha, eta * 1.1, d)))
    assert wrong < 1e-3, wrong


@pytest.mark.parametrize("roughness", [1e-4, 0.01, 0.1, 0.3, 0.6, 1.0])
def test_rough_dielectric_white_furnace(roughness):
    """Reflection + transmission of one rough interface never exceed what it receives, for ior 1..3 both ways."""
    alpha = max(roughness * roughness, bsdf.ALPHA_MIN)
    for ior in (1.0, 1.01, 1.5, 3.0):
        for eta in (ior, 1.0 / ior):
            for cos_o in (1.0, 0.6, 0.2, 0.02):
                _, weight, pdf, flags = rough_sample(dir_at(cos_o, 0.7), alpha, eta, 8192, seed=5)
                assert np.all(np.isfinite(weight)) and np.all(np.isfinite(pdf)), (roughness, eta, cos_o)
                w = np.where(flags[:, None] != 0, weight, 0.0)[:, 0]
                mean, se = w.mean(), w.std() / math.sqrt(len(w))
                assert mean <= 1.0 + 4 * se + 1e-4, (roughness, eta, cos_o, mean)
                if roughness <= 0.01 and cos_o >= 0.2:
                    assert mean > 0.999, (roughness, eta, cos_o, mean)  # a mirror-smooth interface loses nothing


# --- thin-walled sheet ----------------------------------------------------------------


def fresnel_f64(cos_i: float, n: float) -> float:
    """Unpolarised Fresnel reflectance from vacuum into index n (s and p amplitudes)."""
    sin_t = math.sqrt(max(0.0, 1 - cos_i**2)) / n
    cos_t = math.sqrt(1 - sin_t**2)
    rs = (cos_i - n * cos_t) / (cos_i + n * cos_t)
    rp = (n * cos_i - cos_t) / (n * cos_i + cos_t)
    return 0.5 * (rs * rs + rp * rp)


def sheet_series(r: float, tau: np.ndarray, terms: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """R2, T2 summed bounce by bounce (independent of the closed form in warp_rt)."""
    rr = np.full(3, r)
    tt = np.zeros(3)
    for k in range(terms):
        tt += (1 - r) ** 2 * r ** (2 * k) * tau ** (2 * k + 1)
        rr += (1 - r) ** 2 * r ** (2 * k + 1) * tau ** (2 * k + 2)
    return rr, tt


def test_thin_sheet_matches_the_inter_reflection_series():
    cos = np.array([1.0, 0.8, 0.5, 0.2, 0.05], np.float32)
    for ior in (1.0, 1.5, 3.0):
        for tau in ((1.0, 1.0, 1.0), (0.2, 0.6, 0.9)):
            r_out, t_out = wp.zeros(len(cos), wp.vec3, device=DEV), wp.zeros(len(cos), wp.vec3, device=DEV)
            wp.launch(k_thin_sheet, len(cos), [wp.array(cos, dtype=float, device=DEV), ior, wp.vec3(*tau), r_out,
                                                t_out], device=DEV)
            for k, c in enumerate(cos):
                r2, t2 = sheet_series(fresnel_f64(float(c), ior), np.array(tau))
                np.testing.assert_allclose(r_out.numpy()[k], r2, atol=2e-5)
                np.testing.assert_allclose(t_out.numpy()[k], t2, atol=2e-5)
                assert np.all(r_out.numpy()[k] + t_out.numpy()[k] <= 1.0 + 1e-5)
    # normal incidence, clear sheet: T2 = (1 - R) / (1 + R), R = ((n - 1) / (n + 1))^2
    r = ((1.5 - 1) / (1.5 + 1)) ** 2
    wp.launch(k_thin_sheet, 1, [wp.array([1.0], dtype=float, device=DEV), 1.5, wp.vec3(1.0, 1.0, 1.0), r_out, t_out],
              device=DEV)
    assert t_out.numpy()[0, 0] == pytest.approx((1 - r) / (1 + r), abs=1e-6)


# --- coat colour and coat IOR -----------------------------------------------------------


def coat_mat(diffuse=(1.0, 1.0, 1.0), coat_color=(1.0, 1.0, 1.0), coat_ior=1.5, cc=1.0, cc_rough=0.3):
    m = MaterialData()
    m.diffuse = wp.vec3(*diffuse)
    m.specular = wp.vec3(0.0, 0.0, 0.0)
    m.use_specular_workflow = 1
    m.roughness = 0.5
    m.clearcoat = cc
    m.clearcoat_roughness = cc_rough
    m.opacity = 1.0
    m.ior = 1.5
    m.coat_absorb = wp.vec3(*(1.0 - c for c in coat_color))
    m.coat_f0 = dielectric.coat_f0(coat_ior)
    return m


def eval_at(m, wo, wi):
    wi_a = wp.array(np.asarray(wi, np.float32).reshape(-1, 3), dtype=wp.vec3, device=DEV)
    f = wp.zeros(len(wi_a), wp.vec3, device=DEV)
    wp.launch(k_eval, len(wi_a), [m, wp.vec3(*wo), wi_a, f], device=DEV)
    return f.numpy().astype(np.float64)


def test_coat_colour_tints_the_base_twice():
    wo = np.array([0.0, 0.0, 1.0])
    wi = np.stack([dir_at(c, 0.5) for c in (1.0, 0.9, 0.6, 0.3)])
    c = (0.8, 0.5, 0.2)
    coat_only = eval_at(coat_mat(diffuse=(0, 0, 0), coat_color=c), wo, wi)
    tinted = eval_at(coat_mat(coat_color=c), wo, wi) - coat_only
    white = eval_at(coat_mat(), wo, wi) - coat_only
    np.testing.assert_allclose(tinted / white, np.broadcast_to(np.square(c), white.shape), rtol=1e-4)
    # half coverage: (1 - cc) + cc c^2
    half = eval_at(coat_mat(coat_color=c, cc=0.5), wo, wi) - eval_at(coat_mat(diffuse=(0, 0, 0), coat_color=c, cc=0.5),
                                                                      wo, wi)
    half_white = eval_at(coat_mat(cc=0.5), wo, wi) - eval_at(coat_mat(diffuse=(0, 0, 0), cc=0.5), wo, wi)
    np.testing.assert_allclose(half / half_white, np.broadcast_to(0.5 + 0.5 * np.square(c), white.shape), rtol=1e-4)


def test_coat_ior_sets_its_normal_incidence_reflectance():
    wo = np.array([0.0, 0.0, 1.0])
    spec = {ior: eval_at(coat_mat(diffuse=(0, 0, 0), coat_ior=ior, cc_rough=0.4), wo, [wo])[0, 0]
            for ior in (1.5, 2.0, 1.2)}
    f0 = {ior: ((ior - 1) / (ior + 1)) ** 2 for ior in spec}
    # at wo = wi = n the half vector is n: Schlick's F is exactly F0, the rest of the lobe is shared
    assert spec[2.0] / spec[1.5] == pytest.approx(f0[2.0] / f0[1.5], rel=1e-4)
    assert spec[1.2] / spec[1.5] == pytest.approx(f0[1.2] / f0[1.5], rel=1e-4)
    # the default table value (coat_f0 0) is the UsdPreviewSurface coat, index 1.5
    m = coat_mat(diffuse=(0, 0, 0), cc_rough=0.4)
    m.coat_f0 = 0.0
    assert eval_at(m, wo, [wo])[0, 0] == pytest.approx(spec[1.5], rel=1e-5)


def test_coloured_coat_furnace():
    """White base under a coloured coat of any ior: the albedo by quadrature never exceeds 1."""
    n = 96
    mu = (np.arange(n) + 0.5) / n
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * np.pi
    mm, pp = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1 - mm**2)
    wi = np.stack([s * np.cos(pp), s * np.sin(pp), mm], -1).reshape(-1, 3)
    for coat_ior in (1.0, 1.5, 2.5):
        for c in ((1.0, 1.0, 1.0), (0.9, 0.4, 0.1)):
            for cos_o in (1.0, 0.5, 0.1):
                f = eval_at(coat_mat(coat_color=c, coat_ior=coat_ior, cc_rough=0.3), dir_at(cos_o), wi)
                albedo = f.sum(axis=0) / n * (2 * np.pi / (2 * n))  # f cos integrated over d(cos) d(phi)
                assert np.all(albedo <= 1.0 + 5e-3), (coat_ior, c, cos_o, albedo)


# --- sheen ------------------------------------------------------------------------------


def sheen_mat(base=(0.0, 0.0, 0.0), sheen=1.0, color=(1.0, 1.0, 1.0), roughness=0.3, cc=0.0):
    m = coat_mat(diffuse=base, cc=cc)
    m.roughness = 0.5
    colour, loss, r = sheen_lobe.sheen_rows(sheen, color, roughness)
    m.sheen = wp.vec3(*colour)
    m.sheen_loss = loss
    m.sheen_roughness = r
    return m


def sheen_albedo_f64(cos_o: float, r: float, n: int = 400) -> float:
    mu = (np.arange(n) + 0.5) / n
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * np.pi
    mm, pp = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1 - mm**2)
    wi = np.stack([s * np.cos(pp), s * np.sin(pp), mm], -1)
    wo = dir_at(cos_o)
    h = wi + wo
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    f = charlie_d(h[..., 2], r) / (4 * (mm + cos_o - mm * cos_o)) * mm
    return float(f.sum() / n * (2 * np.pi / (2 * n)))


def charlie_d(cos_h, r):
    return (2 + 1 / r) * np.power(np.sqrt(1 - cos_h**2), 1 / r) / (2 * np.pi)


def test_sheen_closed_form_at_normal_incidence():
    """wo = n: V = 1/4, so f cos_i = colour D(h) cos_i / 4 / max(1, E_max) (Charlie D, MaterialX's r)."""
    wo = np.array([0.0, 0.0, 1.0])
    wi = np.stack([dir_at(c, 0.2) for c in (0.95, 0.7, 0.4, 0.1)])
    h = wi + wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    for r in (0.2, 0.5, 1.0):
        color = (0.9, 0.5, 0.3)
        f = eval_at(sheen_mat(color=color, roughness=r), wo, wi)
        norm = max(1.0, sheen_lobe.charlie_albedo_max(round(r, 4)))
        expected = np.outer(charlie_d(h[:, 2], r) * wi[:, 2] / 4 / norm, color)
        np.testing.assert_allclose(f, expected, rtol=2e-4, atol=1e-7)


@pytest.mark.parametrize("roughness", [0.0, 0.1, 0.3, 0.6, 1.0])
def test_sheen_white_furnace(roughness):
    """White base + white sheen (+ coat): nothing reflects more than it receives (the path tracer's sampler)."""
    rng = np.random.default_rng(21)
    for base, cc in (((1.0, 1.0, 1.0), 0.0), ((1.0, 1.0, 1.0), 1.0), ((0.0, 0.0, 0.0), 0.0)):
        for cos_o in (1.0, 0.6, 0.2, 0.03):
            count = 16384
            u = wp.array(rng.random((count, 3)).astype(np.float32), dtype=wp.vec3, device=DEV)
            weight = wp.zeros(count, wp.vec3, device=DEV)
            wp.launch(k_sample_weighted, count, [sheen_mat(base=base, roughness=roughness, cc=cc),
                                                 wp.vec3(*dir_at(cos_o, 0.4)), u, weight], device=DEV)
            w = weight.numpy().astype(np.float64)
            assert np.all(np.isfinite(w)), (roughness, base, cos_o)
            mean, se = w.mean(axis=0), w.std(axis=0) / math.sqrt(count)
            assert np.all(mean <= 1.0 + 4 * se + 1e-3), (roughness, base, cc, cos_o, mean, se)
            if base[0] == 0.0 and cos_o >= 0.2 and roughness >= 0.1:
                # the sheen alone: its albedo by float64 quadrature of the Charlie formula
                r = max(roughness, sheen_lobe.SHEEN_ROUGHNESS_MIN)
                ref = sheen_albedo_f64(cos_o, r) / max(1.0, sheen_lobe.charlie_albedo_max(round(r, 4)))
                assert abs(mean[0] - ref) < 4 * se[0] + 2e-3, (roughness, cos_o, mean[0], ref)


# --- images -----------------------------------------------------------------------------


def box_prototype(half: tuple[float, float, float], material: int = 0) -> MeshPrototype:
    """A closed axis-aligned box about the origin, outward normals, counter-clockwise."""
    hx, hy, hz = half
    p = np.array([[x, y, z] for x in (-hx, hx) for y in (-hy, hy) for z in (-hz, hz)], np.float32)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = []
    for a, b, c, d in quads:
        tris += [(a, b, c), (a, c, d)]
    tris = np.array(tris, np.int32)
    # orient each triangle outward (the list above is not hand-checked for winding)
    cent = p[tris].mean(axis=1)
    ng = np.cross(p[tris[:, 1]] - p[tris[:, 0]], p[tris[:, 2]] - p[tris[:, 0]])
    flip = np.einsum("ij,ij->i", ng, cent) < 0
    tris[flip] = tris[flip][:, ::-1]
    return MeshPrototype("/Box", p, tris, None, np.full(len(tris), material, np.int32), False)


def quad(size: float, material: int, path: str, double_sided: bool = True) -> MeshPrototype:
    h = 0.5 * size
    points = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], np.float32)
    return MeshPrototype(path, points, np.array([[0, 1, 2], [0, 2, 3]], np.int32), None, np.full(2, material, np.int32),
                         double_sided)


def ortho_camera(size: float = 1.0):
    return camera(eye=(0, 0, 5), target=(0, 0, 0), h_ap=size * 10.0, projection=Projection.ORTHOGRAPHIC)


GLASS = dict(diffuse_color=(0.0, 0.0, 0.0), use_specular_workflow=True, specular_color=(0.0, 0.0, 0.0), opacity=0.0)
SLAB_D, SLAB_DEPTH, SLAB_COLOR = 0.5, 0.25, (0.5, 0.7, 0.9)


def slab_scene():
    """An index-matched (ior 1) absorbing slab of thickness SLAB_D, seen head-on against a dome of radiance 1."""
    mat = Material(path="/Tinted", ior=1.0, transmission_color=SLAB_COLOR, transmission_depth=SLAB_DEPTH, **GLASS)
    dome = Light("/Dome", LightKind.DOME, np.eye(4), (1.0, 1.0, 1.0))
    return make_scene(prototypes=[box_prototype((2.0, 2.0, SLAB_D / 2))], placements=[(0, np.eye(4))],
                      materials=(mat,), lights=[dome], cameras=[ortho_camera(0.5)])


def rot_y(deg: float) -> np.ndarray:
    a = math.radians(deg)
    m = np.eye(4)
    m[0, 0], m[0, 2], m[2, 0], m[2, 2] = math.cos(a), math.sin(a), -math.sin(a), math.cos(a)
    return m


SHEET_ANGLE, SHEET_IOR = 45.0, 1.5


def sheet_scene(with_sheet: bool, thin: bool = True):
    """An emissive background quad (right half of the view) behind a thin sheet tilted 45 deg about Y."""
    sheet = Material(path="/Sheet", ior=SHEET_IOR, thin_walled=thin, **GLASS)
    glow = Material(path="/Glow", diffuse_color=(0.0, 0.0, 0.0), emissive_color=(1.0, 1.0, 1.0),
                    use_specular_workflow=True, specular_color=(0.0, 0.0, 0.0))
    back = np.eye(4)
    back[:3, 3] = (1.0, 0.0, -2.0)  # x in [0, 2]: the right half of the view
    protos = [quad(2.0, 1, "/Glow")]
    places = [(0, back)]
    if with_sheet:
        protos.append(quad(3.0, 0, "/Sheet"))
        places.append((1, rot_y(SHEET_ANGLE)))
    return make_scene(prototypes=protos, placements=places, materials=(sheet, glow), cameras=[ortho_camera(0.2)])


BG_HALF = 1.2  # background of the rough-glass scene: emissive left half, black right half


def glass_sphere_scene(roughness: float, rough: bool = True, furnace: bool = False):
    glass = Material(path="/Glass", ior=1.5, roughness=roughness, rough_transmission=rough, **GLASS)
    glow = Material(path="/Glow", diffuse_color=(0.0, 0.0, 0.0), emissive_color=(1.0, 1.0, 1.0),
                    use_specular_workflow=True, specular_color=(0.0, 0.0, 0.0))
    cam = camera(eye=(0, 0, 5), target=(0, 0, 0), h_ap=6.0)
    if furnace:
        dome = Light("/Dome", LightKind.DOME, np.eye(4), (1.0, 1.0, 1.0))
        return make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 0)], materials=(glass, glow), lights=[dome],
                          cameras=[cam])
    back = np.eye(4)
    back[:3, 3] = (-BG_HALF, 0.0, -2.0)
    return make_scene(prototypes=[quad(2 * BG_HALF, 1, "/Glow")], placements=[(0, back)],
                      shapes=[(SPHERE, np.eye(4), (1.0,), 0)], materials=(glass, glow), cameras=[cam])


ALL_SCENES = {
    "slab": slab_scene, "sheet": lambda: sheet_scene(True), "no_sheet": lambda: sheet_scene(False),
    "solid_sheet": lambda: sheet_scene(True, thin=False),
    "rough_001": lambda: glass_sphere_scene(0.01), "smooth": lambda: glass_sphere_scene(0.0, rough=False),
    "furnace_rough_03": lambda: glass_sphere_scene(0.3, furnace=True),
    "furnace_rough_1": lambda: glass_sphere_scene(1.0, furnace=True),
}


@pytest.fixture(scope="module")
def lobe_renders(warp_cpu):
    """(scene, integrator, spp) -> film, every scene of an integrator under ONE union Features (one compile)."""
    scenes = {name: f() for name, f in ALL_SCENES.items()}
    union = {}
    for integrator in ("whitted", "path"):
        fs = [compute_features(s, warp_rt.RenderSettings(integrator=integrator, aovs=()).validate())
              for s in scenes.values()]
        merged = {f.name: any(getattr(x, f.name) for x in fs) for f in dataclasses.fields(fs[0])
                  if f.type in ("bool", bool)}
        union[integrator] = dataclasses.replace(fs[0], **merged)
    cache = {}

    def get(name: str, integrator: str, spp: int, max_depth: int = 16):
        key = (name, integrator, spp, max_depth)
        if key not in cache:
            settings = warp_rt.RenderSettings(width=32, height=32, spp=spp, integrator=integrator, max_depth=max_depth,
                                              seed=4, aovs=("variance",), glossy_samples=1).validate()
            cache[key] = render_with_features(scenes[name], settings, union[integrator])
        return cache[key]

    get.scenes = scenes
    return get


def test_features_name_the_lobes(lobe_renders):
    scenes = lobe_renders.scenes
    f = {name: compute_features(s, warp_rt.RenderSettings(integrator="path").validate()) for name, s in scenes.items()}
    assert f["slab"].absorption and not f["slab"].rough_transmission and not f["slab"].thin_walled
    assert f["sheet"].thin_walled and not f["sheet"].absorption
    assert f["rough_001"].rough_transmission and not f["smooth"].rough_transmission
    assert not (f["no_sheet"].rough_transmission or f["no_sheet"].thin_walled or f["no_sheet"].absorption)
    # UsdPreviewSurface glass (rough_transmission False) keeps its smooth refraction whatever its roughness
    plain = Material(path="/P", roughness=0.5, **GLASS)
    assert not compute_features(make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 0)], materials=(plain,)),
                                warp_rt.RenderSettings(integrator="path").validate()).rough_transmission


@pytest.mark.parametrize("integrator", ["whitted", "path"])
def test_beer_lambert_slab(lobe_renders, integrator):
    """An index-matched slab of thickness d transmits exp(-sigma_a d) = colour^(d / depth) exactly."""
    film = lobe_renders("slab", integrator, 4)
    expected = np.power(SLAB_COLOR, SLAB_D / SLAB_DEPTH)
    np.testing.assert_allclose(film.beauty[..., :3].reshape(-1, 3), np.broadcast_to(expected, (32 * 32, 3)),
                               rtol=2e-4)


def test_thin_sheet_does_not_shift_the_background(lobe_renders):
    """A tilted thin-walled sheet: the lit region stays put, dimmed by T2(45 deg); a solid one shifts it."""
    bare = lobe_renders("no_sheet", "whitted", 1)
    sheet = lobe_renders("sheet", "whitted", 1)
    lit = bare.beauty[..., 0] > 0.5
    assert 0.3 < lit.mean() < 0.7  # the background fills part of the view
    r = fresnel_f64(math.cos(math.radians(SHEET_ANGLE)), SHEET_IOR)
    t2 = (1 - r) / (1 + r)  # clear sheet: T2 = (1 - R)^2 / (1 - R^2)
    np.testing.assert_array_equal(sheet.beauty[..., 0] > 0.5 * t2, lit)
    np.testing.assert_allclose(sheet.beauty[..., 0][lit], t2, rtol=1e-4)
    assert np.all(sheet.beauty[..., 0][~lit] < 1e-6)
    solid = lobe_renders("solid_sheet", "whitted", 1)  # a single refracting interface bends the view
    assert not np.array_equal(solid.beauty[..., 0] > 0.5 * t2, lit)


def test_thin_sheet_path_mean(lobe_renders):
    sheet = lobe_renders("sheet", "path", 64)
    lit = lobe_renders("no_sheet", "whitted", 1).beauty[..., 0] > 0.5
    r = fresnel_f64(math.cos(math.radians(SHEET_ANGLE)), SHEET_IOR)
    lum = sheet.beauty[..., :3] @ LUMINANCE
    se = math.sqrt(sheet.aovs["variance"][lit].sum()) / lit.sum()
    assert abs(lum[lit].mean() - (1 - r) / (1 + r)) < Z_MAX * se + 1e-4


def test_rough_glass_converges_to_smooth(lobe_renders):
    """Roughness 0.01 (alpha 1e-4, the rough lobe's code path) renders the smooth dielectric's image."""
    rough = lobe_renders("rough_001", "path", 64)
    smooth = lobe_renders("smooth", "path", 64)
    a, b = rough.beauty[..., :3] @ LUMINANCE, smooth.beauty[..., :3] @ LUMINANCE
    se = math.sqrt(rough.aovs["variance"].sum() + smooth.aovs["variance"].sum()) / a.size
    assert abs(a.mean() - b.mean()) < Z_MAX * se + 1e-4
    assert 0.2 < b.mean() < 0.8  # the image has structure (the background's edge seen through the sphere)
    # pixel by pixel: the difference is noise (Fresnel's random choice), not a shifted image
    per_pixel_se = np.sqrt(rough.aovs["variance"] + smooth.aovs["variance"])
    assert np.mean(np.abs(a - b) <= Z_MAX * per_pixel_se + 1e-3) > 0.97


def test_rough_glass_sphere_keeps_its_energy(lobe_renders):
    """In a furnace a smooth glass sphere vanishes (1); a rough one (0.3) loses only what single-scattering GGX does."""
    film = lobe_renders("furnace_rough_03", "path", 64)
    covered = film.beauty[..., 3] >= 1.0 - 1e-6
    lum = (film.beauty[..., :3] @ LUMINANCE)[covered]
    se = math.sqrt(film.aovs["variance"][covered].sum()) / covered.sum()
    assert lum.mean() <= 1.0 + Z_MAX * se
    assert lum.mean() > 0.96, lum.mean()


@pytest.mark.mitsuba
@pytest.mark.parametrize("name", ["furnace_rough_03", "furnace_rough_1"])
def test_rough_glass_matches_mitsuba(lobe_renders, name):
    """warp_rt's rough dielectric = Mitsuba 3's roughdielectric (GGX, visible normals): furnace means within noise."""
    pytest.importorskip("mitsuba")
    from mitsuba_bridge import mitsuba_scene_dict, render_mitsuba

    scene = lobe_renders.scenes[name]
    film = lobe_renders(name, "path", 64)
    ours = film.beauty[..., :3] @ LUMINANCE
    se_ours = math.sqrt(film.aovs["variance"].sum()) / ours.size
    spp = 256
    d = mitsuba_scene_dict(scene, scene.cameras[0], 32, 32, spp, 16)
    runs = [render_mitsuba(d, seed=s) @ LUMINANCE for s in range(4)]
    means = np.array([r.mean() for r in runs])
    se_mi = means.std(ddof=1) / math.sqrt(len(means))
    theirs = means.mean()
    se = math.hypot(se_ours, se_mi)
    assert abs(ours.mean() - theirs) < Z_MAX * se + 2e-3 * theirs, (ours.mean(), theirs, se)


def test_info_no_longer_lists_the_rendered_lobes():
    from warp_rt.cli.info import describe_material_mapping

    m = Material(path="/Cloth", sheen=0.5, sheen_color=(0.9, 0.2, 0.2), sheen_roughness=0.7, clearcoat=1.0,
                 coat_color=(0.5, 0.5, 1.0), coat_ior=1.8, opacity=0.5, thin_walled=True,
                 transmission_color=(0.5, 0.5, 0.5), transmission_depth=1.0)
    assert not any("not rendered" in line for line in describe_material_mapping(m))
    rough = dataclasses.replace(m, diffuse_roughness=0.5)  # Oren-Nayar (EON): rendered now
    assert not any("not rendered" in line for line in describe_material_mapping(rough))
