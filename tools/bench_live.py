"""Live scene vs rebuilding the Scene every step: per-step time (update + VLP-16 scan + 320x240 depth capture).

The live step is the update, the lidar scan and the depth camera's capture (the AOV-only kernel,
``live.camera(..., beauty=False)``, what ``live.depth_camera`` launches); the same step with the full camera kernel
(``capture_all`` with the beauty) is printed beside it.  The rebuild peer renders with the batch path's camera
kernel (the batch path has no AOV-only render: ~4 ms of its ~700 ms step).

Generates a stage of >= 200,000 triangles (a 199,712-triangle wall grid, a ground, 10 boxes that move every
step), a lidar and a camera.  For envs 1, 4, 16, 64 (``--envs``) it times, per step: the update
(``set_transforms`` of the 10 boxes), the lidar scan of every env and a raycast ``distance_to_image_plane``
capture of every env (``capture_all``: one launch); interleaved with it, the same depth by the AOV-only kernel
(``live.camera(..., beauty=False)``), that capture again one ray per thread (``shell.PACKET_TILES`` off: the path
before the top level's 2x2 packets, asserted bit for bit the same) and the scan one sub-ray at a time (the lidar's
``PACKETS`` off), and one capture per env (one launch each); and the peers: today's only way,
``scene.replace(instances=...)`` + a fresh upload + scan + render, single env, and Newton's ``SensorCamera`` on
the same geometry (rays per CPU-second: the per-core rate, which other jobs on a shared machine move far less
than wall time).  Prints medians, per-env costs and ratios.  Timings only here, never in tests.

    python tools/bench_live.py --repeats 5 --envs 1 4 16 64 --threads 2   # --steps is --repeats
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import harness


def write_bench_stage(path: Path, boxes: int = 10) -> str:
    from pxr import Gf, Usd, UsdGeom

    st = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(st, "Z")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    UsdGeom.Xform.Define(st, "/World")
    g = UsdGeom.Mesh.Define(st, "/World/Ground")
    g.CreatePointsAttr([(-50, -50, 0), (50, -50, 0), (50, 50, 0), (-50, 50, 0)])
    g.CreateFaceVertexCountsAttr([4])
    g.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    g.CreateSubdivisionSchemeAttr("none")
    n = 316  # 316 x 316 quads x 2 = 199,712 triangles: a wall in the plane x = 12
    ys, zs = np.meshgrid(np.linspace(-10, 10, n + 1), np.linspace(0, 8, n + 1))
    pts = np.stack([12.0 + 0.05 * np.sin(ys * 3.0) * np.cos(zs * 2.0), ys, zs], -1).reshape(-1, 3)
    i = np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]
    quads = np.stack([i, i + 1, i + n + 2, i + n + 1], -1).reshape(-1)
    w = UsdGeom.Mesh.Define(st, "/World/Wall")
    w.CreatePointsAttr([Gf.Vec3f(*p) for p in pts.tolist()])
    w.CreateFaceVertexCountsAttr([4] * (n * n))
    w.CreateFaceVertexIndicesAttr(quads.tolist())
    w.CreateSubdivisionSchemeAttr("none")
    for b in range(boxes):
        c = UsdGeom.Cube.Define(st, f"/World/Box{b}")
        c.CreateSizeAttr(1.0)
        UsdGeom.Xformable(c).AddTransformOp().Set(Gf.Matrix4d().SetTranslate(Gf.Vec3d(4.0 + b * 0.6, -5 + b, 0.5)))
    UsdGeom.Xform.Define(st, "/World/Lidar").AddTranslateOp().Set(Gf.Vec3d(0, 0, 1.5))
    cam = UsdGeom.Camera.Define(st, "/World/Camera")
    cam.CreateFocalLengthAttr(18.0)
    m = Gf.Matrix4d(0, -1, 0, 0, 0, 0, 1, 0, -1, 0, 0, 0, -2, 0, 2, 1)
    UsdGeom.Xformable(cam).AddTransformOp().Set(m)
    st.GetRootLayer().Save()
    return str(path)


def clock() -> tuple[float, float]:
    """(wall, process CPU) seconds now: CPU seconds of every thread of this process, far less moved than wall time
    by the other jobs of a shared machine (rays per CPU-second is the per-core rate)."""
    return time.perf_counter(), time.process_time()


def _median(spans: list) -> tuple[float, float]:
    """Median (wall, CPU) seconds of a list of (start, end) clock() pairs' differences."""
    return tuple(statistics.median(b[i] - a[i] for a, b in spans) for i in (0, 1))


