#!/usr/bin/env python
"""Lidar benchmark: warp_rt's lidar against an Isaac-Lab-style plain ``wp.mesh_query_ray`` kernel, same mesh,
same beams, one run; and the real-time factor of a VLP-16 and an OS1-128 at 10 Hz.

The mesh: a ``--grid`` x ``--grid`` quad ground of 200 m x 200 m and ``--boxes`` random boxes (a street of
obstacles), merged into ONE triangle mesh, as Isaac Lab's ray caster needs.  The sensor stands 1.8 m above
the ground in the middle.  Timed, per preset (medians over ``--repeats`` after an untimed warm-up that compiles):

* ``isaac_lab``: Isaac Lab's ``raycast_mesh_kernel`` shape -- one ``wp.mesh_query_ray`` per ray on one
  ``wp.Mesh``, one launch over all rays (Warp's CPU backend runs a launch on one thread), world rays given.
* ``isaac_lab_pool``: the same kernel launched over ray ranges from a thread pool (all cores), for a
  same-threads comparison.
* ``warp_rt kernel``: warp_rt's lidar kernel on the same beams (two-level traversal, per-hit ids and
  intensity), thread pool.
* ``warp_rt scan``: the whole ``warp_rt.sensors.lidar.scan`` (pattern, poses, kernel, returns, points), ideal
  beams (``--no-noise``, no divergence), and ``scan div``: with the preset's divergence sub-rays.

Points/s counts beams traced per second (one return per beam); the real-time factor is the sensor's scan
period over the time one ``scan`` takes (> 1: faster than the sensor).  The hit distances of the plain kernel
and warp_rt are cross-checked.

Usage::

    python tools/bench_lidar.py                 # grid 200, 300 boxes, 5 repeats
    python tools/bench_lidar.py --repeats 3 --device cuda
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import harness
import numpy as np
import warp as wp

#: Sensor height above the ground [m] (a car roof) and the ground's half size [m].
SENSOR_HEIGHT = 1.8
GROUND_HALF = 100.0
#: Obstacles: random boxes 0.5..6 m wide, 0.5..8 m tall, placed 3..90 m from the sensor.
BOX_SIZE = (0.5, 6.0)
BOX_HEIGHT = (0.5, 8.0)
BOX_DISTANCE = (3.0, 90.0)
#: Rays per launch of the pooled plain kernel (as warp_rt.sensors.lidar.kernels).
POOL_CHUNK = 8192


@wp.kernel(enable_backward=False)
def raycast_mesh_kernel(mesh: wp.uint64, ray_starts: wp.array(dtype=wp.vec3), ray_directions: wp.array(dtype=wp.vec3),
                        start: int, max_dist: float, ray_distance: wp.array(dtype=float)):
    """Isaac Lab's ray caster kernel (isaaclab.utils.warp.kernels.raycast_mesh_kernel), distances only."""
    tid = wp.tid() + start
    q = wp.mesh_query_ray(mesh, ray_starts[tid], ray_directions[tid], max_dist)
    if q.result:
        ray_distance[tid] = q.t
    else:
        ray_distance[tid] = float(wp.inf)


