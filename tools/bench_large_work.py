#!/usr/bin/env python
"""Scaling of long-running and large work (issue 19): memory over many renders, tiled vs untiled images.

Usage::

    python tools/bench_large_work.py                      # 200 renders; a 2048 x 2048 depth map
    python tools/bench_large_work.py --renders 500 --size 4096 --tile 256

Part 1 loads a small stage again and again (a new Scene, hence a new device scene,
each time), renders it at alternating sizes and seeds, and prints the resident memory
after render 10, 50, 100, ... : it must stay flat (device scenes are released with
their Scene; kernels are cached per feature set).

Part 2 renders one depth map (``--aov distance_to_image_plane``, raycast) whole and in
bands of ``--tile`` rows, each in its own process (after one untimed process that
compiles the kernel into the cache), and prints wall time, peak resident
memory (ru_maxrss of that process) and the ratios tiled / whole, next to the
estimate of ``warp_rt.rendering.resources`` for the image buffers.  Both outputs are compared
for equality.
"""

from __future__ import annotations

import gc
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import harness

STAGE = str(harness.STAGES / "primitives.usda")

CHILD = """
import resource, sys, time
from warp_rt.cli import main
t = time.perf_counter()
code = main(sys.argv[1:])
print("RESULT", code, time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
"""


def many_renders(n: int) -> None:
    import warp_rt

    print(f"part 1: {n} renders, each of a newly loaded {Path(STAGE).name} (32x24 / 40x30 px, 2 seeds)")
    probes = sorted({10, 50, 100, 200, 500, 1000, n} & set(range(1, n + 1)))
    start = time.perf_counter()
    first = None
    for i in range(1, n + 1):
        scene = warp_rt.load_stage(STAGE)
        w, h = (32, 24) if i % 2 else (40, 30)
        warp_rt.render(scene, warp_rt.RenderSettings(width=w, height=h, seed=i % 2, aovs=("distance_to_camera",)))
        del scene
        if i in probes:
            gc.collect()
            rss = harness.rss_bytes() / 2**20
            first = first if first is not None else rss
            print(f"  after render {i:5d}: resident {rss:8.1f} MiB  (+{rss - first:6.1f} MiB since render "
                  f"{probes[0]}; {time.perf_counter() - start:6.1f} s)")


def depth_map(size: int, tile: int, repeats: int = 1) -> dict:
    from warp_rt.output.exr import read_exr
    from warp_rt.rendering.resources import gib, image_estimate

    aovs = ("distance_to_image_plane",)
    print(f"\npart 2: {size} x {size} depth map (raycast, --aov distance_to_image_plane), whole vs --tile {tile}"
          f" (median of {repeats} process(es) each)")
    env = harness.child_env()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        warm = ["render", STAGE, "-o", os.path.join(tmp, "warm.exr"), "--width", "16", "--height", "16", "--aov", aovs[0]]
        subprocess.run([sys.executable, "-c", CHILD, *warm], check=False, capture_output=True, env=env)  # compile once, not timed
        for name, extra in (("whole", []), ("tiled", ["--tile", str(tile)])):
            out = os.path.join(tmp, f"{name}.exr")
            args = ["render", STAGE, "-o", out, "--width", str(size), "--height", str(size), "--aov", aovs[0], *extra]
            runs = []
            for _ in range(repeats):
                proc = subprocess.run([sys.executable, "-c", CHILD, *args], check=False, capture_output=True, text=True,
                                      env=env)
                line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT")]
                if proc.returncode != 0 or not line:
                    print(f"  {name}: failed: {proc.stderr.strip()[-500:]}")
                    return results
                runs.append([float(v) for v in line[0].split()[2:]])
            seconds, peak = statistics.median(r[0] for r in runs), max(r[1] for r in runs)
            results[name] = (seconds, peak)
            dev, host = image_estimate(size, size, aovs, rows=tile if name == "tiled" else None)
            print(f"  {name:5s}: {float(seconds):7.2f} s   peak resident {float(peak):8.1f} MiB   "
                  f"estimated image buffers {gib(dev + host)}")
        a, b = read_exr(os.path.join(tmp, "whole.exr")), read_exr(os.path.join(tmp, "tiled.exr"))
        same = sorted(a) == sorted(b) and all((a[k] == b[k]).all() or ((a[k] != a[k]) & (b[k] != b[k])).all()
                                              for k in a)
    (tw, mw), (tt, mt) = results["whole"], results["tiled"]
    print(f"  tiled / whole: time x{tt / tw:.2f}, peak memory x{mt / mw:.2f}; outputs identical: {same}")
    return {"seconds_and_peak_mib": results, "identical": bool(same)}


def main(argv: list[str] | None = None) -> int:
    parser = harness.arg_parser(__doc__, repeats=1)
    parser.add_argument("--renders", type=int, default=200, help="renders in part 1 (default 200)")
    parser.add_argument("--size", type=int, default=2048, help="depth map edge in part 2 [px] (default 2048)")
    parser.add_argument("--tile", type=int, default=256, help="rows per band in part 2 (default 256)")
    args = harness.apply_quick(parser.parse_args(argv), renders=10, size=64, tile=16)
    print(harness.load_line())
    many_renders(args.renders)
    return harness.finish(args, {"part2": depth_map(args.size, args.tile, args.repeats)})


if __name__ == "__main__":
    raise SystemExit(main())