def box_poses(step: int, envs: int, boxes: int) -> np.ndarray:
    """[boxes, envs, 4, 4] USD row-convention poses of the moving boxes at ``step``."""
    out = np.tile(np.eye(4), (boxes, envs, 1, 1))
    for b in range(boxes):
        for k in range(envs):
            out[b, k, 3, :3] = (4.0 + b * 0.6 + 0.3 * np.sin(0.2 * step + k), -5 + b, 0.5 + 0.1 * step)
    return out


def newton_peer(scene, worlds: int, steps: int, boxes: int, live_depth: np.ndarray | None):
    """Newton's SensorCamera on the same geometry (ground, wall mesh, the boxes as kinematic bodies): per-step
    (move the boxes, render 320x240 ray depth in every world) median (wall, CPU) seconds, and the median |depth difference|
    to warp_rt's distance_to_camera of world 0 [m].  None when newton is not installed."""
    try:
        import newton
    except ImportError:
        return None
    import warp as wp
    from newton.sensors import SensorCamera

    wall = next(p for p in scene.prototypes if p.path == "/World/Wall")
    ground = next(p for p in scene.prototypes if p.path == "/World/Ground")
    box = next(p for p in scene.prototypes if p.path.startswith("/World/Box"))
    one = newton.ModelBuilder()
    for proto in (wall, ground):
        one.add_shape_mesh(-1, mesh=newton.Mesh(proto.points, proto.triangles.reshape(-1), compute_inertia=False))
    box_mesh = newton.Mesh(box.points, box.triangles.reshape(-1), compute_inertia=False)
    for b in range(boxes):
        body = one.add_body(xform=wp.transform(wp.vec3(4.0 + b * 0.6, -5 + b, 0.5), wp.quat_identity()),
                            is_kinematic=True)
        one.add_shape_mesh(body, mesh=box_mesh)
    builder = newton.ModelBuilder()
    builder.replicate(one, worlds)
    model = builder.finalize(device="cpu")
    state = model.state()
    sensor = SensorCamera(model)
    rays = SensorCamera.compute_camera_rays_pinhole(320, 240, focal_length=18.0, horizontal_aperture=20.955,
                                                    vertical_aperture=20.955 * 240 / 320, device="cpu")
    rot = wp.quat_from_matrix(wp.mat33(0.0, 0.0, -1.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0))  # camera axes: as the stage's
    cams = wp.array([wp.transform(wp.vec3(-2.0, 0.0, 2.0), rot)] * worlds, dtype=wp.transformf, device="cpu")
    depth = sensor.allocate_image_depth(worlds, 320, 240)
    times = []
    for step in range(steps + 1):
        poses = box_poses(step, worlds, boxes)
        q = state.body_q.numpy()
        for b in range(boxes):
            for k in range(worlds):
                q[k * boxes + b, :3] = poses[b, k, 3, :3]
                q[k * boxes + b, 3:] = (0.0, 0.0, 0.0, 1.0)
        t0 = clock()
        state.body_q.assign(q)
        sensor.update(state, cams, rays, depth_image=depth)
        d = depth.numpy()
        if step:
            times.append((t0, clock()))
    diff = None
    if live_depth is not None:
        ours = live_depth.astype(np.float64)
        theirs = d[0].reshape(240, 320).astype(np.float64)
        both = np.isfinite(ours) & (theirs > 0) & (theirs < 1e5)
        diff = float(np.median(np.abs(ours[both] - theirs[both]))) if both.any() else float("nan")
    return _median(times), diff


