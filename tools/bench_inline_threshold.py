#!/usr/bin/env python
"""A camera kernel at several LLVM inline thresholds: native compile CPU and render CPU, interleaved.

Compile: the camera kernel (by default the README render's: Cornell box, path, default AOVs) is generated in a fresh
process (``WARP_RT_INLINE_THRESHOLD=warp``, so the source is this tree's), then its ``.cpp`` is compiled
by Warp's in-process clang (``warp._src.build.build_cpu``, no precompiled header) with Warp's
``cpu_compiler_flags`` at each ``--thresholds`` value in turn, ``--repeats`` rounds: CPU seconds, medians,
ratio to the first threshold.  Render: one long-lived worker per threshold (``$WARP_RT_INLINE_THRESHOLD``,
its own kernel cache), pinned to ``--pin``, renders of the stage at 128x96 (``--spp``, default 16) on one thread
requested round-robin: CPU seconds, medians, ratio; each worker's image sum (the same image is expected).

    python tools/bench_inline_threshold.py                            # 9000 (Warp's) 2000 1000
    python tools/bench_inline_threshold.py --thresholds 9000 3000 2000 --repeats 11
    python tools/bench_inline_threshold.py --integrator whitted --stage stages/mirror_glass.usda --spp 1
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import harness

ROOT = harness.ROOT

SOURCE = r"""
import shutil, sys
import warp as wp
wp.config.quiet = True
wp.config.kernel_cache_dir = sys.argv[2]
from warp._src import build as B
orig = B.build_cpu
def keep(*a, **k):
    shutil.copy(a[1], sys.argv[1])
    return orig(*a, **k)
B.build_cpu = keep
import warp_rt
scene = warp_rt.load_stage(sys.argv[3])
warp_rt.render(scene, warp_rt.RenderSettings(width=8, height=8, integrator=sys.argv[4], spp=1, threads=1))
"""

COMPILE = r"""
import json, re, sys, time
import warp as wp
wp.config.quiet = True
wp.init()
from warp._src.build import build_cpu
cpp, out, threshold = sys.argv[1], sys.argv[2], sys.argv[3]
flags = re.sub(r"-mllvm=-inline-threshold=\d+", "-mllvm=-inline-threshold=" + threshold, wp.config.cpu_compiler_flags)
c = time.process_time()
build_cpu(out, cpp, extra_flags=flags, use_precompiled_headers=False)
print(json.dumps({"cpu": time.process_time() - c}))
"""

WORKER = r"""
import json, sys, time
import numpy as np
import warp as wp
wp.config.quiet = True
wp.config.kernel_cache_dir = sys.argv[1]
import warp_rt
scene = warp_rt.load_stage(sys.argv[2])
st = warp_rt.RenderSettings(width=128, height=96, integrator=sys.argv[3], spp=int(sys.argv[4]), threads=1)
film = warp_rt.render(scene, st)
print(json.dumps({"sum": float(np.sum(film.beauty.astype(np.float64)))}), flush=True)
for _ in sys.stdin:
    c = time.process_time()
    warp_rt.render(scene, st)
    print(json.dumps({"cpu": time.process_time() - c}), flush=True)
"""


def main(argv=None) -> int:
    ap = harness.arg_parser(__doc__, repeats=5)
    ap.add_argument("--thresholds", nargs="+", default=["9000", "2000", "1000"],
                    help="LLVM inline thresholds (the first is the baseline; Warp's default is 9000)")
    ap.add_argument("--stage", default="stages/cornell_box.usda", help="stage path inside the checkout")
    ap.add_argument("--integrator", default="path")
    ap.add_argument("--spp", type=int, default=16, help="samples per pixel of the timed renders (128x96)")
    ap.add_argument("--pin", default="0", help="the render workers' CPU ('' : no pinning)")
    ap.add_argument("--no-compile", action="store_true", help="only the render comparison")
    args = ap.parse_args(argv)
    print(harness.load_line(), flush=True)
    work = Path(tempfile.mkdtemp(prefix="bench_inline_"))
    data: dict = {"thresholds": args.thresholds, "compile_cpu_s": {}, "render_cpu_s": {}}
    if not args.no_compile:
        cpp = work / "path_kernel.cpp"
        subprocess.run([sys.executable, "-c", SOURCE, str(cpp), str(work / "source_cache"), args.stage,
                        args.integrator], cwd=ROOT,
                       env=harness.child_env(WARP_RT_INLINE_THRESHOLD="warp"), check=True)
        times: dict[str, list[float]] = {t: [] for t in args.thresholds}
        for _ in range(args.repeats):
            for t in args.thresholds:
                r = subprocess.run([sys.executable, "-c", COMPILE, str(cpp), str(work / f"k{t}.o"), t], cwd=ROOT,
                                   env=harness.child_env(), check=True, capture_output=True, text=True)
                times[t].append(json.loads(r.stdout.strip().splitlines()[-1])["cpu"])
        base = statistics.median(times[args.thresholds[0]])
        print(f"native compile of the {args.integrator} kernel ({sum(1 for _ in open(cpp))} lines), CPU seconds:")
        for t in args.thresholds:
            m = statistics.median(times[t])
            data["compile_cpu_s"][t] = times[t]
            print(f"  inline-threshold {t:>5}: median {m:.2f} s, min {min(times[t]):.2f} s, "
                  f"{m / base:.2f}x of {args.thresholds[0]}, object {(work / f'k{t}.o').stat().st_size} B", flush=True)
    pin = ["taskset", "-c", args.pin] if args.pin else []
    workers = {}
    for t in args.thresholds:
        p = subprocess.Popen([*pin, sys.executable, "-c", WORKER, str(work / f"cache{t}"), args.stage, args.integrator,
                              str(args.spp)], cwd=ROOT, text=True,
                             env=harness.child_env(WARP_RT_INLINE_THRESHOLD=t), stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE)
        workers[t] = (p, json.loads(p.stdout.readline())["sum"])
    renders: dict[str, list[float]] = {t: [] for t in args.thresholds}
    for _ in range(max(args.repeats, 3) * 2 + 1):
        for t, (p, _) in workers.items():
            p.stdin.write("x\n")
            p.stdin.flush()
            renders[t].append(json.loads(p.stdout.readline())["cpu"])
    base = statistics.median(renders[args.thresholds[0]])
    print(f"render CPU seconds, {args.stage} {args.integrator} 128x96 {args.spp} spp, 1 thread "
          "(time ratio > 1: slower):")
    for t, (p, total) in workers.items():
        p.stdin.close()
        p.wait()
        m = statistics.median(renders[t])
        data["render_cpu_s"][t] = renders[t]
        print(f"  inline-threshold {t:>5}: median {m:.3f} s, min {min(renders[t]):.3f} s, {m / base:.3f}x the time of "
              f"{args.thresholds[0]}, image sum {total:.6f}", flush=True)
    return harness.finish(args, data)


if __name__ == "__main__":
    sys.exit(main())
