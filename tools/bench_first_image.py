#!/usr/bin/env python
"""The README render command from an empty and from a warm kernel cache, phase by phase, side by side.

Each run is a fresh process running the README's command (``warp-rt render stages/cornell_box.usda -o
cornell.exr --png cornell.png --width 256 --height 256 --integrator path --spp 64``, as ``cli.main()``
runs it).  Per repeat and per tree: one *cold* run in a new, empty ``WARP_CACHE_PATH`` folder, then
``--warm`` *warm* runs in that same folder; trees alternate (A cold, A warm, B cold, B warm, ...)
so a busy spell of the shared machine hits every tree alike.  The child times its phases by
wrapping the functions that do them (nothing in warp_rt is changed):

* ``import``: ``import warp`` and ``warp_rt.cli`` (before ``main``); ``warp init`` is ``wp.init()``;
* ``usd load``: ``warp_rt.load_stage``; ``upload``: the device scene (``renderer.device_scene_for``);
* ``modules``: every Warp ``Module.load`` (name, seconds, compiled or loaded from the cache), with
  the Python code generation (``codegen``) and the native compile (``clang``, wall and CPU) of the
  compiled ones; ``compile`` is the wall time during which any module compiled (modules compiled side
  by side overlap);
* ``render``: the sample passes (``renderer._render_progressive``); ``write``: EXR and PNG;
* ``other``: the rest of the process wall time (interpreter start, argument parsing, exit: as ``cli.run``
  ends the command, ``core.startup.exit_command``, in trees that have it);
* ``cpu``: the process's CPU seconds (user + system, all threads): on a busy machine the steadier figure.

A tree is a git revision (checked out into a temporary ``git worktree``) or ``.`` (this checkout as
it is, uncommitted changes included), optionally followed by ``@NAME=VALUE,...``: environment
variables of its runs (``.@WARP_RT_COMPILE_WORKERS=1``: this checkout compiling one module at a time).  Medians over ``--repeats``; the ratio column is each tree
against the first.

    python tools/bench_first_image.py main .              # before / after, 3 repeats
    python tools/bench_first_image.py . --repeats 5 --warm 2
    python tools/bench_first_image.py . --warmup          # `warp-rt warmup` first, then the "cold" run
    python tools/bench_first_image.py main . .@WARP_RT_COMPILE_WORKERS=1
    python tools/bench_first_image.py . .@PYTHONDONTWRITEBYTECODE=   # bytecode cached after the cold run, as by default

Where ``PYTHONDONTWRITEBYTECODE`` is set (the development VM sets it), every run compiles warp_rt's
~160 modules to bytecode again; a user's Python writes ``__pycache__`` on the first (cold) run and reads it
on the warm ones.  The script prints a note for each tree that runs with it set.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
from pathlib import Path

import harness

ROOT = harness.ROOT

CHILD = r"""
import json, os, sys, time
t_start = time.perf_counter()
T = {"modules": [], "codegen_s": 0.0, "clang_s": 0.0}
import warp as wp
from warp._src import build as _build, context as _ctx

