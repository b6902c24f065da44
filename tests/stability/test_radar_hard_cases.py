"""Radar hard cases: a sensor inside a closed box, grazing ground, edge-on plates, far and tiny targets,
a stage in centimetres, metal materials, and bad radar input.

Every scan is checked for the invariants of a detection list (finite fields, ranges inside
[min, max], velocities inside +-v_max, finite ADC cube) and for one vs two threads giving the same bytes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scene_builders import make_scene, quad_prototype, translate

from stability.helpers import box_prototype
from warp_rt.core.errors import SettingsError
from warp_rt.core.scene import Material
from warp_rt.sensors.radar import RadarSettings, RadarSpec, scan_frame

FACE_MINUS_X = np.array([[0, 0, -1, 0], [0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1]], np.float64)  # quad +Z -> -X
SPEC = RadarSpec(name="hard", adc_samples=64, loops_per_frame=16, tx=2, rx=4, tube_spacing_deg=1.0,
                 azimuth_fov_deg=90.0, elevation_fov_deg=40.0, min_range_m=0.05, max_range_m=40.0,
                 ramp_end_time_us=20.0, sample_rate_ksps=5000.0, slope_mhz_per_us=20.0).validate()


def checked_scan(scene, pose, spec: RadarSpec = SPEC, **kw):
    a = scan_frame(scene, pose, RadarSettings(spec=spec, threads=1, seed=2, **kw))
    b = scan_frame(scene, pose, RadarSettings(spec=spec, threads=2, seed=2, **kw))
    assert a.detections.tobytes() == b.detections.tobytes(), "detections depend on the thread count"
    assert a.cube.tobytes() == b.cube.tobytes()
    d = a.detections
    for name in d.dtype.names:
        if d.dtype[name].kind == "f":
            assert np.all(np.isfinite(d[name])), name
    assert np.all(np.isfinite(a.cube)) and np.all(np.isfinite(a.range_doppler))
    if len(d):
        assert d["range"].min() >= spec.min_range_m - spec.range_resolution_m
        assert d["range"].max() <= spec.max_range_m + spec.range_resolution_m
        assert np.abs(d["radial_velocity"]).max() <= spec.max_velocity_mps * 1.01
    return a


def test_sensor_inside_a_closed_metal_box():
    """Every tube bounces inside a cavity: finite, deterministic, bounded."""
    box = box_prototype((-1, -1, -1), (1, 1, 1), inward=True, double_sided=True)
    scene = make_scene(prototypes=[box], placements=[(0, np.eye(4))], materials=(Material(metallic=1.0),))
    res = checked_scan(scene, np.eye(4), noise=False)
    assert len(res.detections) >= 1
    assert np.min(np.abs(res.detections["range"] - 1.0)) < 2 * SPEC.range_resolution_m  # the facing wall


SPEC_3D = SPEC.replace(tx=3, tx_positions_halfwl=((0, 0), (4, 0), (2, 1))).validate()  # the AWR1843's rows


def test_elevation_array_inside_a_closed_metal_box():
    """The 2-D virtual array in a cavity (returns from every direction, multipath): finite, deterministic,
    x y z on the sphere of the detection's range, elevations within +-90 deg."""
    box = box_prototype((-1, -1, -1), (1, 1, 1), inward=True, double_sided=True)
    scene = make_scene(prototypes=[box], placements=[(0, np.eye(4))], materials=(Material(metallic=1.0),))
    d = checked_scan(scene, np.eye(4), spec=SPEC_3D).detections
    assert len(d)
    assert np.allclose(np.sqrt(d["x"].astype(np.float64) ** 2 + d["y"] ** 2 + d["z"] ** 2), d["range"], atol=1e-4)
    assert np.all(np.abs(d["elevation"]) <= math.pi / 2)


@pytest.mark.parametrize("height", [1e-3, 0.5])
def test_grazing_ground(height):
    ground = quad_prototype(400.0, path="/Ground")  # the XY plane? quad_prototype lies in z = 0
    scene = make_scene(prototypes=[ground], placements=[(0, np.eye(4))])
    checked_scan(scene, translate(0, 0, height))


