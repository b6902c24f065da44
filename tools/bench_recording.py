"""Time the robotics writers against the PLY writer on the same clouds (medians of --repeats, and ratios).

    python tools/bench_recording.py [--frames 10] [--repeats 5]

MCAP (warp_rt.io.McapRecorder: CDR by mcap-ros2-support; zstd chunks, and uncompressed) vs binary PLY
(plyfile) vs KITTI velodyne (.bin), for --frames VLP-16 scans of stages/lidar_demo.usda; plus one 640 x 480
capture (random rgb8, 32FC1 depth, CameraInfo).  File sizes are printed too.
"""

from __future__ import annotations

import os
import tempfile

import harness
import numpy as np


def clouds(frames: int) -> list[np.ndarray]:
    """Real VLP-16 scans of stages/lidar_demo.usda (the car driving: --time 0, consecutive frames)."""
    import warp_rt
    from warp_rt.sensors.lidar import LidarSettings, scan

    stage = harness.STAGES / "lidar_demo.usda"
    scene = warp_rt.load_stage(str(stage), time=0.0, default_light=False)
    return [scan(scene, "/World/Car/Lidar", LidarSettings(preset="velodyne_vlp16", time=0.0), frame=k)
            for k in range(frames)]


def main(argv: list[str] | None = None) -> int:
    parser = harness.arg_parser(__doc__, repeats=5)
    parser.add_argument("--frames", type=int, default=10)
    args = harness.apply_quick(parser.parse_args(argv), frames=1)
    print(harness.load_line())
    from warp_rt.io import McapRecorder
    from warp_rt.io.kitti import write_velodyne
    from warp_rt.sensors.lidar import write_ply

    data = clouds(args.frames)
    with tempfile.TemporaryDirectory() as tmp:
        def mcap(compression="zstd"):
            with McapRecorder(os.path.join(tmp, f"c_{compression}.mcap"), compression=compression) as rec:
                for k, p in enumerate(data):
                    rec.add_scan(p, 0.1 * k, "/L", np.eye(4))

        def ply():
            for k, p in enumerate(data):
                write_ply(os.path.join(tmp, f"c_{k}.ply"), p)

        def kitti():
            for k, p in enumerate(data):
                write_velodyne(os.path.join(tmp, f"c_{k}.bin"), p)

        rng = np.random.default_rng(1)
        rgb = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
        depth = rng.uniform(1, 50, (480, 640)).astype(np.float32)
        calib = {"model": "pinhole", "K": [[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1]], "width": 640,
                 "height": 480, "dist_coeffs": []}

        def capture():
            with McapRecorder(os.path.join(tmp, "i.mcap")) as rec:
                rec.add_capture(rgb, 0.0, "/Cam", calibration=calib, depth=depth, camera_to_world=np.eye(4))

        results = harness.interleaved({"ply": ply, "mcap": mcap, "mcap_none": lambda: mcap("none"),
                                       "kitti_bin": kitti, "capture_640x480": capture}, args.repeats, warmup=0)
        sizes = {"ply": sum(os.path.getsize(os.path.join(tmp, f"c_{k}.ply")) for k in range(args.frames)),
                 "mcap": os.path.getsize(os.path.join(tmp, "c_zstd.mcap")),
                 "mcap_none": os.path.getsize(os.path.join(tmp, "c_none.mcap")),
                 "kitti_bin": sum(os.path.getsize(os.path.join(tmp, f"c_{k}.bin")) for k in range(args.frames)),
                 "capture_640x480": os.path.getsize(os.path.join(tmp, "i.mcap"))}
    report = harness.Report(f"{args.frames} VLP-16 clouds of {sum(map(len, data)) // len(data)} points (mean), "
                            f"median of {args.repeats} (capture_640x480: one image, not comparable to ply)",
                            peer="ply", unit="ms")
    for name, t in results.items():
        report.add(name, t, MB=round(sizes[name] / 1e6, 2))
    report.print()
    return harness.finish(args, report.as_dict())


if __name__ == "__main__":
    raise SystemExit(main())
