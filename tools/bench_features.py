#!/usr/bin/env python
"""Feature specialisation benchmark: kernels compiled for a stage's effects against the all-effects kernel.

For each example stage (``stages/*.usda``) and for ``diffuse_point`` (the primitives
stage with its sphere light, sun and dome replaced by one point light: a diffuse-only
scene with one point light), with the Whitted integrator and the same settings:

* render time (median of ``--repeats`` after an untimed warm-up, variants timed in
  turn so machine load drifts alike) of each kernel variant:
    - ``specialised``: ``compute_features(scene, settings)``, what ``render`` uses;
    - ``all-effects``: every effect switch on (lights, dome, emission, shadows, soft
      shadows, reflection, refraction, glossy, textures, cut-outs);
* the ratio all-effects / variant of whole renders ("all/this") and of the kernel
  launches alone ("kernel"), both in process CPU seconds (all threads: on a shared,
  loaded machine far steadier than wall time, which is also printed), and the max
  absolute difference of the beauty against the all-effects image (same settings,
  same seed: equal to float tolerance);
* the compile time of each variant from a cold kernel cache: one subprocess per
  variant with its own empty ``wp.config.kernel_cache_dir`` set before ``wp.init``,
  rendering a tiny image; the module build seconds come from Warp's own load lines
  (every module compiled during that render: the integrator kernel and any other),
  and the child's CPU seconds for that first render less a warm one ("cold cpu":
  Warp compiles CPU code in-process, so this is the compile work, however loaded the
  machine; the goal is judged on it).

Goals (issue 3): ``diffuse_point`` at least 1.5x faster specialised than all-effects;
every variant an example stage needs compiled from a cold cache in under 5 s.

``--ablation`` also times the all-effects kernel with one effect switched off at a
time on ``diffuse_point``, i.e. what each effect's code costs a diffuse scene.

Usage::

    python tools/bench_features.py                       # 160 x 120, 4 spp, CPU, ~1-2 min
    python tools/bench_features.py --out bench.json --ablation   # + ~2 min
    python tools/bench_features.py --no-cold --repeats 21 --threads 1   # steadier ratios
    python tools/bench_features.py --no-cold --repeats 3 # render times only
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

import harness
import numpy as np

ROOT = harness.ROOT
STAGES = harness.STAGES
#: Every effect switch of Features (not the integrator, sampler, Fresnel mode, recording, AOVs).
EFFECTS = ("lights", "environment", "emission", "shadows", "soft_shadows", "reflection", "refraction", "glossy",
           "textures", "alpha_cutouts")
#: Images agree when |a - b| <= ATOL + RTOL |b| (float32; the variants may contract arithmetic differently).
RTOL, ATOL = 1e-5, 1e-6
#: Goals from issue 3.
GOAL_SPEEDUP = 1.5
GOAL_COLD_COMPILE_S = 5.0
#: Image of the cold-compile subprocess: compiling does not depend on the size.
COLD_SIZE = (8, 6)
#: Warp's module load line (log level INFO), e.g.
#: "Module camera_kernel__locals__camera_shell_kernel_022bc267 90667b1 load on device 'cpu' took 6703.48 ms  (compiled)"
MODULE_LINE = re.compile(r"Module (\S+) (\S+) load on device '([^']+)' took ([\d.]+) ms\s+\((\w+)\)")
DIFFUSE_POINT = "diffuse_point"


# ---------------------------------------------------------------------------
# Scenes and variants
# ---------------------------------------------------------------------------


def load_bench_scene(name: str):
    """A stage of stages/ by file name, or the synthetic ``diffuse_point`` scene."""
    import warp_rt
    from warp_rt.core.scene import Light, LightKind

    if name != DIFFUSE_POINT:
        return warp_rt.load_stage(str(STAGES / name))
    scene = warp_rt.load_stage(str(STAGES / "primitives.usda"))
    bulb = next(l for l in scene.lights if l.kind == LightKind.SPHERE)
    # the sphere light's radiant intensity seen from afar: I = L * (4 pi r^2) / 4 (warp_rt.usd.lights)
    intensity = tuple(float(c) * math.pi * bulb.radius**2 for c in bulb.radiance)
    point = Light("/World/Lights/Point", LightKind.POINT, bulb.object_to_world, intensity)
    return scene.replace(lights=(point,), source=f"{scene.source} (one point light instead of its lights)")


def all_effects(features):
    return dataclasses.replace(features, **{name: True for name in EFFECTS})


def features_to_json(features) -> dict:
    return {f.name: getattr(features, f.name) for f in dataclasses.fields(features) if f.name != "reasons"}


def features_from_json(data: dict):
    from warp_rt.rendering.features import Features

    return Features(**data)


def effects_on(features) -> str:
    return ",".join(name for name in EFFECTS if getattr(features, name)) or "-"


def bench_settings(args, integrator: str = "whitted", size=None):
    from warp_rt.core.settings import RenderSettings

    w, h = size or (args.width, args.height)
    return RenderSettings(width=w, height=h, spp=args.spp, integrator=integrator, aovs=(), seed=1,
                          threads=args.threads, device=args.device).validate()


# ---------------------------------------------------------------------------
# Timing in this process
# ---------------------------------------------------------------------------


def kernel_launcher(scene, settings, features):
    """A callable that launches only the integrator kernel over the image, as ``render`` does (no host work)."""
    from warp_rt.core.camera_model import camera_model
    from warp_rt.rendering.film.upload import allocate_film
    from warp_rt.rendering.integrators import integrator_spec
    from warp_rt.rendering.integrators.shell import camera_kernel, launch_samples
    from warp_rt.rendering.record.upload import inert_record
    from warp_rt.rendering.device_scene import device_scene_for
    from warp_rt.rendering.plan import resolve_resolution, select_camera
    from warp_rt.rendering.renderer import camera_data

    w, h = resolve_resolution(scene, settings)
    cam = camera_data(camera_model(select_camera(scene, settings, w, h), w, h, scene.conform_policy))
    dev = device_scene_for(scene, settings.device)
    film = allocate_film(w, h, settings.aovs, settings.device)
    rec = inert_record(settings.device)
    kernel = camera_kernel(features)
    params = integrator_spec(settings.integrator).make_params(settings)
    return lambda: launch_samples(kernel, params, dev, cam, film, rec, settings, w, h, 0, settings.spp)


def time_variants(scene, settings, variants: dict, repeats: int) -> dict[str, dict]:
    """Median render seconds (wall and process CPU) of each variant, timed in turn, and its last image.

    The ratios use CPU seconds (all threads of this process): on a shared, loaded
    machine they depend far less on what other processes do than wall time does.
    """
    from warp_rt.rendering.renderer import render_with_features

    runs = {}
    for name, f in variants.items():
        runs[("render", name)] = lambda f=f: render_with_features(scene, settings, f)
        runs[("kernel", name)] = kernel_launcher(scene, settings, f)
    # warm-up / compile, then render A, kernel A, render B, kernel B, ... in CPU seconds
    t = harness.interleaved(runs, repeats, clock=time.process_time)
    return {name: {"seconds": t["render", name].median, "wall_seconds": t["render", name].wall_median,
                   "kernel_seconds": t["kernel", name].median, "beauty": t["render", name].result.beauty}
            for name in variants}


# ---------------------------------------------------------------------------
# Cold compile in a subprocess
# ---------------------------------------------------------------------------


def cold_child(scene_name: str, features_json: str, args) -> None:
    """Run in a fresh process: empty kernel cache, render a tiny image, print compile seconds as JSON."""
    import warp as wp

    cache = tempfile.mkdtemp(prefix="warp_rt_cold_")
    wp.config.kernel_cache_dir = cache
    import warp_rt.rendering.device  # sets Warp's log level to WARNING: restore INFO to see module loads

    wp.config.log_level = wp.LOG_INFO
    warp_rt.rendering.device.init_warp()
    wp.config.log_level = wp.LOG_INFO
    from warp_rt.rendering.renderer import render_with_features

    features = features_from_json(json.loads(features_json))
    scene = load_bench_scene(scene_name)
    settings = bench_settings(args, features.integrator, COLD_SIZE)
    first, warm = (harness.time_it(lambda: render_with_features(scene, settings, features), 1, warmup=0,
                                   clock=time.process_time) for _ in range(2))
    print(json.dumps({"first_render_s": first.wall_median, "warm_render_s": warm.wall_median,
                      "compile_cpu_s": first.median - warm.median, "cache": cache}))


def cold_compile(scene_name: str, features, args) -> dict:
    """Compile seconds of every module a render with ``features`` builds, from an empty cache."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--cold-child", scene_name,
           json.dumps(features_to_json(features)), "--device", args.device]
    wall, proc = harness.timed_run(cmd, capture_output=True, text=True, cwd=str(ROOT), env=harness.child_env())
    if proc.returncode != 0:
        raise RuntimeError(f"cold compile of {scene_name} failed:\n{proc.stderr[-2000:]}")
    text = proc.stdout + proc.stderr
    modules = [{"module": m.group(1), "device": m.group(3), "ms": float(m.group(4)), "how": m.group(5)}
               for m in MODULE_LINE.finditer(text)]
    child = json.loads(proc.stdout.strip().splitlines()[-1])
    shutil.rmtree(child.pop("cache"), ignore_errors=True)
    compiled = [m for m in modules if m["how"] == "compiled"]
    integrator = [m for m in compiled if "camera_shell_kernel" in m["module"] or ("_kernel" in m["module"] and "make_" in m["module"])]
    return {
        "integrator_module_s": sum(m["ms"] for m in integrator) / 1e3,
        "all_modules_s": sum(m["ms"] for m in compiled) / 1e3,
        "modules": compiled,
        "process_wall_s": wall,
        **child,
    }


