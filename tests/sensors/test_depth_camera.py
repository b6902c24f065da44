"""Depth cameras: structured-light (Nguyen et al. 2012) and time-of-flight models on the depth AOV."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scene_builders import camera, make_scene, quad_prototype, translate

from warp_rt import RenderSettings
from warp_rt.core.errors import SettingsError
from warp_rt.sensors.depth_camera import (StructuredLight, TimeOfFlight, axial_sigma_m, depth_camera,
                                          write_depth_exr)

W, H = 64, 48
WALL_Z, CARD_Z, CARD_HALF_X, CARD_HALF_Y = 3.0, 1.0, 0.1, 0.2


@pytest.fixture(scope="module")
def scenes():
    """A wall 3 m in front of a camera at the origin (looking down -Z); with and without a card at 1 m."""
    wall = quad_prototype(20.0, path="/Wall")
    card = quad_prototype(1.0, path="/Card")
    card_m = translate(0.0, 0.0, -CARD_Z) @ np.diag([2 * CARD_HALF_X, 2 * CARD_HALF_Y, 1.0, 1.0])
    cam = camera(eye=(0, 0, 0), target=(0, 0, -1), focal=18.0)
    plain = make_scene(prototypes=[wall], placements=[(0, translate(0, 0, -WALL_Z))], cameras=[cam])
    carded = make_scene(prototypes=[wall, card], placements=[(0, translate(0, 0, -WALL_Z)), (1, card_m)],
                        cameras=[cam])
    return plain, carded


SETTINGS = RenderSettings(width=W, height=H)


def test_01_noise_free_depth_is_the_ideal_z(scenes):
    plain, _ = scenes
    img = depth_camera(plain, SETTINGS, StructuredLight(), noise=False)
    assert img.valid.all() and np.allclose(img.depth, WALL_Z, atol=1e-5)
    tof = depth_camera(plain, SETTINGS, TimeOfFlight(), noise=False, invalid="nan")
    assert np.allclose(tof.depth, WALL_Z, atol=1e-5)


def test_02_axial_noise_matches_nguyen_model(scenes):
    plain, _ = scenes
    img = depth_camera(plain, SETTINGS, StructuredLight(lateral=False, flying_probability=0.0), seed=1)
    # incidence on the wall = the pixel ray's angle off the optical axis
    ideal = img.ideal.astype(np.float64)
    pos = img.position.astype(np.float64)
    theta = np.arccos(WALL_Z / np.linalg.norm(pos, axis=-1))
    assert np.allclose(theta, img.incidence, atol=1e-3)
    zscore = (img.depth - ideal) / axial_sigma_m(ideal, theta)
    assert abs(zscore.mean()) < 0.05 and abs(zscore.std() - 1.0) < 0.04
    assert math.isclose(axial_sigma_m(np.array(3.0), np.array(0.0)), 0.0012 + 0.0019 * 2.6 ** 2)


def test_03_projector_shadow_matches_geometry(scenes):
    _, carded = scenes
    b = 0.3
    img = depth_camera(carded, SETTINGS, StructuredLight(baseline_m=b), noise=False)
    pos = img.position.astype(np.float64)
    on_wall = np.abs(pos[..., 2] + WALL_Z) < 1e-4
    x, y = pos[..., 0], pos[..., 1]
    # shadow of the card (x in +-0.1, y in +-0.2 at z = -1) cast by the projector at (b, 0, 0) onto z = -3:
    # x0 < x < x1, |y| < y0 on the wall; `deep` is that rectangle shrunk by the margin, `clear` its outside grown by it
    k = WALL_Z / CARD_Z
    x0, x1 = b + (-CARD_HALF_X - b) * k, b + (CARD_HALF_X - b) * k
    y0 = CARD_HALF_Y * k
    margin = 0.05
    clear = on_wall & ((x < x0 - margin) | (x > x1 + margin) | (np.abs(y) > y0 + margin))
    deep = on_wall & (x > x0 + margin) & (x < x1 - margin) & (np.abs(y) < y0 - margin)
    assert deep.sum() > 20
    assert not img.valid[deep].any()
    assert img.valid[clear].all()
    assert img.valid[~on_wall].all()  # the card itself is seen by the projector
    assert np.all(img.depth[~img.valid] == 0.0)  # invalid = 0


def test_04_flying_pixels_at_the_card_edge(scenes):
    _, carded = scenes
    img = depth_camera(carded, SETTINGS, StructuredLight(baseline_m=0.0, lateral=False, axial=False,
                                                         flying_probability=1.0), seed=2)
    mixed = img.valid & (img.depth > CARD_Z + 1e-3) & (img.depth < WALL_Z - 1e-3)
    assert 10 < mixed.sum() < 2 * (W + H)  # along the card's outline only


def test_05_tof_noise_and_low_signal(scenes):
    plain, _ = scenes
    img = depth_camera(plain, SETTINGS, TimeOfFlight(sigma_m=0.01), seed=3)
    res = img.depth - WALL_Z
    assert abs(res.std() / 0.01 - 1.0) < 0.05
    # low signal: rho cos(theta) / z^2 with rho = 0.18 (default material), z = 3
    limit = 0.18 * 0.97 / WALL_Z ** 2
    low = depth_camera(plain, SETTINGS, TimeOfFlight(min_signal=limit), noise=False)
    pos = low.position.astype(np.float64)
    cos = WALL_Z / np.linalg.norm(pos, axis=-1)
    sure = np.abs(cos - 0.97) > 2e-3
    assert np.array_equal(low.valid[sure], (cos >= 0.97)[sure])


def test_06_seeded_and_exr(scenes, tmp_path):
    plain, _ = scenes
    a = depth_camera(plain, SETTINGS, StructuredLight(), seed=5)
    b = depth_camera(plain, SETTINGS.replace(threads=1), StructuredLight(), seed=5)
    c = depth_camera(plain, SETTINGS, StructuredLight(), seed=6)
    assert np.array_equal(a.depth, b.depth) and not np.array_equal(a.depth, c.depth)
    from warp_rt.output.exr import read_exr

    write_depth_exr(tmp_path / "d.exr", a)
    assert np.array_equal(read_exr(tmp_path / "d.exr")["Z"], a.depth)
    with pytest.raises(SettingsError):
        depth_camera(plain, SETTINGS, StructuredLight(min_depth_m=5.0, max_depth_m=1.0))
