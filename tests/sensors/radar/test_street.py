"""The radar demo stage (stages/radar_street.usda) with both presets: what is where, and how fast it moves."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import warp_rt
from warp_rt.sensors.radar import RadarSettings, scan_frame

STAGE = str(Path(__file__).resolve().parents[3] / "stages" / "radar_street.usda")


@pytest.fixture(scope="module")
def street():
    return warp_rt.load_stage(STAGE, time=24.0, default_light=False)


def _ids(scene) -> dict[str, int]:
    return {path.split("/")[2]: iid for iid, (path, _) in scene.instance_paths.items()}


def test_long_range_preset_sees_the_oncoming_car_corner_reflector_and_wall(street):
    """ARS 408 far scan at t = 1 s: the oncoming car's front at 47.84 m closing at 10 m/s along the lane
    (v_r = -10 x 47.75 / 47.84), the corner reflector at 20.16 m (static), the wall at ~110 m, and no
    detection of the guardrail along the road (a smooth metal surface seen at grazing incidence)."""
    res = scan_frame(street, "/World/Radar", RadarSettings(preset="continental_ars408", time=24.0, noise=False))
    d, spec = res.detections, res.spec
    ids = _ids(street)
    car = d[d["instance_id"] == ids["OncomingCar"]]
    assert len(car)
    best = car[np.argmax(car["snr_db"])]
    r_true = math.hypot(47.75, 3.0)
    assert abs(best["range"] - r_true) < spec.range_resolution_m
    assert abs(best["radial_velocity"] + 10.0 * 47.75 / r_true) < spec.velocity_resolution_mps
    # the car's front (y -3.9 .. -2.1 m) has no specular point for the radar: its return comes mostly from the
    # edge nearest boresight; a 16-element array resolves about 7 deg
    assert math.radians(-5.0) < best["azimuth"] < math.radians(-1.0)
    cr = d[d["instance_id"] == ids["CornerReflector"]]
    assert len(cr) == 1 and abs(cr["range"][0] - math.hypot(20.0, 2.5)) < spec.range_resolution_m
    assert abs(cr["radial_velocity"][0]) < spec.velocity_resolution_mps
    assert np.any(np.abs(d["range"][d["instance_id"] == ids["Wall"]] - 109.75) < 2 * spec.range_resolution_m)
    assert not np.any(d["instance_id"] == ids["Guardrail"])


def test_short_range_preset_sees_the_crossing_cyclist(street):
    """AWR1843 demo profile: the cyclist crossing at 8 m (4 m/s across, azimuth 0: v_r ~ 0) and the pole."""
    res = scan_frame(street, "/World/Radar", RadarSettings(preset="ti_awr1843", time=24.0, noise=False))
    d, spec = res.detections, res.spec
    ids = _ids(street)
    cyc = d[d["instance_id"] == ids["Cyclist"]]
    assert len(cyc)
    best = cyc[np.argmax(cyc["snr_db"])]
    assert abs(best["range"] - 7.7) < 3 * spec.range_resolution_m
    assert abs(best["radial_velocity"]) < spec.velocity_resolution_mps
    assert np.any(d["instance_id"] == ids["Pole"])
