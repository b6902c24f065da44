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

import argparse
import contextlib
import importlib.util
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

# ---------------------------------------------------------------------------
# Paths
# ---------------------------------------------------------------------------

ROOT = Path(__file__).resolve().parents[1]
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


# ---------------------------------------------------------------------------
# Timing
# ---------------------------------------------------------------------------


@dataclass
class Timing:
    """Seconds of the timed calls of one variant (by the chosen clock; ``wall_times`` always by the wall
    clock), and what its last call returned."""

    times: list[float]
    result: Any = None
    wall_times: list[float] = field(default_factory=list)

    @property
    def min(self) -> float:
        return min(self.times)

    @property
    def median(self) -> float:
        return statistics.median(self.times)

    @property
    def wall_median(self) -> float:
        return statistics.median(self.wall_times or self.times)

    def as_dict(self) -> dict:
        return {"min_s": self.min, "median_s": self.median, "times_s": list(self.times)}


def time_it(fn: Callable[[], Any], repeats: int = 5, warmup: int = 1, *, clock: Callable[[], float] = time.perf_counter,
            sync: Callable[[], Any] | None = None) -> Timing:
    """Time ``repeats`` calls of ``fn`` after ``warmup`` untimed ones (which compile kernels, fill caches).

    Args:
        fn: the work; its last result is kept in ``Timing.result``.
        repeats: timed calls (at least 1).
        warmup: untimed calls first.
        clock: seconds now (``time.perf_counter``; ``time.process_time`` for CPU seconds).
        sync: called after each call and inside the timing (e.g. ``wp.synchronize``).
    """
    return interleaved({"": fn}, repeats, warmup, clock=clock, sync=sync)[""]


def once(fn: Callable[[], Any]) -> tuple[float, Any]:
    """Wall seconds of one call of ``fn`` (no warm-up) and its result: for a build or a first render."""
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def interleaved(variants: Mapping[str, Callable[[], Any]], repeats: int = 5, warmup: int = 1, *,
                clock: Callable[[], float] = time.perf_counter, sync: Callable[[], Any] | None = None,
                pin: Iterable[int] | None = None) -> dict[str, Timing]:
    """Time variants in turn, A, B, A, B, ..., so slow spells of a shared machine hit every one alike.

    Each variant first runs ``warmup`` untimed times (all of A's, then all of B's), then ``repeats``
    rounds time one call of each in order.  ``pin`` runs it all on those CPUs (os.sched_setaffinity).
    """
    results: dict[str, Any] = {}
    times: dict[str, list[float]] = {name: [] for name in variants}
    walls: dict[str, list[float]] = {name: [] for name in variants}
    with pinned(pin):
        for name, fn in variants.items():
            for _ in range(warmup):
                results[name] = fn()
                if sync:
                    sync()
        for _ in range(max(1, repeats)):
            for name, fn in variants.items():
                w0, t0 = time.perf_counter(), clock()
                results[name] = fn()
                if sync:
                    sync()
                times[name].append(clock() - t0)
                walls[name].append(time.perf_counter() - w0)
    return {name: Timing(times[name], results.get(name), walls[name]) for name in variants}


def parse_cpus(text: str) -> set[int]:
    """CPU numbers of a list such as ``"0"``, ``"0,2"`` or ``"0-3"``."""
    cpus: set[int] = set()
    for part in (p.strip() for p in text.split(",") if p.strip()):
        lo, _, hi = part.partition("-")
        cpus.update(range(int(lo), int(hi or lo) + 1))
    return cpus


@contextlib.contextmanager
def pinned(cpus: Iterable[int] | None) -> Iterator[None]:
    """Run the body on ``cpus`` only (this process's affinity, restored after; child processes started
    inside inherit it).  None: no change."""
    if cpus is None or not hasattr(os, "sched_setaffinity"):
        yield
        return
    saved = os.sched_getaffinity(0)
    os.sched_setaffinity(0, set(cpus))
    try:
        yield
    finally:
        os.sched_setaffinity(0, saved)


