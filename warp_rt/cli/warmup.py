"""``warp-rt warmup [STAGE ...]``: compile the common kernel variants ahead of time.

A render's kernel depends on its Features (what the scene and settings call for),
never on the resolution or the sample count, so a 4x4 render at 1 spp of a stage
compiles exactly the kernels a full render of it needs; Warp keeps them in its disk
cache, and the real render then starts at once.  Without a stage it warms the
bundled Cornell box (the README's render command) and the README's lidar scan of
``stages/lidar_demo.usda`` when the checkout has ``stages/``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..core.errors import WarpRtError

#: Integrators warmed unless --integrator is given: the default one and the README's.
DEFAULT_INTEGRATORS = ("raycast", "path")
#: The stage warmed when none is named (the README's render command uses it): the checkout's stages/
#: (warp_rt/cli/warmup.py -> the repository root; an editable install, as the README's, has it).
BUNDLED_STAGE = Path(__file__).resolve().parents[2] / "stages" / "cornell_box.usda"
#: The README's lidar command, also warmed when no stage is named: stage, sensor prim, preset, time code.
BUNDLED_LIDAR = (BUNDLED_STAGE.parent / "lidar_demo.usda", "/World/Car/Lidar", "ouster_os1_32", 12.0)


def warm_lidar(stage: Path, sensor: str, preset: str, time_code: float, device: str) -> float:
    """One scan of ``warp-rt lidar STAGE --sensor SENSOR --preset PRESET --time T`` (the command's other
    options at their defaults): its kernels compiled or loaded; returns the seconds it took."""
    from ..sensors.lidar import LidarSettings, scan_frame
    from ..usd import load_stage

    start = time.perf_counter()
    settings = LidarSettings(preset=preset, time=time_code, device=device).validate()
    scan_frame(load_stage(str(stage), time=time_code), sensor, settings, 0)
    return time.perf_counter() - start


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


def warmup(stages: list[str], integrators: tuple[str, ...], aovs: tuple[str, ...],
           device: str) -> tuple[float, list[tuple[str, str, float]]]:
    """Compile (or load) the kernels of each (stage, integrator).

    Returns the seconds the camera kernels took to compile or load, and (stage, integrator, seconds)
    rows: the seconds of each small render after that.

    The camera kernels of all the pairs are compiled first (``compile_notice.load_kernels``: side by side
    with 4 CPUs or more); a 4x4, 1-spp render of each pair then loads whatever else its render uses.  The
    kernels are those of ``warp-rt render STAGE --integrator I`` with the render's defaults (the settings
    below differ only in size and samples, which no kernel depends on).
    """
    from .. import load_stage, render
    from ..core.settings import RenderSettings
    from ..rendering.compile_notice import load_kernels
    from ..rendering.integrators.shell import camera_kernel, camera_kernels
    from ..rendering.plan import plan_render

    jobs = []
    for path in stages:
        scene = load_stage(path)
        for integrator in integrators:
            jobs.append((path, integrator, scene,
                         RenderSettings(width=4, height=4, spp=1, integrator=integrator, aovs=aovs, device=device)))
    start = time.perf_counter()
    kernels = [k for _, _, scene, s in jobs for k in camera_kernels(camera_kernel(plan_render(scene, s).features))]
    load_kernels(kernels, device, f"{len(jobs)} camera kernel{'s' if len(jobs) > 1 else ''}")
    kernels_s = time.perf_counter() - start
    rows = []
    for path, integrator, scene, settings in jobs:
        start = time.perf_counter()
        render(scene, settings)
        rows.append((path, integrator, time.perf_counter() - start))
    return kernels_s, rows


def cmd_warmup(args) -> int:
    """CLI handler: one line per (stage, integrator) with the seconds it took."""
    from ..core.settings import parse_aov_list

    stages = list(args.stage)
    lidar = None
    if not stages:
        if not BUNDLED_STAGE.exists():
            raise WarpRtError("warmup: no STAGE given and the bundled stages/cornell_box.usda is not here")
        stages = [str(BUNDLED_STAGE)]
        lidar = BUNDLED_LIDAR if BUNDLED_LIDAR[0].exists() else None
    integrators = tuple(args.integrator or DEFAULT_INTEGRATORS)
    kernels_s, rows = warmup(stages, integrators, parse_aov_list(args.aov), args.device)
    print(f"camera kernels ready in {kernels_s:.2f} s")
    for path, integrator, seconds in rows:
        print(f"warmed {path} --integrator {integrator}: {seconds:.2f} s", file=sys.stdout)
    if lidar is not None:
        seconds = warm_lidar(*lidar, args.device)
        print(f"warmed {lidar[0]} lidar --sensor {lidar[1]} --preset {lidar[2]} --time {lidar[3]:g}: {seconds:.2f} s")
    return 0
