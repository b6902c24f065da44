"""The layered BSDF of warp_rt.rendering.bsdf.layered and the Oren-Nayar lobe (warp_rt.rendering.bsdf.oren_nayar).

* EON (energy-preserving Oren-Nayar, Portsmouth et al. 2025): roughness 0 is exactly the Lambert
  kernel's value (same bits, the lobe compiled in or not); the Warp lobe equals an independent
  float64 transcription; a white EON lobe reflects 1 at every view angle (the point of the
  model), a grey one less, and with the specular coupling nothing reflects more than it receives
  (renders: tests/rendering/test_known_answers.py ``rough_diffuse_furnace``);
* the layered BSDF (opaque lobes + rough GGX dielectric, opacity 0.5): chi-square of ``sample``
  against ``pdf`` over the whole sphere, the pdf returned with a sample equals ``pdf`` and
  ``eval``'s pdf, and ``eval / pdf`` equals the sample's weight;
* the delta split Whitted branches on: weights sum to the layer's Fresnel split;
* Features: sheen, coat_color and oren_nayar are on only for materials that use them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import warp as wp

from tests.rendering.bsdf.test_lobes import dir_at, sphere_cell_integrals, sphere_chi2_pvalue

import warp_rt
from warp_rt.rendering.bsdf import oren_nayar
from warp_rt.rendering.bsdf.flags import FLAG_DELTA_REFLECTION, FLAG_DELTA_TRANSMISSION, FLAG_DIFFUSE, FLAG_GLOSSY
from warp_rt.rendering.bsdf.layered import LOBES_ALL, make_bsdf
from warp_rt.rendering.bsdf.opaque import make_opaque_lobes
from warp_rt.rendering.materials.upload import material_rows
from warp_rt.rendering.device.types import MaterialData, Surface
from warp_rt.rendering.features import Features, compute_features
from warp_rt.core.scene import Material

from scene_builders import SPHERE, camera, make_scene

wp.config.quiet = True
DEV = "cpu"

#: One kernel set for the whole file: every lobe compiled.
FEATURES = Features(integrator="path", specular=True, refraction=True, rough_transmission=True, thin_walled=True,
                    absorption=True, sheen=True, coat_color=True, oren_nayar=True, reflection=True)
LAYERED = make_bsdf(FEATURES)
LAMBERT_ONLY = make_opaque_lobes(Features(specular=True, sheen=True, coat_color=True))  # all but oren_nayar
OPAQUE_LOBES = wp.constant(int(FLAG_DIFFUSE) | int(FLAG_GLOSSY))
ALL = wp.constant(LOBES_ALL)


def row(**kw) -> MaterialData:
    """The device row of a warp_rt.core.scene.Material (through the real upload code)."""
    mat = Material(path="/M", **kw)
    scene = make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 0)], materials=(mat,), cameras=[camera()])
    return material_rows(scene)[0]


@wp.kernel
def k_opaque_eval(mat: MaterialData, wo: wp.vec3, wi: wp.array(dtype=wp.vec3), full: wp.array(dtype=wp.vec3),
                  lambert: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    n = wp.vec3(0.0, 0.0, 1.0)
    full[i] = LAYERED.opaque.eval(mat, n, wo, wi[i], OPAQUE_LOBES)
    lambert[i] = LAMBERT_ONLY.eval(mat, n, wo, wi[i], OPAQUE_LOBES)


@wp.kernel
def k_eon(rho: float, r: float, wo: wp.vec3, wi: wp.array(dtype=wp.vec3), f: wp.array(dtype=float)):
    i = wp.tid()
    v = oren_nayar.eon_f(wp.vec3(rho, rho, rho), r, wo[2], wi[i][2], wp.dot(wo, wi[i]))
    f[i] = v[0] * wp.max(wi[i][2], 0.0)


@wp.kernel
def k_layered_sample(mat: MaterialData, s: Surface, wo: wp.vec3, u: wp.array(dtype=wp.vec4),
                     wi: wp.array(dtype=wp.vec3), weight: wp.array(dtype=wp.vec3), pdf: wp.array(dtype=float),
                     flags: wp.array(dtype=int), eval_f: wp.array(dtype=wp.vec3), eval_pdf: wp.array(dtype=float)):
    i = wp.tid()
    n = wp.vec3(0.0, 0.0, 1.0)
    bs = LAYERED.sample(mat, s, n, wo, u[i][0], u[i][1], u[i][2], u[i][3])
    wi[i] = bs.wi
    weight[i] = bs.weight
    pdf[i] = bs.pdf
    flags[i] = bs.flags
    e = LAYERED.eval(mat, s, n, wo, bs.wi, ALL)
    eval_f[i] = e.f
    eval_pdf[i] = e.pdf


@wp.kernel
def k_layered_pdf(mat: MaterialData, s: Surface, wo: wp.vec3, wi: wp.array(dtype=wp.vec3),
                  pdf: wp.array(dtype=float)):
    i = wp.tid()
    pdf[i] = LAYERED.pdf(mat, s, wp.vec3(0.0, 0.0, 1.0), wo, wi[i])


@wp.kernel
def k_delta(mat: MaterialData, s: Surface, wo: wp.vec3, out: wp.array(dtype=wp.vec3), flags: wp.array(dtype=int)):
    d = LAYERED.delta(mat, s, wp.vec3(0.0, 0.0, 1.0), wo)
    out[0] = d.reflect_weight
    out[1] = d.transmit_weight
    out[2] = d.reflect_dir
    out[3] = d.transmit_dir
    flags[0] = d.flags


def hemisphere_grid(n: int = 96):
    """Midpoint directions over the upper hemisphere in (cos theta, phi) and their solid-angle weight."""
    mu = (np.arange(n) + 0.5) / n
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * math.pi
    mm, pp = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1 - mm * mm)
    dirs = np.stack([s * np.cos(pp), s * np.sin(pp), mm], -1).reshape(-1, 3)
    return dirs, (1.0 / n) * (2 * math.pi / (2 * n))


def opaque_albedo(mat: MaterialData, cos_o: float) -> tuple[float, np.ndarray, np.ndarray]:
    dirs, dw = hemisphere_grid()
    wi = wp.array(dirs.astype(np.float32), dtype=wp.vec3, device=DEV)
    full, lam = wp.zeros(len(dirs), wp.vec3, device=DEV), wp.zeros(len(dirs), wp.vec3, device=DEV)
    wp.launch(k_opaque_eval, len(dirs), [mat, wp.vec3(*dir_at(cos_o, 0.4)), wi, full, lam], device=DEV)
    return float(full.numpy()[:, 0].sum() * dw), full.numpy(), lam.numpy()


LAMBERT = dict(use_specular_workflow=True, specular_color=(0.0, 0.0, 0.0), roughness=1.0)


# --- Oren-Nayar (EON) ---------------------------------------------------------------------


def test_oren_nayar_roughness_zero_is_exactly_lambert():
    """diffuse_roughness 0 with the EON lobe compiled gives the Lambert kernel's bits."""
    for kw in (LAMBERT, dict(roughness=0.4), dict(clearcoat=1.0, sheen=0.5)):
        m = row(diffuse_color=(0.7, 0.5, 0.3), diffuse_roughness=0.0, **kw)
        for cos_o in (1.0, 0.5, 0.1):
            _, full, lam = opaque_albedo(m, cos_o)
            assert np.array_equal(full, lam), (kw, cos_o)
    # and the EON formula itself at r = 0 is rho / pi (A = 1, f_ms = 0)
    dirs, _ = hemisphere_grid(8)
    f = wp.zeros(len(dirs), float, device=DEV)
    wo = dir_at(0.6, 0.0)
    wp.launch(k_eon, len(dirs), [0.6, 0.0, wp.vec3(*wo), wp.array(dirs.astype(np.float32), dtype=wp.vec3,
                                                                        device=DEV), f], device=DEV)
    np.testing.assert_allclose(f.numpy(), 0.6 / math.pi * dirs[:, 2], rtol=1e-6)


