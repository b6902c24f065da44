"""Lidar hard cases: grazing beams, a sensor inside geometry, far ranges, far sensors, bad sensor input.

Every cloud is checked for the invariants of a point cloud (finite coordinates, ranges inside
[min, max], non-negative intensity) and for one vs two threads giving the same bytes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scene_builders import SPHERE, make_scene, quad_prototype, translate

from stability.helpers import box_prototype
from warp_rt.core.errors import SettingsError
from warp_rt.sensors.lidar import LidarSettings, LidarSpec, generic_spec, load_preset, scan
from warp_rt.sensors.lidar.presets import beams_for

FACE_MINUS_X = np.array([[0, 0, -1, 0], [0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1]], np.float64)  # quad +Z -> -X


def fan(elevations_deg, columns: int = 90, max_range: float = 100.0, min_range: float = 0.01, **kw) -> LidarSpec:
    params = {"elevation_deg": list(elevations_deg), "columns": columns, "rate_hz": 10.0, "direction": "ccw"}
    return LidarSpec(name="fan", pattern="rotating", pattern_params=params, min_range_m=min_range,
                     max_range_m=max_range, sub_ray_rings=kw.pop("sub_ray_rings", 0), **kw).validate()


def checked_scan(scene, pose, spec: LidarSpec, **kw) -> np.ndarray:
    a = scan(scene, pose, LidarSettings(spec=spec, threads=1, **kw))
    b = scan(scene, pose, LidarSettings(spec=spec, threads=2, **kw))
    assert a.tobytes() == b.tobytes(), "cloud depends on the thread count"
    for name in ("x", "y", "z", "intensity", "reflectivity", "azimuth", "elevation", "time"):
        assert np.all(np.isfinite(a[name])), name
    assert np.all(a["intensity"] >= 0) and np.all(a["reflectivity"] >= 0)
    if kw.get("frame", "sensor") == "sensor":
        r = np.sqrt(a["x"].astype(np.float64) ** 2 + a["y"] ** 2 + a["z"] ** 2)
        assert np.all(r >= spec.min_range_m * (1 - 1e-5)) and np.all(r <= spec.max_range_m * (1 + 1e-5))
    return a


def ground_scene():
    return make_scene(prototypes=[quad_prototype(400.0, path="/Ground")], placements=[(0, np.eye(4))])


@pytest.mark.parametrize("height", [1e-3, 1.0])
def test_grazing_beams_on_a_plane(height):
    els = [-0.5, -0.05, -0.01, 0.0, 0.05]
    spec = fan(els, max_range=150.0, min_range=0.001)
    pts = checked_scan(ground_scene(), translate(0, 0, height), spec, noise=False)
    r = np.sqrt(pts["x"].astype(np.float64) ** 2 + pts["y"] ** 2 + pts["z"] ** 2)
    el = np.radians(np.asarray(els))[pts["ring"]]
    assert np.all(el < 0), "a beam parallel to or above the plane returned"
    expected = height / np.sin(-el)
    assert np.max(np.abs(r - expected) / expected) < 2e-3
    reach = [k for k, e in enumerate(els) if e < 0 and height / math.sin(math.radians(-e)) <= 150.0]
    assert len(pts) == 90 * len(reach)


def test_grazing_beams_with_divergence_and_dual_returns():
    spec = fan([-0.2, -0.02], max_range=50.0, min_range=0.001, divergence_h_rad=3e-3, divergence_v_rad=3e-3,
               sub_ray_rings=2, min_echo_separation_m=0.05)
    pts = checked_scan(ground_scene(), translate(0, 0, 0.01), spec, returns="dual")
    assert len(pts) > 0  # footprints stretched along the plane split into echoes: finite and ordered
    beam = np.round(pts["azimuth"], 5) * 10 + pts["ring"]
    for key in np.unique(beam)[:20]:
        echoes = pts[beam == key]
        r = np.sqrt(echoes["x"].astype(np.float64) ** 2 + echoes["y"] ** 2 + echoes["z"] ** 2)
        assert np.all(np.diff(r) >= 0)


@pytest.mark.parametrize("returns", ["strongest", "dual", "last"])
def test_widest_footprints_on_edges_group_as_the_per_beam_reference(returns):
    """217 sub-rays per beam (sub_ray_rings=8, the most) over box edges in front of a far wall and grazing a plane:
    every beam's hits, grouped into echoes by the lidar (sensors.lidar.returns' per-beam kernel), equal an
    independent per-beam reference (tests/lidar_returns_reference.py) bit for bit; the cloud is finite and the
    same on 1 and 2 threads."""
    from lidar_returns_reference import differences, reference_returns

    from warp_rt.sensors.lidar import _plan, _trace
    from warp_rt.sensors.lidar.returns import group_returns

    wall = translate(6.0, 0, 0) @ FACE_MINUS_X
    scene = make_scene(prototypes=[quad_prototype(400.0, path="/Ground"), box_prototype((-0.4, -0.4, -0.3), (0.4, 0.4, 0.3)),
                                   quad_prototype(20.0, path="/Wall")],
                       placements=[(0, np.eye(4)), (1, translate(2.0, 0.0, 0.3)), (2, wall)])
    spec = fan([-8.0, -2.0, 0.0, 4.0], columns=60, max_range=60.0, min_range=0.01, divergence_h_rad=0.05,
               divergence_v_rad=0.03, sub_ray_rings=8, min_echo_separation_m=0.05)
    settings = LidarSettings(spec=spec, threads=1, returns=returns, noise=False)
    checked_scan(scene, translate(0, 0, 0.3), spec, returns=returns, noise=False)
    plan = _plan(scene, translate(0, 0, 0.3), settings, 0)
    hits = _trace(plan)
    assert hits["range"].shape == (240, 217)
    args = (hits["range"], hits["power"], hits["instance_id"], hits["semantic_id"], spec.min_range_m,
            spec.max_range_m, spec.min_echo_separation_m, returns)
    got, want = group_returns(*args), reference_returns(*args)
    assert differences(got, want) == []
    if returns == "dual":
        assert np.any(np.bincount(got.beam) == 2)  # footprints split over the box's edges: two echoes


def test_sensor_inside_a_closed_box_and_a_sphere():
    box = box_prototype((-2, -3, -1), (2, 3, 4), subdivisions=2)
    scene = make_scene(prototypes=[box], placements=[(0, np.eye(4))])
    spec = generic_spec(8, (-60.0, 60.0), 10.0, 10.0)
    pts = checked_scan(scene, np.eye(4), spec, noise=False)
    assert len(pts) == len(beams_for(spec))  # every beam hits a wall from inside
    x, y, z = (pts[k].astype(np.float64) for k in "xyz")
    on_face = np.isclose(np.abs(x), 2, atol=1e-4) | np.isclose(np.abs(y), 3, atol=1e-4) | \
        np.isclose(z, -1, atol=1e-4) | np.isclose(z, 4, atol=1e-4)
    assert on_face.all()
    sphere = make_scene(shapes=[(SPHERE, translate(0.3, 0, 0), (5.0,), 0)])
    pts = checked_scan(sphere, np.eye(4), spec, noise=False)
    assert len(pts) == len(beams_for(spec))
    d = np.sqrt((pts["x"].astype(np.float64) - 0.3) ** 2 + pts["y"] ** 2 + pts["z"] ** 2)
    assert np.allclose(d, 5.0, atol=1e-4)


def test_far_ranges_and_a_far_sensor():
    wall = quad_prototype(4e4, path="/Wall")
    scene = make_scene(prototypes=[wall], placements=[(0, translate(5e4, 0, 0) @ FACE_MINUS_X)])
    spec = fan([0.0], columns=36, max_range=1e5)
    pts = checked_scan(scene, np.eye(4), spec, noise=False)
    az = pts["azimuth"].astype(np.float64)
    r = np.hypot(pts["x"].astype(np.float64), pts["y"])
    # the 4e4-wide wall spans |tan(az)| <= 0.4: azimuths 0, +-10, +-20 deg
    assert len(pts) == 5 and np.allclose(r, 5e4 / np.cos(az), rtol=1e-5)
    assert np.all(pts["intensity"] > 0)
    # a sensor 1e4 away from the origin, 10 m from a wall: the range keeps float32 accuracy at 1e4
    near = make_scene(prototypes=[quad_prototype(50.0)], placements=[(0, translate(1e4 + 10, 0, 0) @ FACE_MINUS_X)])
    pts = checked_scan(near, translate(1e4, 0, 0), fan([0.0], columns=36, max_range=100.0), noise=False)
    assert len(pts) >= 1 and np.allclose(pts["x"], 10.0, atol=5e-3)
    world = checked_scan(near, translate(1e4, 0, 0), fan([0.0], columns=36, max_range=100.0), noise=False,
                         frame="world")
    assert np.allclose(world["x"], 1e4 + 10, atol=5e-3)


def test_bad_sensor_input_is_one_line():
    scene = ground_scene()
    bad = np.eye(4)
    bad[0, 3] = np.nan
    for call, needle in (
        (lambda: scan(scene, bad, LidarSettings(preset="velodyne_vlp16")), "4x4"),
        (lambda: load_preset("velodyne_vlp17"), "unknown preset"),
        (lambda: generic_spec(0, (-10, 10), 1.0, 10.0), "--channels"),
        (lambda: generic_spec(4, (10, -10), 1.0, 10.0), "--vfov"),
        (lambda: generic_spec(4, (-10, 10), 0.0, 10.0), "--hres"),
        (lambda: fan([0.0], min_range=-1.0), "min_range_m"),
        (lambda: fan([0.0], max_range=-1.0), "max_range_m"),
        (lambda: LidarSettings(preset="velodyne_vlp16", min_range_m=-2.0).validate(), "--min-range"),
        (lambda: fan([]), "zero channels"),
    ):
        with pytest.raises(SettingsError) as info:
            call()
        assert needle in str(info.value) and "\n" not in str(info.value), str(info.value)
