#!/usr/bin/env python
"""Where a path sample's time goes on the README's Cornell box: rays per sample and CPU time per sample by variant.

Two parts, both in this process on one thread (``--pin``, default CPU 0), the stage uploaded once:

* **rays per sample** -- ray recording (warp_rt.debug's RayRecord) of every pixel of a ``--record-size`` image at
  the README's settings: path segments per sample (the camera ray and every bounce ray, with the share that leaves
  the scene), shadow rays per sample (next-event estimation) and the share of them blocked, segments by depth;
* **CPU time per sample** -- ``--size`` x ``--size``, ``--spp`` samples, the variants rendered in turn (A, B, C, ...,
  medians of ``--repeats`` in CPU seconds of this process): the README's kernel; ``max_depth`` 1, 2, 3 and 5 (what
  the first bounces cost); the independent sampler instead of Owen-scrambled Sobol (what the low-discrepancy
  sequence costs); shadow rays off (``Features.shadows``: what the any-hit queries cost).  The variants change the
  image (they are for the breakdown, never for rendering).

The traversal's share inside the kernel was measured with ``perf`` (docs/performance.md, "Where a path sample's time
goes"); this script gives the figures that need no profiler.

Usage::

    python tools/bench_path_breakdown.py                # 96 x 96, 16 spp, 5 repeats
    python tools/bench_path_breakdown.py --size 128 --spp 32 --repeats 7
"""

from __future__ import annotations

import dataclasses
import time

import harness
import numpy as np

STAGE = harness.STAGES / "cornell_box.usda"


def rays_per_sample(scene, size: int, spp: int) -> dict:
    """Segments and shadow rays per sample of a recorded render (every pixel of ``size`` x ``size``)."""
    import warp_rt
    from warp_rt.rendering.record.device import FLAG_BLOCKED, FLAG_MISS, SEG_LIGHT_SAMPLE
    from warp_rt.rendering.renderer import render_with_features

    st = warp_rt.RenderSettings(width=size, height=size, integrator="path", spp=spp, progress=False)
    pixels = [(x, y) for y in range(size) for x in range(size)]
    film = render_with_features(scene, st, None, record_pixels=pixels, max_segments=512)
    n = size * size * spp
    kind = np.concatenate([r["kind"] for r in film.rays])
    flags = np.concatenate([r["flags"] for r in film.rays])
    depth = np.concatenate([r["depth"] for r in film.rays])
    shadow = kind == SEG_LIGHT_SAMPLE
    path = ~shadow
    return {
        "samples": n,
        "truncated": int(sum(r["truncated"] for r in film.rays)),
        "segments_per_sample": float(path.sum() / n),
        "misses_per_sample": float((path & (flags == FLAG_MISS)).sum() / n),
        "shadow_rays_per_sample": float(shadow.sum() / n),
        "shadow_blocked_share": float((flags[shadow] == FLAG_BLOCKED).mean()) if shadow.any() else 0.0,
        "segments_by_depth": {int(d): float((path & (depth == d)).sum() / n) for d in range(1, st.max_depth + 1)},
    }


def main(argv=None) -> int:
    ap = harness.arg_parser(__doc__, repeats=5)
    ap.add_argument("--size", type=int, default=96, help="image side of the timed renders [px]")
    ap.add_argument("--spp", type=int, default=16, help="samples per pixel of the timed renders")
    ap.add_argument("--record-size", type=int, default=32, help="image side of the recorded render [px]")
    ap.add_argument("--pin", default="0", help="CPU list ('' : no pinning)")
    args = harness.apply_quick(ap.parse_args(argv), size=16, spp=2, record_size=8)
    import warp as wp

    wp.config.quiet = True
    import warp_rt
    from warp_rt.rendering.plan import plan_render
    from warp_rt.rendering.renderer import render_with_features

    scene = warp_rt.load_stage(str(STAGE))
    print(harness.load_line())
    rays = rays_per_sample(scene, args.record_size, 64)
    print(f"rays per sample ({args.record_size}x{args.record_size}, 64 spp, max depth 8, Russian roulette): "
          f"{rays['segments_per_sample']:.2f} path segments (camera + bounces; {rays['misses_per_sample']:.2f} leave "
          f"the box), {rays['shadow_rays_per_sample']:.2f} shadow rays ({rays['shadow_blocked_share']:.0%} blocked)")
    print("  segments by depth: " + ", ".join(f"{d}: {v:.3f}" for d, v in rays["segments_by_depth"].items()))

    base = warp_rt.RenderSettings(width=args.size, height=args.size, integrator="path", spp=args.spp, threads=1,
                                  progress=False)
    f0 = plan_render(scene, base).features
    variants = {"README kernel": (base, f0),
                "independent sampler": (dataclasses.replace(base, sampler="independent"),
                                        dataclasses.replace(f0, sampler_sobol=False)),
                "no shadow rays": (base, dataclasses.replace(f0, shadows=False))}
    for d in (1, 2, 3, 5):
        variants[f"max_depth {d}"] = (dataclasses.replace(base, max_depth=d), f0)
    fns = {name: (lambda st=st, f=f: render_with_features(scene, st, f)) for name, (st, f) in variants.items()}
    pin = harness.parse_cpus(args.pin) if args.pin else None
    timings = harness.interleaved(fns, args.repeats, clock=time.process_time, pin=pin)
    samples = args.size * args.size * args.spp
    peer = timings["README kernel"].median
    print(f"\nCPU time per sample ({args.size}x{args.size}, {args.spp} spp, 1 thread, medians of {args.repeats}):")
    out = {"rays": rays, "variants": {}}
    for name, t in timings.items():
        ns = t.median / samples * 1e9
        out["variants"][name] = {"ns_per_sample": ns, **t.as_dict()}
        print(f"  {name:22s} {ns:7.0f} ns  ({t.median / peer:.2f}x the README kernel's time)")
    return harness.finish(args, out)


if __name__ == "__main__":
    raise SystemExit(main())