def street_mesh(grid: int, boxes: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Ground grid + random boxes as one mesh: points [V, 3] float32, triangles [T, 3] int32 (Z up)."""
    rng = np.random.default_rng(seed)
    xs = np.linspace(-GROUND_HALF, GROUND_HALF, grid + 1)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    pts = [np.stack([gx.ravel(), gy.ravel(), 0.02 * np.sin(gx.ravel()) * np.cos(gy.ravel())], -1)]
    idx = np.arange((grid + 1) ** 2).reshape(grid + 1, grid + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    tris = [np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)])]
    base = len(pts[0])
    cube_faces = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5],
                           [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    for _ in range(boxes):
        r = rng.uniform(*BOX_DISTANCE)
        phi = rng.uniform(0, 2 * np.pi)
        w, l, h = rng.uniform(*BOX_SIZE), rng.uniform(*BOX_SIZE), rng.uniform(*BOX_HEIGHT)
        cx, cy = r * np.cos(phi), r * np.sin(phi)
        lo, hi = np.array([cx - w / 2, cy - l / 2, 0.0]), np.array([cx + w / 2, cy + l / 2, h])
        corners = np.array([[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]], [lo[0], hi[1], lo[2]],
                            [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]], [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]])
        pts.append(corners)
        tris.append(cube_faces + base)
        base += 8
    return np.concatenate(pts).astype(np.float32), np.concatenate(tris).astype(np.int32)


def main(argv: list[str] | None = None) -> int:
    ap = harness.arg_parser(__doc__, repeats=5)
    ap.add_argument("--grid", type=int, default=200, help="ground quads per side (2 grid^2 triangles)")
    ap.add_argument("--boxes", type=int, default=300)
    ap.add_argument("--presets", default="velodyne_vlp16,ouster_os1_128")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--device", default="cpu")
    args = harness.apply_quick(ap.parse_args(argv), grid=10, boxes=5, presets="velodyne_vlp16")
    print(harness.load_line())
    results = {}

    from warp_rt.core.scene import StageMetrics
    from warp_rt.rendering.device import init_warp
    from warp_rt.rendering.parallel import default_threads
    from warp_rt.rendering.raycast_api import mesh_scene
    from warp_rt.rendering.device_scene import device_scene_for
    from warp_rt.sensors.lidar import LidarSettings, load_preset, scan
    from warp_rt.sensors.lidar.kernels import LidarFeatures, trace_beams
    from warp_rt.sensors.lidar.presets import beams_for

    init_warp()
    device = args.device
    threads = args.threads or default_threads()
    points, triangles = street_mesh(args.grid, args.boxes)
    scene = mesh_scene(points, triangles).replace(metrics=StageMetrics(1.0, "Z"))
    pose = np.eye(4)
    pose[2, 3] = SENSOR_HEIGHT
    mesh = wp.Mesh(points=wp.array(points, dtype=wp.vec3, device=device),
                   indices=wp.array(triangles.reshape(-1), dtype=int, device=device))
    dev = device_scene_for(scene, device)
    print(f"mesh: {len(triangles)} triangles (ground {args.grid}x{args.grid} quads + {args.boxes} boxes); "
          f"device {device}, {threads} CPU threads")
    print(f"{'preset':16s} {'method':16s} {'beams':>8s} {'time ms':>9s} {'Mpts/s':>8s} {'vs isaac':>9s} {'RTF':>7s}")
    for name in args.presets.split(","):
        spec = load_preset(name)
        beams = beams_for(spec)
        n = len(beams)
        o = beams.origin + pose[:3, 3]
        d = beams.direction
        max_r = float(spec.max_range_m)
        o_w = wp.array(o.astype(np.float32), dtype=wp.vec3, device=device)
        d_w = wp.array(d.astype(np.float32), dtype=wp.vec3, device=device)
        dist = wp.zeros(n, dtype=float, device=device)

        def isaac():
            wp.launch(raycast_mesh_kernel, dim=n, inputs=[mesh.id, o_w, d_w, 0, max_r, dist], device=device)
            wp.synchronize_device(device)

        def isaac_pool():
            if not device.startswith("cpu"):
                return isaac()

            def run(s):
                wp.launch(raycast_mesh_kernel, dim=min(POOL_CHUNK, n - s), inputs=[mesh.id, o_w, d_w, s, max_r, dist],
                          device=device)
            with ThreadPoolExecutor(threads) as pool:
                list(pool.map(run, range(0, n, POOL_CHUNK)))

        ups = np.broadcast_to([0.0, 0.0, 1.0], (n, 3))
        refl = np.full(1, -1.0, np.float32)
        feats = LidarFeatures(sub_rays=False, intensity=True)
        hits = {}

        def ours_kernel():
            hits["h"] = trace_beams(dev, o, d, ups, None, max_r, 1.0, refl, 0.0, feats, threads)

        ideal = LidarSettings(spec=spec.replace(sub_ray_rings=0), noise=False, threads=threads, device=device)
        full = LidarSettings(spec=spec, noise=False, threads=threads, device=device)
        rows = [("isaac_lab", isaac), ("isaac_lab_pool", isaac_pool), ("warp_rt kernel", ours_kernel),
                ("warp_rt scan", lambda: scan(scene, pose, ideal)),
                (f"warp_rt scan div{spec.sub_ray_rings and 1 + 3 * spec.sub_ray_rings * (spec.sub_ray_rings + 1)}",
                 lambda: scan(scene, pose, full))]
        base = None
        period = 1.0 / spec.rate_hz
        timings = harness.interleaved(dict(rows), args.repeats)  # one warm-up each compiles
        results[name] = timings
        for label, _ in rows:
            t = timings[label].median
            base = base or t
            rtf = f"{period / t:7.2f}" if label.startswith("warp_rt scan") else "      -"
            print(f"{name:16s} {label:16s} {n:8d} {1e3 * t:9.2f} {n / t / 1e6:8.3f} {base / t:9.2f} {rtf}")
        ref = dist.numpy()
        got = hits["h"]["range"][:, 0]
        both = np.isfinite(ref) & np.isfinite(got)
        agree = np.mean(np.isfinite(ref) == np.isfinite(got))
        rel = np.abs(got[both] - ref[both]) / np.maximum(ref[both], 1e-6)
        print(f"{name:16s} check: hit/miss agreement {agree:.5f}, ranges within 1e-4: {np.mean(rel < 1e-4):.5f} "
              f"of {both.sum()} common hits; sensor rate {n * spec.rate_hz / 1e6:.3f} Mpts/s")
    return harness.finish(args, {"presets": results})


if __name__ == "__main__":
    raise SystemExit(main())
