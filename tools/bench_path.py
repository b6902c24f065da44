#!/usr/bin/env python
"""Path tracing benchmark: warp_rt vs Mitsuba 3 on the Cornell box, and warp_rt's two samplers.

Part 1 (``--stage``, default stages/cornell_box.usda, 256x256, max_depth 8): the
stage rendered at several spp by warp_rt (in this process) and by Mitsuba 3
``scalar_rgb`` and ``llvm_ad_rgb`` (each in a subprocess: Dr.Jit's LLVM and Warp's
must not share a process; llvm needs ``DRJIT_LIBLLVM_PATH`` pointing at a libLLVM
>= 16, found automatically at Debian's libllvm19 path; it is skipped when it does
not load).  Mitsuba gets the same loaded Scene through tests/mitsuba_bridge.py (box
filter, independent sampler).  For each renderer and spp: render seconds (scene
loading and kernel compilation excluded: a warm-up render first), samples/s, RMSE
and relative RMSE (RMSE / mean of the reference, over RGB) against a high-spp
reference, and the time each needs to reach the same RMSE (the RMSE of the best
Mitsuba variant at the largest spp), interpolated in log-log between measured
points (RMSE ~ 1/sqrt(spp) ~ 1/sqrt(time); extrapolated with that slope outside
them), with the ratios.  The two renderers' image means are compared too.  On the
Cornell box the RMSE is dominated by the few pixels on the light quad's edge (its
radiance is ~100x the walls'; at 128x96, 21 pixels carry ~80 % of the independent
sampler's squared error), i.e. by pixel antialiasing, where a stratified sampler
gains most; relMSE (each pixel's error relative to its value) weighs the global
illumination evenly, so both are reported.  Each spp is one render with a fixed
seed: errors repeat exactly from run to run, times do not (take medians of runs).

Part 2 (``--sampler-stages``): warp_rt's ``sobol`` and ``independent`` samplers at
equal time on the example stages (the issue: Sobol becomes the default if it lowers
error at equal time there): RMSE at several spp against a warp_rt reference
(independent sampler, another seed), time to the same RMSE, RMSE at equal time.

References: rendered once (the faster renderer, measured, for part 1; warp_rt for
part 2) as two independent halves A and B, cached under ``--cache`` (default
/tmp/warp_rt_bench) with a note file saying what they are.  The reference's own
noise var(ref) = mean((A - B)^2) / 4 is subtracted from each measured MSE (so a
finite reference does not inflate the errors); it is printed.

Usage::

    python tools/bench_path.py                        # default run (~5 min once references are cached)
    python tools/bench_path.py --spp 4,16,64 --sampler-stages cornell_box --out bench.json
    python tools/bench_path.py --quick                # tiny sizes, a smoke test
    python tools/bench_path.py --runs 5 --sampler-stages ""   # the equal-error goal judged in each of 5 runs

Prints a table; ``--out FILE`` also writes every number as JSON.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import harness
import numpy as np

ROOT = harness.ROOT

#: Debian's libllvm19 (``apt-get install libllvm19``): Dr.Jit's LLVM backend needs >= 16.
DEFAULT_LIBLLVM = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
#: Mitsuba variants tried, in order (scalar always loads; llvm when libLLVM does).
MITSUBA_VARIANTS = ("scalar_rgb", "llvm_ad_rgb")
#: Seed of the reference renders (far from the measured renders' seeds 1, 2, ...).
REFERENCE_SEED = 1000
#: Seconds a Mitsuba worker may take (a reference at thousands of spp on 2 busy cores included).
WORKER_TIMEOUT = 3600
#: relMSE's regulariser (Rousselle et al.'s relMSE, as in denoising papers): pixel values
#: are linear radiance, 0.01 keeps black pixels from dividing by zero.
RELMSE_EPSILON = 1.0e-2
#: Bumped when the cached reference format changes (the cache key includes it).
CACHE_FORMAT = 2
#: ``--sampler-stages`` suffix dropping the stage's point lights (``mirror_glass:no_point_lights``):
#: a point light seen in a roughness-0 metal makes rare ~1e4 fireflies (tests/rendering/integrators/test_path_vs_mitsuba.py)
#: that swamp any RMSE, the reference's included.
NO_POINT_LIGHTS = "no_point_lights"
#: Exit code for user mistakes, as in ``warp-rt``.
EXIT_USAGE = 2


# ---------------------------------------------------------------------------
# Measurements
# ---------------------------------------------------------------------------


@dataclass
class Point:
    """One render: spp, seconds, and its error against the reference."""

    spp: int
    seconds: float
    samples_per_second: float
    rmse: float = float("nan")
    rel_rmse: float = float("nan")
    relmse: float = float("nan")
    mean_rgb: list[float] = field(default_factory=list)


@dataclass
class Series:
    """One renderer (or sampler) at several spp."""

    name: str
    points: list[Point]
    time_to_target: float = float("nan")  # seconds to reach the target RMSE
    time_to_target_relmse: float = float("nan")  # seconds to reach the target relMSE
    rmse_at_equal_time: float = float("nan")
    relmse_at_equal_time: float = float("nan")

    def curve(self, metric: str = "rmse") -> tuple[np.ndarray, np.ndarray]:
        """(seconds, error) of the points; relMSE is turned into its square root (~ 1/sqrt(time) too)."""
        t = np.array([p.seconds for p in self.points])
        e = np.array([getattr(p, metric) for p in self.points], np.float64)
        return t, np.sqrt(e) if metric == "relmse" else e


def time_for_rmse(seconds: np.ndarray, rmse: np.ndarray, target: float) -> float:
    """Seconds at which RMSE reaches ``target``: log-log interpolation between measured points.

    RMSE ~ time^-1/2 for an unbiased estimator at fixed cost per sample; outside the
    measured range the nearest point is extended with that slope.
    """
    ok = np.isfinite(rmse) & (rmse > 0.0)
    if not ok.any() or not (target > 0.0 and math.isfinite(target)):
        return float("nan")
    seconds, rmse = seconds[ok], rmse[ok]
    order = np.argsort(seconds)
    t, e = np.log(seconds[order]), np.log(rmse[order])
    y = math.log(target)
    for i in range(len(t) - 1):
        lo, hi = sorted((e[i], e[i + 1]))
        if lo <= y <= hi and e[i] != e[i + 1]:
            return float(math.exp(t[i] + (y - e[i]) * (t[i + 1] - t[i]) / (e[i + 1] - e[i])))
    k = 0 if y > e.max() else len(t) - 1  # above the first point's error: extend from the first
    return float(math.exp(t[k] - 2.0 * (y - e[k])))


def rmse_at_time(seconds: np.ndarray, rmse: np.ndarray, when: float) -> float:
    """RMSE at ``when`` seconds: log-log interpolation (slope -1/2 outside the measured range)."""
    ok = np.isfinite(rmse) & (rmse > 0.0)
    if not ok.any():
        return float("nan")
    seconds, rmse = seconds[ok], rmse[ok]
    order = np.argsort(seconds)
    t, e = np.log(seconds[order]), np.log(rmse[order])
    x = math.log(when)
    if x <= t[0]:
        return float(math.exp(e[0] - 0.5 * (x - t[0])))
    if x >= t[-1]:
        return float(math.exp(e[-1] - 0.5 * (x - t[-1])))
    return float(math.exp(np.interp(x, t, e)))


def score(point: Point, image: np.ndarray, ref: dict) -> None:
    """Fill ``point``'s RMSE, relative RMSE and relMSE (over RGB), the reference's own noise removed.

    relMSE = mean((x - r)^2 / (r^2 + RELMSE_EPSILON)): each pixel's error relative to its
    value, so a few bright pixels (an emitter's antialiased edge) do not dominate it as
    they dominate the RMSE.  An error the reference's noise swamps is NaN ("n/a").
    """
    err2 = (image.astype(np.float64) - ref["image"]) ** 2 - ref["noise"]
    mse = float(err2.mean())
    relmse = float(np.mean(err2 / (ref["image"] ** 2 + RELMSE_EPSILON)))
    point.rmse = math.sqrt(mse) if mse > 0.0 else float("nan")
    point.rel_rmse = point.rmse / float(ref["image"].mean())
    point.relmse = relmse if relmse > 0.0 else float("nan")


# ---------------------------------------------------------------------------
# warp_rt
# ---------------------------------------------------------------------------


def warp_render(scene, width: int, height: int, spp: int, sampler: str, seed: int, threads: int,
                max_depth: int) -> tuple[np.ndarray, float]:
    """[H, W, 3] float32 image and render seconds (the Film's renderSeconds)."""
    import warp_rt

    settings = warp_rt.RenderSettings(width=width, height=height, spp=spp, integrator="path", sampler=sampler,
                                      seed=seed, threads=threads, max_depth=max_depth, aovs=())
    film = warp_rt.render(scene, settings)
    return film.beauty[..., :3].copy(), float(film.metadata["renderSeconds"])


def measure(name: str, render, width: int, height: int, spp: int, seed: int) -> tuple[Point, np.ndarray]:
    """Render once through ``render(spp, seed) -> (image, seconds)`` and print a progress line."""
    image, seconds = render(spp, seed)
    print(f"  {name:<22} {spp:>6} spp {seconds:8.2f} s", flush=True)
    return Point(spp, seconds, width * height * spp / seconds, mean_rgb=image.mean((0, 1)).tolist()), image


# ---------------------------------------------------------------------------
# Mitsuba (subprocess workers)
# ---------------------------------------------------------------------------


def mitsuba_worker(args: argparse.Namespace) -> int:
    """Subprocess entry: load the stage in one Mitsuba variant, then serve render requests.

    Protocol (one line each way): the parent writes ``SPP SEED PATH``; the worker renders,
    saves the [H, W, 3] float32 image to PATH (.npy) and answers ``SECONDS``.  ``READY``
    is printed once the scene is loaded; an empty line or EOF ends the worker.
    """
    os.environ["WARP_RT_MITSUBA_VARIANT"] = args.variant
    import mitsuba as mi

    mi.set_variant(args.variant)  # raises when the variant cannot load (llvm without libLLVM)
    import drjit as dr

    if hasattr(dr, "set_thread_count"):
        dr.set_thread_count(args.threads)
    mitsuba_scene_dict = harness.tests_module("mitsuba_bridge").mitsuba_scene_dict  # validated by the tests

    import warp_rt

    scene = warp_rt.load_stage(args.stage)
    assert "warp" not in sys.modules, "Warp must not be loaded beside Dr.Jit's LLVM"
    d = mitsuba_scene_dict(scene, scene.cameras[0], args.width, args.height, 1, args.max_depth,
                           scene.conform_policy)
    mscene = mi.load_dict(d)
    compiled: set[int] = set()
    print("READY", flush=True)
    for line in sys.stdin:
        if not line.strip():
            break
        spp_text, seed_text, path = line.split()
        spp, seed = int(spp_text), int(seed_text)
        if args.variant.startswith("llvm") and spp not in compiled:  # JIT-compile this spp's kernel first
            np.array(mi.render(mscene, seed=seed + 7919, spp=spp))
            compiled.add(spp)
        seconds, image = harness.once(lambda spp=spp, seed=seed: np.array(mi.render(mscene, seed=seed, spp=spp),
                                                                          dtype=np.float32)[..., :3])  # waits
        np.save(path, image)
        print(f"{seconds:.6f}", flush=True)
    return 0


class MitsubaWorker:
    """A subprocess holding one Mitsuba variant with the stage loaded (see :func:`mitsuba_worker`)."""

    def __init__(self, variant: str, stage: str, width: int, height: int, max_depth: int, threads: int):
        env = dict(os.environ)
        if variant.startswith("llvm") and "DRJIT_LIBLLVM_PATH" not in env and Path(DEFAULT_LIBLLVM).exists():
            env["DRJIT_LIBLLVM_PATH"] = DEFAULT_LIBLLVM
        self.variant = variant
        self.tmp = tempfile.TemporaryDirectory()
        cmd = [sys.executable, str(Path(__file__).resolve()), "--mitsuba-worker", "--variant", variant, "--stage",
               stage, "--width", str(width), "--height", str(height), "--max-depth", str(max_depth),
               "--threads", str(threads)]
        self.stderr = open(Path(self.tmp.name) / "stderr.txt", "w+")  # noqa: SIM115 (closed by close())
        self.proc = subprocess.Popen(cmd, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=self.stderr, text=True, bufsize=1)
        self.ready = self.proc.stdout.readline().strip() == "READY"

    def failure(self) -> str:
        """One line saying why the worker did not start."""
        self.proc.wait(timeout=WORKER_TIMEOUT)
        self.stderr.seek(0)
        lines = self.stderr.read().strip().splitlines()
        return f"{self.variant} did not load (exit {self.proc.returncode}): {lines[-1] if lines else 'no output'}"

    def render(self, spp: int, seed: int) -> tuple[np.ndarray, float]:
        """[H, W, 3] float32 image and render seconds (scene loading and JIT compilation excluded)."""
        path = Path(self.tmp.name) / "image.npy"
        self.proc.stdin.write(f"{spp} {seed} {path}\n")
        self.proc.stdin.flush()
        answer = self.proc.stdout.readline().strip()
        if not answer:
            raise RuntimeError(self.failure())
        return np.load(path), float(answer)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.write("\n")
            self.proc.stdin.flush()
            self.proc.wait(timeout=60)
        self.stderr.close()
        self.tmp.cleanup()


# ---------------------------------------------------------------------------
# References (cached)
# ---------------------------------------------------------------------------


def cache_key(stage: str, *parts) -> str:
    digest = hashlib.sha256(Path(stage).read_bytes())
    digest.update(repr((CACHE_FORMAT, *parts)).encode())
    return digest.hexdigest()[:16]


def load_or_render_reference(cache: Path, stage: str, label: str, parts: tuple, render_half) -> dict:
    """The reference (mean of halves A and B) and its per-pixel noise variance (A - B)^2 / 4.

    Returns {"image": [H, W, 3], "noise": [H, W, 3], "noise_var": mean noise, ...}, from
    ``cache`` or rendered.

    ``render_half(seed) -> image`` renders one half.  A note file beside the .npz says
    what the reference is, by which renderer, and when.
    """
    cache.mkdir(parents=True, exist_ok=True)
    key = cache_key(stage, label, *parts)
    path = cache / f"{Path(stage).stem}_{key}.npz"
    if path.exists():
        data = np.load(path)
        return {"image": data["image"], "noise": data["noise"], "noise_var": float(data["noise"].mean()),
                "path": str(path), "cached": True, "seconds": float(data["seconds"])}
    print(f"  reference: {label} (cached afterwards in {path})", flush=True)
    seconds, (a, b) = harness.once(lambda: [render_half(REFERENCE_SEED + k).astype(np.float64) for k in (0, 1)])
    image = 0.5 * (a + b)
    noise = (a - b) ** 2 / 4.0
    noise_var = float(noise.mean())
    np.savez(path, image=image, noise=noise, seconds=np.float64(seconds))
    note = (f"warp_rt tools/bench_path.py reference for {stage}\n{label}\n"
            f"settings: {parts}\nrendered {time.strftime('%Y-%m-%d %H:%M:%S')} in {seconds:.1f} s as two halves "
            f"(seeds {REFERENCE_SEED}, {REFERENCE_SEED + 1}); mean RGB {image.mean((0, 1)).tolist()}; "
            f"noise variance of the mean {noise_var:.4g}\n")
    path.with_suffix(".txt").write_text(note)
    return {"image": image, "noise": noise, "noise_var": noise_var, "path": str(path), "cached": False,
            "seconds": seconds}


# ---------------------------------------------------------------------------
# Part 1: warp_rt vs Mitsuba
# ---------------------------------------------------------------------------


def bench_renderers(args: argparse.Namespace, scene) -> dict:
    """Part 1: every renderer at every spp, interleaved (renderer-major within each spp) so that
    a change of machine load during the run affects all of them alike."""
    w, h, depth = args.width, args.height, args.max_depth
    print(f"Part 1: {args.stage} {w}x{h}, max_depth {depth}, spp {args.spp_list}, {args.threads} threads")
    renderers = {}
    warp_name = f"warp_rt {args.sampler}"
    renderers[warp_name] = lambda spp, seed: warp_render(scene, w, h, spp, args.sampler, seed, args.threads, depth)
    renderers[warp_name](1, 0)  # compile / load the kernel
    workers, skipped = [], []
    for variant in args.variants:
        worker = MitsubaWorker(variant, args.stage, w, h, depth, args.threads)
        if not worker.ready:
            skipped.append(worker.failure())
            print(f"  skipped: {skipped[-1]}")
            worker.close()
            continue
        try:
            worker.render(1, 0)  # warm up (llvm: compiles the 1-spp kernel; a wrong libLLVM aborts here)
        except RuntimeError as exc:
            skipped.append(str(exc).splitlines()[0])
            print(f"  skipped: {skipped[-1]}")
            worker.close()
            continue
        workers.append(worker)
        renderers[f"mitsuba {variant}"] = worker.render
    try:
        series = {name: Series(name, []) for name in renderers}
        images: dict[str, list[np.ndarray]] = {name: [] for name in renderers}
        for k, spp in enumerate(args.spp_list):
            for name, render in renderers.items():
                point, image = measure(name, render, w, h, spp, k + 1)
                series[name].points.append(point)
                images[name].append(image)
        # the reference: the renderer with the highest rate at the largest spp
        fastest = max(series.values(), key=lambda x: x.points[-1].samples_per_second)
        ref_spp = args.reference_spp // 2
        ref = load_or_render_reference(Path(args.cache), args.stage, f"{fastest.name}, {2 * ref_spp} spp",
                                       (w, h, depth, 2 * ref_spp),
                                       lambda seed: renderers[fastest.name](ref_spp, seed)[0])
    finally:
        for worker in workers:
            worker.close()
    for name, s in series.items():
        for p, image in zip(s.points, images[name]):
            score(p, image, ref)
    ordered = list(series.values())
    mitsubas = [s for s in ordered if s.name.startswith("mitsuba")]
    target_series = min(mitsubas, key=lambda x: x.points[-1].seconds) if mitsubas else ordered[0]
    target = target_series.points[-1].rmse
    target_relmse = target_series.points[-1].relmse
    for s in ordered:
        s.time_to_target = time_for_rmse(*s.curve(), target)
        s.time_to_target_relmse = time_for_rmse(*s.curve("relmse"), math.sqrt(target_relmse))
    means = {s.name: np.mean([p.mean_rgb for p in s.points], axis=0) for s in ordered}
    warp_mean = means[warp_name]
    mean_diff = {name: ((m - warp_mean) / warp_mean).tolist() for name, m in means.items() if name != warp_name}
    return {
        "stage": args.stage, "width": w, "height": h, "max_depth": depth, "threads": args.threads,
        "reference": {"renderer": fastest.name, "spp": 2 * ref_spp, "path": ref["path"], "cached": ref["cached"],
                      "noise_rmse": math.sqrt(ref["noise_var"]), "mean_rgb": ref["image"].mean((0, 1)).tolist()},
        "target": {"renderer": target_series.name, "spp": target_series.points[-1].spp, "rmse": target,
                   "rel_rmse": target_series.points[-1].rel_rmse, "relmse": target_relmse},
        "series": [asdict(s) for s in ordered],
        "time_ratio_vs_warp_rt": {s.name: s.time_to_target / series[warp_name].time_to_target
                                  for s in ordered if s.name != warp_name},
        "time_ratio_vs_warp_rt_relmse": {s.name: s.time_to_target_relmse / series[warp_name].time_to_target_relmse
                                         for s in ordered if s.name != warp_name},
        "mean_rel_diff_vs_warp_rt": mean_diff,
        "skipped": skipped,
    }


# ---------------------------------------------------------------------------
# Part 2: Sobol vs independent at equal time
# ---------------------------------------------------------------------------


def bench_samplers(args: argparse.Namespace) -> list[dict]:
    import warp_rt
    from warp_rt.core.errors import SettingsError
    from warp_rt.core.scene import LightKind

    out = []
    w, h, depth = args.sampler_width, args.sampler_height, args.max_depth
    for entry in args.sampler_stages:
        name, _, variant = entry.partition(":")
        stage = str(ROOT / "stages" / f"{name}.usda") if not name.endswith((".usda", ".usd", ".usdc")) else name
        scene = warp_rt.load_stage(stage)
        if variant == NO_POINT_LIGHTS:
            scene = scene.replace(lights=tuple(light for light in scene.lights if light.kind != LightKind.POINT))
        elif variant:
            raise SettingsError(f"--sampler-stages {entry}: unknown variant {variant!r} (known: {NO_POINT_LIGHTS})")
        print(f"Part 2: {stage} {w}x{h}, samplers at spp {args.sampler_spp_list}")
        ref_spp = args.sampler_reference_spp // 2
        ref = load_or_render_reference(
            Path(args.cache), stage, f"warp_rt independent, {2 * ref_spp} spp", (w, h, depth, 2 * ref_spp, variant),
            lambda seed, scene=scene, n=ref_spp: warp_render(scene, w, h, n, "independent", seed, args.threads,
                                                             depth)[0])
        warp_render(scene, w, h, 1, "sobol", 0, args.threads, depth)  # compile both kernels
        warp_render(scene, w, h, 1, "independent", 0, args.threads, depth)
        series = [Series("warp_rt sobol", []), Series("warp_rt independent", [])]
        for k, spp in enumerate(args.sampler_spp_list):
            for s in series:
                sampler = s.name.split()[-1]
                point, image = measure(s.name, lambda n, seed, scene=scene, sampler=sampler: warp_render(
                    scene, w, h, n, sampler, seed, args.threads, depth), w, h, spp, k + 1)
                score(point, image, ref)
                s.points.append(point)
        sobol, indep = series
        target, target_relmse = indep.points[-1].rmse, indep.points[-1].relmse
        when = indep.points[-1].seconds
        for s in series:
            s.time_to_target = time_for_rmse(*s.curve(), target)
            s.rmse_at_equal_time = rmse_at_time(*s.curve(), when)
            s.time_to_target_relmse = time_for_rmse(*s.curve("relmse"), math.sqrt(target_relmse))
            s.relmse_at_equal_time = rmse_at_time(*s.curve("relmse"), when) ** 2
        out.append({
            "stage": entry, "width": w, "height": h,
            "reference": {"spp": 2 * ref_spp, "path": ref["path"], "noise_rmse": math.sqrt(ref["noise_var"])},
            "series": [asdict(s) for s in series],
            "target_rmse": target, "equal_time_seconds": when,
            "time_ratio_sobol_over_independent": sobol.time_to_target / indep.time_to_target,
            "rmse_ratio_at_equal_time_sobol_over_independent": sobol.rmse_at_equal_time / indep.rmse_at_equal_time,
            "time_ratio_sobol_over_independent_relmse": sobol.time_to_target_relmse / indep.time_to_target_relmse,
            "relmse_ratio_at_equal_time_sobol_over_independent":
                sobol.relmse_at_equal_time / indep.relmse_at_equal_time,
            "rmse_ratio_at_equal_spp_sobol_over_independent": [a.rmse / b.rmse for a, b in
                                                               zip(sobol.points, indep.points)],
        })
    return out


# ---------------------------------------------------------------------------
# Tables
# ---------------------------------------------------------------------------


def _num(value: float, fmt: str) -> str:
    return "n/a" if not math.isfinite(value) else format(value, fmt)


def print_part1(r: dict) -> None:
    ref = r["reference"]
    print(f"\nReference: {ref['renderer']} {ref['spp']} spp ({'cached' if ref['cached'] else 'rendered'}: "
          f"{ref['path']}), its own noise RMSE {ref['noise_rmse']:.4g} (removed from the errors below)")
    print(f"{'renderer':<24}{'spp':>6}{'seconds':>10}{'Msamples/s':>12}{'RMSE':>10}{'rel RMSE':>10}{'relMSE':>10}")
    for s in r["series"]:
        for p in s["points"]:
            print(f"{s['name']:<24}{p['spp']:>6}{p['seconds']:>10.2f}{p['samples_per_second'] / 1e6:>12.3f}"
                  f"{_num(p['rmse'], '.4f'):>10}{_num(p['rel_rmse'], '.2%'):>10}{_num(p['relmse'], '.4f'):>10}")
    t = r["target"]
    print(f"\nTime to the error of {t['renderer']} at {t['spp']} spp "
          f"(RMSE {_num(t['rmse'], '.4f')}, rel {_num(t['rel_rmse'], '.2%')}; relMSE {_num(t['relmse'], '.4f')}):")
    print(f"  {'renderer':<24}{'RMSE':>10}{'relMSE':>10}")
    for s in r["series"]:
        print(f"  {s['name']:<24}{_num(s['time_to_target'], '.2f'):>9}s{_num(s['time_to_target_relmse'], '.2f'):>9}s")
    for name, ratio in r["time_ratio_vs_warp_rt"].items():
        print(f"  {name} time / warp_rt time: RMSE {_num(ratio, '.2f')}, relMSE "
              f"{_num(r['time_ratio_vs_warp_rt_relmse'][name], '.2f')}  (> 1: warp_rt is faster)")
    for name, diff in r["mean_rel_diff_vs_warp_rt"].items():
        print(f"  image mean, {name} vs warp_rt: " + ", ".join(f"{d:+.2%}" for d in diff) + " (R, G, B)")
    for line in r["skipped"]:
        print(f"  skipped: {line}")


def summarize_runs(runs: list[dict]) -> dict:
    """Per Mitsuba variant: each run's time ratios (Mitsuba time / warp_rt time to its error) and
    throughput ratio, their medians, and in how many runs warp_rt was at least as fast (ratio >= 1)."""
    out = {}
    for name in runs[0]["time_ratio_vs_warp_rt"]:
        rm = [r["time_ratio_vs_warp_rt"][name] for r in runs]
        rel = [r["time_ratio_vs_warp_rt_relmse"][name] for r in runs]
        thr = []
        for r in runs:
            rates = {s["name"]: s["points"][-1]["samples_per_second"] for s in r["series"]}
            warp = next(v for k, v in rates.items() if k.startswith("warp_rt"))
            thr.append(warp / rates[name])
        out[name] = {"rmse": rm, "relmse": rel, "throughput": thr,
                     "median_rmse": float(np.median(rm)), "median_relmse": float(np.median(rel)),
                     "median_throughput": float(np.median(thr)),
                     "met_rmse": sum(x >= 1.0 for x in rm), "met_relmse": sum(x >= 1.0 for x in rel),
                     "runs": len(runs)}
    return out


def print_runs_summary(summary: dict) -> None:
    print("\nOver the runs (time ratio = Mitsuba time / warp_rt time to that Mitsuba's target error; >= 1 meets the goal):")
    for name, s in summary.items():
        fmt = lambda xs: ", ".join(_num(x, ".2f") for x in xs)
        print(f"  {name}: RMSE {fmt(s['rmse'])} (median {s['median_rmse']:.2f}, met in {s['met_rmse']} of "
              f"{s['runs']}); relMSE {fmt(s['relmse'])} (median {s['median_relmse']:.2f}, met in "
              f"{s['met_relmse']} of {s['runs']}); warp_rt throughput / its {fmt(s['throughput'])} "
              f"(median {s['median_throughput']:.2f})")


def print_part2(rows: list[dict]) -> None:
    print(f"\n{'stage':<30}{'sampler':<13}{'spp':>6}{'seconds':>9}{'RMSE':>10}{'rel RMSE':>10}{'relMSE':>10}")
    for r in rows:
        for s in r["series"]:
            for p in s["points"]:
                print(f"{r['stage']:<30}{s['name'].split()[-1]:<13}{p['spp']:>6}{p['seconds']:>9.2f}"
                      f"{_num(p['rmse'], '.4f'):>10}{_num(p['rel_rmse'], '.2%'):>10}{_num(p['relmse'], '.4f'):>10}")
    print("\nSobol / independent (< 1: Sobol is better):")
    print(f"{'stage':<30}{'RMSE, equal time':>18}{'time, equal RMSE':>18}{'relMSE, equal time':>20}"
          f"{'time, equal relMSE':>20}{'RMSE, equal spp':>22}")
    for r in rows:
        spp_ratios = ", ".join(_num(x, ".2f") for x in r["rmse_ratio_at_equal_spp_sobol_over_independent"])
        print(f"{r['stage']:<30}{_num(r['rmse_ratio_at_equal_time_sobol_over_independent'], '.3f'):>18}"
              f"{_num(r['time_ratio_sobol_over_independent'], '.3f'):>18}"
              f"{_num(r['relmse_ratio_at_equal_time_sobol_over_independent'], '.3f'):>20}"
              f"{_num(r['time_ratio_sobol_over_independent_relmse'], '.3f'):>20}{spp_ratios:>22}")


# ---------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------


def int_list(text: str) -> list[int]:
    values = [int(v) for v in text.split(",") if v.strip()]
    if not values or min(values) <= 0:
        raise argparse.ArgumentTypeError(f"expected positive integers separated by commas, got {text!r}")
    return values


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = harness.arg_parser(__doc__, repeats=1, repeat_aliases=("--runs",), json_aliases=("--out",))
    p.add_argument("--stage", default=str(ROOT / "stages" / "cornell_box.usda"), help="part 1 stage")
    p.add_argument("--width", type=int, default=256)
    p.add_argument("--height", type=int, default=256)
    p.add_argument("--spp", default="4,16,64,256", help="part 1 spp list (default 4,16,64,256)")
    p.add_argument("--max-depth", type=int, default=8)
    p.add_argument("--sampler", default="sobol", help="warp_rt sampler in part 1 (default sobol)")
    p.add_argument("--variants", default=",".join(MITSUBA_VARIANTS), help="Mitsuba variants, '' for none")
    p.add_argument("--reference-spp", type=int, default=2048, help="part 1 reference spp (default 2048)")
    p.add_argument("--sampler-stages", default=f"cornell_box,mirror_glass,mirror_glass:{NO_POINT_LIGHTS},primitives",
                   help="part 2 stages (names in stages/ or paths), '' to skip")
    p.add_argument("--sampler-width", type=int, default=128)
    p.add_argument("--sampler-height", type=int, default=96)
    p.add_argument("--sampler-spp", default="16,64,256")
    p.add_argument("--sampler-reference-spp", type=int, default=2048)
    p.add_argument("--threads", type=int, default=2, help="CPU threads for every renderer (default 2)")
    p.add_argument("--cache", default=os.path.join(tempfile.gettempdir(), "warp_rt_bench"),
                   help="where references are cached")
    # subprocess worker (internal)
    p.add_argument("--mitsuba-worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--variant", default="scalar_rgb", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    args.runs = args.repeats  # part 1 is repeated --repeats (--runs) times: the goal is judged in each run
    if args.quick:
        args.width = args.height = 32
        args.spp, args.reference_spp = "2,8", 256
        args.sampler_width, args.sampler_height, args.sampler_spp, args.sampler_reference_spp = 32, 24, "4,16", 256
    try:
        args.spp_list = int_list(args.spp)
        args.sampler_spp_list = int_list(args.sampler_spp)
    except argparse.ArgumentTypeError as err:
        p.error(str(err))
    for name in ("width", "height", "sampler_width", "sampler_height", "threads", "max_depth", "runs"):
        if getattr(args, name) <= 0:
            p.error(f"--{name.replace('_', '-')} must be a positive integer")
    for name in ("reference_spp", "sampler_reference_spp"):
        if getattr(args, name) < 2:
            p.error(f"--{name.replace('_', '-')} must be at least 2 (two halves)")
    args.variants = [v for v in args.variants.split(",") if v]
    unknown = [v for v in args.variants if v not in MITSUBA_VARIANTS]
    if unknown:
        p.error(f"--variants: unknown {unknown[0]!r} (known: {', '.join(MITSUBA_VARIANTS)})")
    args.sampler_stages = [s for s in args.sampler_stages.split(",") if s]
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.mitsuba_worker:
        return mitsuba_worker(args)
    import warp as wp

    wp.config.quiet = True
    import warp_rt
    from warp_rt.core.errors import WarpRtError

    start = time.perf_counter()
    print(harness.load_line())
    try:
        scene = warp_rt.load_stage(args.stage)
        results = {"machine": harness.machine(), "runs": []}
        for run in range(args.runs):
            if args.runs > 1:
                print(f"\n=== Part 1, run {run + 1} of {args.runs} ({harness.load_line()}) ===")
            results["runs"].append(bench_renderers(args, scene))
            print_part1(results["runs"][-1])
        results["renderers"] = results["runs"][0]
        if args.runs > 1:
            results["summary"] = summarize_runs(results["runs"])
            print_runs_summary(results["summary"])
        if args.sampler_stages:
            results["samplers"] = bench_samplers(args)
            print_part2(results["samplers"])
    except WarpRtError as err:
        print(f"bench_path: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    results["seconds"] = time.perf_counter() - start
    results["machine"]["load_average_end"] = list(os.getloadavg())
    print(f"\nTotal {results['seconds']:.0f} s")
    return harness.finish(args, results)


if __name__ == "__main__":
    sys.exit(main())
