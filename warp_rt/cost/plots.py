"""Pictures of a cost study (matplotlib, PNG): error against time, and the equal-time crop strip."""

from __future__ import annotations

import math
import os

import numpy as np

from ..output.png import to_srgb8
from . import metrics
from .table import CostTable

#: Plot size [inches] and resolution [dpi]: a 1000 x 450 px PNG, small enough for the README.
ERROR_FIGSIZE = (10.0, 4.5)
DPI = 100
#: Knob -> marker, so knobs stay apart when printed in grey.
MARKERS = "osD^v<>PX*h"
#: Crop of the strip: this fraction of the image's width and height, about its centre.
CROP_FRACTION = 0.5
#: Each crop is enlarged this many times (nearest neighbour) so pixels stay visible.
CROP_ZOOM = 4


def _pyplot():
    mpl = metrics.require("matplotlib")
    mpl.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_error_vs_time(table: CostTable, path: str | os.PathLike, metrics_shown=("rel_rmse", "flip")) -> None:
    """Log-log error against median wall time, one panel per metric.

    Each knob has its own marker and colour; the Pareto front (no row both faster and
    more accurate) is a step line; the dashed line is the Monte Carlo rate
    error ~ time^-1/2 through the base path tracer, and the dotted horizontal line the
    reference's own relative noise (below it, rel_rmse measures the reference, not the point).
    """
    plt = _pyplot()
    from matplotlib.ticker import NullFormatter

    fig, axes = plt.subplots(1, len(metrics_shown), figsize=ERROR_FIGSIZE, dpi=DPI, squeeze=False)
    knobs = list(dict.fromkeys(r.knob for r in table.rows))
    cmap = plt.get_cmap("tab10")
    for ax, metric in zip(axes[0], metrics_shown):
        for k, knob in enumerate(knobs):
            rows = [r for r in table.knob(knob) if _positive(getattr(r, metric)) and r.wall_s > 0]
            if rows:
                ax.scatter([r.wall_s for r in rows], [getattr(r, metric) for r in rows], s=22, label=knob,
                           marker=MARKERS[k % len(MARKERS)], color=cmap(k % 10), alpha=0.8)
        walls = dict(table.distinct())  # representative row -> median wall time of its twins
        front = [i for i in table.pareto(metric) if _positive(getattr(table.rows[i], metric))]
        if front:
            xs, ys = [walls[i] for i in front], [getattr(table.rows[i], metric) for i in front]
            ax.step(xs, ys, where="post", color="k", linewidth=1.0, label="Pareto front")
            ax.scatter(xs, ys, s=60, facecolors="none", edgecolors="k", linewidths=1.0)
        anchor = _mc_anchor(table, metric)
        if anchor is not None:
            t0, e0 = anchor
            times = [r.wall_s for r in table.rows if r.wall_s > 0]
            t = np.geomspace(min(times), max(times), 20)
            ax.plot(t, e0 * np.sqrt(t0 / t), "--", color="grey", linewidth=1.0, label="error ~ 1/sqrt(time)")
        floor = table.reference.get("rel_error")
        if metric == "rel_rmse" and _positive(floor):
            ax.axhline(floor, color="grey", linestyle=":", linewidth=1.0, label="reference noise")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("median wall time [s]")
        ax.set_ylabel(metric)
        ax.grid(True, which="both", alpha=0.25)
    axes[0][-1].legend(fontsize=7, loc="best")
    fig.suptitle(f"{os.path.basename(table.stage)}, {table.width}x{table.height} px: error against time", fontsize=10)
    fig.tight_layout()
    fig.savefig(os.fspath(path), format="png")
    plt.close(fig)


def _mc_anchor(table: CostTable, metric: str) -> tuple[float, float] | None:
    """(time, error) of the base path tracer, where the Monte Carlo line is drawn through."""
    for r in table.rows:
        if r.knob == "spp x sampler" and r.baseline and _positive(getattr(r, metric)):
            return r.wall_s, getattr(r, metric)
    rows = [r for r in table.rows if r.integrator == "path" and _positive(getattr(r, metric))]
    return (rows[0].wall_s, getattr(rows[0], metric)) if rows else None


def _positive(v) -> bool:
    return v is not None and math.isfinite(v) and v > 0.0


def crop(image: np.ndarray, fraction: float = CROP_FRACTION) -> np.ndarray:
    """The central ``fraction`` x ``fraction`` window of an [H, W, C] image."""
    h, w = image.shape[:2]
    ch, cw = max(1, round(h * fraction)), max(1, round(w * fraction))
    y0, x0 = (h - ch) // 2, (w - cw) // 2
    return image[y0:y0 + ch, x0:x0 + cw]


def plot_equal_time_strip(table: CostTable, seconds: float, renders, path: str | os.PathLike) -> None:
    """The reference and each equal-time render, cropped, side by side, with spp, time and error."""
    plt = _pyplot()
    panels = [("reference", table.reference_beauty, f"{table.reference.get('spp') or '?'} spp")]
    panels += [(r.label, r.beauty, f"{r.spp} spp, {r.wall_s:.2g} s\nrel {r.rel_rmse:.3g}, FLIP {r.flip:.3g}")
               for r in renders]
    c = crop(table.reference_beauty)
    aspect = c.shape[0] / c.shape[1]
    width = 1.8 * len(panels)
    fig, axes = plt.subplots(1, len(panels), figsize=(width, 1.8 * aspect + 0.9), dpi=DPI, squeeze=False)
    for ax, (label, image, note) in zip(axes[0], panels):
        tile = to_srgb8(crop(image))
        ax.imshow(np.repeat(np.repeat(tile, CROP_ZOOM, axis=0), CROP_ZOOM, axis=1), interpolation="nearest")
        ax.set_title(f"{label}\n{note}", fontsize=7)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(f"equal time: about {seconds:.2g} s each (central crop)", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.fspath(path), format="png")
    plt.close(fig)