def test_edge_on_plate_and_degenerate_geometry():
    """A plate seen exactly edge-on (cos_i = 0) and a zero-size one: no NaN from the 1 / cos_i terms."""
    edge_on = np.array([[1, 0, 0, 5], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], np.float64)  # in the XZ plane
    tiny = translate(5, 1, 0) @ FACE_MINUS_X @ np.diag([1e-9, 1e-9, 1e-9, 1.0])
    scene = make_scene(prototypes=[quad_prototype(1.0)], placements=[(0, edge_on), (0, tiny)])
    checked_scan(scene, np.eye(4), noise=False)


def test_target_beyond_max_range_is_not_reported():
    big = translate(60.0, 0, 0) @ FACE_MINUS_X
    scene = make_scene(prototypes=[quad_prototype(20.0)], placements=[(0, big)], materials=(Material(metallic=1.0),))
    res = checked_scan(scene, np.eye(4), noise=False)
    assert len(res.detections) == 0


def test_metal_and_concrete_plates_by_material_class():
    """No primvar: metallic >= 0.5 is a conductor, else concrete (eps 5.24): |Gamma|^2 apart in RCS."""
    place = [(0, translate(8, 0, 0) @ FACE_MINUS_X)]
    metal = make_scene(prototypes=[quad_prototype(1.0)], placements=place, materials=(Material(metallic=1.0),))
    plain = make_scene(prototypes=[quad_prototype(1.0)], placements=place, materials=(Material(),))
    a = checked_scan(metal, np.eye(4), noise=False).detections
    b = checked_scan(plain, np.eye(4), noise=False).detections
    assert len(a) and len(b)
    gamma = (1 - math.sqrt(5.24)) / (1 + math.sqrt(5.24))
    diff = a["rcs_dbsm"].max() - b["rcs_dbsm"].max()
    assert diff == pytest.approx(-20 * math.log10(abs(gamma)), abs=0.3)


def test_sensor_far_from_the_origin():
    """float32 traversal far away: a target 8 m from a sensor at 1e4 m is still found at 8 m."""
    pose = translate(1.0e4, 0, 0)
    plate = translate(1.0e4 + 8.0, 0, 0) @ FACE_MINUS_X
    scene = make_scene(prototypes=[quad_prototype(1.0)], placements=[(0, plate)], materials=(Material(metallic=1.0),))
    d = checked_scan(scene, pose, noise=False).detections
    assert len(d) and abs(d["range"][np.argmax(d["snr_db"])] - 8.0) < SPEC.range_resolution_m


@pytest.mark.parametrize("changes, match", [
    ({"adc_samples": 4}, "adc_samples must be an integer >= 8"),
    ({"sample_rate_ksps": 100.0}, "ADC samples past the ramp end"),
    ({"false_alarm_rate": 1.5}, "false_alarm_rate"),
    ({"tube_spacing_deg": float("nan")}, "tube_spacing_deg"),
    ({"min_range_m": 50.0}, "min_range_m must be < max_range_m"),
    ({"tx_positions_halfwl": ((0, 0),)}, "tx_positions_halfwl must be 2 pairs"),
    ({"rx_positions_halfwl": ((0, 0), (1, 0), (2, 0), (True, 0))}, "rx_positions_halfwl must be 4 pairs"),
    ({"tx_positions_halfwl": ((0, 0), (1e9, 0))}, "tx_positions_halfwl"),
])
def test_bad_radar_specs_are_one_line_errors(changes, match):
    with pytest.raises(SettingsError, match=match) as err:
        SPEC.replace(**changes).validate()
    assert "\n" not in str(err.value)


def test_bad_settings_are_one_line_errors():
    scene = make_scene(prototypes=[quad_prototype(1.0)], placements=[(0, np.eye(4))])
    for kw, match in (({"seed": -1}, "--seed"), ({"tube_spacing_deg": 0.0}, "--tube-spacing"),
                      ({"max_bounces": 0}, "--bounces"), ({"axes": "up"}, "--sensor-axes")):
        with pytest.raises(SettingsError, match=match):
            scan_frame(scene, np.eye(4), RadarSettings(spec=SPEC, **kw))
    with pytest.raises(SettingsError, match="4x4"):
        scan_frame(scene, np.full((4, 4), np.nan), RadarSettings(spec=SPEC))


