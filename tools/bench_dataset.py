#!/usr/bin/env python
"""Dataset throughput: items per second of one job on the local backend with 1 and N workers,
and where an item's time goes (render, annotations: the per-instance alone renders, writers).

Usage::

    python tools/bench_dataset.py [--items 8] [--workers 2] [--size 64 48] [--repeats 3]

Prints figures and ratios against the 1-worker run of the same script (same machine,
warm kernel cache: a first run compiles kernels in every worker).
"""

from __future__ import annotations

import os
import shutil
import time

import harness

STAGE = """#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
)
def Xform "World"
{
    def Camera "Camera"
    {
        double3 xformOp:translate = (0, 0, 10)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        float focalLength = 35
    }
    def SphereLight "Light"
    {
        float inputs:intensity = 50
        double3 xformOp:translate = (0, 4, 6)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
""" + "".join(
    f'''    def Cube "Box{i}"
    {{
        double size = 1
        double3 xformOp:translate = ({-3 + 1.5 * i}, {0.4 * (i % 3) - 0.4}, {-0.5 * (i % 2)})
        uniform token[] xformOpOrder = ["xformOp:translate"]
        token[] semantics:labels:class = ["box{i % 3}"]
    }}
''' for i in range(5)) + "}\n"


def main(argv: list[str] | None = None) -> int:
    parser = harness.arg_parser(__doc__, repeats=3)
    parser.add_argument("--items", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--size", type=int, nargs=2, default=[64, 48])
    args = harness.apply_quick(parser.parse_args(argv), items=2, size=[16, 12])
    from warp_rt.datasets import job_from_dict, render_item, run_job

    print(harness.load_line())
    tmp = str(harness.scratch("bench_dataset"))
    with open(os.path.join(tmp, "s.usda"), "w") as f:
        f.write(STAGE)
    job = job_from_dict({
        "stages": ["s.usda"], "cameras": ["/World/Camera"], "seeds": list(range(args.items)),
        "render": {"width": args.size[0], "height": args.size[1], "integrator": "raycast"},
        "output": {"writers": ["basic", "coco"], "preview_items": 0},
        "randomize": [{"kind": "pose", "prims": ["/World/Box2"], "translate": 0.3}],
    }, source="bench", base_dir=tmp)
    render_item(job, 0, tmp)  # warm: compile in this process
    # --- where one item's time goes (in process, warm) ---------------------------------
    import warp_rt.datasets.annotations as annotations_module

    real_annotate = annotations_module.annotate
    spent = [0.0]

    def timed_annotate(*a, **k):
        t = time.perf_counter()
        try:
            return real_annotate(*a, **k)
        finally:
            spent[0] += time.perf_counter() - t

    annotations_module.annotate = timed_annotate  # render_item imports it at call time
    n_in = args.repeats
    items = iter(range(1, 1 + n_in))
    per_item = harness.time_it(lambda: render_item(job, next(items), tmp), n_in, warmup=0).median
    annotations_module.annotate = real_annotate
    print(f"one item in process ({args.size[0]}x{args.size[1]}, 5 instances, median of {n_in}): {per_item * 1e3:.0f} ms, "
          f"of which annotations (alone renders) {spent[0] / n_in * 1e3:.0f} ms ({spent[0] / n_in / per_item:.0%})")
    # --- the job on the local backend ---------------------------------------------------
    rates = {}
    for workers in (1, args.workers):
        seconds, _ = harness.once(lambda workers=workers: run_job(job, os.path.join(tmp, f"out{workers}"),
                                                                 backend="local", workers=workers))
        rates[workers] = len(job) / seconds
        print(f"local, {workers} worker(s): {len(job)} items in {len(job) / rates[workers]:.1f} s "
              f"= {rates[workers]:.2f} items/s (process start-up included)")
    print(f"ratio {args.workers} workers / 1 worker: {rates[args.workers] / rates[1]:.2f}x on "
          f"{harness.cpu_count()} cores")
    shutil.rmtree(tmp, ignore_errors=True)
    return harness.finish(args, {"per_item_s": per_item, "annotations_s": spent[0] / n_in, "items_per_s": rates})


if __name__ == "__main__":
    raise SystemExit(main())
