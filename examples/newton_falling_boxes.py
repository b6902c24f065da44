"""Boxes falling on a plane in Newton (Warp physics), seen every step by a live warp_rt lidar and depth camera.

Newton moves the bodies; each step their ``state.body_q`` (a ``wp.array`` of ``wp.transform`` on the same
device) goes straight into ``LiveScene.set_transforms``; the live scene refits its top level and the VLP-16
scans and a 160x120 depth image are recorded.  Writes an .npz of every step's clouds and depth images.

    python examples/newton_falling_boxes.py --steps 60 --out falling_boxes.npz
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

#: Box half extents [m] and start poses (x, y, z, yaw deg) of the falling boxes.
HALF = 0.25
STARTS = ((2.0, -0.6, 1.0, 0.0), (2.4, 0.5, 1.8, 30.0), (3.0, 0.0, 2.6, 60.0))


def write_stage(path: Path) -> str:
    """Ground, one cube per box (at its start pose), a lidar and a depth camera looking at the boxes."""
    from pxr import Gf, Usd, UsdGeom

    st = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(st, "Z")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    UsdGeom.Xform.Define(st, "/World")
    g = UsdGeom.Mesh.Define(st, "/World/Ground")
    g.CreatePointsAttr([(-20, -20, 0), (20, -20, 0), (20, 20, 0), (-20, 20, 0)])
    g.CreateFaceVertexCountsAttr([4])
    g.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    g.CreateSubdivisionSchemeAttr("none")
    for i, (x, y, z, yaw) in enumerate(STARTS):
        c = UsdGeom.Cube.Define(st, f"/World/Box{i}")
        c.CreateSizeAttr(2 * HALF)
        m = Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(0, 0, 1), yaw)) * Gf.Matrix4d().SetTranslate(Gf.Vec3d(x, y, z))
        UsdGeom.Xformable(c).AddTransformOp().Set(m)
    UsdGeom.Xform.Define(st, "/World/Lidar").AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, 0.8))
    cam = UsdGeom.Camera.Define(st, "/World/DepthCam")
    cam.CreateFocalLengthAttr(18.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.05, 100.0))
    UsdGeom.Xformable(cam).AddTransformOp().Set(Gf.Matrix4d(0, -1, 0, 0, 0, 0.8, 0.6, 0, -0.6, 0, 0.8, 0,
                                                            -1.0, 0, 1.5, 1))
    st.GetRootLayer().Save()
    return str(path)


def newton_model(device: str):
    """The same boxes as Newton rigid bodies on a ground plane."""
    import newton
    import warp as wp

    b = newton.ModelBuilder()
    b.add_ground_plane()
    for x, y, z, yaw in STARTS:
        q = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), float(np.radians(yaw)))
        body = b.add_body(xform=wp.transform(wp.vec3(x, y, z), q), mass=1.0)
        b.add_shape_box(body, hx=HALF, hy=HALF, hz=HALF)
    return b.finalize(device=device)


def run(steps: int, out: str | None = None, device: str = "cpu", substeps: int = 4, fps: float = 30.0,
        threads: int | None = None) -> dict:
    """Simulate ``steps`` frames; returns {"clouds": [per step POINT_DTYPE], "depth": [H, W] per step,
    "body_q": [steps, bodies, 7]} (and writes them to ``out`` as .npz)."""
    import newton

    from warp_rt import RenderSettings
    from warp_rt.live import LiveScene
    from warp_rt.sensors.depth_camera import TimeOfFlight
    from warp_rt.sensors.lidar import LidarSettings

    stage = write_stage(Path(tempfile.mkdtemp()) / "falling_boxes.usda")
    live = LiveScene.open(stage, device=device)
    lidar = live.lidar("/World/Lidar", LidarSettings(preset="velodyne_vlp16", noise=False, threads=threads))
    depth = live.depth_camera("/World/DepthCam", RenderSettings(width=160, height=120, threads=threads),
                              TimeOfFlight(), noise=False)
    model = newton_model(device)
    solver = newton.solvers.SolverXPBD(model)
    pipe = newton.CollisionPipeline(model)
    contacts = pipe.contacts()
    s0, s1, control = model.state(), model.state(), model.control()
    dt = 1.0 / (fps * substeps)
    clouds, depths, poses = [], [], []
    for _ in range(steps):
        for _ in range(substeps):
            s0.clear_forces()
            pipe.collide(s0, contacts)
            solver.step(s0, s1, control, contacts, dt)
            s0, s1 = s1, s0
        for i in range(len(STARTS)):  # body i's wp.transform, read on the device (a view, no copy)
            live.set_transforms(f"/World/Box{i}", s0.body_q[i:i + 1])
        clouds.append(lidar.scan())
        depths.append(depth.capture().depth)
        poses.append(s0.body_q.numpy().copy())
    result = {"clouds": clouds, "depth": np.stack(depths), "body_q": np.stack(poses)}
    if out:
        from warp_rt.output.atomic import atomic_write

        with atomic_write(out) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, depth=result["depth"], body_q=result["body_q"],
                                **{f"cloud_{k:04d}": c for k, c in enumerate(clouds)})
    live.close()
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--out", default="falling_boxes.npz")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()
    r = run(args.steps, args.out, args.device, threads=args.threads)
    z = r["body_q"][:, :, 2]
    print(f"{args.steps} steps: box heights {np.round(z[0], 3)} -> {np.round(z[-1], 3)} m; "
          f"{np.mean([len(c) for c in r['clouds']]):.0f} points/scan; wrote {args.out}")


if __name__ == "__main__":
    main()