def timed_run(cmd: Sequence[str], **kwargs: Any) -> tuple[float, subprocess.CompletedProcess]:
    """Wall seconds of one child process (``subprocess.run(cmd, **kwargs)``) and its result."""
    t0 = time.perf_counter()
    proc = subprocess.run(list(cmd), check=kwargs.pop("check", False), **kwargs)
    return time.perf_counter() - t0, proc


def cpu_count() -> int:
    """CPUs this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def load_line() -> str:
    """``load average 1.02 0.97 0.88, 2 CPUs``: printed at the start and end of every benchmark."""
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f}, {cpu_count()} CPUs"


def machine() -> dict:
    """What a JSON result records about the machine."""
    import platform

    return {"python": platform.python_version(), "platform": platform.platform(), "cpus": cpu_count(),
            "load_average": list(os.getloadavg())}


def rss_bytes() -> int | None:
    """Resident set size now [bytes] (Linux /proc), or None where unavailable."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


def peak_rss_bytes() -> int:
    """High-water mark of this process's resident set [bytes] (ru_maxrss: KiB on Linux, bytes on macOS)."""
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak if sys.platform == "darwin" else peak * 1024)


# ---------------------------------------------------------------------------
# Reports
# ---------------------------------------------------------------------------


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


# ---------------------------------------------------------------------------
# Options
# ---------------------------------------------------------------------------


def common_options(repeats: int = 5, *, repeat_aliases: Sequence[str] = (),
                   json_aliases: Sequence[str] = ()) -> argparse.ArgumentParser:
    """The options every script takes: ``--repeats N``, ``--quick``, ``--json OUT`` (an argparse parent)."""
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("harness options (every tools/ script)")
    g.add_argument("--repeats", *repeat_aliases, dest="repeats", type=_positive, default=None,
                   help=f"timed runs per variant; medians quoted (default {repeats}; 1 with --quick)")
    p.set_defaults(_default_repeats=repeats)
    g.add_argument("--quick", action="store_true", help="tiny sizes, one repeat: a smoke test, not a benchmark")
    g.add_argument("--json", *json_aliases, dest="json", metavar="OUT", default=None,
                   help="also write the numbers as JSON to OUT")
    return p


class _Parser(argparse.ArgumentParser):
    """Fills ``--repeats`` after parsing: as given, else 1 with ``--quick``, else the script's default."""

    def parse_known_args(self, args=None, namespace=None):
        ns, rest = super().parse_known_args(args, namespace)
        if hasattr(ns, "_default_repeats"):
            default = ns.__dict__.pop("_default_repeats")
            if ns.repeats is None:
                ns.repeats = 1 if ns.quick else default
        return ns, rest


def arg_parser(doc: str | None, repeats: int = 5, *, repeat_aliases: Sequence[str] = (),
               json_aliases: Sequence[str] = ()) -> argparse.ArgumentParser:
    """An ArgumentParser described by the script's docstring (first paragraph) with :func:`common_options`."""
    text = (doc or "").strip()
    return _Parser(
        description=text.split("\n\n")[0], epilog="\n\n".join(text.split("\n\n")[1:]) or None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        parents=[common_options(repeats, repeat_aliases=repeat_aliases, json_aliases=json_aliases)])


def _positive(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text}")
    return value


def apply_quick(args: argparse.Namespace, **small: Any) -> argparse.Namespace:
    """With ``--quick``: the ``small`` values (``apply_quick(args, width=16, height=12)``); the parser has
    already made ``--repeats`` 1 unless it was given."""
    if getattr(args, "quick", False):
        for name, value in small.items():
            setattr(args, name, value)
    return args


def write_json(path: str | os.PathLike, data: Any) -> None:
    """``data`` (with the machine's description added) as indented JSON, written atomically."""
    from warp_rt.output.atomic import atomic_write

    payload = {"machine": machine(), **data} if isinstance(data, dict) and "machine" not in data else data
    with atomic_write(path) as tmp:
        Path(tmp).write_text(json.dumps(payload, indent=2, default=_jsonable))


def _jsonable(value: Any) -> Any:
    if isinstance(value, Timing):
        return value.as_dict()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (np.ndarray, tuple, set)):
        return list(value.tolist() if isinstance(value, np.ndarray) else value)
    return str(value)


