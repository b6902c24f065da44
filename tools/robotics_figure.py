"""docs/robotics_recording.png: what a real ROS 2 recording of warp_rt holds, decoded by rosbags.

Records stages/lidar_demo.usda (the roof lidar, two scans, and a render) with the ``warp-rt`` command into
MCAP files, reads them back with rosbags (an independent reader), and plots the decoded PointCloud2 (placed
in the world by the decoded TF) beside the decoded Image.  This is not a Foxglove screenshot (Foxglove is
not installable offline here); it shows the same messages Foxglove's 3D and Image panels display.

    python tools/robotics_figure.py [--out docs/robotics_recording.png]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import harness
import numpy as np

ROOT = harness.ROOT
STAGE = harness.STAGES / "lidar_demo.usda"


def stage_with_camera(folder: Path) -> Path:
    """lidar_demo.usda as a sublayer, with a camera over the street corner (the demo has none)."""
    from warp_rt.core.camera_model import look_at

    m = look_at((-2.0, -26.0, 11.0), (0.0, 1.0, 1.0), up=(0.0, 0.0, 1.0))
    rows = ", ".join("(" + ", ".join(f"{v:.9g}" for v in row) + ")" for row in m.T)  # USD: row vectors
    path = folder / "lidar_demo_camera.usda"
    path.write_text(f"""#usda 1.0
(
    subLayers = [@{STAGE.as_posix()}@]
    defaultPrim = "World"
    metersPerUnit = 1
    timeCodesPerSecond = 24
    upAxis = "Z"
)

over "World"
{{
    def Camera "Camera"
    {{
        float focalLength = 20
        float horizontalAperture = 20.955
        float verticalAperture = 13.97
        matrix4d xformOp:transform = ({rows})
        uniform token[] xformOpOrder = ["xformOp:transform"]
    }}
}}
""")
    return path


def warp_rt(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "warp_rt.cli", *args], check=True, cwd=ROOT, env=harness.child_env())


def decode(path: Path) -> dict:
    from rosbags.highlevel import AnyReader

    out: dict = {}
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out


def cloud_xyz_intensity(msg) -> np.ndarray:
    types = {1: "i1", 2: "u1", 3: "<i2", 4: "<u2", 5: "<i4", 6: "<u4", 7: "<f4", 8: "<f8"}
    dtype = np.dtype({"names": [f.name for f in msg.fields], "formats": [types[f.datatype] for f in msg.fields],
                      "offsets": [f.offset for f in msg.fields], "itemsize": msg.point_step})
    return np.frombuffer(np.asarray(msg.data, np.uint8).tobytes(), dtype)


def tf_matrix(tf) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    q, t = tf.transform.rotation, tf.transform.translation
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    m[:3, 3] = (t.x, t.y, t.z)
    return m


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(harness.DOCS / "robotics_recording.png"))
    args = parser.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with tempfile.TemporaryDirectory() as tmp:
        scan, frame = Path(tmp) / "scan.mcap", Path(tmp) / "frame.mcap"
        warp_rt("lidar", str(STAGE), "--sensor", "/World/Car/Lidar", "--preset", "velodyne_vlp16", "--time", "0",
                "--frames", "2", "-o", str(scan))
        warp_rt("render", str(stage_with_camera(Path(tmp))), "--width", "480", "--height", "320", "--spp", "4", "--integrator", "whitted",
                "--time", "0", "--exposure", "auto", "-o", str(frame))
        lidar, camera = decode(scan), decode(frame)
    fig = plt.figure(figsize=(12, 5.4), dpi=100)
    ax = fig.add_subplot(1, 2, 1)
    for k, (msg, tf_msg) in enumerate(zip(lidar["/Lidar/points"], lidar["/tf"])):
        pts = cloud_xyz_intensity(msg)
        pose = tf_matrix(tf_msg.transforms[0])
        xyz = np.column_stack([pts["x"], pts["y"], pts["z"]]).astype(np.float64) @ pose[:3, :3].T + pose[:3, 3]
        keep = xyz[:, 2] > 0.05  # the road is the floor of the view
        ax.scatter(xyz[keep, 0], xyz[keep, 1], s=0.4, c=np.log10(pts["reflectivity"][keep] + 1e-3), cmap="viridis")
        ax.plot(*pose[:2, 3], "r^", ms=8, label="world -> Lidar (TF)" if k == 0 else None)
    t0, t1 = (m.header.stamp for m in lidar["/Lidar/points"])
    ax.set_title(f"/Lidar/points (PointCloud2), 2 scans at {t0.sec + t0.nanosec * 1e-9:.1f} s and "
                 f"{t1.sec + t1.nanosec * 1e-9:.1f} s, in the world by /tf", fontsize=9)
    ax.set_xlabel("world x [m]")
    ax.set_ylabel("world y [m]")
    ax.set_aspect("equal")
    ax.set_xlim(-25, 25)
    ax.set_ylim(-20, 20)
    ax.legend(loc="lower right", fontsize=8)
    img = camera["/Camera/image_raw"][0] if "/Camera/image_raw" in camera else next(
        v[0] for k, v in camera.items() if k.endswith("/image_raw") and "depth" not in k)
    info = next(v[0] for k, v in camera.items() if k.endswith("/camera_info") and "depth" not in k)
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.imshow(np.asarray(img.data, np.uint8).reshape(img.height, img.width, 3))
    ax2.set_title(f"image_raw (Image {img.encoding}, {img.width}x{img.height}); CameraInfo "
                  f"{info.distortion_model}, fx {info.k[0]:.0f} px", fontsize=9)
    ax2.axis("off")
    fig.suptitle("A warp_rt ROS 2 recording (MCAP) decoded by rosbags: not a Foxglove screenshot", fontsize=11)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
