#!/usr/bin/env python
"""Cost of the physical camera: pinhole vs lens distortion vs depth of field, and the sensor + ISP.

One stage (a ball in front of a wall, a distant light), rendered with the raycast integrator at
``--width`` x ``--height``, ``--spp`` samples, by cameras that differ only in their lens:

* ``pinhole``: the plain USD camera (the kernel every scene without camera effects uses);
* ``opencvPinhole``: OpenCV rational/tangential distortion (Newton inverse per ray);
* ``opencvFisheye``: OpenCV fisheye (1-D Newton inverse per ray);
* ``dof``: thin lens, fStop 2.8 focused on the ball.

Times are medians over ``--repeats`` renders after an untimed one (which compiles the kernel),
the cameras interleaved (harness.interleaved); ratios are against ``pinhole`` in the same run.  The sensor + ISP (host numpy, sony_imx174,
Malvar 2004) is timed on the pinhole film, with and without noise.

Usage::

    python tools/bench_camera.py                    # 320 x 240, 4 spp
    python tools/bench_camera.py --width 160 --height 120 --repeats 3
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import harness


def write_stage(path: Path, width: int, height: int) -> None:
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Sphere.Define(stage, "/World/Ball").AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, -6.0))
    wall = UsdGeom.Cube.Define(stage, "/World/Wall")
    wall.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, -14.0))
    wall.AddScaleOp().Set(Gf.Vec3f(20.0, 20.0, 0.5))
    UsdLux.DistantLight.Define(stage, "/World/Sun").CreateIntensityAttr(3.0)
    f = 0.6 * width
    lenses = {
        "pinhole": None,
        "opencvPinhole": {"fx": f, "fy": f, "k1": -0.2, "k2": 0.05, "p1": 0.001, "p2": -0.001},
        "opencvFisheye": {"fx": 0.4 * width, "fy": 0.4 * width, "k1": 0.05, "k2": -0.01},
        "dof": None,
    }
    for name, values in lenses.items():
        cam = UsdGeom.Camera.Define(stage, f"/World/{name}")
        cam.CreateVerticalApertureAttr(20.955 * height / width)
        if name == "dof":
            cam.CreateFStopAttr(2.8)
            cam.CreateFocusDistanceAttr(6.0)
        if values is not None:
            prim = cam.GetPrim()
            prim.CreateAttribute("omni:lensdistortion:model", Sdf.ValueTypeNames.Token).Set(name)
            values = {**values, "cx": width / 2 - 0.5, "cy": height / 2 - 0.5}
            for k, v in values.items():
                prim.CreateAttribute(f"omni:lensdistortion:{name}:{k}", Sdf.ValueTypeNames.Float).Set(v)
            prim.CreateAttribute(f"omni:lensdistortion:{name}:imageSize",
                                 Sdf.ValueTypeNames.Int2).Set(Gf.Vec2i(width, height))
    stage.Save()


def main(argv: list[str] | None = None) -> int:
    parser = harness.arg_parser(__doc__, repeats=5)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--spp", type=int, default=4)
    parser.add_argument("--threads", type=int, default=None)
    args = harness.apply_quick(parser.parse_args(argv), width=32, height=24, spp=1)
    print(harness.load_line())

    from warp_rt import RenderSettings, load_stage, render
    from warp_rt.sensors.camera_sensor import load_sensor, simulate

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "camera_bench.usda"
        write_stage(path, args.width, args.height)
        scene = load_stage(str(path))
    base = RenderSettings(width=args.width, height=args.height, spp=args.spp, threads=args.threads,
                          aovs=("distance_to_camera",))
    lenses = ("pinhole", "opencvPinhole", "opencvFisheye", "dof")
    timings = harness.interleaved({name: lambda name=name: render(scene, base.replace(camera=f"/World/{name}"))
                                   for name in lenses}, args.repeats)
    report = harness.Report(f"raycast {args.width}x{args.height}, {args.spp} spp, median of {args.repeats}",
                            peer="pinhole")
    for name in lenses:
        report.add(name, timings[name])
    sensor, isp = load_sensor("sony_imx174")
    film = timings["pinhole"].result
    for noise in (True, False):
        report.add(f"sensor+ISP {'noise on' if noise else 'noise off'}",
                   harness.time_it(lambda noise=noise: simulate(film, sensor, isp, seed=1, noise=noise), args.repeats))
    report.print()
    return harness.finish(args, report.as_dict())


if __name__ == "__main__":
    raise SystemExit(main())
