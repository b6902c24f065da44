"""The one harness of ``tools/``: repository paths, timing, pairing against a peer, stage builders, options.

Every script in ``tools/`` starts with ``import harness`` (``python tools/X.py`` puts ``tools/`` on
``sys.path``); importing it puts this checkout's root first on ``sys.path`` once, so the
``import warp_rt`` that follows is this tree's, whatever is installed.  It imports nothing heavy
(no warp, no pxr): ``python tools/X.py --help`` stays instant.

* Paths: :data:`ROOT`, :data:`STAGES`, :data:`TESTS`, :data:`ASSETS` (the shared USD assets),
  :func:`scratch` (a scratch folder), :func:`tests_module` (a helper that lives beside the tests),
  :func:`child_env` (the environment of a child process that imports this checkout).
* Timing: :func:`time_it` (``repeats`` calls after ``warmup`` untimed ones: min, median, all),
  :func:`once` (one call), :func:`interleaved` (variants run A, B, A, B, ... so machine noise hits all alike; optionally
  pinned to CPUs), :func:`timed_run` (one subprocess), :func:`load_line`, :func:`rss_bytes`.
* Reports: :class:`Report` prints medians, minima and the ratio of each row to a named peer.
* Options: :func:`arg_parser` gives every script ``--repeats``, ``--quick`` and ``--json OUT``;
  :func:`apply_quick` and :func:`finish` do what they mean the same way everywhere.
* Stage builders: :func:`bumpy_sphere`, :func:`pinhole_rays`, :func:`quad_prototype`,
  :func:`mesh_prototype`, :func:`pinhole_camera`, :func:`instances_scene`, :func:`grid_placements`,
  :func:`sphere_lights` (host ``warp_rt.Scene`` objects, no USD).
"""

from __future__ import annotations

import importlib.util
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TOOLS = ROOT / "tools"
STAGES = ROOT / "stages"
TESTS = ROOT / "tests"
DOCS = ROOT / "docs"


def _assets_dir() -> Path:
    """The shared USD assets: ``$WARP_RT_ASSETS``, else ``shared/usd_assets`` in or beside the checkout."""
    if os.environ.get("WARP_RT_ASSETS"):
        return Path(os.environ["WARP_RT_ASSETS"])
    for candidate in (ROOT / "shared" / "usd_assets", ROOT.parent / "shared" / "usd_assets",
                      ROOT.parents[1] / "shared" / "usd_assets"):
        if candidate.is_dir():
            return candidate
    return ROOT.parent / "shared" / "usd_assets"


ASSETS = _assets_dir()

if sys.path[:1] != [str(ROOT)]:  # this checkout's warp_rt before any installed one, once
    sys.path[:] = [str(ROOT)] + [p for p in sys.path if p != str(ROOT)]


def scratch(name: str) -> Path:
    """A fresh scratch folder ``<tmp>/warp_rt_tools/<name>_XXXX`` (the caller removes it when it wants)."""
    base = Path(os.environ.get("WARP_RT_SCRATCH", tempfile.gettempdir())) / "warp_rt_tools"
    base.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f"{name}_", dir=base))


def tests_module(name: str):
    """Import a helper module that lives beside the tests (``tests/<name>.py``), without ``tests/`` on sys.path."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, TESTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def child_env(tree: Path | str = ROOT, **extra: str) -> dict[str, str]:
    """The environment of a child process that imports ``tree``'s warp_rt (first on PYTHONPATH)."""
    path = os.environ.get("PYTHONPATH", "")
    return dict(os.environ, PYTHONPATH=str(tree) + (os.pathsep + path if path else ""), **extra)

from .options import apply_quick, arg_parser, common_options, finish, write_json
from .report import Report, ratio
from .stages import (
    BUMP_AMPLITUDE,
    bumpy_sphere,
    grid_placements,
    instances_scene,
    mesh_prototype,
    pinhole_camera,
    pinhole_rays,
    quad_prototype,
    sphere_lights,
    translate,
)
from .timing import (
    Timing,
    cpu_count,
    interleaved,
    load_line,
    machine,
    once,
    parse_cpus,
    peak_rss_bytes,
    pinned,
    rss_bytes,
    time_it,
    timed_run,
)

__all__ = [
    "ASSETS",
    "BUMP_AMPLITUDE",
    "DOCS",
    "ROOT",
    "STAGES",
    "TESTS",
    "TOOLS",
    "Report",
    "Timing",
    "apply_quick",
    "arg_parser",
    "bumpy_sphere",
    "child_env",
    "common_options",
    "cpu_count",
    "finish",
    "grid_placements",
    "instances_scene",
    "interleaved",
    "load_line",
    "machine",
    "mesh_prototype",
    "once",
    "parse_cpus",
    "peak_rss_bytes",
    "pinhole_camera",
    "pinhole_rays",
    "pinned",
    "quad_prototype",
    "ratio",
    "rss_bytes",
    "scratch",
    "sphere_lights",
    "tests_module",
    "time_it",
    "timed_run",
    "translate",
    "write_json",
]
