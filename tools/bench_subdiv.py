#!/usr/bin/env python
"""Subdivision benchmark: stage load time with subdivision surfaces refined against their cages.

Printed in one run, for each stage: ``load_stage`` time at ``--subdiv-level 0`` (control
cages: the importer as before subdivision existed) and at the default level (or ``--level``),
triangles stored, and the ratio.  Then the refiner alone on a synthetic height-field grid of
``--grid`` x ``--grid`` quads at levels 1 and 2 (topology, limit points and limit normals),
as refined faces per second.  Times are the median of ``--repeats`` runs after one untimed
warm-up (pxr plugin loading).

Usage::

    python tools/bench_subdiv.py                      # teapot, mcusd, subdiv_pyramids; 200 x 200 grid
    python tools/bench_subdiv.py --level 3 --grid 400
"""

from __future__ import annotations

from pathlib import Path

import harness
import numpy as np

DEFAULT_STAGES = ("teapot/Teapot.usd", "mcusd/McUsd.usda", "subdiv_pyramids/Creases_SpinningPyramids.usda")


def grid(n: int):
    ys, xs = np.mgrid[0:n + 1, 0:n + 1]
    points = np.stack([xs.ravel(), ys.ravel(), np.sin(0.3 * xs.ravel()) * np.cos(0.2 * ys.ravel())], 1).astype(float)
    i = (ys[:-1, :-1] * (n + 1) + xs[:-1, :-1]).ravel()
    return points, np.stack([i, i + 1, i + n + 2, i + n + 1], 1)


def main(argv: list[str] | None = None) -> int:
    parser = harness.arg_parser(__doc__.lstrip().split("\n", 1)[1], repeats=3)
    parser.add_argument("stages", nargs="*", help="stages (default: teapot, mcusd, subdiv_pyramids)")
    parser.add_argument("--level", type=int, default=None, help="subdivision level (default: the per-mesh rule)")
    parser.add_argument("--grid", type=int, default=200, help="quads per side of the synthetic grid (default 200)")
    args = harness.apply_quick(parser.parse_args(argv), grid=20)
    if args.quick and not args.stages:
        args.stages = [str(harness.STAGES / "primitives.usda")]

    import warp_rt
    from warp_rt.geometry.subdiv import Refiner

    stages = args.stages or [str(harness.ASSETS / s) for s in DEFAULT_STAGES]
    print(harness.load_line())
    results = {"stages": {}, "refiner": {}}
    print(f"{'stage':<40} {'cage load':>10} {'subdiv load':>12} {'ratio':>6} {'cage tris':>10} {'subdiv tris':>12}")
    for path in stages:
        if not Path(path).exists():
            print(f"{path}: not present, skipped")
            continue
        cage_t = harness.time_it(lambda path=path: warp_rt.load_stage(path, subdiv_level=0), args.repeats)
        smooth_t = harness.time_it(lambda path=path: warp_rt.load_stage(path, subdiv_level=args.level), args.repeats)
        (t0, cage), (t1, smooth) = (cage_t.median, cage_t.result), (smooth_t.median, smooth_t.result)
        results["stages"][path] = {"cage": cage_t, "subdiv": smooth_t, "cage_triangles": cage.num_triangles,
                                   "subdiv_triangles": smooth.num_triangles}
        print(f"{Path(path).name:<40} {t0:>9.3f}s {t1:>11.3f}s {t1 / t0:>6.2f} {cage.num_triangles:>10} "
              f"{smooth.num_triangles:>12}")
    points, quads = grid(args.grid)
    counts = np.full(len(quads), 4)
    print(f"refiner on a {args.grid}x{args.grid} quad grid (Catmull-Clark, limit points + normals):")
    for level in (1, 2):
        timing = harness.time_it(lambda level=level: (lambda rf: (rf, rf.points(points)))(
            Refiner(counts, quads.ravel(), len(points), "catmullClark", level))[0], args.repeats)
        t, r = timing.median, timing.result
        results["refiner"][level] = timing
        print(f"  level {level}: {len(quads)} -> {len(r.counts)} faces in {t:.3f} s "
              f"({len(r.counts) / t / 1e6:.2f} M refined faces/s)")
    return harness.finish(args, results)


if __name__ == "__main__":
    raise SystemExit(main())