# ---------------------------------------------------------------------------
# Main
# ---------------------------------------------------------------------------


def scene_names(args) -> list[str]:
    names = [p.name for p in sorted(STAGES.glob("*.usda"))] if not args.stages else list(args.stages)
    return names + ([DIFFUSE_POINT] if DIFFUSE_POINT not in names else [])


def run_benchmark(args) -> dict:
    from warp_rt.rendering.device import init_warp
    from warp_rt.rendering.features import compute_features

    init_warp()
    results = {"settings": {"width": args.width, "height": args.height, "spp": args.spp, "integrator": "whitted",
                            "repeats": args.repeats, "device": args.device, "threads": args.threads},
               "machine": harness.machine(),
               "scenes": []}
    import warp as wp

    results["machine"]["warp"] = wp.__version__
    cold_done: dict = {}  # Features -> cold compile result (a variant compiles once for all scenes)
    for name in scene_names(args):
        scene = load_bench_scene(name)
        settings = bench_settings(args)
        special = compute_features(scene, settings)
        variants = {"specialised": special, "all-effects": all_effects(special)}
        timing = time_variants(scene, settings, variants, args.repeats)
        ref = timing["all-effects"]
        rows = []
        for vname, f in variants.items():
            t = timing[vname]
            diff = float(np.max(np.abs(t["beauty"] - ref["beauty"])))
            row = {"variant": vname, "effects": effects_on(f), "render_s": t["seconds"], "wall_s": t["wall_seconds"],
                   "kernel_s": t["kernel_seconds"], "kernel_speedup_vs_all": ref["kernel_seconds"] / t["kernel_seconds"],
                   "speedup_vs_all": ref["seconds"] / t["seconds"], "max_abs_diff": diff,
                   "equal": bool(np.allclose(t["beauty"], ref["beauty"], rtol=RTOL, atol=ATOL)),
                   "features": features_to_json(f)}
            if not args.no_cold:
                if f not in cold_done:
                    cold_done[f] = cold_compile(name, f, args)
                    cold_done[f]["first_scene"] = name
                row["cold"] = {k: v for k, v in cold_done[f].items()}
            rows.append(row)
        entry = {"scene": name, "source": scene.source, "reasons": dict(special.reasons), "variants": rows}
        if not args.no_cold:
            needed = [r for r in rows if r["variant"] == "specialised"]
            entry["cold_compile_needed_s"] = sum(r["cold"]["all_modules_s"] for r in needed)
            entry["cold_compile_needed_cpu_s"] = sum(r["cold"]["compile_cpu_s"] for r in needed)
        results["scenes"].append(entry)
        print_scene(entry, file=sys.stderr)
    if args.ablation:
        results["ablation"] = ablation(args)
    return results