def finish(args: argparse.Namespace, data: Any) -> int:
    """End of a script: the load line, ``--json`` written if asked; returns 0 (the exit code)."""
    print(load_line() + " at the end")
    if getattr(args, "json", None):
        write_json(args.json, data)
        print(f"wrote {args.json}")
    return 0


# ---------------------------------------------------------------------------
# Stage builders (host Scenes, no USD)
# ---------------------------------------------------------------------------

#: Amplitude of :func:`bumpy_sphere`'s radial bumps (fraction of the radius): the BVH sees a non-trivial surface.
BUMP_AMPLITUDE = 0.03


def bumpy_sphere(target_triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """A bumpy UV sphere of radius ~1 with close to ``target_triangles`` triangles, shared vertices.

    ``n`` latitude bands and ``2n`` longitudes give ``4 n (n - 1)`` triangles (fans at the poles,
    two triangles per quad elsewhere), counter-clockwise seen from outside.

    Returns:
        points [V, 3] float32, triangles [T, 3] int32.
    """
    n = max(3, round((1.0 + math.sqrt(1.0 + target_triangles)) / 2.0))
    n_lon = 2 * n
    theta = np.pi * np.arange(1, n) / n  # interior rings, from the north pole (+Y)
    phi = 2.0 * np.pi * np.arange(n_lon) / n_lon
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    r = 1.0 + BUMP_AMPLITUDE * np.sin(7.0 * th) * np.cos(5.0 * ph)
    ring = np.stack([r * np.sin(th) * np.cos(ph), r * np.cos(th), -r * np.sin(th) * np.sin(ph)], -1)
    points = np.concatenate([[[0.0, 1.0, 0.0]], ring.reshape(-1, 3), [[0.0, -1.0, 0.0]]])
    south = len(points) - 1

    def vid(k: np.ndarray, j: np.ndarray) -> np.ndarray:  # ring k in [0, n-2], longitude j
        return 1 + k * n_lon + j % n_lon

    j = np.arange(n_lon)
    north_cap = np.stack([np.zeros(n_lon, int), vid(0, j), vid(0, j + 1)], -1)
    south_cap = np.stack([np.full(n_lon, south), vid(n - 2, j + 1), vid(n - 2, j)], -1)
    k, jj = (a.ravel() for a in np.meshgrid(np.arange(n - 2), j, indexing="ij"))
    a, b, c, d = vid(k, jj), vid(k + 1, jj), vid(k + 1, jj + 1), vid(k, jj + 1)
    triangles = np.concatenate([north_cap, np.stack([a, b, c], -1), np.stack([a, c, d], -1), south_cap]).astype(np.int32)
    p = points[triangles]  # flip any triangle whose normal points toward the centre (star-shaped mesh)
    inward = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p.mean(1)) < 0
    triangles[inward] = triangles[inward][:, [0, 2, 1]]
    return points.astype(np.float32), np.ascontiguousarray(triangles)


