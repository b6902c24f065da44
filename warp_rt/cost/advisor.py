"""The settings advisor: the cheapest row that meets an error target, or the most accurate within a time.

Only rows ``warp-rt render`` can express are candidates (tessellated shapes are not a
render option), and the answer carries the command line that renders them.  The
error is the study's ``rel_rmse`` by default: luminance RMSE over the reference's mean
luminance, the same measure as ``warp-rt render --target-error`` estimates.
"""

from __future__ import annotations

import math
import shlex
from dataclasses import dataclass

from ..core.errors import SettingsError
from .table import ERROR_METRICS, CostRow, CostTable

#: RenderSettings field -> how ``warp-rt render`` spells it (flag, kind); "neg" flags are
#: store-true switches for a False value.
CLI_FLAGS: dict[str, tuple[str, str]] = {
    "width": ("--width", "value"),
    "height": ("--height", "value"),
    "camera": ("--camera", "value"),
    "integrator": ("--integrator", "value"),
    "spp": ("--spp", "value"),
    "max_depth": ("--max-depth", "value"),
    "seed": ("--seed", "value"),
    "shadow_samples": ("--shadow-samples", "value"),
    "glossy_samples": ("--glossy-samples", "value"),
    "min_weight": ("--min-weight", "value"),
    "fresnel": ("--fresnel", "value"),
    "sampler": ("--sampler", "value"),
    "shadows": ("--no-shadows", "neg"),
    "reflection": ("--no-reflection", "neg"),
    "refraction": ("--no-refraction", "neg"),
    "glossy": ("--no-glossy", "neg"),
    "russian_roulette": ("--no-russian-roulette", "neg"),
    "dof": ("--no-dof", "neg"),
    "denoise": ("--denoise", "pos"),
    "motion_blur": ("--no-motion-blur", "neg"),
    "sensor": ("--sensor", "value"),
    "sensor_noise": ("--no-noise", "neg"),
}


#: Errors within this fraction of each other count as equal when choosing the most accurate
#: settings in a time budget: a study's errors carry a few per cent of Monte Carlo noise of
#: their own (the reference's, the seed's), so a smaller difference is not a reason to pay more.
ERROR_TIE = 0.02


@dataclass(frozen=True)
class Advice:
    """What the advisor chose.

    Attributes:
        row: the chosen CostRow.
        index: its index in ``table.rows``.
        wall_s: its median wall time [s] (of all rows that rendered the same image).
        settings: RenderSettings keyword arguments that render it.
        command: the ``warp-rt render`` command line.
        reason: one line: what was asked, what the row achieves.
    """

    row: CostRow
    index: int
    wall_s: float
    settings: dict
    command: str
    reason: str


def command_line(stage: str, settings: dict, output: str = "out.exr") -> str:
    """The ``warp-rt render`` command for a row's settings dict."""
    args = ["warp-rt", "render", stage, "-o", output]
    for name, value in settings.items():
        if name not in CLI_FLAGS:
            raise SettingsError(f"setting {name} has no warp-rt render option")
        flag, kind = CLI_FLAGS[name]
        if kind == "neg":
            if not value:
                args.append(flag)
        elif kind == "pos":
            if value:
                args.append(flag)
        else:
            args += [flag, f"{value:g}" if isinstance(value, float) else str(value)]
    return shlex.join(args)


def advise(
    table: CostTable, target_error: float | None = None, time_budget: float | None = None, metric: str = "rel_rmse"
) -> Advice | None:
    """Choose settings from a study.

    Args:
        table: a CostTable from warp_rt.cost.study.
        target_error: pick the fastest row (median wall time) whose ``metric`` <= this.
        time_budget: pick the row with the lowest ``metric`` whose wall time [s] <= this (errors
            within ERROR_TIE of the lowest count as equal; the fastest of those is chosen).
            With both, the fastest row meeting the target within the budget.
        metric: one of rel_rmse (default), rmse, flip.

    Returns:
        The Advice, or None when no row qualifies.

    Raises:
        SettingsError: neither target nor budget given, or a bad metric/value.
    """
    if metric not in ERROR_METRICS:
        raise SettingsError(f"metric must be one of {', '.join(ERROR_METRICS)}, got {metric!r}")
    if target_error is None and time_budget is None:
        raise SettingsError("give --target-error or --time-budget to the advisor")
    for name, value in (("--target-error", target_error), ("--time-budget", time_budget)):
        if value is not None and not (isinstance(value, (int, float)) and value > 0 and math.isfinite(value)):
            raise SettingsError(f"{name} must be a positive number, got {value!r}")
    # sensor rows measure the ISP image against another reference (the knob's own comparison): not advised
    eligible = [i for i, r in enumerate(table.rows)
                if r.cli and _finite(getattr(r, metric)) and r.settings.get("sensor") is None]
    candidates = [(table.rows[i], i, wall) for i, wall in table.distinct(eligible)]
    if time_budget is not None:
        candidates = [c for c in candidates if c[2] <= time_budget]
    if target_error is not None:
        candidates = [c for c in candidates if getattr(c[0], metric) <= target_error]
        best = min(candidates, key=lambda c: (c[2], getattr(c[0], metric)), default=None)
    elif candidates:
        # the most accurate, where errors within ERROR_TIE of the best count as equal: then the fastest
        least = min(getattr(c[0], metric) for c in candidates)
        tied = [c for c in candidates if getattr(c[0], metric) <= least * (1.0 + ERROR_TIE)]
        best = min(tied, key=lambda c: (c[2], getattr(c[0], metric)))
    else:
        best = None
    if best is None:
        return None
    chosen, index, wall = best
    asked = " and ".join(
        part for part in (
            f"{metric} <= {target_error:g}" if target_error is not None else "",
            f"wall time <= {time_budget:g} s" if time_budget is not None else "",
        ) if part
    )
    reason = (f"{'cheapest' if target_error is not None else 'most accurate'} settings with {asked}: "
              f"{chosen.knob} = {chosen.value}, {metric} {getattr(chosen, metric):.3g} in {wall:.3g} s")
    if chosen.settings.get("denoise"):
        reason += ("; denoised with Open Image Denoise: biased (it blurs detail the albedo/normal guides do not show, "
                   "the error no longer falls as 1/sqrt(spp)); the EXR keeps the unbiased noisy beauty")
    return Advice(chosen, index, wall, dict(chosen.settings),
                  command_line(table.stage, chosen.settings), reason)


def _finite(v) -> bool:
    return v is not None and math.isfinite(v)
