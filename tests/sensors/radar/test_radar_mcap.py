"""``warp-rt radar ... -o x.mcap``: a ROS 2 recording read back by an independent decoder (rosbags): the
decoded PointCloud2 fields equal the scan's detections, the /tf_static pose equals the sensor prim's pose
(pxr), --frames N gives N messages with increasing stamps; bad outputs are one-line errors."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import warp_rt
from warp_rt.cli import main
from warp_rt.sensors.radar import DETECTION_DTYPE, RadarSettings, scan_frame

from .radar_stages import new_stage, trihedral, xform

rosbags = pytest.importorskip("rosbags")
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

SMALL = str(Path(__file__).with_name("small_radar.toml"))
YAW = 20.0
RADAR_AT = np.array([1.0, 2.0, 0.5])
BORESIGHT = np.array([math.cos(math.radians(YAW)), math.sin(math.radians(YAW)), 0.0])
DATATYPES = {1: "i1", 2: "u1", 3: "<i2", 4: "<u2", 5: "<i4", 6: "<u4", 7: "<f4", 8: "<f8"}  # sensor_msgs/PointField


@pytest.fixture(scope="module")
def stage(tmp_path_factory) -> str:
    """A radar at (1, 2, 0.5) turned 20 deg about Z, and a trihedral 6 m down its boresight approaching it
    at 2 m/s (24 time codes per second)."""
    from pxr import Gf, UsdGeom

    path = tmp_path_factory.mktemp("radar_mcap") / "radar.usda"
    st = new_stage(path)
    xform(st, "/World/Radar", translate=tuple(RADAR_AT), rotate_z=YAW)
    far, near = RADAR_AT + 7.0 * BORESIGHT, RADAR_AT + 5.0 * BORESIGHT
    xform(st, "/World/Target", samples={0: tuple(far), 24: tuple(near)})
    trihedral(st, "/World/Target/Tri", a=0.1)
    r = Gf.Rotation(Gf.Vec3d(1, 1, 1).GetNormalized(), Gf.Vec3d(*(-BORESIGHT)))
    UsdGeom.Xformable(st.GetPrimAtPath("/World/Target/Tri")).AddOrientOp().Set(Gf.Quatf(r.GetQuat()))
    st.Save()
    return str(path)


def decode(path) -> list[tuple[str, int, object]]:
    """(topic, log time [ns], message) of every message of the bag, decoded by rosbags."""
    from rosbags.highlevel import AnyReader

    with AnyReader([Path(path)]) as reader:
        return [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]


def detections_of(msg) -> np.ndarray:
    """The PointCloud2's points as a structured array laid out by its own PointFields."""
    dtype = np.dtype({"names": [f.name for f in msg.fields], "formats": [DATATYPES[f.datatype] for f in msg.fields],
                      "offsets": [f.offset for f in msg.fields], "itemsize": msg.point_step})
    assert msg.width * msg.point_step == len(msg.data) and msg.height == 1 and not msg.is_bigendian
    return np.frombuffer(bytes(msg.data), dtype)


def pose_of(tf) -> np.ndarray:
    """[4, 4] child-to-parent of a geometry_msgs/TransformStamped (quaternion x y z w written out)."""
    q, t = tf.transform.rotation, tf.transform.translation
    x, y, z, w = q.x, q.y, q.z, q.w
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    m[:3, 3] = (t.x, t.y, t.z)
    return m


def prim_pose(stage: str, prim: str) -> np.ndarray:
    from pxr import Usd, UsdGeom

    st = Usd.Stage.Open(stage)
    return np.array(UsdGeom.Xformable(st.GetPrimAtPath(prim)).ComputeLocalToWorldTransform(Usd.TimeCode(6.0))).T


def test_mcap_detections_and_pose_read_back_by_rosbags(stage, tmp_path):
    """Three frames from time code 6: three PointCloud2 on /Radar/detections stamped 6/24 s + k/20 s (the
    preset's 20 Hz), each equal field for field (bit for bit) to the API's scan of that frame, the target
    found at its range and approach speed; one /tf_static world -> Radar equal to the prim's pose."""
    out = tmp_path / "dets.mcap"
    assert main(["radar", stage, "--sensor", "/World/Radar", "--preset", SMALL, "--time", "6", "--frames", "3",
                 "-o", str(out), "--seed", "3", "--tube-spacing", "0.25"]) == 0
    msgs = decode(out)
    clouds = [(t, m) for topic, t, m in msgs if topic == "/Radar/detections"]
    statics = [m for topic, _, m in msgs if topic == "/tf_static"]
    assert len(clouds) == 3 and len(statics) == 1 and not any(topic == "/tf" for topic, _, _ in msgs)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in clouds]
    assert np.allclose(stamps, [6.0 / 24.0 + k / 20.0 for k in range(3)], atol=1e-9)
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert [t for t, _ in clouds] == [round(s * 1e9) for s in stamps]  # log time = stamp
    for k, (_, msg) in enumerate(clouds):
        t = 6.0 + k * 24.0 / 20.0
        scene = warp_rt.load_stage(stage, time=t, default_light=False)
        ref = scan_frame(scene, "/World/Radar", RadarSettings(preset=SMALL, time=t, seed=3,
                                                                                tube_spacing_deg=0.25), k).detections
        got = detections_of(msg)
        assert msg.header.frame_id == "Radar"
        assert list(got.dtype.names) == list(DETECTION_DTYPE.names)
        assert {"x", "y", "z", "range", "azimuth", "elevation", "radial_velocity", "rcs_dbsm", "snr_db",
                "instance_id", "semantic_id"} <= set(got.dtype.names)
        assert len(got) == len(ref) >= 1
        for name in DETECTION_DTYPE.names:
            assert got[name].tobytes() == ref[name].tobytes(), name
        best = got[np.argmax(got["snr_db"])]
        assert abs(best["range"] - (7.0 - 2.0 * t / 24.0)) < 0.39 and abs(best["radial_velocity"] + 2.0) < 1.52
    (tf,) = statics[0].transforms
    assert tf.header.frame_id == "world" and tf.child_frame_id == "Radar"
    assert np.allclose(pose_of(tf), prim_pose(stage, "/World/Radar"), atol=1e-9)


def test_mcap_without_time_stamps_frames_by_the_frame_rate(stage, tmp_path):
    out = tmp_path / "static.mcap"
    assert main(["radar", stage, "--sensor", "/World/Radar", "--preset", SMALL, "--frames", "2", "--no-noise",
                 "--tube-spacing", "0.5", "-o", str(out)]) == 0
    clouds = [m for topic, _, m in decode(out) if topic == "/Radar/detections"]
    assert [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in clouds] == [0.0, 0.05]


def test_bad_mcap_output_is_one_line_and_writes_nothing(stage, tmp_path):
    for out in (tmp_path / "missing" / "x.mcap", tmp_path / "x.txt"):
        r = subprocess.run([sys.executable, "-m", "warp_rt.cli", "radar", stage, "--sensor", "/World/Radar",
                            "--preset", SMALL, "-o", str(out)], capture_output=True, text=True, check=False)
        assert r.returncode == 2 and r.stderr.startswith("warp-rt: error: -o ") and r.stderr.count("\n") == 1
        assert not out.exists()
    assert not list(tmp_path.glob("*.mcap*"))
