"""Known-answer scenes run against every integrator (pbrt's "unit sphere, Kd = 0.5, Le = 0.5: radiance 1").

Each scene has an answer that does not need another renderer:

* white furnace: a Lambert sphere (albedo rho) under a uniform dome of radiance 1.  A
  convex body never sees itself, so every pixel on it is exactly rho, for every
  integrator (raycast and Whitted add the dome as an ambient term: exact here);
* closed emissive furnace: the camera inside a closed, double-sided, emissive Lambert
  sphere (Le, rho).  Each segment adds Le: ``Le (1 - rho^D) / (1 - rho)`` for D
  segments (path, reference); raycast and Whitted stop after direct light:
  ``Le (1 + rho)``;
* glass sphere in the furnace: a clear dielectric loses no energy, so the sphere
  disappears (radiance 1) up to what deep internal reflections past max_depth take;
* rough metal in the furnace: no closed form (single-scattering GGX loses energy),
  so the fast path tracer must agree with the reference within the noise both report;
* rough white diffuse in the furnace: the energy-preserving Oren-Nayar lobe (EON) of albedo 1
  reflects all it receives at every angle, so every pixel is the dome's 1 for every integrator;
* a rough glass sphere (GGX transmission, Walter et al. 2007) in front of a sphere light, no
  dome: the path tracer reaches the light by next-event estimation through the rough exit
  interface with MIS against its BSDF samples; it must agree with the reference, which only
  finds the light by BSDF sampling;
* the Cornell box: tests/rendering/integrators/test_path_vs_mitsuba.py holds the path tracer to Mitsuba 3;
  here path and reference must agree within their noise, so the reference inherits
  that agreement without Mitsuba installed.

Noise: each pixel's variance AOV is the squared standard error of its mean
luminance; the image mean's standard error is sqrt(sum var) / N.  An agreement
holds when |difference| < Z_MAX combined standard errors.

Cost: every integrator renders every scene with ONE Features value (the union of the
scenes' effects), so each integrator compiles one kernel (the general kernel renders
what the specialised ones do: tests/rendering/test_feature_kernels.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import STAGES
from scene_builders import SPHERE, camera, make_scene

import warp_rt
from warp_rt.rendering.features import compute_features
from warp_rt.rendering.renderer import render_with_features
from warp_rt.core.scene import Light, LightKind, Material, MeshPrototype

#: Rec. 709 luminance (the variance AOV's).
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
#: Agreement bound in combined standard errors (P(|z| > 4.5) = 7e-6 per comparison).
Z_MAX = 4.5
W, H = 24, 24
RHO = 0.8  # furnace albedo
LE, RHO_CLOSED, DEPTH_CLOSED = 0.5, 0.5, 4

LAMBERT = dict(use_specular_workflow=True, specular_color=(0.0, 0.0, 0.0), roughness=1.0)
INTEGRATORS = ("raycast", "whitted", "path", "reference")


def dome(radiance=1.0) -> Light:
    return Light("/Dome", LightKind.DOME, np.eye(4), (radiance,) * 3)


def uv_sphere(radius: float, n_theta: int = 12, n_phi: int = 24, material: int = 0) -> MeshPrototype:
    """A closed, double-sided UV sphere mesh (faceted) about the origin."""
    pts = [(0.0, 0.0, radius), (0.0, 0.0, -radius)]
    for i in range(1, n_theta):
        th = np.pi * i / n_theta
        for j in range(n_phi):
            ph = 2 * np.pi * j / n_phi
            pts.append((radius * np.sin(th) * np.cos(ph), radius * np.sin(th) * np.sin(ph), radius * np.cos(th)))

    def ring(i, j):
        return 2 + (i - 1) * n_phi + j % n_phi

    tris = []
    for j in range(n_phi):
        tris.append((0, ring(1, j), ring(1, j + 1)))
        tris.append((1, ring(n_theta - 1, j + 1), ring(n_theta - 1, j)))
    for i in range(1, n_theta - 1):
        for j in range(n_phi):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)
            tris += [(a, c, d), (a, d, b)]
    tris = np.array(tris, np.int32)
    return MeshPrototype("/Furnace", np.array(pts, np.float32), tris, None, np.full(len(tris), material, np.int32),
                         True)


def furnace_scene(material: Material):
    cam = camera(eye=(0, 0, 5), target=(0, 0, 0), h_ap=6.0)  # the unit sphere fills the frame
    return make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 0)], materials=(material,), lights=[dome()], cameras=[cam])


def closed_furnace_scene():
    mat = Material(path="/Emissive", diffuse_color=(RHO_CLOSED,) * 3, emissive_color=(LE,) * 3, **LAMBERT)
    cam = camera(eye=(0, 0, 0.2), target=(0, 0, -1), h_ap=30.0)
    return make_scene(prototypes=[uv_sphere(2.0)], placements=[(0, np.eye(4))], materials=(mat,), cameras=[cam])


def rough_glass_lit_scene():
    glass = Material(path="/RoughGlass", diffuse_color=(0.0,) * 3, opacity=0.0, ior=1.5, roughness=0.35,
                     rough_transmission=True, **{k: v for k, v in LAMBERT.items() if k != "roughness"})
    light = Light("/Sphere", LightKind.SPHERE, _translate(0.0, 0.0, -3.0), (2.0,) * 3, radius=1.5)
    cam = camera(eye=(0, 0, 5), target=(0, 0, 0), h_ap=6.0)
    return make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 0)], materials=(glass,), lights=[light], cameras=[cam])


def _translate(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)  # column vectors (warp_rt.core.scene's object_to_world convention)
    return m


#: name -> (scene factory, max_depth, {integrator: expected mean luminance or None (compare with reference)}).
SCENES = {
    "white_furnace": (lambda: furnace_scene(Material(path="/White", diffuse_color=(RHO,) * 3, **LAMBERT)), 8,
                      dict.fromkeys(INTEGRATORS, RHO)),
    "closed_emissive_furnace": (closed_furnace_scene, DEPTH_CLOSED, {
        "raycast": LE * (1 + RHO_CLOSED), "whitted": LE * (1 + RHO_CLOSED),
        "path": LE * (1 - RHO_CLOSED**DEPTH_CLOSED) / (1 - RHO_CLOSED),
        "reference": LE * (1 - RHO_CLOSED**DEPTH_CLOSED) / (1 - RHO_CLOSED)}),
    "glass_sphere": (lambda: furnace_scene(Material(path="/Glass", diffuse_color=(0.0,) * 3, opacity=0.0, ior=1.5,
                                                    **LAMBERT)), 16,
                     {"path": 1.0, "reference": 1.0}),
    "rough_metal": (lambda: furnace_scene(Material(path="/Metal", diffuse_color=(0.95, 0.64, 0.54), metallic=1.0,
                                                   roughness=0.5)), 8,
                    {"path": None}),
}
SCENES["rough_glass_lit"] = (lambda: rough_glass_lit_scene(), 6, {"path": None})
SCENES["rough_diffuse_furnace"] = (
    lambda: furnace_scene(Material(path="/RoughWhite", diffuse_color=(1.0,) * 3, diffuse_roughness=0.9, **LAMBERT)), 8,
    dict.fromkeys(INTEGRATORS, 1.0))
#: spp per integrator (the reference converges slowest).
SPP = {"raycast": 4, "whitted": 16, "path": 64, "reference": 128}


@pytest.fixture(scope="module")
def scenes():
    return {name: factory() for name, (factory, _, _) in SCENES.items()}


@pytest.fixture(scope="module")
def union_features(scenes):
    """Per integrator: one Features value covering every known-answer scene (one compile each)."""
    out = {}
    for integrator in INTEGRATORS:
        fs = [compute_features(s, warp_rt.RenderSettings(integrator=integrator, aovs=()).validate())
              for s in scenes.values()]
        merged = {f.name: any(getattr(x, f.name) for x in fs) for f in dataclasses.fields(fs[0])
                  if f.type in ("bool", bool)}
        out[integrator] = dataclasses.replace(fs[0], **merged)
    return out


@pytest.fixture(scope="module")
def renders(warp_cpu, scenes, union_features):
    """(scene, integrator) -> (mean luminance of the fully covered pixels, its standard error)."""
    cache = {}

    def get(name: str, integrator: str):
        if (name, integrator) not in cache:
            depth = SCENES[name][1]
            settings = warp_rt.RenderSettings(width=W, height=H, spp=SPP[integrator], integrator=integrator,
                                              max_depth=depth, seed=3, aovs=("variance",))
            film = render_with_features(scenes[name], settings.validate(), union_features[integrator])
            covered = film.beauty[..., 3] >= 1.0 - 1e-6
            assert covered.sum() > 0.5 * W * H, f"{name}: the object must fill the frame"
            lum = film.beauty[..., :3] @ LUMINANCE
            n = int(covered.sum())
            se = float(np.sqrt(film.aovs["variance"][covered].sum()) / n)
            cache[(name, integrator)] = (float(lum[covered].mean()), se)
        return cache[(name, integrator)]

    return get


CASES = [(name, integrator) for name, (_, _, expected) in SCENES.items() for integrator in expected]


@pytest.mark.parametrize("name,integrator", CASES)
def test_known_answer(renders, name, integrator):
    """Every integrator against the scene's closed form (or against the reference when there is none)."""
    expected = SCENES[name][2][integrator]
    mean, se = renders(name, integrator)
    if expected is None:  # no closed form: the reference is the answer
        expected, se_ref = renders(name, "reference")
        se = float(np.hypot(se, se_ref))
    # float32 accumulation and the max_depth truncation of the glass sphere: 2e-3 relative slack
    bound = Z_MAX * se + 2e-3 * expected
    assert abs(mean - expected) <= bound, f"{name}/{integrator}: {mean:.5f} vs {expected:.5f} (bound {bound:.2g})"
    assert se < 0.02 * expected, f"{name}/{integrator}: too noisy to mean anything (se {se:.3g})"