def _timed(obj, name, key):
    f = getattr(obj, name, None)
    if f is None:
        return
    def g(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            T[key] = T.get(key, 0.0) + time.perf_counter() - t
    setattr(obj, name, g)

_timed(wp, "init", "warp_init_s")
_timed(_ctx.Module, "_run_codegen", "codegen_s")
_timed(_build, "build_cpu", "clang_s")
_bc = _build.build_cpu
def _build_cpu(*a, **k):  # the native compile runs in the calling thread: its CPU seconds
    c = time.thread_time()
    try:
        return _bc(*a, **k)
    finally:
        T["clang_cpu_s"] = T.get("clang_cpu_s", 0.0) + time.thread_time() - c
_build.build_cpu = _build_cpu
_load = _ctx.Module.load
def _module_load(self, *a, **k):
    c0, t = T["clang_s"], time.perf_counter()
    try:
        return _load(self, *a, **k)
    finally:
        end = time.perf_counter()
        if end - t > 1e-3 or T["clang_s"] > c0:  # (threads compiling side by side: intervals overlap)
            T["modules"].append([self.name, end - t, T["clang_s"] > c0, t, end])
_ctx.Module.load = _module_load
import warp_rt
from warp_rt.cli import main
import warp_rt.rendering.renderer as _renderer
import warp_rt.output.exr as _exr, warp_rt.output.png as _png
T["import_s"] = time.perf_counter() - t_start
_timed(warp_rt, "load_stage", "usd_load_s")
_timed(_renderer, "device_scene_for", "upload_s")
_timed(_renderer, "_render_progressive", "render_s")
_timed(_exr, "write_exr", "write_s")
_timed(_png, "write_png", "write_s")
sys.argv = ["warp-rt", *sys.argv[1:]]
rc = main()
T["rc"] = rc
T["process_s"] = time.perf_counter() - t_start
_t = os.times()
T["cpu_s"] = _t.user + _t.system
print("BENCH" + json.dumps(T), flush=True)
from warp_rt.core import startup as _startup
getattr(_startup, "exit_command", sys.exit)(rc)  # the process ends as the command's does (``cli.run``)
"""

PHASES = ("import_s", "warp_init_s", "usd_load_s", "upload_s", "compile_s", "render_s", "write_s")


def readme_argv(out: Path) -> list[str]:
    """The README's render command (writing into ``out``)."""
    return ["render", str(ROOT / "stages" / "cornell_box.usda"), "-o", str(out / "cornell.exr"), "--png",
            str(out / "cornell.png"), "--width", "256", "--height", "256", "--integrator", "path", "--spp", "64"]


def run_child(tree: Path, cache: Path, argv: list[str], extra: dict[str, str]) -> dict:
    """One process of ``tree`` with kernel cache ``cache`` (and ``extra`` environment): phase times, wall seconds."""
    env = harness.child_env(tree, WARP_CACHE_PATH=str(cache), **extra)
    wall, proc = harness.timed_run([sys.executable, "-c", CHILD, *argv], capture_output=True, text=True, env=env,
                                   cwd=tree)
    line = next((x for x in proc.stdout.splitlines() if x.startswith("BENCH")), None)
    if line is None or proc.returncode != 0:
        raise SystemExit(f"bench_first_image: child failed in {tree}:\n{proc.stdout}\n{proc.stderr}")
    out = json.loads(line[5:])
    out["wall_s"] = wall
    out["compile_s"] = _union([(t0, t1) for _, _, compiled, t0, t1 in out["modules"] if compiled])
    out["load_s"] = sum(s for _, s, compiled, _, _ in out["modules"] if not compiled)
    out["other_s"] = wall - sum(out.get(k, 0.0) for k in PHASES) - out["load_s"]
    out["compiled"] = [name for name, _, compiled, _, _ in out["modules"] if compiled]
    return out


def _union(intervals: list[tuple[float, float]]) -> float:
    """Seconds covered by the union of (start, end) intervals: the wall time of modules loaded side by side."""
    total, end = 0.0, float("-inf")
    for t0, t1 in sorted(intervals):
        if t1 > end:
            total += t1 - max(t0, end)
            end = t1
    return total


def run_warmup(tree: Path, cache: Path, extra: dict[str, str]) -> float:
    """``warp-rt warmup`` of ``tree`` into ``cache``: wall seconds."""
    env = harness.child_env(tree, WARP_CACHE_PATH=str(cache), **extra)
    wall, proc = harness.timed_run([sys.executable, "-m", "warp_rt.cli", "warmup"], capture_output=True, text=True,
                                   env=env, cwd=tree)
    if proc.returncode != 0:
        raise SystemExit(f"bench_first_image: warmup failed in {tree}:\n{proc.stdout}\n{proc.stderr}")
    return wall


def med(runs: list[dict], key: str) -> float:
    return statistics.median(r.get(key, 0.0) for r in runs)


def main(argv: list[str] | None = None) -> int:
    ap = harness.arg_parser(__doc__, repeats=3)
    ap.add_argument("trees", nargs="*", default=["."], help="git revisions, or '.' for this checkout (first: peer)")
    ap.add_argument("--warm", type=int, default=1, help="warm runs after each cold run (default 1)")
    ap.add_argument("--warmup", action="store_true", help="run `warp-rt warmup` into the empty cache first")
    args = ap.parse_args(argv)
    tmp = harness.scratch("bench_first_image")
    trees: dict[str, Path] = {}
    envs: dict[str, dict[str, str]] = {}
    added: dict[str, Path] = {}
    try:
        for k, spec in enumerate(args.trees):
            rev, _, env_text = spec.partition("@")
            name = f"{k}:{spec}"
            envs[name] = dict(item.split("=", 1) for item in env_text.split(",") if item)
            if rev == ".":
                trees[name] = ROOT
            elif rev in added:
                trees[name] = added[rev]
            else:
                tree = tmp / f"tree{k}"
                subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(tree), rev],
                               check=True)
                added[rev] = trees[name] = tree
        print(harness.load_line())
        for name in trees:
            if (envs[name].get("PYTHONDONTWRITEBYTECODE", os.environ.get("PYTHONDONTWRITEBYTECODE")) or ""):
                print(f"note: {name} runs with PYTHONDONTWRITEBYTECODE set, so every run compiles warp_rt's .py files "
                      "again (a user's Python caches them after the first run; "
                      f"'{name.split(':', 1)[1].split('@')[0]}@PYTHONDONTWRITEBYTECODE=' measures that)")
        print("command: warp-rt " + " ".join(readme_argv(Path("."))[:1] + ["stages/cornell_box.usda"]
                                             + readme_argv(Path("."))[2:]))
        cold: dict[str, list[dict]] = {n: [] for n in trees}
        warm: dict[str, list[dict]] = {n: [] for n in trees}
        warmups: dict[str, list[float]] = {n: [] for n in trees}
        for rep in range(args.repeats):
            for name, tree in trees.items():
                cache, out = tmp / f"cache_{name.split(':')[0]}_{rep}", tmp / f"out_{name.split(':')[0]}_{rep}"
                out.mkdir()
                if args.warmup:
                    warmups[name].append(run_warmup(tree, cache, envs[name]))
                c = run_child(tree, cache, readme_argv(out), envs[name])
                cold[name].append(c)
                for _ in range(args.warm):
                    warm[name].append(run_child(tree, cache, readme_argv(out), envs[name]))
                w = warm[name][-1] if args.warm else {"wall_s": float("nan"), "compiled": []}
                print(f"  repeat {rep + 1} {name}: cold {c['wall_s']:.2f} s (compiled {len(c['compiled'])} "
                      f"module(s), {c['compile_s']:.2f} s), warm {w['wall_s']:.2f} s "
                      f"(compiled {len(w['compiled'])}), {harness.load_line()}", flush=True)
        print(f"\nmedians of {args.repeats} cold runs and {args.repeats * args.warm} warm runs [s]")
        cols = ("wall_s", "cpu_s") + PHASES + ("load_s", "other_s")
        head = "| tree | run | " + " | ".join(c[:-2].replace("_", " ") for c in cols) + " | modules compiled |"
        print(head + "\n|" + "---|" * (len(cols) + 3))
        peer = next(iter(trees))
        for name in trees:
            for label, runs in (("cold", cold[name]), ("warm", warm[name])):
                if not runs:
                    continue
                n_comp = statistics.median(len(r["compiled"]) for r in runs)
                print(f"| {name} | {label} | " + " | ".join(f"{med(runs, c):.2f}" for c in cols) + f" | {n_comp:g} |")
        for label, runs in (("cold", cold), ("warm", warm)):
            if all(runs[n] for n in trees):
                ratios = ", ".join(f"{n} {med(runs[n], 'wall_s') / med(runs[peer], 'wall_s'):.2f}x" for n in trees)
                print(f"{label} wall against {peer}: {ratios}")
        for name in trees:
            mods: dict[str, list[tuple[float, float]]] = {}
            for r in cold[name]:
                for mname, s, compiled, _, _ in r["modules"]:
                    if compiled:
                        mods.setdefault(mname, []).append(s)
            print(f"\n{name}: modules compiled in the cold runs (median seconds; codegen {med(cold[name], 'codegen_s'):.2f} s, "
                  f"native compile {med(cold[name], 'clang_s'):.2f} s wall, {med(cold[name], 'clang_cpu_s'):.2f} s CPU in all)")
            for mname, ss in sorted(mods.items(), key=lambda kv: -statistics.median(kv[1])):
                print(f"    {statistics.median(ss):7.2f}  {mname}")
            if warmups[name]:
                print(f"  warp-rt warmup before each cold run: median {statistics.median(warmups[name]):.2f} s")
        data = {n: {"cold": cold[n], "warm": warm[n], "warmup_s": warmups[n]} for n in trees}
        return harness.finish(args, data)
    finally:
        for tree in added.values():
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False)
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
