"""ROS 2 recordings (warp_rt.io): every file is decoded by an independent reader (rosbags) and compared
with what warp_rt wrote elsewhere (the PLY clouds, the EXR and camera.json of the same render), bit for bit;
CameraInfo + TF project a point to the pixel cv2.projectPoints gives with the camera.json coefficients."""

from __future__ import annotations

import json
import math
import types
from pathlib import Path

import numpy as np
import pytest

rosbags = pytest.importorskip("rosbags")
cv2 = pytest.importorskip("cv2")

from datasets_helpers import stage_text

from warp_rt import SettingsError
from warp_rt.cli import main
from paths import REPO

ROOT = REPO
LIDAR_STAGE = ROOT / "stages" / "lidar_demo.usda"
LIDAR_ARGS = ["--sensor", "/World/Car/Lidar", "--preset", "velodyne_vlp16", "--no-noise"]


def read_bag(path) -> list[tuple[str, str, int, object]]:
    """(topic, msgtype, log time [ns], message) of every message, decoded by rosbags."""
    from rosbags.highlevel import AnyReader

    out = []
    with AnyReader([Path(path)]) as reader:
        for conn, t, raw in reader.messages():
            out.append((conn.topic, conn.msgtype, t, reader.deserialize(raw, conn.msgtype)))
    return out


def seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def quat_matrix(q) -> np.ndarray:
    """Rotation of a unit quaternion (x, y, z, w), written out (independent of scipy)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def tf_matrix(tf) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_matrix(tf.transform.rotation)
    t = tf.transform.translation
    m[:3, 3] = (t.x, t.y, t.z)
    return m


def cloud_array(msg) -> np.ndarray:
    """A PointCloud2 as a structured array built from its own fields (names, offsets, datatypes)."""
    types_ = {1: "i1", 2: "u1", 3: "<i2", 4: "<u2", 5: "<i4", 6: "<u4", 7: "<f4", 8: "<f8"}
    dtype = np.dtype({"names": [f.name for f in msg.fields], "formats": [types_[f.datatype] for f in msg.fields],
                      "offsets": [f.offset for f in msg.fields], "itemsize": msg.point_step})
    return np.frombuffer(np.asarray(msg.data, np.uint8).tobytes(), dtype)


# --- lidar ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def lidar_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("lidar_mcap")
    runs = {}
    for name, extra in (("default", []), ("timed", ["--time", "12"])):
        for suffix in ("mcap", "ply"):
            out = tmp / f"{name}.{suffix}"
            assert main(["lidar", str(LIDAR_STAGE), *LIDAR_ARGS, "--frames", "2", *extra, "-o", str(out)]) == 0
        runs[name] = tmp / f"{name}.mcap"
    return tmp, runs


def test_point_clouds_are_the_ply_clouds_bit_for_bit(lidar_runs):
    """Each frame's PointCloud2 holds the PLY's fields, in its order and types, and the same bytes."""
    from warp_rt.sensors.lidar import POINT_DTYPE
    from warp_rt.sensors.lidar.output import read_ply

    tmp, runs = lidar_runs
    clouds = [m for topic, _, _, m in read_bag(runs["default"]) if topic == "/Lidar/points"]
    assert len(clouds) == 2
    for k, msg in enumerate(clouds):
        ply = read_ply(tmp / f"default_{k:04d}.ply")
        assert [f.name for f in msg.fields] == list(ply.dtype.names) == list(POINT_DTYPE.names)
        assert msg.point_step == sum(POINT_DTYPE[n].itemsize for n in POINT_DTYPE.names) == 47
        assert msg.is_dense and not msg.is_bigendian and msg.height == 1 and msg.width == len(ply) > 1000
        assert msg.row_step == msg.point_step * msg.width
        assert msg.header.frame_id == "Lidar"
        cloud = cloud_array(msg)
        for name in POINT_DTYPE.names:
            assert cloud.dtype[name] == np.dtype(ply.dtype[name]).newbyteorder("<"), name
            np.testing.assert_array_equal(cloud[name], ply[name], err_msg=name)


def test_scan_stamps_are_the_scan_starts(lidar_runs):
    """Default time: frame k at k / rate (VLP-16: 10 Hz); --time 12 at 24 fps: 0.5 s, then 0.6 s."""
    _, runs = lidar_runs
    for name, expected in (("default", (0.0, 0.1)), ("timed", (0.5, 0.6))):
        msgs = [(t, m) for topic, _, t, m in read_bag(runs[name]) if topic == "/Lidar/points"]
        assert [seconds(m.header.stamp) for _, m in msgs] == pytest.approx(expected, abs=1e-9)
        assert [t for t, _ in msgs] == [round(e * 1e9) for e in expected]


def test_tf_places_the_lidar_where_usd_has_it(lidar_runs):
    """Static sensor: one /tf_static transform; a moving one: one /tf transform per scan start, equal to
    the prim's world transform from pxr at that time code (12 and 12 + 24 / 10)."""
    from pxr import Usd, UsdGeom

    _, runs = lidar_runs
    stage = Usd.Stage.Open(str(LIDAR_STAGE))
    prim = stage.GetPrimAtPath("/World/Car/Lidar")

    def usd_pose(code):
        tc = Usd.TimeCode.Default() if code is None else Usd.TimeCode(code)
        return np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(tc)).T

    static = [m for topic, _, _, m in read_bag(runs["default"]) if topic == "/tf_static"]
    assert [topic for topic, *_ in read_bag(runs["default"]) if topic == "/tf"] == []
    assert len(static) == 1 and len(static[0].transforms) == 1
    tf = static[0].transforms[0]
    assert (tf.header.frame_id, tf.child_frame_id) == ("world", "Lidar")
    np.testing.assert_allclose(tf_matrix(tf), usd_pose(None), atol=1e-12)
    moving = [m for topic, _, _, m in read_bag(runs["timed"]) if topic == "/tf"]
    assert len(moving) == 2
    for msg, code in zip(moving, (12.0, 14.4)):
        (tf,) = msg.transforms
        assert seconds(tf.header.stamp) == pytest.approx(code / 24.0, abs=1e-9)
        np.testing.assert_allclose(tf_matrix(tf), usd_pose(code), atol=1e-9)