def ablation(args) -> list[dict]:
    """All-effects kernel with one effect off at a time, on diffuse_point: the cost of each effect's code."""
    scene = load_bench_scene(DIFFUSE_POINT)
    settings = bench_settings(args)
    from warp_rt.rendering.features import compute_features

    full = all_effects(compute_features(scene, settings))
    variants = {"all-effects": full}
    for name in EFFECTS:
        variants[f"-{name}"] = dataclasses.replace(full, **{name: False})
    variants["-reflection-refraction-glossy"] = dataclasses.replace(full, reflection=False, refraction=False,
                                                                    glossy=False)
    variants["minimal (lights,shadows)"] = dataclasses.replace(
        full, **{n: n in ("lights", "shadows") for n in EFFECTS})
    timing = time_variants(scene, settings, variants, args.repeats)
    ref = timing["all-effects"]
    rows = []
    for vname in variants:
        t = timing[vname]
        rows.append({"variant": vname, "render_s": t["seconds"], "wall_s": t["wall_seconds"],
                     "kernel_s": t["kernel_seconds"], "kernel_speedup_vs_all": ref["kernel_seconds"] / t["kernel_seconds"],
                     "speedup_vs_all": ref["seconds"] / t["seconds"],
                     "max_abs_diff": float(np.max(np.abs(t["beauty"] - ref["beauty"])))})
    print("\nablation on diffuse_point (all-effects kernel, one effect off):", file=sys.stderr)
    for r in rows:
        print(f"  {r['variant']:32s} {r['render_s']:8.3f} s  x{r['speedup_vs_all']:5.2f}  kernel x{r['kernel_speedup_vs_all']:5.2f}  "
              f"max|diff| {r['max_abs_diff']:.2e}", file=sys.stderr)
    return rows


