"""The default light rig counts in a stage's Features: on a lightless stage the kernel specialised to
its Features renders what the all-effects kernel renders (the rig's distant light and dome switch
``lights``, ``environment`` and ``shadows`` on; before the fix they were added after the Features
were computed, so the specialised kernel left the headlight out: image means 0.050 vs 0.075)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import ASSETS, require_asset

import warp_rt
from warp_rt.rendering.features import EFFECTS, compute_features
from warp_rt.rendering.renderer import render_with_features
from warp_rt.core.settings import RenderSettings
from tests.rendering.test_feature_kernels import ATOL, RTOL

TEAPOT = ASSETS / "teapot" / "Teapot.usd"
#: The subject is the specialised kernel: the suite's all-effects kernel (conftest) is off.
pytestmark = pytest.mark.specialised_kernels


@pytest.fixture(scope="module")
def teapot():
    require_asset(TEAPOT)
    return warp_rt.load_stage(str(TEAPOT), subdiv_level=1)


@pytest.mark.parametrize("integrator", ["whitted"])  # the bug is in the Features, not an integrator
def test_lightless_stage_specialised_kernel_matches_all_effects(teapot, integrator):
    assert teapot.default_light and not teapot.lights  # the importer leaves the rig to the renderer
    settings = RenderSettings(width=32, height=24, spp=2, integrator=integrator, aovs=(), max_depth=3,
                              shadow_samples=1, glossy_samples=1, seed=3).validate()
    special = compute_features(teapot, settings)
    assert special.lights and special.environment and special.shadows  # the rig's headlight and dome
    everything = dataclasses.replace(special, **{name: True for name in EFFECTS})
    fast = render_with_features(teapot, settings, special)
    slow = render_with_features(teapot, settings, everything)
    plain = warp_rt.render(teapot, settings)  # the renderer's own Features: the same kernel as `special`
    assert fast.beauty[..., :3].mean() > 0.02  # lit by the rig
    np.testing.assert_allclose(fast.beauty, slow.beauty, rtol=RTOL, atol=ATOL)
    np.testing.assert_array_equal(plain.beauty, fast.beauty)


def test_features_without_the_rig_have_no_lights(teapot):
    """--no-default-light: nothing emits, so the Features have no lights (the rig is the only reason)."""
    dark = teapot.replace(default_light=False)
    settings = RenderSettings(width=8, height=8, integrator="whitted", aovs=()).validate()
    f = compute_features(dark, settings)
    assert not f.lights and not f.environment and not f.shadows