def test_absurdly_fast_object_is_clipped_without_warnings(tmp_path):
    """Fuzz finding (--radar, seed 33): a prim translated by 1e20 per time code gave path rates past int64 in
    the echo merge (numpy's 'invalid value encountered in cast').  Rates are clipped to 2e4 m/s: the scan is
    finite and raises no warning."""
    import warnings

    from pxr import Gf, Usd, UsdGeom

    import warp_rt

    path = tmp_path / "fast.usda"
    st = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(st, "Z")
    UsdGeom.Xform.Define(st, "/World/Radar")
    x = UsdGeom.Xform.Define(st, "/World/Mover")
    op = x.AddTranslateOp()
    op.Set(Gf.Vec3d(0, 0, 0), 0)
    op.Set(Gf.Vec3d(1e20, 0, 0), 1)
    m = UsdGeom.Mesh.Define(st, "/World/Mover/Plate")
    m.CreatePointsAttr([(5, -1, -1), (5, 1, -1), (5, 1, 1), (5, -1, 1)])
    m.CreateFaceVertexCountsAttr([4])
    m.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    st.Save()
    scene = warp_rt.load_stage(str(path), time=0.0, default_light=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = checked_scan(scene, "/World/Radar", time=0.0)
    assert len(res.echoes.dldt_mps) and np.all(np.abs(res.echoes.dldt_mps) <= 2.0e4 * (1 + 1e-9))


def test_velocity_field_far_from_the_origin_fits_float32(tmp_path):
    """Fuzz finding (--radar, seed 34): a prim spinning about an axis 3e38 away from the world origin gave a
    velocity field beyond float32 ('overflow encountered in cast'); the tables are clipped to +-1e30, finite,
    without a warning."""
    import warnings

    from pxr import Gf, Usd, UsdGeom

    from warp_rt.usd.velocity import velocity_tables

    st = Usd.Stage.CreateInMemory()
    x = UsdGeom.Xform.Define(st, "/Spin")
    x.AddTranslateOp().Set(Gf.Vec3d(3e38, 0.0, 0.0))
    op = x.AddRotateZOp()
    op.Set(0.0, 0)
    op.Set(90.0, 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        vm, vo = velocity_tables(st, 24.0, {1: ("/Spin", -1)}, 0.0)
    assert np.all(np.isfinite(vm)) and np.all(np.isfinite(vo))
    assert np.abs(vm).max() > 0 and np.abs(vo).max() == pytest.approx(1e30)


def test_live_radar_absurd_step_is_clipped_and_refused_moves_change_nothing():
    """A live radar (fixed pose) on an in-memory scene: a plate moved 1 m in a step of 1e-12 s (1e12 m/s) gives
    path rates clipped to 2e4 m/s, finite detections and no numpy warning; a move refused with a one-line
    SettingsError (NaN) leaves the next scan as it was; 1 and 2 threads give the same bytes."""
    import warnings

    from warp_rt.live import LiveScene

    plate = translate(8.0, 0, 0) @ FACE_MINUS_X
    scene = make_scene(prototypes=[quad_prototype(1.0)], placements=[(0, plate)], materials=(Material(metallic=1.0),))
    path = next(iter(scene.instance_paths.values()))[0]
    outs = []
    for threads in (1, 2):
        live = LiveScene(scene)
        radar = live.radar(np.eye(4), RadarSettings(spec=SPEC, seed=2, threads=threads), step_s=1e-12)
        first = radar.scan_result()
        assert len(first.detections) and abs(first.detections["radial_velocity"]).max() < SPEC.velocity_resolution_mps
        moved = plate.copy()
        moved[0, 3] -= 1.0
        live.set_transform(path, moved.T)  # USD row convention
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            fast = radar.scan_result()
        assert np.all(np.abs(fast.echoes.dldt_mps) <= 2.0e4 * (1 + 1e-9)) and np.abs(fast.echoes.dldt_mps).max() > 1e3
        for name in fast.detections.dtype.names:
            if fast.detections.dtype[name].kind == "f":
                assert np.all(np.isfinite(fast.detections[name])), name
        with pytest.raises(SettingsError) as err:
            live.set_transform(path, np.full((4, 4), np.nan))
        assert "\n" not in str(err.value)
        still = radar.scan_result()  # no move since the last scan: static again, the plate where it was moved to
        assert abs(still.detections["radial_velocity"]).max() < SPEC.velocity_resolution_mps
        assert abs(still.detections["range"][np.argmax(still.detections["snr_db"])] - 7.0) < SPEC.range_resolution_m
        outs.append((first.cube.tobytes(), fast.cube.tobytes(), still.detections.tobytes()))
        live.close()
    assert outs[0] == outs[1]