def pinhole_rays(width: int, height: int, eye_distance: float = 3.0,
                 vertical_fov_deg: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre rays of a pinhole camera at (0, 0, ``eye_distance``) looking down -Z, +Y up, row-major.

    Pixel (i, j) maps to camera-space (sx, sy, -1) as in warp_rt.core.camera_model.

    Returns:
        origins [W*H, 3] float32, unit directions [W*H, 3] float32.
    """
    half_y = math.tan(math.radians(vertical_fov_deg) / 2.0)
    half_x = half_y * width / height
    sx = -half_x + (np.arange(width) + 0.5) / width * 2.0 * half_x
    sy = half_y - (np.arange(height) + 0.5) / height * 2.0 * half_y
    gx, gy = np.meshgrid(sx, sy)  # [H, W]
    dirs = np.stack([gx, gy, -np.ones_like(gx)], -1).reshape(-1, 3)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    origins = np.broadcast_to([0.0, 0.0, eye_distance], dirs.shape)
    return np.ascontiguousarray(origins, np.float32), np.ascontiguousarray(dirs, np.float32)


def translate(x: float, y: float, z: float) -> np.ndarray:
    """4x4 translation matrix (column vectors)."""
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def mesh_prototype(path: str, points: np.ndarray, triangles: np.ndarray):
    """A single-material ``MeshPrototype`` (no corner normals, one-sided)."""
    from warp_rt.core.scene import MeshPrototype

    return MeshPrototype(path, np.asarray(points, np.float32), np.asarray(triangles, np.int32), None,
                         np.zeros(len(triangles), np.int32), False)


def quad_prototype(size: float, path: str = "/Floor"):
    """A ``size`` x ``size`` floor in the y = 0 plane, centred on the origin."""
    h = 0.5 * size
    points = np.array([[-h, 0, -h], [h, 0, -h], [h, 0, h], [-h, 0, h]], np.float32)
    return mesh_prototype(path, points, np.array([[0, 2, 1], [0, 3, 2]], np.int32))


def pinhole_camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), vertical_fov_deg: float = 40.0, aspect: float = 1.0,
                   clipping_range=(0.01, 1.0e5), path: str = "/Camera"):
    """A perspective ``Camera`` at ``eye`` looking at ``target`` (+Y up) with that vertical field of view [deg]."""
    from warp_rt.core.camera_model import look_at
    from warp_rt.core.scene import Camera, Projection

    aperture = 20.955
    focal = aperture / (2.0 * math.tan(math.radians(vertical_fov_deg) / 2.0))
    return Camera(path, look_at(eye, target), Projection.PERSPECTIVE, focal, aperture * aspect, aperture, 0.0, 0.0,
                  tuple(clipping_range))


def instances_scene(prototypes: Sequence, placements: Sequence[tuple[int, np.ndarray]], lights: Sequence = (),
                    cameras: Sequence = (), source: str = "<tools>", **fields: Any):
    """A host Scene of mesh instances (``placements``: (prototype index, 4x4 object-to-world)), no analytic shapes.

    Extra ``fields`` (e.g. ``render_resolution``) go to ``Scene``.
    """
    from warp_rt.core.scene import AnalyticShapes, Instances, Material, Scene, StageMetrics, WarningLog

    n = len(placements)
    inst = Instances(np.array([i for i, _ in placements], np.int32).reshape(n),
                     np.array([m for _, m in placements], np.float64).reshape(n, 4, 4),
                     np.arange(1, n + 1, dtype=np.uint32), np.zeros(n, np.uint32))
    return Scene(source=source, time=0.0, metrics=StageMetrics(1.0, "Y"), materials=(Material(),),
                 prototypes=tuple(prototypes), instances=inst, shapes=AnalyticShapes.empty(), lights=tuple(lights),
                 cameras=tuple(cameras or (pinhole_camera(),)), semantic_labels=("",),
                 instance_paths={i + 1: (f"/Mesh{i}", -1) for i in range(n)}, warnings=WarningLog(), **fields)


def grid_placements(count: int, spacing: float = 2.5) -> tuple[list[tuple[int, np.ndarray]], int]:
    """``count`` instances of prototype 0 on a square grid in the z = 0 plane, and the grid's side."""
    side = math.ceil(math.sqrt(count))
    return [(0, translate(spacing * (i % side), spacing * (i // side), 0.0)) for i in range(count)], side


def sphere_lights(count: int, total_radiance: float, height: float | tuple[float, float] = 2.0, spread: float = 4.0,
                  radius: float = 0.05, seed: int = 1) -> list:
    """``count`` small SphereLights over the y = 0 floor: x, z uniform in [-spread, spread], radiance shared.

    ``height`` is one y for all, or a (low, high) range drawn per light after the x, z positions.
    """
    from warp_rt.core.scene import Light, LightKind

    rng = np.random.default_rng(seed)
    xz = rng.uniform(-spread, spread, (count, 2))
    ys = rng.uniform(*height, count) if isinstance(height, tuple) else np.full(count, float(height))
    return [Light(f"/Light{i}", LightKind.SPHERE, translate(x, y, z), (total_radiance / count,) * 3, radius=radius)
            for i, ((x, z), y) in enumerate(zip(xz, ys))]
