"""Renders at equal time: each chosen configuration gets the samples per pixel that fit one wall time.

The time per sample of a configuration comes from the study's rows: a straight line
``wall = a + b * spp`` through the rows that differ from it only in spp (the spp
sweep), else ``wall / spp`` of its one row.  The image of each is then rendered,
timed once and compared with the reference, so the strip shows what the same time
buys with each choice.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..sensors.camera_sensor import render_with_sensor as render  # the Film, then the camera sensor if any
from ..core.scene import Scene
from ..core.settings import RenderSettings
from . import metrics
from .table import CostRow, CostTable

#: (label, knob, value) of the rows compared at equal time, when the study has them.
DEFAULT_CONFIGS = (
    ("raycast", "integrator x max_depth", "raycast"),
    ("whitted", "integrator x max_depth", "whitted depth 8"),
    ("path sobol", "spp x sampler", "16 sobol"),
    ("path independent", "spp x sampler", "16 independent"),
    ("path no roulette", "russian_roulette", "off"),
    ("path depth 3", "integrator x max_depth", "path depth 3"),
)
#: The equal time, when not given: that of this row (the 64-spp Sobol path tracer)...
DEFAULT_TIME_ROW = ("spp x sampler", "64 sobol")
#: ... else this many times the base path tracer's.
DEFAULT_TIME_FACTOR = 4.0


@dataclass
class EqualTimeRender:
    """One panel of the strip: what ran, for how long, how far from the reference."""

    label: str
    settings: dict
    spp: int
    wall_s: float
    rel_rmse: float
    flip: float
    beauty: np.ndarray  # [H, W, 4] float32

    def as_dict(self) -> dict:
        return {"label": self.label, "settings": self.settings, "spp": self.spp, "wall_s": self.wall_s,
                "rel_rmse": self.rel_rmse, "flip": self.flip}


def _same_but_spp(a: dict, b: dict) -> bool:
    return {k: v for k, v in a.items() if k != "spp"} == {k: v for k, v in b.items() if k != "spp"}


def spp_for_time(table: CostTable, row: CostRow, seconds: float) -> int:
    """Samples per pixel of ``row``'s settings that take about ``seconds`` (at least 1)."""
    family = [r for r in table.rows if r.tessellation == row.tessellation and _same_but_spp(r.settings, row.settings)]
    spps = np.array(sorted({r.spp for r in family}), float)
    if len(spps) >= 2:
        walls = np.array([min(r.wall_s for r in family if r.spp == s) for s in spps])
        slope, intercept = np.polyfit(spps, walls, 1)
        if slope > 0.0:
            return max(1, int((seconds - max(intercept, 0.0)) / slope))
    return max(1, int(seconds * row.spp / max(row.wall_s, 1e-9)))


def equal_time_renders(
    table: CostTable, scene: Scene, seconds: float | None = None, configs=DEFAULT_CONFIGS
) -> tuple[float, list[EqualTimeRender]]:
    """Render each config of ``configs`` found in ``table`` with the spp that fits ``seconds``.

    Args:
        table: the study (its rows give the cost per sample; its reference the error).
        scene: the scene the study ran on.
        seconds: the common wall time [s]; None: DEFAULT_TIME_ROW's, else DEFAULT_TIME_FACTOR x
            the base path tracer's.
        configs: (label, knob, value) triples naming rows of the table.

    Returns:
        (the wall time aimed at [s], one EqualTimeRender per config present).
    """
    present = []
    for label, knob, value in configs:
        try:
            present.append((label, table.find(knob, value)))
        except KeyError:
            continue
    if seconds is None:
        try:
            seconds = table.find(*DEFAULT_TIME_ROW).wall_s
        except KeyError:
            bases = [r.wall_s for r in table.rows if r.baseline and r.integrator == "path"]
            seconds = DEFAULT_TIME_FACTOR * (min(bases) if bases else max(r.wall_s for r in table.rows))
    out = []
    from .study import STUDY_AOVS

    for label, row in present:
        spp = spp_for_time(table, row, seconds)
        settings = {**row.settings, "spp": spp}
        t0 = time.perf_counter()
        film = render(scene, RenderSettings(**settings, aovs=STUDY_AOVS))
        wall = time.perf_counter() - t0
        out.append(EqualTimeRender(label, settings, spp, wall, metrics.rel_rmse(film.beauty, table.reference_beauty),
                                   metrics.flip(film.beauty, table.reference_beauty), film.beauty))
    return seconds, out
