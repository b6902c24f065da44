"""Path-tracing time per sample against the number of UsdLux lights (the light sampler's scaling).

n small SphereLights (total power fixed) scattered over a floor (harness.sphere_lights); one path
kernel for every n (only scene data changes), a warm-up render first, then the best and the median
of ``--repeats`` timed renders.  Prints seconds per sample and the ratio to the 1-light run of the
same script.

    python tools/bench_light_scaling.py [--counts 1,10,100,1000] [--size 64x48] [--spp 4]
"""

from __future__ import annotations

import math

import harness
import numpy as np

import warp_rt


def lights_scene(n: int, seed: int = 1) -> warp_rt.Scene:
    """A 20 x 20 floor under ``n`` sphere lights 0.5 to 3 units above it (total radiance 200)."""
    lights = harness.sphere_lights(n, 200.0, height=(0.5, 3.0), seed=seed)
    camera = harness.pinhole_camera(eye=(0, 5, 6), vertical_fov_deg=math.degrees(2 * math.atan(20.955 / 50.0)),
                                    clipping_range=(0.01, 1000.0))
    return harness.instances_scene([harness.quad_prototype(20.0)], [(0, np.eye(4))], lights, [camera],
                                   source="<bench_light_scaling>")


def main(argv: list[str] | None = None) -> int:
    ap = harness.arg_parser(__doc__, repeats=3, repeat_aliases=("--repeat",))
    ap.add_argument("--counts", default="1,10,100,1000")
    ap.add_argument("--size", default="64x48")
    ap.add_argument("--spp", type=int, default=4)
    args = harness.apply_quick(ap.parse_args(argv), counts="1,10", size="16x12", spp=1)
    w, h = (int(v) for v in args.size.split("x"))
    settings = warp_rt.RenderSettings(width=w, height=h, spp=args.spp, integrator="path", max_depth=4, seed=3)
    print(harness.load_line())
    report = harness.Report(f"path {w}x{h}, {args.spp} spp, seconds per render; ratio to 1 light", peer="1 lights")
    for n in (int(c) for c in args.counts.split(",")):
        scene = lights_scene(n)
        t = harness.time_it(lambda scene=scene: warp_rt.render(scene, settings), args.repeats)
        report.add(f"{n} lights", t, s_per_sample_min=t.min / args.spp)
        print(f"{n:>7} lights {t.min / args.spp:>10.4f} s/sample (min)", flush=True)
    report.print()
    return harness.finish(args, report.as_dict())


if __name__ == "__main__":
    raise SystemExit(main())