def print_scene(entry: dict, file=sys.stdout) -> None:
    print(f"\n{entry['scene']}", file=file)
    for r in entry["variants"]:
        cold = r.get("cold")
        c = (f"  cold {cold['all_modules_s']:5.2f} s wall, {cold['compile_cpu_s']:5.2f} s CPU"
             f" ({len(cold['modules'])} module(s))") if cold else ""
        print(f"  {r['variant']:12s} {r['render_s']:8.3f} s  x{r['speedup_vs_all']:5.2f}  "
              f"max|diff| {r['max_abs_diff']:.2e} {'equal' if r['equal'] else 'DIFFER'}{c}  [{r['effects']}]",
              file=file)


def print_table(results: dict) -> None:
    s = results["settings"]
    print(f"\nwhitted, {s['width']}x{s['height']}, {s['spp']} spp, median of {s['repeats']}, device {s['device']}"
          f" (warp {results['machine']['warp']}, {results['machine']['cpus']} CPUs)")
    header = (f"{'scene':18s} {'variant':12s} {'cpu s':>9s} {'wall s':>7s} {'all/this':>8s} {'kernel':>7s} {'max|diff|':>10s} {'same':>5s}"
              f" {'cold s':>7s} {'cold cpu':>8s}  effects compiled")
    print(header)
    print("-" * len(header))
    for entry in results["scenes"]:
        for r in entry["variants"]:
            cold = (f"{r['cold']['all_modules_s']:7.2f} {r['cold']['compile_cpu_s']:8.2f}" if "cold" in r
                    else f"{'-':>7s} {'-':>8s}")
            print(f"{entry['scene']:18s} {r['variant']:12s} {r['render_s']:9.3f} {r['wall_s']:7.3f} {r['speedup_vs_all']:8.2f}"
                  f" {r['kernel_speedup_vs_all']:7.2f}"
                  f" {r['max_abs_diff']:10.2e} {'yes' if r['equal'] else 'NO':>5s} {cold}  {r['effects']}")
    dp = next((e for e in results["scenes"] if e["scene"] == DIFFUSE_POINT), None)
    if dp:
        for r in dp["variants"]:
            if r["variant"] != "all-effects":
                ok = "meets" if r["speedup_vs_all"] >= GOAL_SPEEDUP else "MISSES"
                print(f"goal: {DIFFUSE_POINT} {r['variant']} x{r['speedup_vs_all']:.2f} render, "
                      f"x{r['kernel_speedup_vs_all']:.2f} kernel only, vs all-effects "
                      f"({ok} the {GOAL_SPEEDUP}x goal)")
    for entry in results["scenes"]:
        if "cold_compile_needed_s" in entry:
            t, c = entry["cold_compile_needed_s"], entry["cold_compile_needed_cpu_s"]
            ok = "meets" if c < GOAL_COLD_COMPILE_S else "MISSES"
            print(f"goal: {entry['scene']} needs {t:.2f} s wall, {c:.2f} s CPU of cold compile "
                  f"({ok} the {GOAL_COLD_COMPILE_S:g} s goal in CPU seconds)")


def main(argv: list[str] | None = None) -> int:
    parser = harness.arg_parser(__doc__, repeats=5, json_aliases=("--out",))
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--height", type=int, default=120)
    parser.add_argument("--spp", type=int, default=4)
    parser.add_argument("--threads", type=int, default=None, help="CPU threads (default: one per core)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--stages", nargs="*", help="stage file names in stages/ (default: all)")
    parser.add_argument("--no-cold", action="store_true", help="skip the cold-cache compile subprocesses")
    parser.add_argument("--ablation", action="store_true", help="cost of each effect's code on diffuse_point")
    parser.add_argument("--cold-child", nargs=2, metavar=("SCENE", "FEATURES_JSON"), help=argparse.SUPPRESS)
    args = harness.apply_quick(parser.parse_args(argv), width=16, height=12, spp=1, no_cold=True,
                               stages=["primitives.usda"])
    if args.cold_child:
        cold_child(args.cold_child[0], args.cold_child[1], args)
        return 0
    print(harness.load_line())
    results = run_benchmark(args)
    print_table(results)
    return harness.finish(args, results)


if __name__ == "__main__":
    sys.exit(main())
