"""The cost study: render a reference, sweep the knobs, time each point and measure its error.

Timing: each configuration is first rendered once at ``COMPILE_PROBE_PX`` pixels and
1 spp; that wall time is its compile cost (Warp kernel compile, or Warp's on-disk
kernel cache load, plus the device-scene build of a new scene), reported apart and
the same for every row that shares the kernel.  The render itself is timed in
``repeats`` interleaved passes over all configurations (pass 1 also renders the image
whose error is measured), and the median over passes is reported: a burst of load from
another process then spoils one sample of several configurations rather than every
sample of one.  Renders are deterministic for a seed, so one image per configuration
gives its error.

The reference is a Sobol path trace at ``ref_spp`` and ``REFERENCE_MAX_DEPTH``
with a seed offset from the sweep's, so its noise is independent of every point's;
it is rendered as two independent halves, whose difference measures its own relative
error: the floor under every ``rel_rmse`` (rel_rmse^2 ~ point's error^2 + floor^2).
"""

from __future__ import annotations

import math
import os
import statistics
import time
from dataclasses import dataclass, fields

import numpy as np

from ..core.errors import SettingsError
from ..rendering.features import compute_features
from ..rendering.plan import resolve_resolution
from ..sensors.camera_sensor import render_with_sensor as render  # the Film, then the camera sensor if any
from ..core.scene import Scene
from ..core.settings import RenderSettings
from . import metrics
from .knobs import BASE_SPP, Point, sweep_points
from .table import CostRow, CostTable

#: Width [px] when neither width nor height is given: 64 x 48 (4:3) is 3,072 pixels, so
#: a study of an example stage (~100 configurations, a 1024-spp reference) takes minutes on 2 cores.
DEFAULT_WIDTH = 64
#: Samples per pixel of the rendered reference (16x the base path tracer's largest sweep step / 4).
REFERENCE_SPP = 1024
#: Path segments of the reference: deep enough that cutting paths removes < 1e-3 of the light
#: in the example stages (Russian roulette keeps it cheap).
REFERENCE_MAX_DEPTH = 32
#: Added to the seed for the reference, so its noise is independent of the sweep's (same seed =
#: same first samples: a 16-spp render would share its noise with the reference).
REFERENCE_SEED_OFFSET = 7919
#: Side [px] of the compile probe render.
COMPILE_PROBE_PX = 4
#: A configuration whose first render takes this long [s] is not timed again (one sample).
MAX_REPEAT_SECONDS = 3.0
#: One timing sample of a fast configuration is the mean of back-to-back renders adding up to
#: at least this [s] (at most MAX_BURST renders), so a millisecond render is not one scheduler tick.
MIN_BURST_SECONDS = 0.1
MAX_BURST = 20
#: AOVs every study render produces (the geometry errors read them; they cost one ray per pixel).
STUDY_AOVS = ("distance_to_camera", "normals")
#: Share of a --budget the reference may take.
REFERENCE_BUDGET_SHARE = 0.3
#: Fewest reference samples per pixel under a budget.
MIN_REFERENCE_SPP = 64
#: Samples per pixel of the probe that estimates the path tracer's cost under a budget.
BUDGET_PROBE_SPP = 4
#: Settings not shown in a row's settings (the study's own, or not a choice about accuracy).
_HIDDEN = ("aovs", "progress", "threads", "device", "time_budget", "target_error")


@dataclass
class _Measured:
    walls: list[float]
    compile_s: float
    errors: dict
    features: object
    beauty: np.ndarray


def settings_dict(settings: RenderSettings) -> dict:
    """RenderSettings fields that differ from the defaults (hidden ones left out), JSON-able."""
    default = RenderSettings()
    out = {}
    for f in fields(RenderSettings):
        v = getattr(settings, f.name)
        if f.name in _HIDDEN or v == getattr(default, f.name):
            continue
        out[f.name] = getattr(v, "value", v)
    return out


