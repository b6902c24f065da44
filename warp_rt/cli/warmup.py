"""``warp-rt warmup [STAGE ...]``: compile the common kernel variants ahead of time.

A render's kernel depends on its Features (what the scene and settings call for),
never on the resolution or the sample count, so a 4x4 render at 1 spp of a stage
compiles exactly the kernels a full render of it needs; Warp keeps them in its disk
cache, and the real render then starts at once.  Without a stage it warms the
bundled Cornell box (the README's command) when the checkout has ``stages/``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..core.errors import WarpRtError

#: Integrators warmed unless --integrator is given: the default one and the README's.
DEFAULT_INTEGRATORS = ("raycast", "path")
#: The stage warmed when none is named (the README's render command uses it).
BUNDLED_STAGE = Path(__file__).resolve().parent.parent / "stages" / "cornell_box.usda"


def add_parser(sub) -> None:
    """Register the ``warmup`` subcommand on the CLI's subparsers."""
    from ..core.settings import Integrator

    w = sub.add_parser("warmup", help="compile the kernels of stages ahead of time (first run only)")
    w.add_argument("stage", nargs="*", help="USD stages (default: the bundled Cornell box)")
    w.add_argument("--integrator", action="append", choices=[i.value for i in Integrator], default=None,
                   help=f"integrator to compile for (repeat; default {', '.join(DEFAULT_INTEGRATORS)})")
    w.add_argument("--aov", default="all", help="AOVs the renders will ask for (default all, as render)")
    from .options import add_device_options

    add_device_options(w, threads=False)


def warmup(stages: list[str], integrators: tuple[str, ...], aovs: tuple[str, ...], device: str) -> list[tuple[str, str, float]]:
    """Compile (or load) the kernels of each (stage, integrator); returns (stage, integrator, seconds) rows."""
    from .. import load_stage, render
    from ..core.settings import RenderSettings

    rows = []
    for path in stages:
        scene = load_stage(path)
        for integrator in integrators:
            settings = RenderSettings(width=4, height=4, spp=1, integrator=integrator, aovs=aovs, device=device)
            start = time.perf_counter()
            render(scene, settings)
            rows.append((path, integrator, time.perf_counter() - start))
    return rows


def cmd_warmup(args) -> int:
    """CLI handler: one line per (stage, integrator) with the seconds it took."""
    from ..core.settings import parse_aov_list

    stages = list(args.stage)
    if not stages:
        if not BUNDLED_STAGE.exists():
            raise WarpRtError("warmup: no STAGE given and the bundled stages/cornell_box.usda is not here")
        stages = [str(BUNDLED_STAGE)]
    integrators = tuple(args.integrator or DEFAULT_INTEGRATORS)
    for path, integrator, seconds in warmup(stages, integrators, parse_aov_list(args.aov), args.device):
        print(f"warmed {path} --integrator {integrator}: {seconds:.2f} s", file=sys.stdout)
    return 0
