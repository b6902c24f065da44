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

import tempfile
from pathlib import Path

import harness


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


def main(argv: list[str] | None = None) -> int:
    p = harness.arg_parser(__doc__, repeats=3)
    p.add_argument("--size", nargs=2, type=int, default=[160, 120])
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--objects", type=int, default=16)
    p.add_argument("--integrator", default="raycast", choices=("raycast", "whitted", "path", "reference"))
    p.add_argument("--lights", type=int, default=0, help="RectLights above the spheres, also rendered moving")
    args = harness.apply_quick(p.parse_args(argv), size=[16, 12], spp=1, objects=2)
    from warp_rt import RenderSettings, load_stage, render

    print(harness.load_line())

    w, h = args.size
    runs = [("motion blur on", False, None), ("motion blur off", False, False)]
    if args.lights:
        runs.insert(0, ("lights moving", True, None))
    variants = {}
    with tempfile.TemporaryDirectory() as tmp:
        for k, (label, lights_move, blur) in enumerate(runs):
            scene = load_stage(make_stage(str(Path(tmp) / f"m{k}.usda"), args.objects, args.lights, lights_move),
                               time=0.0)
            settings = RenderSettings(width=w, height=h, spp=args.spp, aovs=(), motion_blur=blur,
                                      integrator=args.integrator)
            variants[label] = lambda scene=scene, settings=settings: render(scene, settings)
        timings = harness.interleaved(variants, args.repeats)  # one warm-up each compiles
    times = {label: (t.min, t.median) for label, t in timings.items()}
    for label, t in times.items():
        print(f"{label:16s} min {t[0]:8.3f} s  median {t[1]:8.3f} s  ({w}x{h}, "
              f"{args.spp} spp, {args.objects} moving spheres, {args.lights} lights, {args.integrator})")
    on, off = times["motion blur on"], times["motion blur off"]
    print(f"ratio on/off     min {on[0] / off[0]:8.2f}    median {on[1] / off[1]:8.2f}")
    if args.lights:
        moving = times["lights moving"]
        print(f"ratio lights moving/still  min {moving[0] / on[0]:8.2f}    median {moving[1] / on[1]:8.2f}")
    return harness.finish(args, {"timings": timings})


if __name__ == "__main__":
    raise SystemExit(main())