def load_reference(path: str | os.PathLike) -> tuple[np.ndarray, dict]:
    """Beauty [H, W, 4] float32 and the distance_to_camera / normals AOVs found in an EXR."""
    from ..output.exr import read_exr

    ch = read_exr(path)
    if not all(c in ch for c in "RGB"):
        raise SettingsError(f"--reference {os.fspath(path)}: no R, G, B channels (not a warp-rt render?)")
    h, w = ch["R"].shape
    alpha = ch.get("A", np.ones((h, w)))
    beauty = np.stack([ch["R"], ch["G"], ch["B"], alpha], axis=-1).astype(np.float32)
    aovs = {}
    if "distance_to_camera.Z" in ch:
        aovs["distance_to_camera"] = ch["distance_to_camera.Z"].astype(np.float32)
    if all(f"normals.{c}" in ch for c in "XYZ"):
        aovs["normals"] = np.stack([ch[f"normals.{c}"] for c in "XYZ"], axis=-1).astype(np.float32)
    return beauty, aovs


def _reference_spp_for_budget(scene, settings: RenderSettings, ref_spp: int, budget: float) -> int:
    """The largest power of two <= ref_spp whose render fits REFERENCE_BUDGET_SHARE of the budget (compiled already)."""
    probe = settings.replace(spp=BUDGET_PROBE_SPP)
    t0 = time.perf_counter()
    render(scene, probe)
    per_spp = (time.perf_counter() - t0) / BUDGET_PROBE_SPP
    affordable = REFERENCE_BUDGET_SHARE * budget / max(per_spp, 1e-9)
    spp = MIN_REFERENCE_SPP
    while spp * 2 <= min(ref_spp, affordable):
        spp *= 2
    return min(spp, ref_spp)


