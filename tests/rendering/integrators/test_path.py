"""Path tracing known answers: white furnace, closed forms, MIS, energy bounds, determinism, progressive stop."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp
from scene_builders import PLANE, SPHERE, camera, make_scene, point_light, translate

import warp_rt
from warp_rt.rendering.device.sampling import power_heuristic
from warp_rt.core.scene import Light, LightKind, Material

DOME_L = (0.8, 0.6, 0.4)


def lambert(rho: float, path: str = "/lambert") -> Material:
    return Material(path=path, diffuse_color=(rho, rho, rho), use_specular_workflow=True,
                    specular_color=(0.0, 0.0, 0.0), roughness=1.0)


def furnace(material: Material, **kw):
    dome = Light("/Dome", LightKind.DOME, np.eye(4), DOME_L)
    scene = make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 0)], materials=(material,), lights=[dome],
                       cameras=[camera(eye=(0, 0, 4), focal=80.0)])
    kw.setdefault("spp", 32)
    kw.setdefault("max_depth", 32)
    return warp_rt.render(scene, warp_rt.RenderSettings(width=12, height=12, integrator="path",
                                                        aovs=("instance_id",), **kw))


def test_white_furnace_returns_the_dome():
    """An albedo-1 Lambert sphere in a uniform dome is invisible: every pixel equals the dome radiance."""
    film = furnace(lambert(1.0), spp=64)
    on = film.aovs["instance_id"] > 0
    assert on.sum() > 40
    mean = film.beauty[on][:, :3].mean(0)
    np.testing.assert_allclose(mean, DOME_L, rtol=0.01)
    # pixel by pixel within 5 standard errors (the variance AOV is the squared standard error of luminance)
    lum = film.beauty[..., :3] @ np.array([0.2126, 0.7152, 0.0722])
    lum_dome = np.dot(DOME_L, [0.2126, 0.7152, 0.0722])
    se = np.sqrt(film.aovs["variance"]) + 1e-6
    assert np.all(np.abs(lum[on] - lum_dome) <= 5 * se[on] + 1e-4)
    np.testing.assert_allclose(film.beauty[~on][:, :3], np.broadcast_to(DOME_L, film.beauty[~on][:, :3].shape))


def test_half_albedo_furnace_closed_form():
    """A convex Lambert sphere of albedo rho never sees itself: L = rho * L_dome exactly."""
    film = furnace(lambert(0.5), spp=64)
    on = film.aovs["instance_id"] > 0
    np.testing.assert_allclose(film.beauty[on][:, :3].mean(0), 0.5 * np.array(DOME_L), rtol=0.01)


@pytest.mark.parametrize("roughness, least", [(0.0, 0.98), (0.3, 0.9), (1.0, 0.25)])
def test_energy_bounded_for_a_white_metal(roughness, least):
    """A metal of F0 = 1 returns at most the dome: single-scattering GGX loses energy to masking as it
    gets rough (about 60% at alpha = 1), never gains; a mirror loses nothing."""
    metal = Material(path="/metal", diffuse_color=(1.0, 1.0, 1.0), metallic=1.0, roughness=roughness)
    film = furnace(metal, spp=32)
    on = film.aovs["instance_id"] > 0
    mean = film.beauty[on][:, :3].mean(0)
    assert np.all(mean <= np.array(DOME_L) * 1.01)
    assert np.all(mean >= np.array(DOME_L) * least)


def test_glass_sphere_in_furnace_returns_the_dome():
    """A lossless dielectric neither adds nor removes energy: the dome is returned (ior 1.5, smooth)."""
    glass = Material(path="/glass", diffuse_color=(1, 1, 1), opacity=0.0, ior=1.5, roughness=0.0)
    film = furnace(glass, spp=32, max_depth=64)
    on = film.aovs["instance_id"] > 0
    np.testing.assert_allclose(film.beauty[on][:, :3].mean(0), DOME_L, rtol=0.02)


@wp.kernel
def heuristic_kernel(a: wp.array(dtype=float), b: wp.array(dtype=float), out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = power_heuristic(a[i], b[i]) + power_heuristic(b[i], a[i])


def test_mis_weights_sum_to_one():
    rng = np.random.default_rng(0)
    a = np.concatenate([rng.uniform(0, 10, 500), rng.uniform(0, 1e-3, 100), [0.0, 5.0]]).astype(np.float32)
    b = np.concatenate([rng.uniform(0, 10, 500), rng.uniform(0, 1e3, 100), [3.0, 0.0]]).astype(np.float32)
    out = wp.zeros(len(a), dtype=float, device="cpu")
    wp.launch(heuristic_kernel, dim=len(a), inputs=[wp.array(a), wp.array(b), out], device="cpu")
    np.testing.assert_allclose(out.numpy(), 1.0, rtol=1e-6)


def lit_plane_scene():
    return make_scene(shapes=[(PLANE, np.eye(4), (20.0, 20.0), 0), (SPHERE, translate(0, 0, 1), (0.7,), 0)],
                      materials=(lambert(0.7),), lights=[point_light((1.5, 1.0, 3.0), (30.0, 30.0, 30.0))],
                      cameras=[camera(eye=(0, -5, 3), target=(0, 0, 0.7))])


def test_direct_light_matches_raycast_where_unoccluded():
    """max_depth 2 is direct light only: on every pixel that sees the light unoccluded it equals raycast's
    closed form (unshadowed Lambert under the point light), within the noise both report; elsewhere less.

    Both integrators jitter the same way inside the pixel (the shell's camera sample), so a pixel's two
    means estimate the same box-filtered value; a pixel counts as unoccluded when its centre and its
    8 neighbours' centres see the light past the sphere (an analytic shadow test on the position AOV)
    and all 9 see the same object.
    """
    scene = lit_plane_scene()
    kw = dict(width=40, height=30, spp=32, seed=2)  # 24 x 18 left only 4 lit sphere pixels with lit neighbours
    aovs = ("position", "instance_id", "variance")
    ray = warp_rt.render(scene, warp_rt.RenderSettings(integrator="raycast", aovs=aovs, **kw))
    path = warp_rt.render(scene, warp_rt.RenderSettings(integrator="path", max_depth=2, aovs=aovs,
                                                        sampler="independent", **kw))
    p = ray.aovs["position"].astype(np.float64)
    to_light = np.array([1.5, 1.0, 3.0]) - p
    dist = np.linalg.norm(to_light, axis=-1)
    d = to_light / dist[..., None]
    oc = p - np.array([0.0, 0.0, 1.0])
    b = np.einsum("hwc,hwc->hw", oc, d)
    c = np.einsum("hwc,hwc->hw", oc, oc) - 0.7**2
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    blocked = [(tt > 1e-3) & (tt < dist) for tt in (-b - root, -b + root)]  # a sphere point has the root t = 0
    lit = ~((disc > 0) & (blocked[0] | blocked[1]))
    ids = ray.aovs["instance_id"]
    ok = np.zeros_like(lit)
    h, w = lit.shape
    for y in range(1, h - 1):
        for x in range(1, w - 1):
            ok[y, x] = lit[y - 1:y + 2, x - 1:x + 2].all() and (ids[y - 1:y + 2, x - 1:x + 2] == ids[y, x]).all()
    on_sphere = ok & (ids == ids.max())
    assert ok.sum() > 100 and on_sphere.sum() > 10  # plane and sphere pixels are both compared
    lum = np.array([0.2126, 0.7152, 0.0722])
    lr, lp = ray.beauty[..., :3] @ lum, path.beauty[..., :3] @ lum
    se = np.sqrt(ray.aovs["variance"] + path.aovs["variance"])
    z = np.abs(lp - lr)[ok] / (se[ok] + 1e-6 * lr[ok])
    assert z.max() < 5.0, f"worst unoccluded pixel differs by {z.max():.1f} sigma"
    # shadows can only remove light
    assert (lp <= lr + 5.0 * se + 1e-6).all()
    assert lp[~lit].mean() < 0.5 * lr[~lit].mean()  # and they do: the sphere's shadow is in the image



def test_same_image_for_any_thread_count_and_any_pass_split():
    scene = lit_plane_scene()
    base = warp_rt.RenderSettings(width=20, height=14, spp=6, integrator="path", seed=3, aovs=())
    one = warp_rt.render(scene, base.replace(threads=1))
    two = warp_rt.render(scene, base.replace(threads=2))
    np.testing.assert_array_equal(one.beauty, two.beauty)
    # a target error that is never met runs the same 6 samples in passes of 1, 2 and 3
    passes = warp_rt.render(scene, base.replace(target_error=1e-9))
    assert passes.metadata["samplesTaken"] == 6
    np.testing.assert_allclose(passes.beauty, one.beauty, rtol=1e-6, atol=1e-7)


def test_target_error_stops_early():
    scene = lit_plane_scene()
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=16, height=12, spp=4096, integrator="path",
                                                        target_error=0.05, aovs=()))
    assert film.metadata["samplesTaken"] < 4096
    assert film.metadata["relativeError"] <= 0.05


def test_variance_aov_predicts_the_spread_across_seeds():
    scene = lit_plane_scene()
    s = warp_rt.RenderSettings(width=10, height=8, spp=16, integrator="path", aovs=(), sampler="independent")
    films = [warp_rt.render(scene, s.replace(seed=k)) for k in range(24)]
    lum = np.stack([f.beauty[..., :3] @ np.array([0.2126, 0.7152, 0.0722]) for f in films])
    empirical = lum.var(axis=0, ddof=1).mean()
    predicted = np.mean([f.aovs["variance"].mean() for f in films])
    assert 0.6 < predicted / empirical < 1.6


def test_sobol_lowers_error_against_independent_at_equal_spp():
    scene = lit_plane_scene()
    ref = warp_rt.render(scene, warp_rt.RenderSettings(width=16, height=12, spp=1024, integrator="path", aovs=()))
    errs = {}
    for sampler in ("sobol", "independent"):
        e = []
        for seed in range(3):
            f = warp_rt.render(scene, warp_rt.RenderSettings(width=16, height=12, spp=16, integrator="path", aovs=(),
                                                             sampler=sampler, seed=seed + 10))
            e.append(np.sqrt(np.mean((f.beauty[..., :3] - ref.beauty[..., :3]) ** 2)))
        errs[sampler] = np.mean(e)
    assert errs["sobol"] < errs["independent"]
