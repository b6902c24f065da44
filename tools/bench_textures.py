#!/usr/bin/env python
"""Texturing benchmark: mcusd rendered with its 75 textures against the same stage with textures ignored.

Both renders use the raycast integrator (one camera ray per sample, every material
input, normal map and the dome looked up), the stage's camera, the same resolution,
samples per pixel and AOVs.  "Textures ignored" is the same Scene with every
material's texture bindings, every light's texture and the decoded images removed,
so the kernel is compiled without texture code (``Features.textures`` off).

Printed in one run: device texture memory (atlas with mip levels, bindings, dome
CDFs), render time (median of ``--repeats`` after an untimed warm-up that compiles
the kernels) and the cost per sample, with and without textures.

Usage::

    python tools/bench_textures.py                      # 320 x 240, 4 spp, CPU
    python tools/bench_textures.py --device cuda --width 1280 --height 720 --spp 16
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import harness

DEFAULT_STAGE = harness.ASSETS / "mcusd" / "McUsd.usda"


def without_textures(scene):
    """The same Scene with every texture binding, light texture and decoded image dropped."""
    materials = tuple(dataclasses.replace(m, texture_inputs=()) for m in scene.materials)
    lights = tuple(dataclasses.replace(l, texture=-1) for l in scene.lights)
    return scene.replace(materials=materials, lights=lights, textures=())


def main(argv: list[str] | None = None) -> int:
    parser = harness.arg_parser(__doc__, repeats=3)
    parser.add_argument("--stage", default=str(DEFAULT_STAGE))
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--spp", type=int, default=4)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=None)
    args = harness.apply_quick(parser.parse_args(argv), width=32, height=24, spp=1)
    if not Path(args.stage).exists():
        print(f"{args.stage}: not found", file=sys.stderr)
        return 2

    from warp_rt.core.settings import RenderSettings
    from warp_rt.rendering.device import init_warp
    from warp_rt.rendering.device_scene import device_scene_for
    from warp_rt.rendering.renderer import render
    from warp_rt.usd import load_stage

    init_warp()
    print(harness.load_line())
    load_s, textured = harness.once(lambda: load_stage(args.stage))
    plain = without_textures(textured)
    settings = RenderSettings(width=args.width, height=args.height, spp=args.spp, integrator="raycast",
                              aovs=("albedo", "normals"), device=args.device, threads=args.threads)
    samples = args.width * args.height * args.spp
    scenes = {"textured": textured, "textures ignored": plain}
    # the warm-up compiles kernels, builds and caches the device scene; then the two interleaved
    timings = harness.interleaved({label: lambda s=s: render(s, settings) for label, s in scenes.items()},
                                  args.repeats)
    rows = [(label, timings[label].median, device_scene_for(scene, args.device).texture_bytes, timings[label].result)
            for label, scene in scenes.items()]
    print(f"stage: {args.stage}  ({len(textured.textures)} textures decoded in {load_s:.2f} s with the stage)")
    print(f"render: raycast {args.width}x{args.height}, {args.spp} spp ({samples} samples), device {args.device}, "
          f"median of {args.repeats}")
    print(f"{'':18s} {'texture memory':>16s} {'render':>10s} {'per sample':>12s}")
    for label, seconds, nbytes, _ in rows:
        print(f"{label:18s} {nbytes / 2**20:13.2f} MiB {seconds:9.3f} s {1e9 * seconds / samples:9.1f} ns")
    extra = rows[0][1] - rows[1][1]
    print(f"texturing costs {1e9 * extra / samples:.1f} ns per sample ({100 * extra / rows[1][1]:+.1f} %), "
          f"{(rows[0][2] - rows[1][2]) / 2**20:.2f} MiB of device memory")
    albedo_t, albedo_p = rows[0][3].aovs["albedo"], rows[1][3].aovs["albedo"]
    print(f"(check: mean albedo textured {albedo_t.mean():.4f} vs constants {albedo_p.mean():.4f})")
    return harness.finish(args, {"load_s": load_s, "samples": samples, "rows": {
        label: {**timings[label].as_dict(), "texture_bytes": nbytes} for label, _, nbytes, _ in rows}})


if __name__ == "__main__":
    sys.exit(main())
