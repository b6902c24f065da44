"""The cost table: one row per swept configuration, with its time and its error; CSV, Markdown, JSON.

A :class:`CostTable` holds the rows, what the reference was, and the reference image
itself (``reference_beauty``, not serialised) so that a notebook or a test can
compare its own renders with it.
"""

from __future__ import annotations

import csv
import io
import json
import math
import statistics
from dataclasses import asdict, dataclass, field, fields

import numpy as np

#: Columns of table.csv / table.md, in order (``settings`` is a JSON object in the CSV).
COLUMNS = (
    "knob", "value", "integrator", "spp", "tessellation", "wall_s", "wall_min_s", "repeats", "compile_s",
    "rmse", "rel_rmse", "flip", "depth_rmse", "coverage_err", "normal_err_deg", "same_kernel_as_base",
    "baseline", "settings",
)
#: Metrics the advisor and the plots accept.
ERROR_METRICS = ("rel_rmse", "rmse", "flip")


@dataclass
class CostRow:
    """One configuration: what it was, what it cost, how far it is from the reference.

    Attributes:
        knob, value: the knob swept and its value (see warp_rt.cost.knobs).
        integrator, spp: from the settings, for reading the table.
        tessellation: None (analytic shapes) or the tessellate_analytic level.
        settings: RenderSettings fields that differ from their defaults (width, height, camera
            included), JSON-able: what ``RenderSettings(**settings)`` renders.
        wall_s: median over ``repeats`` timing passes of the wall time [s] of one render
            (kernel compile excluded; a fast render's sample is the mean of a short burst).
        wall_min_s: the fastest sample [s].
        repeats: timing samples (passes) taken.
        compile_s: wall time [s] of the first, tiny render of this kernel configuration in this
            process: kernel compile (or Warp's on-disk cache load) plus device-scene build.
        rmse, rel_rmse, flip: beauty errors (warp_rt.cost.metrics).
        depth_rmse [scene units], coverage_err [fraction], normal_err_deg [deg]: AOV errors.
        same_kernel_as_base: the kernel Features equal those of the knob's baseline point
            (a knob that changes no kernel code can only change the image through arguments).
        baseline: the knob's base setting.
        cli: whether ``warp-rt render`` can express the settings (tessellation cannot).
    """

    knob: str
    value: str
    integrator: str
    spp: int
    tessellation: int | None
    settings: dict
    wall_s: float
    wall_min_s: float
    repeats: int
    compile_s: float
    rmse: float
    rel_rmse: float
    flip: float
    depth_rmse: float | None = None
    coverage_err: float | None = None
    normal_err_deg: float | None = None
    same_kernel_as_base: bool = True
    baseline: bool = False
    cli: bool = True

    def as_dict(self) -> dict:
        return {k: _json_number(v) for k, v in asdict(self).items()}


