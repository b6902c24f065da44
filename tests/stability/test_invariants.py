"""Case 7: invariants.  No NaN or Inf in any output, energy bounded (a white furnace never returns more
than its environment), the same image for any thread count.

``helpers.render`` checks the first and the last on every render of the suite; this file adds the
furnaces with known answers and the thread check on the example stages with every integrator.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scene_builders import SPHERE, camera, make_scene

import warp_rt
from warp_rt.core.scene import Material

from .helpers import WHITE, box_prototype, dome, render

STAGES = Path(__file__).resolve().parents[2] / "stages"
L = 0.7

FURNACE_MATERIALS = {
    "lambert_white": WHITE,
    "rough_metal": Material(path="/metal", diffuse_color=(1.0, 1.0, 1.0), metallic=1.0, roughness=0.6),
    "mirror": Material(path="/mirror", diffuse_color=(1.0, 1.0, 1.0), metallic=1.0, roughness=0.0),
    "plastic": Material(path="/plastic", diffuse_color=(1.0, 1.0, 1.0), roughness=0.3),
    "clearcoat": Material(path="/coat", diffuse_color=(1.0, 1.0, 1.0), roughness=0.8, clearcoat=1.0,
                          clearcoat_roughness=0.05),
    "half_glass": Material(path="/half", diffuse_color=(1.0, 1.0, 1.0), roughness=0.5, opacity=0.5),
}


@pytest.mark.parametrize("name", sorted(FURNACE_MATERIALS))
def test_white_furnace_never_returns_more_than_the_environment(name):
    """A white object under a constant dome L: at most L (losses only from single-scattering GGX and the
    depth limit); white Lambert returns exactly L."""
    scene = make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 0)], materials=(FURNACE_MATERIALS[name],),
                       lights=[dome(L)], cameras=[camera(eye=(0, -4, 0.5), target=(0, 0, 0), focal=40.0)])
    w = render(scene, integrator="whitted", max_depth=8, aovs=("instance_id",))
    on = w.aovs["instance_id"] > 0
    assert on.sum() > 100
    if name in ("lambert_white", "mirror"):  # deterministic: every pixel
        assert w.beauty[..., :3].max() <= L * (1 + 1e-5), f"whitted: {w.beauty[..., :3].max()}"
    else:  # GGX rays are Monte Carlo: single pixels scatter, their mean may not exceed L
        assert w.beauty[on][:, :3].mean() <= L * 1.01, f"whitted: {w.beauty[on][:, :3].mean()}"
    p = render(scene, integrator="path", max_depth=16, spp=32, aovs=("instance_id",), check_threads=False)
    values = p.beauty[on][:, 0]
    # 576 pixels x 32 samples: the mean is known to well under 1%
    assert values.mean() <= L * 1.01, f"path: {values.mean()}"
    if name == "lambert_white":
        np.testing.assert_allclose(w.beauty[on][:, :3], L, rtol=1e-5)
        assert values.mean() >= L * 0.99


def test_closed_furnace_has_the_geometric_series_answer():
    """Camera inside a closed box whose inner walls emit E and reflect a (Lambert): the radiance is the sum
    of E a^k over the bounces a path may make, E (1 - a^D) / (1 - a) for D segments, and never more than
    E / (1 - a).  Whitted traces no diffuse interreflection: it sees E + a E (emission plus direct light
    from the emitting walls) and stays below the bound too."""
    a, E, depth = 0.5, 1.0, 6
    wall = Material(path="/wall", diffuse_color=(a, a, a), use_specular_workflow=True, specular_color=(0, 0, 0),
                    roughness=1.0, emissive_color=(E, E, E))
    box = box_prototype((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0), material=0, subdivisions=2, inward=True)
    scene = make_scene(prototypes=[box], placements=[(0, np.eye(4))], materials=(wall,),
                       cameras=[camera(eye=(0.1, -0.2, 0.05), target=(0.3, 1.0, 0.2), focal=15.0, clip=(1e-3, 10.0))])
    p = render(scene, integrator="path", max_depth=depth, spp=32, sampler="independent", check_threads=False)
    expected = E * (1 - a**depth) / (1 - a)
    assert p.beauty[..., :3].mean() == pytest.approx(expected, rel=0.02)
    assert p.beauty[..., :3].mean() <= E / (1 - a)
    w = render(scene, integrator="whitted", max_depth=depth, shadow_samples=16, spp=4)
    # area-sampled emitters near a concave edge are noisy (1 / d^2): the mean is the answer
    assert w.beauty[..., :3].mean() == pytest.approx(E * (1 + a), rel=0.03)


@pytest.mark.parametrize("stage", sorted(p.name for p in STAGES.glob("*.usda")))
def test_example_stages_are_finite_and_thread_independent(stage):
    """Every example stage with every integrator: finite, non-negative, identical with 1 and 2 threads
    (helpers.render), at a size that splits the rows into different chunks per thread count."""
    scene = warp_rt.load_stage(str(STAGES / stage))
    for integrator in ("raycast", "whitted", "path"):
        film = render(scene, width=20, height=15, integrator=integrator, spp=2, max_depth=4,
                      aovs=warp_rt.AOV_NAMES)
        assert film.beauty[..., 3].max() == 1.0, f"{stage}: nothing in view"


def test_whitted_glossy_samples_do_not_lose_energy():
    """More GGX rays at a camera hit must not lower the mean: each ray's weight is 1 / count, and a ray
    dropped on a full stack would lose its share (64 samples returned 34% instead of 79% of the dome on
    a rough metal before the count was capped by half the free stack: 12 at a camera hit)."""
    scene = make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 0)], materials=(FURNACE_MATERIALS["rough_metal"],),
                       lights=[dome(L)], cameras=[camera(eye=(0, -4, 0.5), target=(0, 0, 0), focal=40.0)])
    means = []
    for samples in (1, 4, 64):
        film = render(scene, integrator="whitted", max_depth=6, glossy_samples=samples, spp=4, aovs=("instance_id",),
                      check_threads=samples == 64)
        on = film.aovs["instance_id"] > 0
        means.append(film.beauty[on][:, 0].mean())
    assert max(means) - min(means) <= 0.02 * L, means
