#!/usr/bin/env python
"""What motion blur costs: one stage of moving squares, rendered with motion blur on and off.

Prints seconds per render (best of --repeats, after a warm-up that compiles both kernels) and
their ratio.  ``--no-motion-blur`` compiles the plain kernel (the static scene's), so the ratio
is the price of the per-ray key interpolation and the swept top-level boxes.

    python tools/bench_motion.py [--size 160 120] [--spp 16] [--objects 16] [--repeats 3] [--integrator path]

With ``--integrator path`` or ``whitted`` the shadow rays and bounces are traced at each sample's
time too (warp_rt.rendering.motion.device.make_timed_traversal), so the ratio includes their interpolation.

``--lights N`` adds N RectLights above the spheres and a third render with the same lights moving
over the shutter (``Features.moving_lights``: each light posed at the sample's time,
warp_rt.rendering.motion.device.light_at): the ratio moving/still is the price of posing the lights.

    python tools/bench_motion.py --integrator path --lights 4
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


def make_stage(path: str, objects: int, lights: int = 0, lights_move: bool = False) -> str:
    from pxr import Gf, Usd, UsdGeom, UsdLux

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
    for i in range(lights):  # facing the spheres (-Z toward them), from in front of them
        light = UsdLux.RectLight.Define(stage, f"/light{i}")
        light.CreateWidthAttr(3.0)
        light.CreateHeightAttr(3.0)
        light.CreateIntensityAttr(20.0)
        op = UsdGeom.Xformable(light).AddTranslateOp()
        x = (i - 0.5 * (lights - 1)) * 5.0
        if lights_move:
            op.Set(Gf.Vec3d(x - 2.0, 0, 10), -1.0)
            op.Set(Gf.Vec3d(x + 2.0, 0, 10), 1.0)
        else:
            op.Set(Gf.Vec3d(x, 0, 10))
    stage.GetRootLayer().Save()
    return path


def timed_renders(scene, settings, repeats: int) -> tuple[float, float]:
    """(min, median) seconds of ``repeats`` renders after one that compiles."""
    import statistics

    from warp_rt import render

    render(scene, settings)  # compile
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        render(scene, settings)
        runs.append(time.perf_counter() - t0)
    return min(runs), statistics.median(runs)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", nargs=2, type=int, default=[160, 120])
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--objects", type=int, default=16)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--integrator", default="raycast", choices=("raycast", "whitted", "path", "reference"))
    p.add_argument("--lights", type=int, default=0, help="RectLights above the spheres, also rendered moving")
    args = p.parse_args()
    from warp_rt import RenderSettings, load_stage

    w, h = args.size
    runs = [("motion blur on", False, None), ("motion blur off", False, False)]
    if args.lights:
        runs.insert(0, ("lights moving", True, None))
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, lights_move, blur in runs:
            path = make_stage(str(Path(tmp) / f"m{len(times)}.usda"), args.objects, args.lights, lights_move)
            scene = load_stage(path, time=0.0)
            settings = RenderSettings(width=w, height=h, spp=args.spp, aovs=(), motion_blur=blur,
                                      integrator=args.integrator)
            times[label] = timed_renders(scene, settings, args.repeats)
            print(f"{label:16s} min {times[label][0]:8.3f} s  median {times[label][1]:8.3f} s  ({w}x{h}, "
                  f"{args.spp} spp, {args.objects} moving spheres, {args.lights} lights, {args.integrator})")
    on, off = times["motion blur on"], times["motion blur off"]
    print(f"ratio on/off     min {on[0] / off[0]:8.2f}    median {on[1] / off[1]:8.2f}")
    if args.lights:
        moving = times["lights moving"]
        print(f"ratio lights moving/still  min {moving[0] / on[0]:8.2f}    median {moving[1] / on[1]:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
