"""What accuracy costs in time: the cost study, its table and plots, and the settings advisor.

Python API (the same study as ``warp-rt cost``)::

    import warp_rt, warp_rt.cost
    scene = warp_rt.load_stage("stages/cornell_box.usda")
    table = warp_rt.cost.study(scene)                  # CostTable: one CostRow per configuration
    advice = warp_rt.cost.advise(table, target_error=0.05)
    print(advice.command)                               # the warp-rt render line that meets it
    warp_rt.cost.write_outputs(table, "cost_out", scene=scene)

Needs the optional packages of ``pip install warp_rt[cost]`` (matplotlib, flip-evaluator).
"""

from __future__ import annotations

from .advisor import Advice, advise, command_line
from .equal_time import EqualTimeRender, equal_time_renders
from .knobs import KNOBS, Point, sweep_points
from .report import write_outputs
from .study import study
from .table import CostRow, CostTable

__all__ = [
    "KNOBS",
    "Advice",
    "CostRow",
    "CostTable",
    "EqualTimeRender",
    "Point",
    "advise",
    "command_line",
    "equal_time_renders",
    "study",
    "sweep_points",
    "write_outputs",
]