# --- cameras: CameraInfo of every lens model ---------------------------------------------------------

W, H = 96, 64
LENSES = {  # token: (fx, fy, cx, cy, coefficients in COEFF_NAMES order), expected ROS model
    "pinhole5": ("opencvPinhole", (70.0, 72.0, 47.3, 30.8, (-0.25, 0.06, 0.002, -0.003, -0.004) + (0.0,) * 7),
                 "plumb_bob"),
    "rational": ("opencvPinhole", (70.0, 72.0, 47.3, 30.8, (-0.25, 0.06, 0.002, -0.003, -0.004, 0.01, 0.002, 0.0)
                                   + (0.0,) * 4), "rational_polynomial"),
    "fisheye": ("opencvFisheye", (30.0, 30.0, 47.5, 31.5, (0.05, -0.01, 0.002, -0.0005)), "equidistant"),
}


def lens_calibration(key: str) -> tuple[dict, np.ndarray]:
    """(camera.json dict, [4, 4] T_world_camera) of a lens at a tilted pose (warp_rt.core.lens.calibration)."""
    from scipy.spatial.transform import Rotation

    from warp_rt.core.lens import MODEL_TOKENS, LensDistortion, calibration

    token, (fx, fy, cx, cy, coeffs), _ = LENSES[key]
    lens = LensDistortion(MODEL_TOKENS[token], fx, fy, cx, cy, (W, H), coeffs)
    c2w = np.eye(4)
    c2w[:3, :3] = Rotation.from_euler("xyz", (5.0, -10.0, 3.0), degrees=True).as_matrix()
    c2w[:3, 3] = (0.5, -0.25, 1.0)
    model = types.SimpleNamespace(camera_to_world=c2w, window=(-0.5, 0.5, -0.3, 0.3), width=W, height=H)
    calib = json.loads(json.dumps(calibration(model, lens)))  # as camera.json holds it
    return calib, np.asarray(calib["T_world_camera"])