def main() -> int:
    ap = harness.arg_parser(__doc__, repeats=5, repeat_aliases=("--steps",))  # --repeats: timed steps
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 4, 16, 64])
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--boxes", type=int, default=10)
    args = harness.apply_quick(ap.parse_args(), envs=[1, 2], boxes=2)
    print(harness.load_line())
    import warp_rt
    from warp_rt import RenderSettings
    from warp_rt.live import LiveScene
    from warp_rt.rendering.integrators import shell
    from warp_rt.sensors.lidar import kernels as lidar_kernels
    from warp_rt.sensors.lidar import LidarSettings, scan

    tmp = Path(tempfile.mkdtemp())
    path = write_bench_stage(tmp / "bench_live.usda", args.boxes)
    scene = warp_rt.load_stage(path)
    from warp_rt.sensors.lidar.presets import beams_for, load_preset

    beams = len(beams_for(load_preset("velodyne_vlp16")).time)
    print(f"stage: {scene.num_instanced_triangles} triangles, {args.boxes} moving boxes; threads {args.threads}; "
          f"VLP-16 {beams} beams + 320x240 depth per env")
    ls = LidarSettings(preset="velodyne_vlp16", noise=False, intensity=False, threads=args.threads)
    rs = RenderSettings(width=320, height=240, integrator="raycast", spp=1,
                        aovs=("distance_to_image_plane", "distance_to_camera"),
                        threads=args.threads, progress=False)
    box_paths = [f"/World/Box{b}" for b in range(args.boxes)]

    # ---- peer: rebuild the Scene each step (scene.replace + a fresh upload) ----------------------------------
    rebuild = []
    rows = [next(i for i, (p, _) in enumerate(scene.instance_paths.values()) if p == bp) for bp in box_paths]
    ids = list(scene.instance_paths)
    for step in range(args.repeats + 1):
        poses = box_poses(step, 1, args.boxes)
        t0 = clock()
        o2w = np.array(scene.instances.object_to_world)
        for b, r in enumerate(rows):
            inst_row = int(np.nonzero(scene.instances.instance_id == ids[r])[0][0])
            o2w[inst_row] = poses[b, 0].T
        import dataclasses

        s = scene.replace(instances=dataclasses.replace(scene.instances, object_to_world=o2w))
        scan(s, "/World/Lidar", ls)
        warp_rt.render(s, rs)
        if step:  # step 0 compiles
            rebuild.append((t0, clock()))
    rb, rb_cpu = _median(rebuild)
    print(f"rebuild each step (1 env): {rb * 1e3:.1f} ms/step wall, {rb_cpu * 1e3:.1f} ms CPU")

    results = {}
    for envs in args.envs:
        live = LiveScene(scene, envs=envs, env_spacing=(40.0, 0.0, 0.0))
        lidar = live.lidar("/World/Lidar", ls)
        cam = live.camera("/World/Camera", rs)
        depth = live.camera("/World/Camera", rs, beauty=False)  # the depth-only path (AOV-only kernel)
        t = {name: [] for name in ("update", "scan", "capture", "step", "step_full", "depth", "loop", "per_ray",
                                   "scan_per_ray")}
        for step in range(args.repeats + 1):
            poses = box_poses(step, envs, args.boxes)
            marks = [clock()]
            for b, bp in enumerate(box_paths):
                live.set_transforms(bp, poses[b])
            marks.append(clock())
            lidar.scan_all()
            marks.append(clock())
            films = cam.capture_all()
            marks.append(clock())
            depth_films = depth.capture_all()  # the depth camera's path: the AOV-only kernel, every env
            marks.append(clock())
            shell.PACKET_TILES = False  # A/B: the same capture one pixel (one ray) per thread, as before the packets
            c0 = clock()
            per_ray = depth.capture_all()
            c1 = clock()
            shell.PACKET_TILES = True
            lidar_kernels.PACKETS = False  # ... and the scan one sub-ray at a time
            s0 = clock()
            lidar.scan_all()
            s1 = clock()
            lidar_kernels.PACKETS = True
            if envs > 1:  # ... and one capture (one launch) per env, as before capture_all had one launch
                for k in range(envs):
                    cam.capture(k)
            marks.append(clock())
            if step:  # step 0 compiles
                for name, (a, b) in zip(("update", "scan", "capture", "depth", "loop"), zip(marks, marks[1:])):
                    t[name].append((a, b))
                t["per_ray"].append((c0, c1))
                t["scan_per_ray"].append((s0, s1))
                t["step_full"].append((marks[0], marks[3]))  # update + scan + capture (camera kernel)
                # update + scan + depth capture (AOV-only): the live step of a lidar and a depth camera
                span = tuple(marks[2][i] - marks[0][i] + marks[4][i] - marks[3][i] for i in (0, 1))
                t["step"].append(((0.0, 0.0), span))
        assert np.array_equal(depth_films[0].aovs["distance_to_camera"], films[0].aovs["distance_to_camera"],
                              equal_nan=True)
        for a, b in zip(depth_films, per_ray):  # packets or one ray at a time: the same depth, bit for bit
            for name in ("distance_to_image_plane", "distance_to_camera"):
                assert np.array_equal(a.aovs[name].view(np.uint32), b.aovs[name].view(np.uint32)), name
        med = {name: _median(v) for name, v in t.items() if v}
        wall, cpu = med["step"]
        full_wall, full_cpu = med["step_full"]
        rays = envs * (beams + 320 * 240)  # lidar beams + pixels, every env
        print(f"live envs {envs:3d}: step {wall * 1e3:8.1f} ms (update {med['update'][0] * 1e3:6.2f} ms = "
              f"{med['update'][0] / wall:5.1%}, scan {med['scan'][0] * 1e3:7.1f}, depth capture "
              f"{med['depth'][0] * 1e3:7.1f}); per env {wall / envs * 1e3:7.1f} ms wall, {cpu / envs * 1e3:7.1f} ms "
              f"CPU (update {med['update'][1] / envs * 1e3:.2f}, scan {med['scan'][1] / envs * 1e3:.1f}, depth "
              f"{med['depth'][1] / envs * 1e3:.1f}); {rays / cpu / 1e6:.2f} M rays per CPU-second; rebuild / live per "
              f"env {rb / (wall / envs):.1f}x wall, {rb_cpu / (cpu / envs):.1f}x CPU")
        print(f"  with the full camera kernel (capture_all, beauty too): per env {full_wall / envs * 1e3:7.1f} ms wall, "
              f"{full_cpu / envs * 1e3:7.1f} ms CPU; rebuild / live per env {rb / (full_wall / envs):.1f}x wall, "
              f"{rb_cpu / (full_cpu / envs):.1f}x CPU")
        pix = 320 * 240 * envs
        line = (f"  depth capture_all: full camera kernel {med['capture'][1] / envs * 1e3:6.1f} ms CPU per env "
                f"({pix / med['capture'][1] / 1e6:.2f} M rays per CPU-s), AOV-only {med['depth'][1] / envs * 1e3:6.1f} ms "
                f"CPU per env ({pix / med['depth'][1] / 1e6:.2f} M rays per CPU-s)")
        if envs > 1:
            line += (f"; one capture per env {med['loop'][1] / envs * 1e3:6.1f} ms CPU per env (capture_all "
                     f"{med['loop'][1] / med['capture'][1]:.2f}x faster)")
        print(line)
        res = {"step_ms": wall * 1e3, "step_cpu_ms": cpu * 1e3, "per_env_ms": wall / envs * 1e3,
               "per_env_cpu_ms": cpu / envs * 1e3, "depth_cpu_ms_per_env": med["depth"][1] / envs * 1e3,
               "scan_cpu_ms_per_env": med["scan"][1] / envs * 1e3,
               "full_step_cpu_ms_per_env": full_cpu / envs * 1e3, "rebuild_ratio_cpu": rb_cpu / (cpu / envs),
               "capture_cpu_ms_per_env": med["capture"][1] / envs * 1e3}
        peer = newton_peer(scene, envs, args.repeats, args.boxes, films[0].aovs["distance_to_camera"])
        if peer is not None:
            (n_wall, n_cpu), diff = peer
            ours = pix / med["depth"][1]
            theirs = pix / n_cpu
            print(f"  newton SensorCamera {envs:3d} worlds: step {n_wall * 1e3:8.1f} ms wall, {n_cpu * 1e3:8.1f} ms CPU, "
                  f"{theirs / 1e6:.2f} M rays per CPU-s; warp_rt depth-only / newton rays per CPU-s "
                  f"{ours / theirs:.2f}x (full camera kernel {pix / med['capture'][1] / theirs:.2f}x); "
                  f"median |depth diff| {diff:.2e} m")
            single = pix / med["per_ray"][1]
            print(f"  AOV-only one ray per thread (shell.PACKET_TILES off, the path before 2x2 packets): "
                  f"{med['per_ray'][1] / envs * 1e3:6.1f} ms CPU per env, {single / theirs:.2f}x newton; packets / "
                  f"one ray {med['per_ray'][1] / med['depth'][1]:.2f}x")
            res.update(newton_cpu_ms=n_cpu * 1e3, newton_ratio=ours / theirs, per_ray_newton_ratio=single / theirs,
                       per_ray_cpu_ms_per_env=med["per_ray"][1] / envs * 1e3)
        print(f"  scan one sub-ray at a time (lidar kernels.PACKETS off): {med['scan_per_ray'][1] / envs * 1e3:6.1f} ms "
              f"CPU per env against {med['scan'][1] / envs * 1e3:6.1f} with packets ({med['scan_per_ray'][1] / med['scan'][1]:.2f}x)")
        res.update(scan_per_ray_cpu_ms_per_env=med["scan_per_ray"][1] / envs * 1e3)
        results[envs] = res
        live.close()
    return harness.finish(args, {"envs": args.envs, "boxes": args.boxes, "results": results})


if __name__ == "__main__":
    raise SystemExit(main())
