#!/usr/bin/env python
"""What motion blur costs: one stage of moving squares, rendered with motion blur on and off.

Prints seconds per render (best of --repeats, after a warm-up that compiles both kernels) and
their ratio.  ``--no-motion-blur`` compiles the plain kernel (the static scene's), so the ratio
is the price of the per-ray key interpolation and the swept top-level boxes.

    python tools/bench_motion.py [--size 160 120] [--spp 16] [--objects 16] [--repeats 3] [--integrator path]

With ``--integrator path`` or ``whitted`` the shadow rays and bounces are traced at each sample's
time too (warp_rt.device.motion.make_timed_traversal), so the ratio includes their interpolation.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))


def make_stage(path: str, objects: int) -> str:
    from pxr import Gf, Usd, UsdGeom

    stage = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(stage, "Y")
    cam = UsdGeom.Camera.Define(stage, "/cam")
    cam.CreateShutterOpenAttr(-0.25)
    cam.CreateShutterCloseAttr(0.25)
    UsdGeom.Xformable(cam).AddTranslateOp().Set(Gf.Vec3d(0, 0, 30))
    for i in range(objects):
        s = UsdGeom.Sphere.Define(stage, f"/s{i}")
        s.CreateRadiusAttr(1.0)
        op = UsdGeom.Xformable(s).AddTranslateOp()
        x, y = (i % 4) * 4.0 - 6.0, (i // 4) * 4.0 - 6.0
        op.Set(Gf.Vec3d(x - 1, y, 0), -1.0)
        op.Set(Gf.Vec3d(x + 1, y, 0), 1.0)
        UsdGeom.Xformable(s).AddRotateYOp().Set(0.0, -1.0)
        UsdGeom.Xformable(s).GetOrderedXformOps()[1].Set(90.0, 1.0)
    stage.GetRootLayer().Save()
    return path


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", nargs=2, type=int, default=[160, 120])
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--objects", type=int, default=16)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--integrator", default="raycast", choices=("raycast", "whitted", "path", "reference"))
    args = p.parse_args()
    from warp_rt import RenderSettings, load_stage, render

    with tempfile.TemporaryDirectory() as tmp:
        scene = load_stage(make_stage(str(Path(tmp) / "m.usda"), args.objects), time=0.0)
    w, h = args.size
    times = {}
    for label, blur in (("motion blur on", None), ("motion blur off", False)):
        settings = RenderSettings(width=w, height=h, spp=args.spp, aovs=(), motion_blur=blur,
                                  integrator=args.integrator)
        render(scene, settings)  # compile
        best = float("inf")
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            render(scene, settings)
            best = min(best, time.perf_counter() - t0)
        times[label] = best
        print(f"{label:16s} {best:8.3f} s  ({w}x{h}, {args.spp} spp, {args.objects} moving spheres, "
              f"{args.integrator})")
    print(f"ratio on/off     {times['motion blur on'] / times['motion blur off']:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