def world_points(t_world_camera: np.ndarray) -> np.ndarray:
    """Points 3..6 m in front of the camera, off axis, in world coordinates."""
    rng = np.random.default_rng(3)
    cam = np.column_stack([rng.uniform(-0.4, 0.4, 12), rng.uniform(-0.3, 0.3, 12), np.ones(12)])
    cam *= rng.uniform(3.0, 6.0, 12)[:, None]
    return cam @ t_world_camera[:3, :3].T + t_world_camera[:3, 3]


def cv_project(points_cam: np.ndarray, K, D, fisheye: bool) -> np.ndarray:
    K = np.asarray(K, np.float64).reshape(3, 3)
    D = np.asarray(D, np.float64)
    z = np.zeros(3)
    if fisheye:
        return cv2.fisheye.projectPoints(points_cam.reshape(-1, 1, 3), z, z, K, D)[0].reshape(-1, 2)
    return cv2.projectPoints(points_cam, z, z, K, D)[0].reshape(-1, 2)


@pytest.mark.parametrize("key", sorted(LENSES))
def test_camera_info_projects_as_camera_json(tmp_path, key):
    """CameraInfo's K and D are camera.json's (in ROS's model), TF gives the camera.json pose, and a
    world point goes to the same pixel through (TF, CameraInfo) as through camera.json in cv2."""
    from warp_rt.io import McapRecorder

    calib, pose = lens_calibration(key)
    rgb = np.random.default_rng(1).integers(0, 256, (H, W, 3), dtype=np.uint8)
    with McapRecorder(tmp_path / "cam.mcap") as rec:
        rec.add_capture(rgb, 1.25, "/World/Cam", calibration=calib, camera_to_world=pose)
    msgs = {topic: m for topic, _, _, m in read_bag(tmp_path / "cam.mcap")}
    assert set(msgs) == {"/Cam/image_raw", "/Cam/camera_info", "/tf_static"}
    info = msgs["/Cam/camera_info"]
    assert info.distortion_model == LENSES[key][2]
    assert (info.width, info.height) == (W, H) and info.header.frame_id == "Cam_optical"
    assert seconds(info.header.stamp) == 1.25
    np.testing.assert_array_equal(np.asarray(info.k).reshape(3, 3), np.asarray(calib["K"]))
    n = len(info.d)
    assert n == {"plumb_bob": 5, "rational_polynomial": 8, "equidistant": 4}[info.distortion_model]
    np.testing.assert_array_equal(info.d, np.asarray(calib["dist_coeffs"])[:n])
    assert not np.any(np.asarray(calib["dist_coeffs"])[n:])  # nothing dropped
    np.testing.assert_array_equal(np.asarray(info.p).reshape(3, 4)[:, :3], np.asarray(calib["K"]))
    np.testing.assert_array_equal(np.asarray(info.r), np.eye(3).ravel())
    image = msgs["/Cam/image_raw"]
    assert image.encoding == "rgb8" and image.step == 3 * W
    np.testing.assert_array_equal(np.asarray(image.data).reshape(H, W, 3), rgb)

    (tf,) = msgs["/tf_static"].transforms
    assert (tf.header.frame_id, tf.child_frame_id) == ("world", "Cam_optical")
    pts = world_points(pose)
    fisheye = info.distortion_model == "equidistant"
    w2c_ros = np.linalg.inv(tf_matrix(tf))
    ros_px = cv_project(pts @ w2c_ros[:3, :3].T + w2c_ros[:3, 3], info.k, info.d, fisheye)
    w2c = np.asarray(calib["world_to_camera"])
    json_px = cv_project(pts @ w2c[:3, :3].T + w2c[:3, 3], calib["K"], calib["dist_coeffs"], fisheye)
    assert np.all((json_px > 0) & (json_px < (W, H)))
    np.testing.assert_allclose(ros_px, json_px, atol=1e-6)