@pytest.mark.parametrize("r", [0.2, 0.6, 1.0])
def test_oren_nayar_matches_float64_transcription(r):
    rng = np.random.default_rng(int(r * 10))
    dirs = rng.normal(size=(400, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    dirs[:, 2] = np.abs(dirs[:, 2]) + 1e-3
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    for cos_o in (0.95, 0.5, 0.15):
        wo = dir_at(cos_o, 1.1)
        f = wp.zeros(len(dirs), float, device=DEV)
        wp.launch(k_eon, len(dirs), [0.7, r, wp.vec3(*wo), wp.array(dirs.astype(np.float32), dtype=wp.vec3,
                                                                          device=DEV), f], device=DEV)
        expect = oren_nayar.eon_fcos_np(0.7, r, wo[None, :], dirs)
        np.testing.assert_allclose(f.numpy(), expect, rtol=2e-4, atol=1e-6)
    # rough diffuse is not Lambert: back-scattering brightens at grazing view, r = 1
    wo = dir_at(0.2, 0.0)
    back, fwd = np.array([wo]), np.array([[-wo[0], -wo[1], wo[2]]])
    if r == 1.0:
        assert oren_nayar.eon_fcos_np(0.7, r, wo, back)[0] > 1.3 * oren_nayar.eon_fcos_np(0.7, r, wo, fwd)[0]


@pytest.mark.parametrize("r", [0.25, 0.5, 1.0])
def test_oren_nayar_white_furnace(r):
    """A white EON lobe reflects what it receives at every view angle; grey and coupled lobes reflect less."""
    white = row(diffuse_color=(1.0, 1.0, 1.0), diffuse_roughness=r, **LAMBERT)
    for cos_o in (1.0, 0.7, 0.4, 0.15, 0.05):
        a, _, _ = opaque_albedo(white, cos_o)
        assert a == pytest.approx(1.0, abs=4e-3), (r, cos_o, a)  # energy-preserving (midpoint quadrature error)
    grey = row(diffuse_color=(0.5, 0.5, 0.5), diffuse_roughness=r, **LAMBERT)
    plastic = row(diffuse_color=(1.0, 1.0, 1.0), diffuse_roughness=r, roughness=0.3, ior=1.5)
    for cos_o in (1.0, 0.4, 0.1):
        a, _, _ = opaque_albedo(grey, cos_o)
        assert 0.4 < a < 0.5 + 1e-3, (r, cos_o, a)
        a, _, _ = opaque_albedo(plastic, cos_o)
        assert a <= 1.0 + 5e-3, (r, cos_o, a)


# --- the layered BSDF: sampling against pdf and eval ------------------------------------------


def surface(front: int) -> Surface:
    s = Surface()
    s.front = front
    s.ng = wp.vec3(0.0, 0.0, 1.0) if front else wp.vec3(0.0, 0.0, -1.0)
    return s


@pytest.mark.parametrize("front,cos_o", [(1, 0.8), (1, 0.3), (0, 0.9)])
def test_layered_sample_matches_pdf_and_eval(front, cos_o):
    mat = row(diffuse_color=(0.6, 0.5, 0.4), roughness=0.4, opacity=0.5, rough_transmission=True, ior=1.5,
              diffuse_roughness=0.5, sheen=0.3, clearcoat=0.5, clearcoat_roughness=0.2, coat_color=(0.9, 0.8, 1.0))
    s = surface(front)
    wo = dir_at(cos_o, 0.3)
    count = 400_000  # (seeds fixed; at 400k the leaving case gives p ~ 0.7, no resolution limit)
    u = wp.array(np.random.default_rng(1 + front * 10 + int(cos_o * 10)).random((count, 4)).astype(np.float32),
                 dtype=wp.vec4, device=DEV)
    arrs = [wp.zeros(count, t, device=DEV) for t in (wp.vec3, wp.vec3, float, int, wp.vec3, float)]
    wp.launch(k_layered_sample, count, [mat, s, wp.vec3(*wo), u, *arrs], device=DEV)
    wi, weight, pdf, flags, ef, epdf = (a.numpy().astype(np.float64) for a in arrs)
    flags = flags.astype(int)
    valid = flags != 0
    assert valid.mean() > 0.8
    assert np.all(np.isfinite(weight)) and np.all(np.isfinite(pdf))
    assert set(np.unique(flags[valid])) >= {int(FLAG_DIFFUSE), int(FLAG_GLOSSY), 16}  # 16: GLOSSY_TRANSMISSION
    # the pdf returned with a sample is eval's pdf, and eval / pdf is the weight
    np.testing.assert_allclose(pdf[valid], epdf[valid], rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(weight[valid], ef[valid] / epdf[valid, None], rtol=1e-4, atol=1e-6)

    def pdf_fn(d, m=mat):
        a = wp.array(np.ascontiguousarray(d, np.float32), dtype=wp.vec3, device=DEV)
        out = wp.zeros(len(d), float, device=DEV)
        wp.launch(k_layered_pdf, len(d), [m, s, wp.vec3(*wo), a, out], device=DEV)
        return out.numpy().astype(np.float64)

    cells = sphere_cell_integrals(pdf_fn)
    assert cells.sum() <= 1.0 + 2e-3
    p = sphere_chi2_pvalue(wi, valid, cells)
    assert p > 0.01, p
    # power: the pdf of another material (opacity 0.3) is rejected
    other = row(diffuse_color=(0.6, 0.5, 0.4), roughness=0.4, opacity=0.3, rough_transmission=True, ior=1.5)
    wrong = sphere_chi2_pvalue(wi, valid, sphere_cell_integrals(lambda d: pdf_fn(d, other)))
    assert wrong < 1e-3, wrong


def test_layered_white_furnace_rough_glass_and_opaque():
    """Sampled albedo (mean weight) of the two-layer mixture never exceeds 1 (a clear rough glass ~ 1)."""
    for kw in (dict(diffuse_color=(1.0, 1.0, 1.0), roughness=0.3, opacity=0.5, rough_transmission=True),
               dict(diffuse_color=(0.0, 0.0, 0.0), roughness=0.05, opacity=0.0, rough_transmission=True),
               dict(diffuse_color=(1.0, 1.0, 1.0), diffuse_roughness=1.0, roughness=0.5, sheen=1.0, clearcoat=1.0)):
        mat = row(**kw)
        for front in (1, 0):
            for cos_o in (1.0, 0.5, 0.1):
                count = 40_000
                u = wp.array(np.random.default_rng(7).random((count, 4)).astype(np.float32), dtype=wp.vec4,
                             device=DEV)
                arrs = [wp.zeros(count, t, device=DEV) for t in (wp.vec3, wp.vec3, float, int, wp.vec3, float)]
                wp.launch(k_layered_sample, count, [mat, surface(front), wp.vec3(*dir_at(cos_o, 0.2)), u, *arrs],
                          device=DEV)
                w = np.where(arrs[3].numpy()[:, None] != 0, arrs[1].numpy(), 0.0).astype(np.float64)[:, 0]
                mean, se = w.mean(), w.std() / math.sqrt(count)
                assert mean <= 1.0 + 4 * se + 2e-3, (kw, front, cos_o, mean)


def test_delta_split_is_the_fresnel_split():
    """Smooth glass, opacity 0.25: reflection + transmission = 1 - opacity (clear), Snell's direction."""
    mat = row(diffuse_color=(0.0, 0.0, 0.0), roughness=0.0, opacity=0.25, ior=1.5, **{"metallic": 0.0})
    out, flags = wp.zeros(4, wp.vec3, device=DEV), wp.zeros(1, int, device=DEV)
    wo = dir_at(0.6, 0.0)
    wp.launch(k_delta, 1, [mat, surface(1), wp.vec3(*wo), out, flags], device=DEV)
    r, t, dr, dt = out.numpy().astype(np.float64)
    assert flags.numpy()[0] == int(FLAG_DELTA_REFLECTION) | int(FLAG_DELTA_TRANSMISSION)
    # the opaque mirror (opacity 0.25, F0 0.04 by Schlick) adds to the dielectric's exact Fresnel reflection
    c, sin_t = 0.6, math.sqrt(1 - 0.36) / 1.5
    ct = math.sqrt(1 - sin_t**2)
    fr = 0.5 * (((1.5 * c - ct) / (1.5 * c + ct)) ** 2 + ((c - 1.5 * ct) / (c + 1.5 * ct)) ** 2)
    schlick = 0.04 + 0.96 * (1 - c) ** 5
    assert r[0] == pytest.approx(0.75 * fr + 0.25 * schlick, rel=1e-4)
    assert t[0] == pytest.approx(0.75 * (1 - fr), rel=1e-4)
    assert dr == pytest.approx([-wo[0], -wo[1], wo[2]], abs=1e-6)
    assert dt[2] == pytest.approx(-ct, abs=1e-5) and -dt[0] == pytest.approx(sin_t, abs=1e-5)


# --- Features ---------------------------------------------------------------------------------


def test_features_compile_the_opaque_lobes_only_when_used():
    settings = warp_rt.RenderSettings(integrator="path").validate()

    def features(**kw):
        scene = make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 0)], materials=(Material(path="/M", **kw),),
                           cameras=[camera()])
        return compute_features(scene, settings)

    plain = features()
    assert not (plain.sheen or plain.coat_color or plain.oren_nayar)
    assert features(sheen=0.5).sheen and not features(sheen=0.5, sheen_color=(0.0, 0.0, 0.0)).sheen
    assert features(clearcoat=1.0, coat_color=(0.5, 0.5, 1.0)).coat_color
    assert features(clearcoat=1.0, coat_ior=1.8).coat_color
    assert not features(clearcoat=1.0).coat_color  # the UsdPreviewSurface coat: no colour code
    assert not features(coat_color=(0.5, 0.5, 1.0)).coat_color  # no coat at all
    on = features(diffuse_roughness=0.3)
    assert on.oren_nayar and "diffuse_roughness 0.3" in dict(on.reasons)["oren_nayar"]
    assert dataclasses.replace(on, reasons=()) == on  # reasons are not part of the identity
