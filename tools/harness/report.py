"""Reports: a table of medians and minima with each row's ratio to a named peer."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import Any

from .timing import Timing


def ratio(value: float, peer: float, kind: str = "time") -> float:
    """``value / peer`` for ``kind="time"`` (> 1: slower than the peer), ``peer / value`` for ``"speedup"``."""
    if kind not in ("time", "speedup"):
        raise ValueError(f"ratio kind {kind!r}: expected 'time' or 'speedup'")
    num, den = (value, peer) if kind == "time" else (peer, value)
    return num / den if den else float("nan")


@dataclass
class Report:
    """A table of timed rows: each row's median and minimum and its ratio to the ``peer`` row.

    Args:
        title: printed above the table.
        peer: the row the ratios are against (default: the first row added).
        kind: ``"time"`` (ratio = row / peer) or ``"speedup"`` (ratio = peer / row).
        unit: ``"s"`` or ``"ms"`` (what the times are printed in).
    """

    title: str
    peer: str | None = None
    kind: str = "time"
    unit: str = "s"
    rows: dict[str, dict] = field(default_factory=dict)

    def add(self, name: str, timing: Timing | float, **extra: Any) -> None:
        """A row: a Timing (or one number of seconds) and extra columns printed after the ratio."""
        if not isinstance(timing, Timing):
            timing = Timing([float(timing)])
        self.peer = self.peer or name
        self.rows[name] = {"timing": timing, "extra": extra}

    def ratio(self, name: str, stat: str = "median") -> float:
        """The row's ``stat`` ("median" or "min") against the peer's, as ``kind`` says."""
        return ratio(getattr(self.rows[name]["timing"], stat), getattr(self.rows[self.peer]["timing"], stat), self.kind)

    def lines(self) -> list[str]:
        """The printed table, line by line."""
        scale = 1e3 if self.unit == "ms" else 1.0
        width = max([len(n) for n in self.rows] + [8])
        label = ("vs " if self.kind == "time" else "speedup vs ") + (self.peer or "")
        head = f"{'':{width}} {'median':>10} {'min':>10} {label + ' (median / min)':>26}"
        extra_keys = list(dict.fromkeys(k for r in self.rows.values() for k in r["extra"]))
        head += "".join(f" {k:>12}" for k in extra_keys)
        out = [self.title, head]
        for name, row in self.rows.items():
            t = row["timing"]
            cells = "".join(f" {_cell(row['extra'].get(k, '')):>12}" for k in extra_keys)
            ratios = f"{self.ratio(name):.2f}x / {self.ratio(name, 'min'):.2f}x"
            out.append(f"{name:{width}} {t.median * scale:>8.4f} {self.unit:<1} {t.min * scale:>8.4f} {self.unit:<1} "
                       f"{ratios:>26}{cells}")
        return out

    def print(self, file=None) -> None:
        print("\n".join(self.lines()), file=file or sys.stdout, flush=True)

    def as_dict(self) -> dict:
        return {"title": self.title, "peer": self.peer, "ratio": self.kind, "rows": {
            name: {**row["timing"].as_dict(), "ratio_median": self.ratio(name), "ratio_min": self.ratio(name, "min"),
                   **row["extra"]}
            for name, row in self.rows.items()}}


def _cell(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)
