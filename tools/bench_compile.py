"""First-image cost of the README render command: cold (empty kernel cache) and warm, per module.

Each run is a fresh process (``python -m warp_rt.cli render ...`` with the README's
arguments) whose Warp kernel cache is a temporary folder: the first run in a folder
is cold (every module compiles), the second warm (every module comes from the disk
cache).  Per run it prints the wall time, the modules loaded with the seconds each
took (``warp_rt.rendering.compile_notice.LOAD_TIMES``) and the render time; with
``--opt-levels`` it repeats the pair for each Warp ``optimization_level`` (CPU
default: 2) to weigh compile time against render speed, and with ``--cpu-flags`` for each
set of CPU compiler flags (``wp.config.cpu_compiler_flags``, Warp's default ``-march=native``;
Warp's ``fast_math`` option is ignored on the CPU, so fast math is measured through the flags), and
with ``--noinline`` for each set of device functions compiled as calls instead of inlined
(``@wp.func(inline=False)``, Warp's ``noinline`` hint, set on the functions as they are defined):
``traversal`` (the scene query's intersect / occluded and its object loop, inlined at 3-4 call sites
each) or ``all`` (every warp_rt device function without an inline hint of its own).

    python tools/bench_compile.py                         # default level, README command
    python tools/bench_compile.py --opt-levels 2 1 0 --spp 16
    python tools/bench_compile.py --cpu-flags "-march=native -ffast-math -fno-finite-math-only"
    python tools/bench_compile.py --noinline traversal all

Timings are noisy on a shared machine: the load average is printed; compare levels
only within one run of this script.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile

import harness

ROOT = harness.ROOT

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import warp as wp
cache, level, flags, noinline = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
if noinline != "none":
    from warp._src import context as _ctx
    _TRAVERSAL = {"intersect", "occluded", "object_loop"}  # the scene query (warp_rt.rendering.accel.device.query)
    _init = _ctx.Function.__init__
    def _no_inline(self, *a, **kw):
        _init(self, *a, **kw)
        mod = getattr(getattr(self, "func", None), "__module__", "") or ""
        if self.inline_hint is None and mod.startswith("warp_rt") and (noinline == "all" or self.key in _TRAVERSAL):
            self.inline_hint = "noinline"
    _ctx.Function.__init__ = _no_inline
wp.config.kernel_cache_dir = cache
wp.config.quiet = True
if level != "default":
    wp.config.optimization_level = int(level)
if flags != "default":
    wp.config.cpu_compiler_flags = flags
from warp_rt.cli import main
try:
    from warp_rt.rendering.compile_notice import LOAD_TIMES
except ImportError:  # a checkout from before the compile notices: no per-module times
    LOAD_TIMES = []
sys.argv = ["warp-rt", *sys.argv[5:]]  # as the command runs (cli.main() reading sys.argv: warp_rt.core.startup applies)
rc = main()
print("BENCH" + json.dumps({"rc": rc, "process_s": time.perf_counter() - t0, "loads": LOAD_TIMES}))
"""


def run_once(cache: str, level: str, argv: list[str], flags: str = "default", noinline: str = "none") -> dict:
    wall, proc = harness.timed_run([sys.executable, "-c", CHILD, cache, level, flags, noinline, *argv],
                                   capture_output=True, text=True, env=harness.child_env(), cwd=ROOT)
    line = next((l for l in proc.stdout.splitlines() if l.startswith("BENCH")), None)
    if line is None:
        raise SystemExit(f"bench_compile: child failed:\n{proc.stdout}\n{proc.stderr}")
    out = json.loads(line[5:])
    out["wall_s"] = wall
    out["render_line"] = next((l for l in proc.stdout.splitlines() if l.startswith("wrote")), "")
    out["stderr"] = proc.stderr.strip().splitlines()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = harness.arg_parser(__doc__, repeats=1, repeat_aliases=("--warm-repeats",))
    ap.add_argument("--opt-levels", nargs="*", default=["default"], help="Warp optimization_level values to try")
    ap.add_argument("--cpu-flags", nargs="*", default=[],
                    help="CPU compiler flag sets to try at the default level (each a quoted string)")
    ap.add_argument("--noinline", nargs="*", default=[], choices=["traversal", "all"],
                    help="device functions to compile as calls (Warp's noinline hint) at the default level")
    ap.add_argument("--width", type=int, default=256)
    ap.add_argument("--height", type=int, default=256)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--integrator", default="path")
    args = harness.apply_quick(ap.parse_args(argv), width=16, height=16, spp=1)
    print(harness.load_line())
    with tempfile.TemporaryDirectory() as tmp:
        argv = ["render", str(ROOT / "stages" / "cornell_box.usda"), "-o", f"{tmp}/c.exr", "--png", f"{tmp}/c.png",
                "--width", str(args.width), "--height", str(args.height), "--integrator", args.integrator,
                "--spp", str(args.spp)]
        print("command: warp-rt " + " ".join(argv[:1] + ["stages/cornell_box.usda"] + argv[2:]).replace(tmp, "TMP"))
        summary = []
        rows = ([(level, "default", "none") for level in args.opt_levels]
                + [("default", f, "none") for f in args.cpu_flags] + [("default", "default", n) for n in args.noinline])
        for k, (level, flags, noinline) in enumerate(rows):
            cache = f"{tmp}/cache_{k}"
            cold = run_once(cache, level, argv, flags, noinline)
            warm = [run_once(cache, level, argv, flags, noinline) for _ in range(args.repeats)]
            warm_wall = statistics.median(w["wall_s"] for w in warm)
            label = level if flags == "default" else f"flags {flags.strip()!r}"
            if noinline != "none":
                label = f"noinline {noinline}"
            print(f"\n== optimization_level {level}, cpu_compiler_flags {flags}, noinline {noinline}")
            print(f"cold: {cold['wall_s']:.2f} s wall   ({cold['render_line']})")
            for name, seconds, compiled in cold["loads"]:
                print(f"    module {name:<40s} {seconds:7.2f} s {'compiled' if compiled else 'cached'}")
            for line in cold["stderr"]:
                print(f"    stderr: {line}")
            print(f"warm: {warm_wall:.2f} s wall (median of {len(warm)})   ({warm[0]['render_line']})")
            for name, seconds, compiled in warm[0]["loads"]:
                print(f"    module {name:<40s} {seconds:7.2f} s {'compiled' if compiled else 'cached'}")
            render_s = [float(w["render_line"].split(", ")[2].split(" s")[0]) for w in warm if w["render_line"]]
            compile_s = sum(s for _, s, c in cold["loads"] if c)
            summary.append((label, cold["wall_s"], compile_s, warm_wall, statistics.median(render_s or [float("nan")])))
        print("\nlevel / flags   cold wall [s]  compiling [s]  warm wall [s]  warm render [s]")
        base = summary[0]
        for level, cold_s, comp_s, warm_s, render_s in summary:
            print(f"{level}\n{'':<15s} {cold_s:13.2f}  {comp_s:13.2f}  {warm_s:13.2f}  {render_s:15.2f}   "
                  f"compile x{comp_s / max(base[2], 1e-9):.2f}, render x{render_s / max(base[4], 1e-9):.2f}")
    keys = ("label", "cold_wall_s", "compile_s", "warm_wall_s", "warm_render_s")
    return harness.finish(args, {"rows": [dict(zip(keys, row)) for row in summary]})


if __name__ == "__main__":
    raise SystemExit(main())