def test_ftheta_lens_warns_once_and_writes_camera_json(tmp_path, caplog):
    """f-theta has no ROS model: no CameraInfo, one warning naming the camera, camera.json beside."""
    from warp_rt.core.lens import LensDistortion, LensModel, calibration
    from warp_rt.io import McapRecorder

    lens = LensDistortion(LensModel.FTHETA, 0.0, 0.0, 47.5, 31.5, (W, H), (0.0, 0.02, 1e-5, 0.0, 0.0), 200.0)
    model = types.SimpleNamespace(camera_to_world=np.eye(4), window=(-0.5, 0.5, -0.3, 0.3), width=W, height=H)
    calib = calibration(model, lens)
    rgb = np.zeros((H, W, 3), np.uint8)
    with caplog.at_level("WARNING", logger="warp_rt"), McapRecorder(tmp_path / "f.mcap") as rec:
        for t in (0.0, 0.1):
            rec.add_capture(rgb, t, "/World/Fish", calibration=calib, camera_to_world=np.eye(4))
    warnings = [r.getMessage() for r in caplog.records if "no ROS camera model" in r.getMessage()]
    assert len(warnings) == 1 and "/World/Fish" in warnings[0] and "ftheta" in warnings[0]
    topics = [topic for topic, *_ in read_bag(tmp_path / "f.mcap")]
    assert topics.count("/Fish/image_raw") == 2 and "/Fish/camera_info" not in topics
    assert json.loads((tmp_path / "f.camera.json").read_text()) == json.loads(json.dumps(calib))


# --- a render ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def render_pair(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("render_mcap")
    stage = tmp / "s.usda"
    stage.write_text(stage_text().replace("metersPerUnit = 1", "metersPerUnit = 0.5"))
    args = ["render", str(stage), "--width", "32", "--height", "24", "--spp", "1", "--integrator", "raycast",
            "--float", "--time", "6"]
    assert main([*args, "-o", str(tmp / "frame.exr")]) == 0
    assert main([*args, "-o", str(tmp / "frame.mcap")]) == 0
    return tmp


def test_rendered_capture_is_the_exr_and_camera_json(render_pair):
    """render -o frame.mcap: rgb8 = the PNG preview's encoding of the EXR beauty; 32FC1 depth = the EXR's
    distance_to_image_plane in metres (metersPerUnit 0.5); CameraInfo = camera.json; stamp = 6 / 24 s;
    TF = camera.json's pose with its translation in metres."""
    from warp_rt.output.exr import read_exr
    from warp_rt.output.png import to_srgb8

    tmp = render_pair
    exr = read_exr(tmp / "frame.exr")
    calib = json.loads((tmp / "frame.camera.json").read_text())
    assert not (tmp / "frame.camera.json").with_name("frame.mcap.camera.json").exists()
    msgs = {topic: m for topic, _, _, m in read_bag(tmp / "frame.mcap")}
    assert set(msgs) == {"/Camera/image_raw", "/Camera/camera_info", "/Camera/depth/image_raw",
                         "/Camera/depth/camera_info", "/tf_static"}
    beauty = np.dstack([exr[c] for c in ("R", "G", "B", "A")])
    rgb = np.asarray(msgs["/Camera/image_raw"].data).reshape(24, 32, 3)
    np.testing.assert_array_equal(rgb, to_srgb8(beauty))
    assert rgb.std() > 0
    depth_msg = msgs["/Camera/depth/image_raw"]
    assert depth_msg.encoding == "32FC1" and depth_msg.step == 4 * 32
    depth = np.frombuffer(np.asarray(depth_msg.data, np.uint8).tobytes(), "<f4").reshape(24, 32)
    expected = (exr["distance_to_image_plane.Z"].astype(np.float64) * 0.5).astype(np.float32)
    np.testing.assert_array_equal(depth, expected)
    assert np.isinf(depth).any() and np.isfinite(depth).any()
    info = msgs["/Camera/camera_info"]
    assert info.distortion_model == "plumb_bob" and list(info.d) == [0.0] * 5
    np.testing.assert_array_equal(np.asarray(info.k).reshape(3, 3), np.asarray(calib["K"]))
    assert seconds(info.header.stamp) == pytest.approx(0.25, abs=1e-9)
    (tf,) = msgs["/tf_static"].transforms
    pose = np.asarray(calib["T_world_camera"])
    pose[:3, 3] *= 0.5
    np.testing.assert_allclose(tf_matrix(tf), pose, atol=1e-12)


