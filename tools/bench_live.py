"""Live scene vs rebuilding the Scene every step: per-step time (update + VLP-16 scan + 320x240 depth capture).

Generates a stage of >= 200,000 triangles (a 199,712-triangle wall grid, a ground, 10 boxes that move every
step), a lidar and a camera.  For envs 1, 4, 16, 64 (``--envs``) it times, per step: the update
(``set_transforms`` of the 10 boxes), the lidar scan of every env and a raycast ``distance_to_image_plane``
capture of every env; and the peer: today's only way, ``scene.replace(instances=...)`` + a fresh upload + scan +
render, single env.  Prints medians, per-env costs and ratios.  Timings only here, never in tests.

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


def box_poses(step: int, envs: int, boxes: int) -> np.ndarray:
    """[boxes, envs, 4, 4] USD row-convention poses of the moving boxes at ``step``."""
    out = np.tile(np.eye(4), (boxes, envs, 1, 1))
    for b in range(boxes):
        for k in range(envs):
            out[b, k, 3, :3] = (4.0 + b * 0.6 + 0.3 * np.sin(0.2 * step + k), -5 + b, 0.5 + 0.1 * step)
    return out


def newton_peer(scene, worlds: int, steps: int, boxes: int, live_depth: np.ndarray | None):
    """Newton's SensorCamera on the same geometry (ground, wall mesh, the boxes as kinematic bodies): per-step
    (move the boxes, render 320x240 ray depth in every world) median seconds, and the median |depth difference|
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
        t0 = time.perf_counter()
        state.body_q.assign(q)
        sensor.update(state, cams, rays, depth_image=depth)
        d = depth.numpy()
        if step:
            times.append(time.perf_counter() - t0)
    diff = None
    if live_depth is not None:
        ours = live_depth.astype(np.float64)
        theirs = d[0].reshape(240, 320).astype(np.float64)
        both = np.isfinite(ours) & (theirs > 0) & (theirs < 1e5)
        diff = float(np.median(np.abs(ours[both] - theirs[both]))) if both.any() else float("nan")
    return statistics.median(times), diff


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
        t0 = time.perf_counter()
        o2w = np.array(scene.instances.object_to_world)
        for b, r in enumerate(rows):
            inst_row = int(np.nonzero(scene.instances.instance_id == ids[r])[0][0])
            o2w[inst_row] = poses[b, 0].T
        import dataclasses

        s = scene.replace(instances=dataclasses.replace(scene.instances, object_to_world=o2w))
        scan(s, "/World/Lidar", ls)
        warp_rt.render(s, rs)
        if step:  # step 0 compiles
            rebuild.append(time.perf_counter() - t0)
    rb = statistics.median(rebuild)
    print(f"rebuild each step (1 env): {rb * 1e3:.1f} ms/step")

    for envs in args.envs:
        live = LiveScene(scene, envs=envs, env_spacing=(40.0, 0.0, 0.0))
        lidar = live.lidar("/World/Lidar", ls)
        cam = live.camera("/World/Camera", rs)
        upd, stp, scan_t, cap_t = [], [], [], []
        for step in range(args.repeats + 1):
            poses = box_poses(step, envs, args.boxes)
            t0 = time.perf_counter()
            for b, bp in enumerate(box_paths):
                live.set_transforms(bp, poses[b])
            t1 = time.perf_counter()
            lidar.scan_all()
            t2 = time.perf_counter()
            films = cam.capture_all()
            t3 = time.perf_counter()
            if step:
                upd.append(t1 - t0)
                scan_t.append(t2 - t1)
                cap_t.append(t3 - t2)
                stp.append(t3 - t0)
        m = statistics.median(stp)
        rays = envs * (beams + 320 * 240)  # lidar beams + pixels, every env
        print(f"live envs {envs:3d}: step {m * 1e3:8.1f} ms (update {statistics.median(upd) * 1e3:6.2f} ms = "
              f"{statistics.median(upd) / m:5.1%}, scan {statistics.median(scan_t) * 1e3:7.1f}, capture "
              f"{statistics.median(cap_t) * 1e3:7.1f}); per env {m / envs * 1e3:7.1f} ms; "
              f"{rays / m / 1e6:.2f} M rays/s ({rays / m / 1e6 / (args.threads or 1):.2f} per thread); "
              f"rebuild / live per env {rb / (m / envs):.1f}x")
        peer = newton_peer(scene, envs, args.repeats, args.boxes, films[0].aovs["distance_to_camera"])
        if peer is not None:
            cam_per_env = statistics.median(cap_t) / envs
            pix = 320 * 240 * envs
            print(f"  newton SensorCamera {envs:3d} worlds: step {peer[0] * 1e3:8.1f} ms, "
                  f"{pix / peer[0] / 1e6:.2f} M rays/s"
                  f" vs warp_rt depth capture {320 * 240 / cam_per_env / 1e6:.2f} M rays/s (ratio "
                  f"{peer[0] / envs / cam_per_env:.2f}x time); median |depth diff| {peer[1]:.2e} m")
        live.close()
    return harness.finish(args, {"envs": args.envs, "boxes": args.boxes})


if __name__ == "__main__":
    raise SystemExit(main())
