"""Whitted traces at most GLOSSY_SAMPLES_CAP GGX rays at a hit, and the cost study labels what it measured.

The cost study sweeps ``glossy_samples`` up to 16; whitted's ray stack caps the rays at
GLOSSY_SAMPLES_CAP (12), so the "16" row is labelled "16 (12 traced)".  The label is only
honest if the cap is real: with the same seed, 16 requested samples render exactly the
image of 12, and 11 do not.
"""

from __future__ import annotations

import numpy as np
import pytest
from scene_builders import SPHERE, camera, make_scene, point_light, quad_prototype, translate

import warp_rt
from warp_rt.cost.knobs import KNOBS
from warp_rt.rendering.integrators.whitted import GLOSSY_SAMPLES_CAP
from warp_rt.core.scene import Material


@pytest.fixture(scope="module")
def glossy_scene():
    metal = Material(diffuse_color=(0.9, 0.6, 0.3), metallic=1.0, roughness=0.35)
    wall = Material(diffuse_color=(0.8, 0.8, 0.8))
    return make_scene(prototypes=[quad_prototype(8.0, material=1)], placements=[(0, translate(0, 0, -2))],
                      shapes=[(SPHERE, np.eye(4), (1.0,), 0)], materials=(metal, wall),
                      lights=[point_light((2, 3, 4), (40.0, 40.0, 40.0))], cameras=[camera(eye=(0, 0, 5))])


def _render(scene, glossy: int) -> np.ndarray:
    settings = warp_rt.RenderSettings(width=24, height=16, spp=1, integrator="whitted", glossy_samples=glossy,
                                      aovs=(), seed=3, threads=1)
    return warp_rt.render(scene, settings).beauty


def test_more_glossy_samples_than_the_cap_trace_the_cap(glossy_scene):
    capped = _render(glossy_scene, GLOSSY_SAMPLES_CAP)
    assert capped[..., :3].mean() > 0.0
    np.testing.assert_array_equal(_render(glossy_scene, GLOSSY_SAMPLES_CAP + 4), capped)
    below = _render(glossy_scene, GLOSSY_SAMPLES_CAP - 1)
    assert not np.array_equal(below, capped)  # below the cap every sample counts (the test can fail)


def test_cost_study_labels_the_capped_row(glossy_scene):
    points = KNOBS["glossy_samples"].build(glossy_scene, (4, GLOSSY_SAMPLES_CAP, 16), 1)
    labels = {dict(p.changes)["glossy_samples"]: p.value for p in points}
    assert labels == {4: "4", GLOSSY_SAMPLES_CAP: str(GLOSSY_SAMPLES_CAP), 16: f"16 ({GLOSSY_SAMPLES_CAP} traced)"}