# --- atomicity ------------------------------------------------------------------------------------


def test_interrupted_recording_leaves_nothing(tmp_path):
    """An exception (Ctrl-C) inside the recorder: no file, no temporary, an old file untouched."""
    from warp_rt.io import McapRecorder
    from warp_rt.sensors.lidar import POINT_DTYPE

    pts = np.zeros(4, POINT_DTYPE)
    with pytest.raises(KeyboardInterrupt), McapRecorder(tmp_path / "a.mcap") as rec:
        rec.add_scan(pts, 0.0, "/L")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "b.mcap").write_bytes(b"old")
    with pytest.raises(KeyboardInterrupt), McapRecorder(tmp_path / "b.mcap") as rec:
        rec.add_scan(pts, 0.0, "/L")
        raise KeyboardInterrupt
    assert [p.name for p in tmp_path.iterdir()] == ["b.mcap"] and (tmp_path / "b.mcap").read_bytes() == b"old"
    rec = McapRecorder(tmp_path / "b.mcap")
    rec.add_scan(pts, 0.0, "/L")
    assert (tmp_path / "b.mcap").read_bytes() == b"old"  # nothing moves before close
    rec.close()
    (msg,) = [m for _, _, _, m in read_bag(tmp_path / "b.mcap")]
    assert msg.width == 4 and not math.isnan(seconds(msg.header.stamp))


def test_mcap_has_its_summary(tmp_path):
    """A closed recording has the MCAP summary (statistics, channel and chunk indexes): read by mcap's
    own indexed reader without scanning."""
    from mcap.reader import make_reader

    from warp_rt.io import McapRecorder
    from warp_rt.sensors.lidar import POINT_DTYPE

    with McapRecorder(tmp_path / "s.mcap") as rec:
        for k in range(3):
            rec.add_scan(np.zeros(5, POINT_DTYPE), 0.1 * k, "/L", np.eye(4))
    with open(tmp_path / "s.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count == 4  # 3 clouds + 1 /tf_static
    assert sorted(c.topic for c in summary.channels.values()) == ["/L/points", "/tf_static"]
    assert summary.chunk_indexes


@pytest.mark.subprocess
def test_importing_warp_rt_io_loads_no_encoder():
    """``import warp_rt.io`` stays light: mcap, mcap_ros2, scipy and pxr load only when a recorder is made."""
    import os
    import subprocess
    import sys

    code = ("import sys, warp_rt.io; print(sorted({m.split('.')[0] for m in sys.modules} & "
            "{'mcap', 'mcap_ros2', 'scipy', 'pxr', 'warp'}))")
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=str(ROOT)),
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]"


