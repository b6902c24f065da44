"""The opaque layer compiled without ``Features.specular`` (every material F0 = 0, no clearcoat) against the general
one: eval, pdf, sample and the lobe probabilities bit for bit on the materials for which the scene's Features
leave ``specular`` off (warp_rt.rendering.bsdf.opaque takes es, ec, kd and the Fresnel-0 specular term as the
constants they equal there, issue 31)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import warp as wp

from warp_rt.core.scene import Material
from warp_rt.rendering.bsdf.flags import FLAG_DIFFUSE, FLAG_GLOSSY
from warp_rt.rendering.bsdf.opaque import make_opaque_lobes
from warp_rt.rendering.device.types import MaterialData
from warp_rt.rendering.features import Features, max_specular

wp.config.quiet = True
N = 4096
LOBE_MASKS = (int(FLAG_DIFFUSE), int(FLAG_GLOSSY), int(FLAG_DIFFUSE) | int(FLAG_GLOSSY))


def make_kernel(lobes):
    @wp.kernel
    def k(mat: MaterialData, n: wp.array(dtype=wp.vec3), wo: wp.array(dtype=wp.vec3), wi: wp.array(dtype=wp.vec3),
          u: wp.array(dtype=wp.vec3), out: wp.array2d(dtype=float)):
        i = wp.tid()
        for m in range(3):
            mask = int(1)
            if m == 1:
                mask = int(2)
            elif m == 2:
                mask = int(3)
            f = lobes.eval(mat, n[i], wo[i], wi[i], mask)
            out[i, 3 * m] = f[0]
            out[i, 3 * m + 1] = f[1]
            out[i, 3 * m + 2] = f[2]
        out[i, 9] = lobes.pdf(mat, n[i], wo[i], wi[i])
        p = lobes.lobe_probabilities(mat, wp.dot(n[i], wo[i]))
        out[i, 10] = p[0]
        out[i, 11] = p[1]
        out[i, 12] = p[2]
        bs = lobes.sample(mat, n[i], wo[i], u[i][0], u[i][1], u[i][2])
        out[i, 13] = bs.wi[0]
        out[i, 14] = bs.wi[1]
        out[i, 15] = bs.wi[2]
        out[i, 16] = bs.weight[0]
        out[i, 17] = bs.weight[1]
        out[i, 18] = bs.weight[2]
        out[i, 19] = bs.pdf
        out[i, 20] = float(bs.flags)

    return k


BASE = Features(integrator="path")
VARIANTS = {"plain": {}, "oren_nayar": {"oren_nayar": True}, "sheen": {"sheen": True}}
KERNELS = {(name, spec): make_kernel(make_opaque_lobes(dataclasses.replace(BASE, specular=spec, **extra)))
           for name, extra in VARIANTS.items() for spec in (False, True)}


def device_material(m: Material, diffuse_roughness: float = 0.0, sheen: float = 0.0) -> MaterialData:
    d = MaterialData()
    d.diffuse = wp.vec3(*m.diffuse_color)
    d.emissive = wp.vec3(0.0, 0.0, 0.0)
    d.specular = wp.vec3(*m.specular_color)
    d.use_specular_workflow = int(m.use_specular_workflow)
    d.metallic = float(m.metallic)
    d.roughness = float(m.roughness)
    d.clearcoat = float(m.clearcoat)
    d.clearcoat_roughness = float(m.clearcoat_roughness)
    d.opacity = 1.0
    d.ior = float(m.ior)
    d.diffuse_roughness = diffuse_roughness
    d.sheen = wp.vec3(sheen, 0.5 * sheen, 0.25 * sheen)
    d.sheen_loss = 0.3 * sheen
    d.sheen_roughness = 0.4
    return d


def directions(rng, count: int, upper: bool) -> np.ndarray:
    v = rng.normal(size=(count, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    if upper:
        v[:, 2] = np.abs(v[:, 2])
    return v.astype(np.float32)


def run(name: str, spec: bool, mat: MaterialData, seed: int = 5) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = directions(rng, N, False)
    wo = directions(rng, N, False)
    wi = directions(rng, N, False)
    wo[::2] = np.where(np.sum(wo[::2] * n[::2], 1, keepdims=True) < 0, -wo[::2], wo[::2])  # half above the surface
    wi[::3] = np.where(np.sum(wi[::3] * n[::3], 1, keepdims=True) < 0, -wi[::3], wi[::3])
    u = rng.random((N, 3)).astype(np.float32)
    out = wp.zeros((N, 21), dtype=float, device="cpu")
    arrays = [wp.array(a, dtype=wp.vec3, device="cpu") for a in (n, wo, wi, u)]
    wp.launch(KERNELS[(name, spec)], dim=N, inputs=[mat, *arrays, out], device="cpu")
    return out.numpy()


LAMBERT_MATERIALS = [
    Material(path="/white", diffuse_color=(0.885809, 0.698859, 0.666422), roughness=1.0, specular_color=(0, 0, 0),
             use_specular_workflow=True),
    Material(path="/smooth", diffuse_color=(0.2, 0.9, 0.4), roughness=0.0, specular_color=(0, 0, 0),
             use_specular_workflow=True),
    Material(path="/mid", diffuse_color=(1.0, 0.0, 0.5), roughness=0.37, specular_color=(0, 0, 0),
             use_specular_workflow=True),
    Material(path="/black", diffuse_color=(0.0, 0.0, 0.0), roughness=0.5, specular_color=(0, 0, 0),
             use_specular_workflow=True),
    Material(path="/ior1", diffuse_color=(0.5, 0.5, 0.5), roughness=0.8, metallic=0.0, ior=1.0,
             use_specular_workflow=False),
    Material(path="/metal-black", diffuse_color=(0.0, 0.0, 0.0), roughness=0.6, metallic=1.0, ior=1.5,
             use_specular_workflow=False),
]


@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize("material", LAMBERT_MATERIALS, ids=lambda m: m.path)
def test_lobes_without_specular_are_the_general_lobes_bit_for_bit(material, variant):
    """On every material whose Features leave ``specular`` off (max_specular 0, no clearcoat), 4,096 random
    (n, wo, wi, u) give the same 21 floats (eval of each lobe mask, pdf, lobe probabilities, sample) with and
    without the specialisation, NaN for NaN."""
    assert max_specular(material) == 0.0 and material.clearcoat == 0.0
    mat = device_material(material, diffuse_roughness=0.6 if variant == "oren_nayar" else 0.0,
                          sheen=0.7 if variant == "sheen" else 0.0)
    lambert = run(variant, False, mat)
    general = run(variant, True, mat)
    assert np.array_equal(lambert.view(np.uint32), general.view(np.uint32)), \
        np.argwhere(lambert.view(np.uint32) != general.view(np.uint32))[:5]
    assert np.isfinite(general).all()
    lit = general[:, 0:3].max(1) > 0.0  # the comparison covers lit directions, not only zeros
    assert lit.mean() > 0.1 or max(material.diffuse_color) == 0.0


def test_the_specialisation_is_only_exact_for_f0_zero():
    """A material with F0 = 0.04 (which turns Features.specular on) does not give the general lobes' values without
    it: the equality above is a property of F0 = 0, not of two equal kernels."""
    shiny = Material(path="/shiny", diffuse_color=(0.5, 0.5, 0.5), roughness=0.3, specular_color=(0.04, 0.04, 0.04),
                     use_specular_workflow=True)
    assert max_specular(shiny) > 0.0
    mat = device_material(shiny)
    assert not np.array_equal(run("plain", False, mat), run("plain", True, mat))


@pytest.mark.specialised_kernels
def test_cornell_box_path_image_is_the_general_lobes_image():
    """The README scene (every material F0 = 0: Features.specular off) rendered by path with its own kernel and with
    ``specular`` forced on: the same beauty and AOVs bit for bit (what tools/fuzz_stages.py's check_lambert_lobes
    checks on random stages)."""
    import warp_rt
    from warp_rt.rendering.plan import plan_render
    from warp_rt.rendering.renderer import render_with_features

    scene = warp_rt.load_stage("stages/cornell_box.usda")
    settings = warp_rt.RenderSettings(width=24, height=20, integrator="path", spp=4, progress=False)
    features = plan_render(scene, settings).features
    assert not features.specular
    lambert = render_with_features(scene, settings, features)
    general = render_with_features(scene, settings, dataclasses.replace(features, specular=True))
    assert np.array_equal(lambert.beauty, general.beauty)
    assert lambert.aovs.keys() == general.aovs.keys()
    for k in lambert.aovs:
        assert np.array_equal(lambert.aovs[k], general.aovs[k], equal_nan=True), k
    assert float(lambert.beauty[..., :3].mean()) > 0.05