def _render_reference(scene: Scene, settings: RenderSettings) -> tuple[np.ndarray, dict, float]:
    """Render the reference as two independent halves and return their mean and its own relative error.

    Halves with seeds ``seed`` and ``seed + 1`` (settings.spp / 2 each) are independent
    estimates, so E[(A - B)^2] / 4 is the variance of their mean whatever the sampler (a
    variance-based estimate would overstate the error of Owen-scrambled Sobol).

    Returns:
        beauty [H, W, 4], AOVs (from the first half; they do not depend on samples),
        relative RMS error of the mean (luminance, as metrics.rel_rmse).
    """
    half = max(1, settings.spp // 2)
    a = render(scene, settings.replace(spp=half))
    b = render(scene, settings.replace(spp=half, seed=settings.seed + 1))
    beauty = (0.5 * (a.beauty.astype(np.float64) + b.beauty)).astype(np.float32)
    spread = metrics.rmse_luminance(a.beauty, b.beauty)
    mean = float(metrics.luminance(beauty[..., :3]).mean())
    return beauty, a.aovs, (0.5 * spread / mean if mean > 0.0 else math.inf)


def study(
    scene: Scene,
    camera: str | None = None,
    width: int | None = None,
    height: int | None = None,
    reference: str | os.PathLike | None = None,
    budget: float | None = None,
    knobs=None,
    repeats: int = 3,
    progress: bool = True,
    *,
    ref_spp: int = REFERENCE_SPP,
    base_spp: int = BASE_SPP,
    seed: int = 0,
    threads: int | None = None,
    device: str = "cpu",
) -> CostTable:
    """Measure what accuracy costs in time on ``scene``: every knob's wall time against its error.

    Args:
        scene: a loaded stage (``warp_rt.load_stage``).
        camera: camera prim path (None: the renderer's default).
        width, height: image size [px]; both None: DEFAULT_WIDTH wide, the stage's aspect.
            With ``reference`` the EXR's size is used (a different size given is an error).
        reference: an EXR rendered by warp-rt (beauty, and distance_to_camera / normals AOVs
            for the geometry errors); None: render one (path, ``ref_spp``, REFERENCE_MAX_DEPTH).
        budget: seconds for the study (compiles included); the reference is shrunk to fit and
            points that would overrun are skipped (listed in ``table.skipped``).  None: no limit.
        knobs: knob names of warp_rt.cost.knobs.KNOBS, or name -> values; None: all that apply.
        repeats: timing passes over all configurations (the median per configuration is reported;
            a configuration whose render takes MAX_REPEAT_SECONDS is timed once).
        progress: show a tqdm bar over the sweep.
        ref_spp: reference samples per pixel.
        base_spp: samples per pixel of the base path tracer the single knobs move from.
        seed, threads, device: as RenderSettings.

    Returns:
        The CostTable (rows in sweep order; reference image attached).

    Raises:
        SettingsError: a bad size, knob, camera or reference; StageError from rendering.
        WarpRtError: flip-evaluator is not installed.
    """
    metrics.require("flip_evaluator")
    if not isinstance(repeats, int) or repeats < 1:
        raise SettingsError(f"--repeats must be a positive integer, got {repeats!r}")
    if budget is not None and not (isinstance(budget, (int, float)) and budget > 0):
        raise SettingsError(f"--budget must be a positive number of seconds, got {budget!r}")
    start = time.perf_counter()
    ref_info: dict = {}
    if reference is not None:
        ref_beauty, ref_aovs = load_reference(reference)
        h, w = ref_beauty.shape[:2]
        if (width is not None and width != w) or (height is not None and height != h):
            raise SettingsError(f"--reference {os.fspath(reference)} is {w}x{h}, not the --width/--height asked for")
        width, height = w, h
        ref_info = {"source": os.fspath(reference), "spp": None, "seed": None, "wall_s": None, "rel_error": None}
    if width is None and height is None:
        width = DEFAULT_WIDTH
    width, height = resolve_resolution(scene, RenderSettings(width=width, height=height).validate())
    base = RenderSettings(width=width, height=height, camera=camera, aovs=STUDY_AOVS, threads=threads,
                          device=device, seed=seed).validate()
    points = sweep_points(scene, knobs, base_spp)
    from tqdm import tqdm

    bar = tqdm(total=len(points) + (reference is None), desc="cost", unit="config", disable=not progress,
               leave=False)
    scenes: dict[int | None, Scene] = {None: scene}
    compiled: dict[tuple, float] = {}
    if reference is None:
        ref_settings = base.replace(integrator="path", spp=ref_spp, max_depth=REFERENCE_MAX_DEPTH,
                                    seed=seed + REFERENCE_SEED_OFFSET, sampler="sobol").validate()
        _compile(scene, _features_key(scenes, Point("reference", "", ()), ref_settings), ref_settings, compiled)
        if budget is not None:
            ref_settings = ref_settings.replace(spp=_reference_spp_for_budget(scene, ref_settings, ref_spp, budget))
        bar.set_postfix_str(f"reference {ref_settings.spp} spp")
        t0 = time.perf_counter()
        ref_beauty, ref_aovs, rel_error = _render_reference(scene, ref_settings)
        ref_info = {"source": "rendered", "spp": ref_settings.spp, "seed": ref_settings.seed,
                    "max_depth": ref_settings.max_depth, "wall_s": time.perf_counter() - t0, "rel_error": rel_error}
        bar.update(1)
    path_cost = ref_info["wall_s"] / ref_info["spp"] if ref_info.get("spp") else None

    cache: dict[tuple, _Measured] = {}
    baselines: dict[tuple[str, str], object] = {}
    rows: list[CostRow] = []
    row_features: list = []
    done: list[tuple[Point, RenderSettings, _Measured]] = []
    skipped: list[dict] = []
    from ..rendering.interrupt import report_task

    for point in points:
        report_task(len(done) + len(skipped), len(points), "configurations")  # names it when interrupted
        bar.set_postfix_str(f"{point.knob}: {point.value}")
        settings = base.replace(**point.settings).validate()
        if budget is not None and (point.tessellation, settings) not in cache:  # a twin already measured is free
            estimate = (settings.spp * path_cost if settings.integrator.value == "path" and path_cost else 0.0)
            if time.perf_counter() - start + estimate > budget:
                skipped.append({"knob": point.knob, "value": point.value, "reason": "time budget"})
                bar.update(1)
                continue
        measured = _measure(scenes, point, settings, compiled, cache, ref_beauty, ref_aovs)
        if point.baseline:
            baselines[(point.knob, settings.integrator.value)] = measured.features
        done.append((point, settings, measured))
        bar.update(1)
    # passes 2..repeats: every configuration once more, in turn
    again = [(key, m) for key, m in cache.items() if m.walls[0] < MAX_REPEAT_SECONDS]
    bar.total = bar.n + (repeats - 1) * len(again)
    for rep in range(1, repeats):
        bar.set_postfix_str(f"timing pass {rep + 1} of {repeats}")
        for (level, settings), m in again:
            if budget is not None and time.perf_counter() - start + m.walls[0] > budget:
                break
            m.walls.append(_time_burst(_scene_for(scenes, level), settings))
            bar.update(1)
    bar.close()
    report_task(len(points), len(points), "configurations")
    for point, settings, measured in done:
        rows.append(_row(point, settings, measured))
        row_features.append(measured.features)
    for row, features in zip(rows, row_features):
        base_features = baselines.get((row.knob, row.integrator))
        row.same_kernel_as_base = base_features is not None and features == base_features
    return CostTable(rows=rows, stage=scene.source, width=width, height=height, camera=camera,
                     reference=ref_info, skipped=skipped, reference_beauty=ref_beauty, reference_aovs=ref_aovs)


def _scene_for(scenes: dict, level: int | None) -> Scene:
    if level not in scenes:
        from ..geometry.implicit_shapes import tessellate_analytic

        scenes[level] = tessellate_analytic(scenes[None], level)
    return scenes[level]


def _features_key(scenes: dict, point: Point, settings: RenderSettings):
    return (point.tessellation, compute_features(_scene_for(scenes, point.tessellation), settings))


def _compile(scene: Scene, fkey, settings: RenderSettings, compiled: dict) -> float:
    """Time a tiny first render of a kernel configuration (once per configuration and scene)."""
    if fkey not in compiled:
        t0 = time.perf_counter()
        render(scene, settings.replace(width=COMPILE_PROBE_PX, height=COMPILE_PROBE_PX, spp=1, time_budget=None,
                                       target_error=None))
        compiled[fkey] = time.perf_counter() - t0
    return compiled[fkey]


def _time_burst(scene: Scene, settings: RenderSettings) -> float:
    """One timing sample [s per render]: the mean of back-to-back renders adding up to MIN_BURST_SECONDS."""
    walls = []
    while not walls or (sum(walls) < MIN_BURST_SECONDS and len(walls) < MAX_BURST):
        t0 = time.perf_counter()
        render(scene, settings)
        walls.append(time.perf_counter() - t0)
    return sum(walls) / len(walls)


def _measure(scenes, point: Point, settings: RenderSettings, compiled: dict, cache: dict,
             ref_beauty, ref_aovs) -> _Measured:
    """Compile probe, first timed render and errors of one configuration (cached by scene and settings)."""
    key = (point.tessellation, settings)
    if key in cache:
        return cache[key]
    scene = _scene_for(scenes, point.tessellation)
    fkey = _features_key(scenes, point, settings)
    _compile(scene, fkey, settings, compiled)
    t0 = time.perf_counter()
    film = render(scene, settings)
    first = time.perf_counter() - t0
    if first < MIN_BURST_SECONDS:
        first = _time_burst(scene, settings)
    beauty = film.beauty
    if settings.denoise:  # the denoise knob: the error of the denoised layer (alpha from the beauty)
        beauty = np.concatenate([film.aovs["denoised"], film.beauty[..., 3:]], axis=-1)
    reference = ref_beauty
    if settings.sensor is not None:  # the sensor_noise knob: the ISP image against the reference's, noise free
        beauty, reference = sensor_images(film, settings, ref_beauty)
    errors = metrics.all_errors(beauty, film.aovs, reference, ref_aovs)
    cache[key] = _Measured([first], compiled[fkey], errors, fkey, beauty)
    return cache[key]


def sensor_images(film, settings: RenderSettings, ref_beauty: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """([H, W, 4], [H, W, 4]): the film's sensor + ISP image and the reference's through the same sensor
    without noise, both decoded from 8-bit sRGB to linear [0, 1] (alpha from the beauties)."""
    from types import SimpleNamespace

    from ..sensors.camera_sensor import load_sensor, simulate

    sensor, isp = load_sensor(settings.sensor)
    ref_film = SimpleNamespace(beauty=np.asarray(ref_beauty, np.float32), metadata=dict(film.metadata))
    ref_isp = simulate(ref_film, sensor, isp, seed=settings.seed, noise=False).isp

    def linear(srgb8: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        c = srgb8.astype(np.float64) / 255.0
        lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
        return np.concatenate([lin, alpha[..., None]], axis=-1).astype(np.float32)

    return linear(film.isp, film.beauty[..., 3]), linear(ref_isp, np.asarray(ref_beauty)[..., 3])


def _row(point: Point, settings: RenderSettings, m: _Measured) -> CostRow:
    return CostRow(
        knob=point.knob, value=point.value, integrator=settings.integrator.value, spp=settings.spp,
        tessellation=point.tessellation, settings=settings_dict(settings),
        wall_s=statistics.median(m.walls), wall_min_s=min(m.walls), repeats=len(m.walls), compile_s=m.compile_s,
        baseline=point.baseline, cli=point.tessellation is None, **m.errors,
    )