def test_render_time_range_records_a_sequence(tmp_path, capsys):
    """render --time 0:2 -o seq.mcap: three captures stamped 0, 1/24, 2/24 s, each the image a single
    render at that time code records; a static camera: one /tf_static transform.  A range with -o .exr
    is one line."""
    stage = tmp_path / "s.usda"
    stage.write_text(stage_text().replace('double3 xformOp:translate = (-1.5, 0.0, 0.0)',
                                          'double3 xformOp:translate.timeSamples = {0: (-1.5, 0, 0), 2: (1.5, 0, 0)}'))
    args = ["render", str(stage), "--width", "16", "--height", "12", "--spp", "1", "--integrator", "raycast"]
    assert main([*args, "--time", "0:2", "-o", str(tmp_path / "seq.mcap")]) == 0
    assert main([*args, "--time", "1", "-o", str(tmp_path / "one.mcap")]) == 0
    seq = read_bag(tmp_path / "seq.mcap")
    images = [m for topic, _, _, m in seq if topic == "/Camera/image_raw"]
    assert [seconds(m.header.stamp) for m in images] == pytest.approx([0.0, 1 / 24, 2 / 24], abs=1e-9)
    (one,) = [m for topic, _, _, m in read_bag(tmp_path / "one.mcap") if topic == "/Camera/image_raw"]
    np.testing.assert_array_equal(np.asarray(images[1].data), np.asarray(one.data))
    assert not np.array_equal(np.asarray(images[0].data), np.asarray(images[2].data))  # the box moved
    assert [topic for topic, *_ in seq].count("/tf_static") == 1 and "/tf" not in [topic for topic, *_ in seq]
    capsys.readouterr()
    assert main([*args, "--time", "0:2", "-o", str(tmp_path / "seq.exr")]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "warp-rt: error: --time 0:2: a sequence is written to one -o NAME.mcap"
    assert main([*args, "--time", "2:0", "-o", str(tmp_path / "bad.mcap")]) == 2
    assert "END >= START" in capsys.readouterr().err


def test_tf_static_is_latched_for_ros2_bag_play(tmp_path):
    """/tf_static's channel carries rosbag2's offered_qos_profiles: reliable, transient local, keep last 1
    (as rosbags parses them); the cloud's channel has the defaults."""
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability, QosHistory, QosReliability

    from warp_rt.io import McapRecorder
    from warp_rt.sensors.lidar import POINT_DTYPE

    with McapRecorder(tmp_path / "q.mcap") as rec:
        rec.add_scan(np.zeros(2, POINT_DTYPE), 0.0, "/L", np.eye(4))
    with AnyReader([tmp_path / "q.mcap"]) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    (static,) = qos["/tf_static"]
    assert static.durability == QosDurability.TRANSIENT_LOCAL and static.reliability == QosReliability.RELIABLE
    assert static.history == QosHistory.KEEP_LAST and static.depth == 1
    assert qos["/L/points"] == []


def test_dataset_sequence_recording_merges_the_items(tmp_path):
    """mcap_sequence: each item's ros2_NNNN.mcap, and ros2_sequence.mcap with every item's messages by stamp
    (byte-equal images); the camera moves between the items' time codes, so its pose is on /tf per stamp."""
    from warp_rt.datasets import job_from_dict, run_job

    stage = tmp_path / "s.usda"
    stage.write_text(stage_text().replace('double3 xformOp:translate = (0, 0, 10)',
                                          'double3 xformOp:translate.timeSamples = {0: (0, 0, 10), 2: (0.5, 0, 10)}', 1))
    job = job_from_dict({"stages": [str(stage)], "cameras": ["/World/Camera"], "time_codes": [2, 0],
                         "render": {"width": 16, "height": 12, "integrator": "raycast"},
                         "output": {"writers": ["mcap_sequence"], "preview_items": 0}},
                        source="test", base_dir=str(tmp_path))
    out = tmp_path / "out"
    run_job(job, str(out), backend="local", workers=1)
    seq = read_bag(out / "ros2_sequence.mcap")
    images = [m for topic, _, _, m in seq if topic == "/Camera/image_raw"]
    assert [seconds(m.header.stamp) for m in images] == pytest.approx([0.0, 2 / 24], abs=1e-9)
    for k, msg in zip((1, 0), images):  # item 0 is time code 2, item 1 time code 0
        (item,) = [m for topic, _, _, m in read_bag(out / f"ros2_{k:04d}.mcap") if topic == "/Camera/image_raw"]
        np.testing.assert_array_equal(np.asarray(msg.data), np.asarray(item.data))
    tfs = [m.transforms for topic, _, _, m in seq if topic == "/tf"]
    assert "/tf_static" not in [topic for topic, *_ in seq] and len(tfs) == 2
    xs = [tf_matrix(t[0])[0, 3] for t in tfs]
    assert xs == pytest.approx([0.0, 0.5], abs=1e-12)


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_every_compression_decodes_to_the_same_cloud(tmp_path, compression):
    from warp_rt.io import McapRecorder
    from warp_rt.sensors.lidar import POINT_DTYPE

    pts = np.zeros(500, POINT_DTYPE)
    pts["x"] = np.linspace(-3, 3, 500)
    pts["ring"] = np.arange(500) % 16
    pts["time"] = np.linspace(0, 0.1, 500)
    with McapRecorder(tmp_path / "c.mcap", compression=compression) as rec:
        rec.add_scan(pts, 0.0, "/L")
    (msg,) = [m for topic, _, _, m in read_bag(tmp_path / "c.mcap") if topic == "/L/points"]
    assert cloud_array(msg).tobytes() == pts.tobytes()
    with pytest.raises(SettingsError, match="compression 'gzip': expected zstd, lz4 or none"):
        McapRecorder(tmp_path / "d.mcap", compression="gzip")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.mcap"]


def test_orthographic_capture_has_no_camera_info_and_one_warning(tmp_path, caplog):
    """An orthographic Film (no calibration): its image and pose are recorded, no CameraInfo, one warning
    naming the camera; ``warp_rt.io`` is reachable from ``import warp_rt`` alone."""
    import warp_rt
    from warp_rt.core.film import Film
    from warp_rt.io.capture import record_film

    c2w = np.eye(4)
    c2w[:3, 3] = (1.0, 2.0, 3.0)
    film = Film(beauty=np.full((6, 8, 4), 0.5, np.float32),
                metadata={"camera": "/World/Ortho", "metersPerUnit": 0.01, "cameraToWorld": c2w.T.astype(np.float32),
                          "timeCode": float("nan")})
    with caplog.at_level("WARNING", logger="warp_rt"), warp_rt.io.McapRecorder(tmp_path / "o.mcap") as rec:
        record_film(rec, film, 0.0)
    assert [r.getMessage() for r in caplog.records if "orthographic" in r.getMessage()] == [
        f"/World/Ortho: an orthographic camera has no ROS camera model: no CameraInfo in {tmp_path / 'o.mcap'}"]
    msgs = {topic: m for topic, _, _, m in read_bag(tmp_path / "o.mcap")}
    assert set(msgs) == {"/Ortho/image_raw", "/tf_static"}
    (tf,) = msgs["/tf_static"].transforms
    expected = c2w @ np.diag([1.0, -1.0, -1.0, 1.0])  # USD camera axes -> optical (OpenCV) axes
    expected[:3, 3] *= 0.01
    np.testing.assert_allclose(tf_matrix(tf), expected, atol=1e-7)


def test_world_frame_cloud_is_stamped_in_world(tmp_path):
    """lidar --frame world -o .mcap: the cloud's frame_id is world (its points are already placed)."""
    out = tmp_path / "w.mcap"
    assert main(["lidar", str(LIDAR_STAGE), *LIDAR_ARGS, "--frame", "world", "-o", str(out)]) == 0
    (msg,) = [m for topic, _, _, m in read_bag(out) if topic == "/Lidar/points"]
    assert msg.header.frame_id == "world"
    z = cloud_array(msg)["z"]
    assert abs(np.median(z)) < 0.5  # most points are on the road (world z = 0), not 1.9 m below the sensor
