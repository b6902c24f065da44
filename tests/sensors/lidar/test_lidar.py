"""Lidar: patterns, ranges against closed forms, returns, intensity, motion, noise, determinism, outputs, CLI.

Two kernel variants are compiled for the whole file (single ray with intensity; sub-rays with intensity).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from lidar_stages import ground, new_stage, quad, sensor, wall_x
from scene_builders import SPHERE, make_scene, quad_prototype, translate

import warp_rt
from warp_rt.core.errors import SettingsError, StageError
from warp_rt.sensors.lidar import POINT_DTYPE, LidarSettings, LidarSpec, generic_spec, load_preset, scan, scan_frame
from warp_rt.sensors.lidar.presets import beams_for, builtin_presets

VLP16_TABLE = [-15, 1, -13, 3, -11, 5, -9, 7, -7, 9, -5, 11, -3, 13, -1, 15]
PLY_FIELDS = ("x y z intensity reflectivity ring azimuth elevation time return instance_id semantic_id").split()


def one_channel(columns: int = 360, el: float = 0.0, rate: float = 10.0, max_range: float = 100.0, **kw) -> LidarSpec:
    """A 1-beam spinning lidar (CCW, column 0 at azimuth 0), ideal unless kw says otherwise."""
    params = {"elevation_deg": [el], "columns": columns, "rate_hz": rate, "direction": "ccw"}
    return LidarSpec(name="one", pattern="rotating", pattern_params=params, min_range_m=0.05, max_range_m=max_range,
                     sub_ray_rings=kw.pop("sub_ray_rings", 0), rate_hz=rate, **kw).validate()


def ideal(**kw) -> LidarSettings:
    return LidarSettings(noise=False, **kw)


@pytest.fixture(scope="module")
def ground_stage(tmp_path_factory):
    path = tmp_path_factory.mktemp("lidar") / "ground.usda"
    st = new_stage(path)
    ground(st)
    sensor(st, translate=(0.0, 0.0, 2.0))
    st.GetRootLayer().Save()
    return str(path)


@pytest.fixture(scope="module")
def ground_scene(ground_stage):
    return warp_rt.load_stage(ground_stage)


# ---- patterns and presets (no tracing) ----------------------------------------------------------------

def test_01_vlp16_preset_table_and_timing():
    spec = load_preset("velodyne_vlp16")
    b = beams_for(spec)
    assert (b.rings, b.columns) == (16, 1808)  # floor(1 / (10 Hz * 55.296 us))
    assert np.allclose(np.degrees(b.elevation.reshape(16, -1)[:, 0]), VLP16_TABLE)
    t = b.time.reshape(16, 1808)
    assert np.allclose(t[5, 7], 7 * 55.296e-6 + 5 * 2.304e-6)
    # clockwise: azimuth falls by 360 deg * 10 Hz * dt
    az = np.unwrap(b.azimuth.reshape(16, -1)[0])
    assert np.allclose(np.diff(az), -2 * np.pi * 10 * 55.296e-6)


def test_02_every_builtin_preset_loads():
    names = builtin_presets()
    assert {"velodyne_vlp16", "ouster_os1_32", "ouster_os1_128", "livox_rosette", "isaac_grid",
            "isaac_pinhole"} <= set(names)
    shapes = {n: (beams_for(load_preset(n)).rings, beams_for(load_preset(n)).columns) for n in names}
    assert shapes["ouster_os1_128"] == (128, 1024) and shapes["ouster_os1_32"] == (32, 1024)
    assert shapes["isaac_grid"] == (11, 17)  # 1.0 x 1.6 m every 0.1 m, both ends included


def test_03_rosette_is_non_repetitive_and_in_fov():
    spec = load_preset("livox_rosette")
    a, b = beams_for(spec, t0=0.0), beams_for(spec, t0=0.1)
    half = math.radians(38.4) / 2
    for beams in (a, b):
        off_axis = np.arccos(np.clip(beams.direction[:, 0], -1, 1))
        assert off_axis.max() <= half * 1.01
    # frame 1 lands between frame 0's samples: its nearest-neighbour distances are not zero
    d = np.linalg.norm(a.direction[::10, None, :] - b.direction[None, ::10, :], axis=-1).min(axis=1)
    assert np.median(d) > 1e-4


def test_04_user_toml_preset(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text('name = "mine"\npattern = "rotating"\n[pattern_params]\nelevation_deg = [-2.0, 2.0]\n'
                 'columns = 90\nrate_hz = 5.0\n[range]\nmin_m = 0.2\nmax_m = 30.0\n')
    spec = load_preset(str(p))
    assert spec.name == "mine" and spec.max_range_m == 30.0 and spec.rate_hz == 5.0
    assert len(beams_for(spec)) == 180
    p.write_text('pattern = "rotating"\n[pattern_params]\nelevation_deg = []\ncolumns = 9\nrate_hz = 5.0\n')
    with pytest.raises(SettingsError, match="zero channels"):
        load_preset(str(p))


# ---- ranges against closed forms ---------------------------------------------------------------------

def test_10_plane_range_per_ring_and_counts(ground_scene):
    pts = scan(ground_scene, "/World/Lidar", ideal(preset="velodyne_vlp16", sub_ray_rings=0))
    assert pts.dtype == POINT_DTYPE
    el_table = np.radians(VLP16_TABLE)
    r = np.sqrt(pts["x"].astype(float) ** 2 + pts["y"] ** 2 + pts["z"] ** 2)
    expected = 2.0 / np.sin(-el_table[pts["ring"]])
    assert np.max(np.abs(r - expected) / expected) < 2e-5
    # the ring keeps its index: its elevation from x, y, z matches the table to 0.01 deg
    el = np.degrees(np.arctan2(pts["z"], np.hypot(pts["x"], pts["y"])))
    assert np.max(np.abs(el - np.asarray(VLP16_TABLE)[pts["ring"]])) < 0.01
    # points = channels x columns - misses: upward rings and the -1 deg ring (114.6 m > 100 m) miss
    hits = [k for k, e in enumerate(VLP16_TABLE) if e < 0 and 2.0 / math.sin(math.radians(-e)) <= 100.0]
    assert len(pts) == 1808 * len(hits) == 16 * 1808 - 1808 * (16 - len(hits))
    assert set(np.unique(pts["ring"])) == set(hits)
    assert np.all(pts["return"] == 0) and np.all(pts["instance_id"] == 1)


def test_11_sphere_closed_form():
    """Sensor at (-d, 0, 0) facing a sphere of radius R at the origin: r = d cos(g) - sqrt(R^2 - d^2 sin^2 g)."""
    R, d = 2.0, 6.0
    scene = make_scene(shapes=[(SPHERE, np.eye(4), (R,), 0)])
    spec = generic_spec(9, (-16.0, 16.0), 1.0, 10.0).replace(min_range_m=0.05)
    pts = scan(scene, translate(-d, 0, 0), ideal(spec=spec))
    r = np.sqrt(pts["x"].astype(float) ** 2 + pts["y"] ** 2 + pts["z"] ** 2)
    dirs = np.stack([pts["x"], pts["y"], pts["z"]], -1) / r[:, None]
    cos_g = dirs[:, 0]
    sin2 = 1 - cos_g ** 2
    assert np.all(d * d * sin2 <= R * R * (1 + 1e-4))
    expected = d * cos_g - np.sqrt(np.maximum(R * R - d * d * sin2, 0))
    assert len(pts) > 50
    assert np.max(np.abs(r - expected)) < 2e-4
    # every beam whose direction passes the sphere well inside its rim is a point
    beams = beams_for(spec)
    inside = (d * d * (1 - beams.direction[:, 0] ** 2) < (0.98 * R) ** 2) & (beams.direction[:, 0] > 0)
    assert len(pts) >= inside.sum()


def test_12_grid_pattern_heights(ground_scene):
    pts = scan(ground_scene, "/World/Lidar", ideal(preset="isaac_grid"))
    assert len(pts) == 11 * 17
    assert np.allclose(pts["z"], -2.0, atol=1e-5)  # straight down from 2 m, origins on the sensor's grid


# ---- intensity ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def wall_stage(tmp_path_factory):
    path = tmp_path_factory.mktemp("lidar") / "wall.usda"
    st = new_stage(path)
    wall_x(st, 8.0, reflectance=0.5)
    sensor(st)
    st.GetRootLayer().Save()
    return str(path)


def test_20_intensity_falls_with_incidence_and_range(wall_stage, ground_scene):
    scene = warp_rt.load_stage(wall_stage)
    pts = scan(scene, "/World/Lidar", ideal(spec=one_channel(columns=720)))
    az = pts["azimuth"].astype(np.float64)
    assert len(pts) > 100 and np.all(np.abs(az) < math.pi / 2)
    r = 8.0 / np.cos(az)
    # primvars:warp_rt:lidarReflectance = 0.5, cos(incidence) = cos(az), 1/r^2
    assert np.allclose(pts["intensity"], 0.5 * np.cos(az) / r ** 2, rtol=2e-4)
    assert np.allclose(pts["reflectivity"], 0.5 * np.cos(az), rtol=2e-4)
    # without the primvar: the material's albedo luminance (UsdPreviewSurface default 0.18)
    g = scan(ground_scene, "/World/Lidar", ideal(preset="velodyne_vlp16", sub_ray_rings=0))
    assert np.allclose(g["reflectivity"], 0.18 * np.sin(-g["elevation"].astype(np.float64)), rtol=2e-4)


def test_21_atmospheric_attenuation(wall_stage):
    scene = warp_rt.load_stage(wall_stage)
    a = scan(scene, "/World/Lidar", ideal(spec=one_channel(columns=36)))
    b = scan(scene, "/World/Lidar", ideal(spec=one_channel(columns=36, attenuation_per_m=0.01)))
    r = np.sqrt(a["x"].astype(float) ** 2 + a["y"] ** 2)
    assert np.allclose(b["intensity"] / a["intensity"], np.exp(-0.02 * r), rtol=1e-4)
    assert np.allclose(b["reflectivity"], a["reflectivity"], rtol=1e-4)  # calibrated: attenuation undone


# ---- returns -----------------------------------------------------------------------------------------

def _edge_scene():
    """A near wall at x = 5 covering y > 0 and a far wall at x = 10 behind it (host scene, no USD)."""
    near = quad_prototype(20.0, path="/Near")
    far = quad_prototype(200.0, path="/Far")
    rot = np.array([[0, 0, -1, 0], [0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1]], np.float64)  # +Z -> -X facing
    near_m = translate(5.0, 10.0, 0.0) @ rot
    far_m = translate(10.0, 0.0, 0.0) @ rot
    return make_scene(prototypes=[near, far], placements=[(0, near_m), (1, far_m)])


def test_30_edge_gives_dual_returns_at_both_ranges():
    scene = _edge_scene()
    spec = one_channel(columns=3600, divergence_h_rad=0.02, divergence_v_rad=0.02, sub_ray_rings=2,
                       min_echo_separation_m=0.5)
    dual = scan(scene, np.eye(4), ideal(spec=spec, returns="dual"))
    front = np.abs(dual["azimuth"]) < 0.3
    dual = dual[front]
    beam_key = np.round(dual["azimuth"], 6)
    keys, counts = np.unique(beam_key, return_counts=True)
    two = keys[counts == 2]
    assert 3 <= len(two) <= 40  # only the beams whose footprint straddles the edge (azimuth 0)
    assert np.all(np.abs(two) < 0.03)
    for k in two:
        echoes = dual[beam_key == k]
        r = np.sqrt(echoes["x"].astype(float) ** 2 + echoes["y"] ** 2)
        assert list(echoes["return"]) == [0, 1]
        assert abs(r[0] - 5.0) < 0.05 and abs(r[1] - 10.0) < 0.1
    # single-return modes on the same beams: first = near, last = far, strongest = the larger share
    first = scan(scene, np.eye(4), ideal(spec=spec, returns="first"))
    last = scan(scene, np.eye(4), ideal(spec=spec, returns="last"))
    for cloud, want in ((first, 5.0), (last, 10.0)):
        sel = np.isin(np.round(cloud["azimuth"], 6), two)
        assert np.allclose(np.hypot(cloud["x"][sel], cloud["y"][sel]), want, atol=0.1)
    # a beam fully on one flat surface reports its centre ray's range (power-weighted mean)
    centre = dual[(np.abs(dual["azimuth"] - 0.2) < 1e-3)]
    assert len(centre) == 1 and abs(float(centre["x"][0]) - 5.0) < 2e-3


def test_31_min_and_max_range(wall_stage):
    scene = warp_rt.load_stage(wall_stage)
    assert len(scan(scene, "/World/Lidar", ideal(spec=one_channel(columns=36), max_range_m=7.9))) == 0
    far = scan(scene, "/World/Lidar", ideal(spec=one_channel(columns=36), min_range_m=20.0))
    az = np.radians(np.arange(36) * 10.0)
    r = 8.0 / np.cos(az)
    assert len(far) == np.sum((np.cos(az) > 0) & (r >= 20.0) & (r <= 100.0)) == 4  # azimuths +-70, +-80 deg
    assert np.all(np.hypot(far["x"], far["y"]) >= 20.0)
    pts = scan(scene, "/World/Lidar", ideal(spec=one_channel(columns=36), max_range_m=10.0))
    assert np.all(np.hypot(pts["x"], pts["y"]) <= 10.0 + 1e-4)


# ---- motion ------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def moving_stage(tmp_path_factory):
    """The sensor moves at v = 2 m/s along +X toward a wall at x = 8 (24 time codes per second)."""
    path = tmp_path_factory.mktemp("lidar") / "moving.usda"
    st = new_stage(path, fps=24.0)
    wall_x(st, 8.0)
    sensor(st, samples={0.0: (0.0, 0.0, 0.0), 24.0: (2.0, 0.0, 0.0)})
    st.GetRootLayer().Save()
    return str(path)


def test_40_moving_sensor_displaces_points_by_v_times_time(moving_stage):
    scene = warp_rt.load_stage(moving_stage, time=0.0)
    spec = one_channel(columns=360)
    pts = scan(scene, "/World/Lidar", ideal(spec=spec, time=0.0))
    assert len(pts) > 100 and pts["time"].max() > 0.04
    assert np.allclose(pts["x"], 8.0 - 2.0 * pts["time"], atol=2e-4)  # sensor frame at each firing time
    world = scan(scene, "/World/Lidar", ideal(spec=spec, time=0.0, frame="world"))
    assert np.allclose(world["x"], 8.0, atol=2e-4)  # placed with the pose at the firing time
    # frame 1 starts 0.1 s later: 0.2 m closer
    f1 = scan(scene, "/World/Lidar", ideal(spec=spec, time=0.0), frame=1)
    assert np.allclose(f1["x"], 8.0 - 0.2 - 2.0 * f1["time"], atol=2e-4)
    # the default time: a static sensor at the default (first) sample, no distortion
    static = scan(warp_rt.load_stage(moving_stage), "/World/Lidar", ideal(spec=spec))
    assert np.ptp(static["x"]) < 1e-4


# ---- noise and determinism -----------------------------------------------------------------------------

def test_50_noise_statistics_match_sigmas(ground_scene):
    base = load_preset("velodyne_vlp16").replace(sub_ray_rings=0, range_sigma_m=0.05, range_sigma_per_m=0.0)
    pts = scan(ground_scene, "/World/Lidar", LidarSettings(spec=base, seed=3))
    el = np.radians(np.asarray(VLP16_TABLE))[pts["ring"]]
    r = np.sqrt(pts["x"].astype(float) ** 2 + pts["y"] ** 2 + pts["z"] ** 2)
    res = r - 2.0 / np.sin(-el)
    assert abs(res.mean()) < 0.003 and abs(res.std() / 0.05 - 1) < 0.05
    # range-dependent sigma: 0.001 * r
    dep = base.replace(range_sigma_m=0.0, range_sigma_per_m=0.001)
    pts = scan(ground_scene, "/World/Lidar", LidarSettings(spec=dep, seed=4))
    el = np.radians(np.asarray(VLP16_TABLE))[pts["ring"]]
    true = 2.0 / np.sin(-el)
    z = (np.sqrt(pts["x"].astype(float) ** 2 + pts["y"] ** 2 + pts["z"] ** 2) - true) / (0.001 * true)
    assert abs(z.std() - 1) < 0.05
    # elevation jitter: the fired beam's elevation is recovered from the range on the plane
    jit = base.replace(range_sigma_m=0.0, elevation_sigma_deg=0.1)
    pts = scan(ground_scene, "/World/Lidar", LidarSettings(spec=jit, seed=5))
    r = np.sqrt(pts["x"].astype(float) ** 2 + pts["y"] ** 2 + pts["z"] ** 2)
    fired = -np.degrees(np.arcsin(2.0 / r))
    dev = fired - np.asarray(VLP16_TABLE)[pts["ring"]]
    assert abs(dev.std() / 0.1 - 1) < 0.06
    # general dropout rate (CARLA dropoff_general_rate)
    drop = base.replace(range_sigma_m=0.0, dropout_rate=0.3)
    kept = len(scan(ground_scene, "/World/Lidar", LidarSettings(spec=drop, seed=6))) / (7 * 1808)
    assert abs(kept - 0.7) < 0.02
    # intensity dropout (CARLA): kept with probability 1 - zero * (1 - I / limit) below the limit
    ref = scan(ground_scene, "/World/Lidar", LidarSettings(spec=base.replace(range_sigma_m=0.0), noise=False))
    limit = float(np.percentile(ref["intensity"], 80))
    keep_p = np.where(ref["intensity"] > limit, 1.0, 1.0 - 0.6 * (1.0 - ref["intensity"] / limit))
    idrop = base.replace(range_sigma_m=0.0, dropout_intensity_limit=limit, dropout_zero_intensity=0.6)
    kept = len(scan(ground_scene, "/World/Lidar", LidarSettings(spec=idrop, seed=9)))
    assert abs(kept - keep_p.sum()) < 4 * math.sqrt(np.sum(keep_p * (1 - keep_p)))
    # --no-noise: every random effect off
    clean = scan(ground_scene, "/World/Lidar", LidarSettings(spec=drop.replace(range_sigma_m=0.05), noise=False))
    assert len(clean) == 7 * 1808


def test_51_same_seed_same_cloud_whatever_threads(ground_scene):
    spec = load_preset("velodyne_vlp16").replace(azimuth_sigma_deg=0.05, dropout_rate=0.1)
    a = scan(ground_scene, "/World/Lidar", LidarSettings(spec=spec, seed=7, threads=1))
    b = scan(ground_scene, "/World/Lidar", LidarSettings(spec=spec, seed=7, threads=2))
    c = scan(ground_scene, "/World/Lidar", LidarSettings(spec=spec, seed=8, threads=2))
    assert a.tobytes() == b.tobytes()
    assert a.tobytes() != c.tobytes()


# ---- Omniverse attributes, outputs, CLI --------------------------------------------------------------

def test_60_omni_sensor_core_attributes(tmp_path):
    from pxr import Sdf

    path = tmp_path / "omni.usda"
    st = new_stage(path)
    ground(st)
    prim = sensor(st, translate=(0, 0, 2.0)).GetPrim()
    attrs = {"scanType": (Sdf.ValueTypeNames.Token, "ROTARY"), "rotationDirection": (Sdf.ValueTypeNames.Token, "CCW"),
             "scanRateBaseHz": (Sdf.ValueTypeNames.UInt, 10), "patternFiringRateHz": (Sdf.ValueTypeNames.UInt, 3600),
             "nearRangeM": (Sdf.ValueTypeNames.Float, 0.3), "farRangeM": (Sdf.ValueTypeNames.Float, 50.0),
             "emitterState:s001:elevationDeg": (Sdf.ValueTypeNames.FloatArray, [-10.0, -20.0]),
             "emitterState:s001:azimuthDeg": (Sdf.ValueTypeNames.FloatArray, [0.0, 0.0]),
             "emitterState:s001:fireTimeNs": (Sdf.ValueTypeNames.UIntArray, [0, 1000])}
    for name, (typ, value) in attrs.items():
        prim.CreateAttribute(f"omni:sensor:Core:{name}", typ).Set(value)
    st.GetRootLayer().Save()
    scene = warp_rt.load_stage(str(path))
    res = scan_frame(scene, "/World/Lidar", ideal())
    assert res.range_image.shape == (2, 360)
    el = np.degrees(np.arctan2(res.points["z"], np.hypot(res.points["x"], res.points["y"])))
    assert np.allclose(el, np.array([-10.0, -20.0])[res.points["ring"]], atol=0.01)
    assert len(res.points) == 720


def test_61_ply_and_range_image_roundtrip(ground_scene, tmp_path):
    from warp_rt.output.exr import read_exr
    from warp_rt.sensors.lidar import write_ply, write_range_image
    from warp_rt.sensors.lidar.output import read_ply

    res = scan_frame(ground_scene, "/World/Lidar", ideal(preset="velodyne_vlp16", sub_ray_rings=0))
    write_ply(tmp_path / "c.ply", res.points)
    back = read_ply(tmp_path / "c.ply")
    assert list(back.dtype.names) == PLY_FIELDS
    for name in PLY_FIELDS:
        assert np.array_equal(back[name], res.points[name])
    write_range_image(tmp_path / "r.exr", res)
    ch = read_exr(tmp_path / "r.exr")
    assert ch["range"].shape == (16, 1808)
    r = np.sqrt(res.points["x"].astype(float) ** 2 + res.points["y"] ** 2 + res.points["z"] ** 2)
    img = ch["range"][res.points["ring"], np.arange(len(res.points)) % 1808]
    assert np.allclose(img, r, rtol=1e-5)
    assert np.all(ch["range"][1] == 0)  # the +1 deg ring: no return


def test_62_cli_writes_outputs(ground_stage, tmp_path, capsys):
    from warp_rt.cli import main

    out = tmp_path / "c.ply"
    rc = main(["lidar", ground_stage, "--sensor", "/World/Lidar", "--preset", "generic", "--channels", "4",
               "--vfov", "-30", "-10", "--hres", "2", "--rate", "10", "-o", str(out), "--frames", "2",
               "--time", "0", "--range-image", str(tmp_path / "r.exr"), "--no-noise"])
    assert rc == 0, capsys.readouterr().err
    from warp_rt.sensors.lidar.output import read_ply

    for k in range(2):
        assert len(read_ply(tmp_path / f"c_{k:04d}.ply")) == 4 * 180
        assert (tmp_path / f"r_{k:04d}.exr").is_file()


@pytest.mark.parametrize("args, needle", [
    (["--preset", "no_such_lidar"], "unknown preset"),
    (["--preset", "velodyne_vlp16", "--sensor", "/World/Nope"], "/World/Nope"),
    (["--preset", "generic", "--channels", "0"], "--channels"),
    (["--preset", "velodyne_vlp16", "--min-range", "-1"], "--min-range"),
    (["--preset", "velodyne_vlp16", "--max-range", "-5"], "--max-range"),
])
def test_63_bad_input_one_line_no_file(ground_stage, tmp_path, capsys, args, needle):
    from warp_rt.cli import main

    out = tmp_path / "bad.ply"
    argv = ["lidar", ground_stage, "-o", str(out)]
    if "--sensor" not in args:
        argv += ["--sensor", "/World/Lidar"]
    rc = main(argv + args)
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("warp-rt: error:") and needle in err and "\n" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_64_api_errors(ground_scene):
    with pytest.raises(StageError, match="/World/Missing"):
        scan(ground_scene, "/World/Missing", ideal(preset="velodyne_vlp16"))
    with pytest.raises(SettingsError, match="--returns"):
        scan(ground_scene, "/World/Lidar", ideal(preset="velodyne_vlp16", returns="best"))
    with pytest.raises(SettingsError, match="omni:sensor:Core"):
        scan(ground_scene, "/World/Lidar", ideal())
    with pytest.raises(SettingsError):
        LidarSpec(name="x", pattern="rotating", min_range_m=-1.0).validate()


def test_65_screenshot_offscreen(ground_scene, tmp_path):
    from warp_rt.sensors.lidar.view import show_cloud

    res = scan_frame(ground_scene, "/World/Lidar", ideal(spec=generic_spec(4, (-30, -10), 4.0, 10.0)))
    show_cloud(ground_scene, res, screenshot=str(tmp_path / "v.png"), color_by="ring", window_size=(160, 120))
    from PIL import Image

    img = np.asarray(Image.open(tmp_path / "v.png"))
    assert img.shape[:2] == (120, 160) and img.std() > 1.0


def test_32_cutout_edge_gives_two_returns(tmp_path):
    """A quad cut away (opacity texture + opacityThreshold) on its left half, a floor 1 m below it: a beam
    straddling the cut edge reports both surfaces; beams fully on either side one each."""
    from pxr import Sdf, Usd, UsdGeom, UsdShade
    from tests.usd.test_textures import quad_stage

    rgba = np.zeros((4, 8, 4), np.uint8)
    rgba[:, :, :3] = 200
    rgba[:, 4:, 3] = 255  # alpha 1 for x > 0.5
    path = quad_stage(tmp_path, rgba, wrap="clamp")
    stage = Usd.Stage.Open(str(path))
    surf = UsdShade.Shader(stage.GetPrimAtPath("/Looks/M/Surf"))
    tex = UsdShade.Shader(stage.GetPrimAtPath("/Looks/M/Tex"))
    surf.CreateInput("opacity", Sdf.ValueTypeNames.Float).ConnectToSource(tex.CreateOutput("a", Sdf.ValueTypeNames.Float))
    surf.CreateInput("opacityThreshold", Sdf.ValueTypeNames.Float).Set(0.5)
    quad(stage, "/Floor", [(-5, -5, -1), (5, -5, -1), (5, 5, -1), (-5, 5, -1)])
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.GetRootLayer().Save()
    scene = warp_rt.load_stage(str(path))
    spec = LidarSpec(name="probe", pattern="grid",
                     pattern_params={"resolution_m": 0.3, "size_m": [0.6, 0.0], "direction": [0.0, 0.0, -1.0]},
                     min_range_m=0.1, max_range_m=10.0, divergence_h_rad=0.1, divergence_v_rad=0.1, sub_ray_rings=2,
                     min_echo_separation_m=0.5).validate()
    pts = scan(scene, translate(0.5, 0.5, 2.0), ideal(spec=spec, returns="dual"))
    by_x = {round(float(x), 2): sorted(-pts["z"][np.isclose(pts["x"], x, atol=1e-3)].astype(float).round(3))
            for x in (-0.3, 0.0, 0.3)}
    # ranges within 0.01: the footprint (+-0.05 rad, 0.1 m at 2 m) slants its sub-rays by up to 0.13 %
    assert len(by_x[-0.3]) == 1 and abs(by_x[-0.3][0] - 3.0) < 0.01  # over the cut-away half: the floor only
    assert len(by_x[0.3]) == 1 and abs(by_x[0.3][0] - 2.0) < 0.01  # over the opaque half: the quad only
    assert len(by_x[0.0]) == 2 and abs(by_x[0.0][0] - 2.0) < 0.01 and abs(by_x[0.0][1] - 3.0) < 0.01


def test_41_moving_object_seen_at_its_slice_time(tmp_path):
    """A wall moving at -2 m/s along X toward a static sensor: with K object slices, a beam fired in slice j
    sees the wall where it is at the middle of slice j."""
    from pxr import Gf, UsdGeom

    path = tmp_path / "moving_wall.usda"
    st = new_stage(path, fps=24.0)
    wall_x(st, 0.0)
    op = UsdGeom.Xformable(st.GetPrimAtPath("/World/Wall")).AddTranslateOp()
    op.Set(Gf.Vec3d(8.0, 0, 0), 0.0)
    op.Set(Gf.Vec3d(6.0, 0, 0), 24.0)
    sensor(st)
    st.GetRootLayer().Save()
    scene = warp_rt.load_stage(str(path), time=0.0)
    spec = one_channel(columns=360)
    k = 5
    pts = scan(scene, "/World/Lidar", ideal(spec=spec, time=0.0, object_slices=k))
    duration = 359 / 3600.0
    width = duration / k
    mid = (np.minimum(np.floor(pts["time"] / width), k - 1) + 0.5) * width
    assert len(pts) > 100
    assert np.allclose(pts["x"], 8.0 - 2.0 * mid, atol=2e-4)
    frozen = scan(scene, "/World/Lidar", ideal(spec=spec, time=0.0))
    assert np.allclose(frozen["x"], 8.0, atol=2e-4)
