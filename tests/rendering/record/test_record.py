"""Ray recording: the recorded segments are the render's own rays, and recording changes no pixel."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import STAGES

import warp_rt
from warp_rt.rendering.renderer import render_with_features


@pytest.fixture(scope="module")
def mirror_glass():
    return warp_rt.load_stage(str(STAGES / "mirror_glass.usda"))


@pytest.mark.parametrize("integrator, spp", [("raycast", 1), ("whitted", 2), ("path", 4)])
def test_recorded_contributions_sum_to_the_pixel(mirror_glass, integrator, spp):
    settings = warp_rt.RenderSettings(width=40, height=30, spp=spp, integrator=integrator, aovs=(), seed=5)
    pixels = [(20, 15), (12, 17), (30, 10), (5, 25)]
    plain = warp_rt.render(mirror_glass, settings)
    recorded = render_with_features(mirror_glass, settings, None, record_pixels=pixels)
    np.testing.assert_array_equal(plain.beauty, recorded.beauty)  # recording changes no pixel
    for rays in recorded.rays:
        x, y = rays["pixel"]
        assert not rays["truncated"]
        assert len(rays["kind"]) >= spp  # at least one camera ray per sample
        total = rays["contribution"].sum(0) / spp
        np.testing.assert_allclose(total, recorded.beauty[y, x, :3], rtol=1e-4, atol=1e-6)
        assert np.all((rays["kind"] == 0) == (rays["depth"] == 1))
