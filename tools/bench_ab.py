#!/usr/bin/env python
"""Render time of two (or more) git revisions, measured side by side on a noisy machine.

Each revision is checked out into a temporary ``git worktree`` and gets its own Warp kernel cache
(the module hash does not see every change that matters, e.g. how the code is generated), then
one long-lived worker process per revision loads the stage and compiles once; renders are then
requested round-robin (A, B, A, B, ...) so that slow spells of a shared machine hit every variant
alike.  ``--pin CPU`` runs every worker on one core (default 0): the two vCPUs of the project's
machine are not alike, and a variant left on the busier one looks slower than it is.

Prints per revision the min and median render time over ``--reps`` and the ratio to the first
revision (> 1: faster), plus each image's mean (the same image is expected unless the change
alters sampling).

Usage::

    python tools/bench_ab.py HEAD~1 HEAD                       # Cornell box, path, 128x96, 16 spp
    python tools/bench_ab.py main my-branch --integrator whitted --stage stages/mirror_glass.usda
    python tools/bench_ab.py HEAD HEAD --reps 9                # noise floor: two copies of one revision
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = r"""
import json, os, sys, time
import warp as wp
wp.config.quiet = True
wp.config.kernel_cache_dir = os.environ["BENCH_AB_CACHE"]
import numpy as np
import warp_rt
a = json.loads(sys.argv[1])
scene = warp_rt.load_stage(a["stage"])
st = warp_rt.RenderSettings(width=a["width"], height=a["height"], integrator=a["integrator"], spp=a["spp"],
                            threads=a["threads"])
t = time.perf_counter()
film = warp_rt.render(scene, st)
print(json.dumps({"first": time.perf_counter() - t, "mean": float(np.mean(film.beauty))}), flush=True)
for _ in sys.stdin:
    t = time.perf_counter()
    warp_rt.render(scene, st)
    print(json.dumps({"wall": time.perf_counter() - t}), flush=True)
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("revisions", nargs="+", help="git revisions (the first is the baseline)")
    ap.add_argument("--stage", default="stages/cornell_box.usda", help="stage path inside the checkout")
    ap.add_argument("--integrator", default="path")
    ap.add_argument("--width", type=int, default=128)
    ap.add_argument("--height", type=int, default=96)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--reps", type=int, default=15)
    ap.add_argument("--pin", default="0", help="CPU list for taskset ('' : no pinning)")
    args = ap.parse_args(argv)
    job = json.dumps({k: getattr(args, k) for k in ("stage", "integrator", "width", "height", "spp", "threads")})
    tmp = Path(tempfile.mkdtemp(prefix="bench_ab_"))
    trees, workers = [], {}
    try:
        for k, rev in enumerate(args.revisions):
            tree = tmp / f"tree{k}"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(tree), rev], check=True)
            trees.append(tree)
            env = dict(os.environ, PYTHONPATH=str(tree), BENCH_AB_CACHE=str(tmp / f"cache{k}"))
            cmd = [sys.executable, "-c", WORKER, job]
            if args.pin:
                cmd = ["taskset", "-c", args.pin] + cmd
            name = f"{k}:{rev}"
            workers[name] = subprocess.Popen(cmd, cwd=tree, env=env, text=True, stdin=subprocess.PIPE,
                                             stdout=subprocess.PIPE)
        print(f"{args.stage} {args.integrator} {args.width}x{args.height} {args.spp} spp, {args.threads} thread(s), "
              f"pinned to CPU {args.pin or '-'}, {args.reps} interleaved renders per revision")
        means = {}
        for name, p in workers.items():
            r = json.loads(p.stdout.readline())
            means[name] = r["mean"]
            print(f"  {name}: first render (compile + load) {r['first']:.1f} s")
        times = {name: [] for name in workers}
        for _ in range(args.reps):
            for name, p in workers.items():
                p.stdin.write("go\n")
                p.stdin.flush()
                times[name].append(json.loads(p.stdout.readline())["wall"])
        base = None
        for name, ts in times.items():
            lo, med = min(ts), statistics.median(ts)
            base = base or (lo, med)
            print(f"  {name:24s} min {lo:.3f} s  median {med:.3f} s  speedup {base[0] / lo:.2f}x (min) "
                  f"{base[1] / med:.2f}x (median)  image mean {means[name]:.6f}")
        return 0
    finally:
        for p in workers.values():
            if p.stdin:
                p.stdin.close()
            p.wait()
        for tree in trees:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False)
        subprocess.run(["rm", "-rf", str(tmp)], check=False)


if __name__ == "__main__":
    sys.exit(main())
