"""Every ``warp-rt`` command: argument parsing and the one-line errors, nothing else.

``main`` (warp_rt.cli.commands.main) dispatches to the commands (``run``: the console script, main and the
process's end); ``lidar`` and ``dataset`` have their own modules here,
``info`` and ``warmup`` the text report and the ahead-of-time compile.  The work itself lives in the
applications (warp_rt.sensors, warp_rt.datasets, warp_rt.cost, warp_rt.debug) and the render core.
"""

from .commands import main, run

__all__ = ["main", "run"]