@pytest.mark.parametrize("name", [n for n in SCENES if n != "closed_emissive_furnace"])
def test_reference_agrees_with_path_within_noise(renders, name):
    """The fast path tracer (NEE, MIS, Russian roulette) and the brute-force reference agree."""
    m_path, se_path = renders(name, "path")
    m_ref, se_ref = renders(name, "reference")
    se = float(np.hypot(se_path, se_ref))
    assert abs(m_path - m_ref) <= Z_MAX * se + 1e-4, f"{name}: path {m_path:.5f}, reference {m_ref:.5f} (se {se:.2g})"


def test_cornell_box_reference_agrees_with_path(warp_cpu):
    """Global illumination from one emissive quad: path (held to Mitsuba 3) and reference agree in the mean."""
    scene = warp_rt.load_stage(STAGES / "cornell_box.usda")
    out = {}
    for integrator, spp in (("path", 256), ("reference", 1024)):
        settings = warp_rt.RenderSettings(width=16, height=16, spp=spp, integrator=integrator, max_depth=8, seed=5,
                                          aovs=("variance",))
        film = warp_rt.render(scene, settings)
        lum = film.beauty[..., :3] @ LUMINANCE
        out[integrator] = (float(lum.mean()), float(np.sqrt(film.aovs["variance"].sum()) / lum.size))
    (m_p, se_p), (m_r, se_r) = out["path"], out["reference"]
    se = float(np.hypot(se_p, se_r))
    assert se < 0.04 * m_p, f"too noisy: se {se:.3g} of {m_p:.4f}"
    assert abs(m_p - m_r) <= Z_MAX * se, f"path {m_p:.5f}, reference {m_r:.5f} (se {se:.2g})"


@pytest.mark.parametrize("integrator", ["raycast", "whitted", "reference"])
def test_every_integrator_stops_at_the_target_error(warp_cpu, scenes, union_features, integrator):
    """The shell's progressive passes serve every integrator: --target-error stops early, the estimate holds."""
    settings = warp_rt.RenderSettings(width=W, height=H, spp=4096, integrator=integrator, max_depth=8, seed=1,
                                      aovs=("variance",), target_error=0.01).validate()
    film = render_with_features(scenes["rough_metal"], settings, union_features[integrator])
    taken = film.metadata["samplesTaken"]
    assert 2 <= taken < 4096 and film.metadata["relativeError"] <= 0.01
    lum = film.beauty[..., :3] @ LUMINANCE
    rel = float(np.sqrt(film.aovs["variance"].mean())) / float(lum.mean())  # the same estimate, from the AOV
    assert rel == pytest.approx(film.metadata["relativeError"], rel=1e-3)