def _json_number(v):
    """NaN and infinities -> None (JSON has neither); numpy scalars -> Python."""
    if isinstance(v, (np.floating, np.integer)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


@dataclass
class CostTable:
    """The result of :func:`warp_rt.cost.study`.

    Attributes:
        rows: one per swept configuration, in sweep order.
        stage: stage file of the scene.
        width, height: image size [px] of every render.
        camera: camera prim path (None: the renderer's default choice).
        reference: how the reference was made: {"source": "rendered" or an EXR path, "spp", "seed",
            "wall_s", "rel_error" (its own estimated relative noise, the floor under every rel_rmse)}.
        skipped: points left out (the time budget ran out), as {"knob", "value", "reason"}.
        reference_beauty: [H, W, 4] float32 reference image (not serialised).
        reference_aovs: its distance_to_camera / normals AOVs (not serialised).
    """

    rows: list[CostRow]
    stage: str
    width: int
    height: int
    camera: str | None
    reference: dict
    skipped: list[dict] = field(default_factory=list)
    reference_beauty: np.ndarray | None = field(default=None, repr=False)
    reference_aovs: dict = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self):
        return iter(self.rows)

    def knob(self, name: str) -> list[CostRow]:
        """Rows of one knob (as named in the table, e.g. "spp x sampler")."""
        return [r for r in self.rows if r.knob == name]

    def find(self, knob: str, value: str) -> CostRow:
        """The row of ``knob`` with ``value``; KeyError if none."""
        for r in self.rows:
            if r.knob == knob and r.value == value:
                return r
        raise KeyError(f"no row {knob} = {value}")

    def distinct(self, rows: list[int] | None = None) -> list[tuple[int, float]]:
        """One (row index, wall time [s]) per distinct image among ``rows`` (default all).

        Rows whose errors are all equal rendered the same pixels (a setting that changes
        nothing, such as Schlick Fresnel without glass, or a knob's baseline listed under
        several knobs): they differ only in timing noise.  The row with the fewest
        non-default settings speaks for the group, with the group's median wall time.
        """
        groups: dict[tuple, list[int]] = {}
        for i in range(len(self.rows)) if rows is None else rows:
            r = self.rows[i]
            groups.setdefault((r.integrator, r.spp, r.tessellation, r.rmse, r.rel_rmse, r.flip), []).append(i)
        return [
            (min(group, key=lambda i: (len(self.rows[i].settings), not self.rows[i].baseline, i)),
             statistics.median(self.rows[i].wall_s for i in group))
            for group in groups.values()
        ]

    def pareto(self, metric: str = "rel_rmse") -> list[int]:
        """Indices of distinct images no other beats in both wall time and ``metric``, fastest first."""
        ok = [i for i, r in enumerate(self.rows) if _finite(getattr(r, metric))]
        order = sorted(self.distinct(ok), key=lambda c: (c[1], getattr(self.rows[c[0]], metric)))
        front, best = [], math.inf
        for i, _ in order:
            e = getattr(self.rows[i], metric)
            if e < best:
                front.append(i)
                best = e
        return front

    # -- serialisation ------------------------------------------------------------

    def to_json(self) -> dict:
        """Everything but the images, JSON-able."""
        return {
            "stage": self.stage, "width": self.width, "height": self.height, "camera": self.camera,
            "reference": {k: _json_number(v) for k, v in self.reference.items()},
            "units": {"wall_s": "s", "compile_s": "s", "rmse": "linear radiance", "rel_rmse": "fraction of mean luminance",
                      "flip": "mean HDR-FLIP in [0, 1]", "depth_rmse": "scene units", "coverage_err": "fraction of pixels",
                      "normal_err_deg": "degrees"},
            "rows": [r.as_dict() for r in self.rows],
            "pareto_rel_rmse": self.pareto("rel_rmse"),
            "skipped": self.skipped,
        }

    def to_csv(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(COLUMNS)
        for r in self.rows:
            d = r.as_dict()
            writer.writerow([json.dumps(d[c], sort_keys=True) if c == "settings" else _csv_cell(d[c]) for c in COLUMNS])
        return buf.getvalue()

    def to_markdown(self) -> str:
        shown = ("knob", "value", "wall_s", "compile_s", "rel_rmse", "rmse", "flip", "depth_rmse", "normal_err_deg")
        lines = [
            (f"Stage `{self.stage}`, {self.width} x {self.height} px; reference: {self.reference.get('source')} "
             f"({self.reference.get('spp')} spp, own relative noise {_fmt(self.reference.get('rel_error'))})."),
            "",
            "| " + " | ".join(shown) + " |",
            "|" + "|".join("---" for _ in shown) + "|",
        ]
        front = set(self.pareto("rel_rmse"))
        for i, r in enumerate(self.rows):
            d = r.as_dict()
            cells = [_fmt(d[c]) for c in shown]
            if i in front:
                cells[1] = f"**{cells[1]}**"
            lines.append("| " + " | ".join(cells) + " |")
        lines += ["", ("Bold: on the Pareto front of wall time against rel_rmse (rows that rendered the same image "
                       "count once). Times in seconds, median of timing passes, compile apart; rel_rmse is "
                       "luminance RMSE / mean reference luminance.")]
        return "\n".join(lines) + "\n"

    @staticmethod
    def row_fields() -> tuple[str, ...]:
        return tuple(f.name for f in fields(CostRow))


def _finite(v) -> bool:
    return v is not None and isinstance(v, (int, float)) and math.isfinite(v)


def _csv_cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)
