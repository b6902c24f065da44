"""Where a warm live step's CPU time goes: bench_live's stage (199,834 triangles, 10 moving boxes), a VLP-16 and a
320x240 depth camera, broken down by phase (medians of ``--repeats`` steps, CPU ms per env by ``time.process_time``).

Phases: the update (``set_transforms`` of the boxes); the lidar scan (its trace kernel, the host's returns
grouping, the rest of the host work: plans, points, range images); the camera capture (the camera kernel launch, the
rest: plans, film, copies) with the full camera kernel and with the AOV-only kernel (the depth camera's).  The
kernels are timed around ``parallel.launch_rows`` / ``launch_ranges`` (every thread's CPU time, as the launches
run in this process), the host work around the functions named.  Timings only here, never in tests.

    python tools/profile_live_step.py --envs 1 4 --threads 1 2 --repeats 6
"""

from __future__ import annotations

import collections
import functools
import statistics
import time
from pathlib import Path

import harness


def _instrument(acc: dict) -> None:
    """Wrap the phases' functions so that each call adds its CPU seconds to ``acc[label]``."""
    import warp_rt.rendering.parallel as parallel
    import warp_rt.sensors.lidar as lidar
    import warp_rt.sensors.lidar.kernels as lidar_kernels

    def wrap(owner, name, label, also=()):
        real = getattr(owner, name)

        @functools.wraps(real)
        def timed(*a, **k):
            t = time.process_time()
            try:
                return real(*a, **k)
            finally:
                acc[label] += time.process_time() - t

        for where in (owner, *also):
            setattr(where, name, timed)

    wrap(parallel, "launch_ranges", "lidar kernel", also=(lidar_kernels,))
    wrap(parallel, "launch_rows", "camera kernel")  # integrators.shell imports it at each launch
    wrap(lidar, "group_returns", "lidar returns")


def main() -> int:
    ap = harness.arg_parser(__doc__, repeats=6)
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 4])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = harness.apply_quick(ap.parse_args(), envs=[1], threads=[1])
    print(harness.load_line())
    import tempfile

    import bench_live

    import warp_rt
    from warp_rt import RenderSettings
    from warp_rt.live import LiveScene
    from warp_rt.sensors.lidar import LidarSettings

    acc: dict = collections.defaultdict(float)
    _instrument(acc)
    path = bench_live.write_bench_stage(Path(tempfile.mkdtemp()) / "bench_live.usda")
    scene = warp_rt.load_stage(path)
    boxes = [f"/World/Box{b}" for b in range(10)]
    results = {}
    for threads in args.threads:
        ls = LidarSettings(preset="velodyne_vlp16", noise=False, intensity=False, threads=threads)
        rs = RenderSettings(width=320, height=240, integrator="raycast", spp=1, threads=threads, progress=False,
                            aovs=("distance_to_image_plane", "distance_to_camera"))
        for envs in args.envs:
            live = LiveScene(scene, envs=envs, env_spacing=(40.0, 0.0, 0.0))
            lidar, cam = live.lidar("/World/Lidar", ls), live.camera("/World/Camera", rs)
            depth = live.camera("/World/Camera", rs, beauty=False)
            rows = collections.defaultdict(list)
            for step in range(args.repeats + 1):
                poses = bench_live.box_poses(step, envs, len(boxes))
                marks = {}
                for name, work in (("update", lambda: [live.set_transforms(bp, poses[b]) for b, bp in enumerate(boxes)]),
                                   ("scan", lidar.scan_all), ("capture", cam.capture_all),
                                   ("depth", depth.capture_all)):
                    acc.clear()
                    t = time.process_time()
                    work()
                    marks[name] = (time.process_time() - t, dict(acc))
                if not step:  # step 0 compiles
                    continue
                rows["update"].append(marks["update"][0])
                scan, inner = marks["scan"]
                rows["scan: kernel"].append(inner.get("lidar kernel", 0.0))
                rows["scan: returns (echo kernel + numpy)"].append(inner.get("lidar returns", 0.0))
                rows["scan: other host"].append(scan - sum(inner.values()))
                for name in ("capture", "depth"):
                    total, inner = marks[name]
                    label = "full camera kernel" if name == "capture" else "AOV-only (depth)"
                    rows[f"{label}: kernel"].append(inner.get("camera kernel", 0.0))
                    rows[f"{label}: host"].append(total - inner.get("camera kernel", 0.0))
                rows["step (update + scan + depth)"].append(marks["update"][0] + scan + marks["depth"][0])
            live.close()
            med = {k: statistics.median(v) * 1e3 / envs for k, v in rows.items()}
            print(f"--- threads {threads}, envs {envs}: CPU ms per env, median of {args.repeats} steps")
            for k, v in med.items():
                print(f"  {k:34s} {v:8.2f}")
            results[f"threads{threads}_envs{envs}"] = med
    print(harness.load_line() + " at the end")
    return harness.finish(args, results)


if __name__ == "__main__":
    raise SystemExit(main())
