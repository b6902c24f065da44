"""A dataset job: a TOML file == the :class:`Job` dataclass, expanded into :class:`Item` s.

Items are stages x cameras x time codes x seeds x randomization draws, in that
nesting order (the last varies fastest); an item's index is its position in that
order.  Everything an item needs is in the job and its index, so any item
re-renders alone (``render_item``) to the same bytes.

TOML keys (paths relative to the job file)::

    seed = 0                           # job seed; item seeds derive from it and the index
    stages = ["scenes/a.usda"]
    cameras = ["/World/Camera"]        # or [] with a [camera.orbit] / [camera.box] randomizer
    time_codes = [0]                   # optional (default: the stage's default time)
    seeds = [0, 1, 2]                  # optional replication axis (default [0])
    draws = 1                          # randomization draws per (stage, camera, time, seed)
    [render]                           # RenderSettings fields
    width = 64
    [output]
    writers = ["basic", "coco"]
    preview_items = 16
    [camera.orbit]                     # see warp_rt.datasets.randomizers
    [[randomize]]
    kind = "light"
"""

from __future__ import annotations

import dataclasses
import difflib
import os
import tomllib
from dataclasses import dataclass, field

import numpy as np

from ..core.errors import SettingsError, WarpRtError
from .errors import JobError
from ..core.settings import AOV_NAMES, RenderSettings

#: AOVs the annotations are computed from (added to the job's [render] aovs).
ANNOTATION_AOVS = ("distance_to_camera", "distance_to_image_plane", "normals", "instance_id", "semantic_id")
#: Preview contact sheet: items shown by default.
DEFAULT_PREVIEW_ITEMS = 16


@dataclass(frozen=True)
class OutputSpec:
    """``[output]`` table."""

    writers: tuple[str, ...] = ("basic",)  # names in warp_rt.datasets.writers.WRITERS
    preview_items: int = DEFAULT_PREVIEW_ITEMS  # items on DIR/preview.png (0: no preview)


@dataclass(frozen=True)
class Job:
    """A dataset job (the TOML file as a dataclass; paths are absolute once loaded).

    Attributes:
        stages: USD stage files.
        cameras: camera prim paths; empty: a camera randomizer defines ``GENERATED_CAMERA``.
        time_codes: USD time codes; (None,) = each stage's default time.
        seeds: a replication axis; each value is recorded with its items.
        draws: randomization draws per (stage, camera, time code, seed).
        seed: the job seed.
        render: RenderSettings fields (without ``camera`` and ``seed``: set per item).
        output: writers and preview.
        camera_randomizer: ``{"orbit": {...}}`` or ``{"box": {...}}`` or {}.
        randomizers: the ``[[randomize]]`` tables, in order.
        source: the job file ('' when built in Python).
    """

    stages: tuple[str, ...]
    cameras: tuple[str, ...] = ()
    time_codes: tuple[float | None, ...] = (None,)
    seeds: tuple[int, ...] = (0,)
    draws: int = 1
    seed: int = 0
    render: dict = field(default_factory=dict)
    output: OutputSpec = OutputSpec()
    camera_randomizer: dict = field(default_factory=dict)
    randomizers: tuple[dict, ...] = ()
    lidar: dict = field(default_factory=dict)  # [lidar]: sensor prim, preset, returns, noise, intensity, frame
    source: str = ""

    # -- expansion ------------------------------------------------------------------

    @property
    def camera_axis(self) -> tuple[str | None, ...]:
        """Cameras of the item grid (None: the generated camera of a camera randomizer)."""
        return self.cameras or (None,)

    def __len__(self) -> int:
        return len(self.stages) * len(self.camera_axis) * len(self.time_codes) * len(self.seeds) * self.draws

    def item(self, index: int) -> "Item":
        """The item at ``index`` (row-major over stages, cameras, time codes, seeds, draws)."""
        if not 0 <= index < len(self):
            raise JobError(f"{self.source or 'job'}: item {index} out of range (job has {len(self)} items)")
        rest, draw = divmod(index, self.draws)
        rest, seed_pos = divmod(rest, len(self.seeds))
        rest, time_pos = divmod(rest, len(self.time_codes))
        stage_pos, camera_pos = divmod(rest, len(self.camera_axis))
        return Item(
            index=index,
            stage=self.stages[stage_pos],
            camera=self.camera_axis[camera_pos],
            time_code=self.time_codes[time_pos],
            seed=self.seeds[seed_pos],
            draw=draw,
            item_seed=item_seed(self.seed, index),
        )

    def items(self) -> list["Item"]:
        return [self.item(i) for i in range(len(self))]

    def render_settings(self, item: "Item") -> RenderSettings:
        """The validated RenderSettings of ``item`` (its camera and seed; annotation AOVs added)."""
        fields = dict(self.render)
        aovs = tuple(fields.pop("aovs", AOV_NAMES))
        aovs = tuple(dict.fromkeys(aovs + ANNOTATION_AOVS))
        from .randomizers import GENERATED_CAMERA

        return RenderSettings(
            **fields, aovs=aovs, camera=item.camera or GENERATED_CAMERA, seed=item.item_seed
        ).validate()

    def to_dict(self) -> dict:
        """JSON-able form (what a Ray task or a manifest line carries)."""
        d = dataclasses.asdict(self)
        d["output"] = dataclasses.asdict(self.output)
        return d

    @staticmethod
    def from_dict(d: dict) -> "Job":
        d = dict(d)
        d["output"] = OutputSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in d["output"].items()})
        for key in ("stages", "cameras", "time_codes", "seeds", "randomizers"):
            d[key] = tuple(d[key])
        return Job(**d)


@dataclass(frozen=True)
class Item:
    """One image of a job: (stage, camera, time code, seed, draw) and its derived seed."""

    index: int
    stage: str
    camera: str | None
    time_code: float | None
    seed: int
    draw: int
    item_seed: int  # drives the randomizers and is the render seed

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def item_seed(job_seed: int, index: int) -> int:
    """A 31-bit seed from the job seed and the item index (numpy SeedSequence: well mixed,
    the same on every platform), so items are independent and each re-renders alone."""
    return int(np.random.SeedSequence([int(job_seed), int(index)]).generate_state(1, np.uint32)[0] >> 1)


# --- TOML -------------------------------------------------------------------------------

_TOP_KEYS = ("seed", "stages", "cameras", "time_codes", "seeds", "draws", "render", "output", "camera", "randomize",
             "lidar")
#: ``[lidar]`` keys: one lidar scanned per item from the item's stage and time (warp_rt.sensors.lidar).
_LIDAR_KEYS = ("sensor", "preset", "returns", "noise", "intensity", "frame")
#: Writer that every job with a ``[lidar]`` table gets (its PLY clouds).
LIDAR_WRITER = "lidar_ply"
_OUTPUT_KEYS = tuple(f.name for f in dataclasses.fields(OutputSpec))
_RENDER_REFUSED = {
    "camera": "use the job's cameras = [...] key",
    "seed": "use the job's seed key (items derive theirs)",
}


def _unknown(source: str, where: str, key: str, known) -> JobError:
    close = difflib.get_close_matches(key, list(known), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return JobError(f"{source}: unknown key {where}{key!r}{hint}")


def load_job(path: str | os.PathLike) -> Job:
    """Read and check a TOML job file (no rendering).

    Raises:
        JobError: unreadable TOML, an unknown key, a bad value, a missing stage or a
            camera prim that does not exist in a stage (one line naming it).
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise JobError(f"{path}: no such job file") from None
    except OSError as err:
        raise JobError(f"{path}: cannot read job file: {err.strerror or err}") from None
    except tomllib.TOMLDecodeError as err:
        raise JobError(f"{path}: invalid TOML: {err}") from None
    job = job_from_dict(data, source=path, base_dir=os.path.dirname(os.path.abspath(path)))
    check_job(job)
    return job


def job_from_dict(data: dict, source: str = "job", base_dir: str = ".") -> Job:
    """Build a Job from TOML-shaped data; keys are checked, values typed (stages made absolute)."""
    for key in data:
        if key not in _TOP_KEYS:
            raise _unknown(source, "", key, _TOP_KEYS)

    def strings(key: str, default=()) -> tuple[str, ...]:
        value = data.get(key, list(default))
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise JobError(f"{source}: {key} must be a list of strings, got {value!r}")
        return tuple(value)

    def ints(key: str, default) -> tuple[int, ...]:
        value = data.get(key, default)
        if not isinstance(value, list) or not value or not all(_is_int(v) and v >= 0 for v in value):
            raise JobError(f"{source}: {key} must be a non-empty list of non-negative integers, got {value!r}")
        return tuple(value)

    stages = strings("stages")
    if not stages:
        raise JobError(f"{source}: stages must list at least one USD stage")
    stages = tuple(os.path.normpath(os.path.join(base_dir, s)) for s in stages)
    cameras = strings("cameras")
    time_codes = data.get("time_codes", None)
    if time_codes is None:
        time_codes = (None,)
    elif (not isinstance(time_codes, list) or not time_codes
          or not all(isinstance(t, (int, float)) and not isinstance(t, bool) for t in time_codes)):
        raise JobError(f"{source}: time_codes must be a non-empty list of numbers, got {time_codes!r}")
    else:
        time_codes = tuple(float(t) for t in time_codes)
    seeds = ints("seeds", [0])
    draws = data.get("draws", 1)
    if not _is_int(draws) or draws <= 0:
        raise JobError(f"{source}: draws must be a positive integer, got {draws!r}")
    seed = data.get("seed", 0)
    if not _is_int(seed) or seed < 0:
        raise JobError(f"{source}: seed must be a non-negative integer, got {seed!r}")

    render = data.get("render", {})
    if not isinstance(render, dict):
        raise JobError(f"{source}: [render] must be a table")
    for key in render:
        if key in _RENDER_REFUSED:
            raise JobError(f"{source}: [render] {key}: not a job option ({_RENDER_REFUSED[key]})")
    try:
        settings = RenderSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in render.items()})
        settings.validate()
    except SettingsError as err:
        raise JobError(f"{source}: [render]: {err}") from None
    render = {k: list(v) if isinstance(v, list) else v for k, v in render.items()}

    output = data.get("output", {})
    if not isinstance(output, dict):
        raise JobError(f"{source}: [output] must be a table")
    for key in output:
        if key not in _OUTPUT_KEYS:
            raise _unknown(source, "output.", key, _OUTPUT_KEYS)
    from .writers import WRITERS

    writers = output.get("writers", ["basic"])
    if not isinstance(writers, list) or not all(isinstance(w, str) for w in writers):
        raise JobError(f"{source}: output.writers must be a list of writer names, got {writers!r}")
    for w in writers:
        if w not in WRITERS:
            raise JobError(f"{source}: output.writers: unknown writer {w!r} (known: {', '.join(WRITERS)})")
    preview = output.get("preview_items", DEFAULT_PREVIEW_ITEMS)
    if not _is_int(preview) or preview < 0:
        raise JobError(f"{source}: output.preview_items must be a non-negative integer, got {preview!r}")

    from .randomizers import check_camera_randomizer, check_randomizer

    camera_rand = data.get("camera", {})
    if not isinstance(camera_rand, dict):
        raise JobError(f"{source}: [camera] must be a table such as [camera.orbit]")
    camera_rand = check_camera_randomizer(camera_rand, source, base_dir)
    if not cameras and not camera_rand:
        raise JobError(f"{source}: cameras is empty and there is no [camera.orbit] or [camera.box] randomizer")
    randomize = data.get("randomize", [])
    if not isinstance(randomize, list) or not all(isinstance(r, dict) for r in randomize):
        raise JobError(f"{source}: randomize must be an array of tables ([[randomize]])")
    randomizers = tuple(check_randomizer(r, i, source, base_dir) for i, r in enumerate(randomize))
    lidar = _check_lidar(data.get("lidar", {}), source, base_dir)
    if lidar and LIDAR_WRITER not in writers:
        writers = list(writers) + [LIDAR_WRITER]
    return Job(
        stages=stages,
        cameras=cameras,
        time_codes=time_codes,
        seeds=seeds,
        draws=draws,
        seed=seed,
        render=render,
        output=OutputSpec(writers=tuple(dict.fromkeys(writers)), preview_items=preview),
        camera_randomizer=camera_rand,
        randomizers=randomizers,
        lidar=lidar,
        source=source,
    )


def _check_lidar(table, source: str, base_dir: str) -> dict:
    """The ``[lidar]`` table, checked (a .toml preset path made absolute); {} when absent."""
    if not isinstance(table, dict):
        raise JobError(f"{source}: [lidar] must be a table")
    if not table:
        return {}
    for key in table:
        if key not in _LIDAR_KEYS:
            raise _unknown(source, "lidar.", key, _LIDAR_KEYS)
    sensor = table.get("sensor")
    if not isinstance(sensor, str) or not sensor.startswith("/"):
        raise JobError(f"{source}: lidar.sensor must be a prim path such as '/World/Lidar', got {sensor!r}")
    out = {"sensor": sensor}
    preset = table.get("preset")
    if preset is not None:
        if not isinstance(preset, str):
            raise JobError(f"{source}: lidar.preset must be a preset name or a .toml path, got {preset!r}")
        if preset.lower().endswith(".toml"):
            preset = os.path.normpath(os.path.join(base_dir, preset))
        from ..sensors.lidar.presets import load_preset

        try:
            load_preset(preset)
        except WarpRtError as err:
            raise JobError(f"{source}: lidar.preset: {err}") from None
        out["preset"] = preset
    returns = table.get("returns", "strongest")
    if returns not in ("first", "last", "strongest", "dual"):
        raise JobError(f"{source}: lidar.returns must be first, last, strongest or dual, got {returns!r}")
    frame = table.get("frame", "sensor")
    if frame not in ("sensor", "world"):
        raise JobError(f"{source}: lidar.frame must be sensor or world, got {frame!r}")
    for key in ("noise", "intensity"):
        if not isinstance(table.get(key, True), bool):
            raise JobError(f"{source}: lidar.{key} must be true or false, got {table[key]!r}")
    out.update(returns=returns, frame=frame, noise=table.get("noise", True), intensity=table.get("intensity", True))
    return out


def check_job(job: Job) -> None:
    """Check what needs the stages: they open, the cameras and randomized prims exist.

    Opens each stage with pxr only (no conversion, no kernels), so a bad job fails
    before anything renders.
    """
    from pxr import UsdGeom

    from ..core.scene import WarningLog
    from ..usd.stage import open_stage

    for path in job.stages:
        if not os.path.isfile(path):
            raise JobError(f"{job.source}: stage {path}: no such file")
        try:
            stage = open_stage(path, WarningLog())
        except WarpRtError as err:
            raise JobError(f"{job.source}: stage {err}") from None
        for cam in job.cameras:
            prim = stage.GetPrimAtPath(cam) if cam.startswith("/") else None
            if not prim or not prim.IsA(UsdGeom.Camera):
                known = [str(p.GetPath()) for p in stage.Traverse() if p.IsA(UsdGeom.Camera)]
                raise JobError(
                    f"{job.source}: camera {cam}: no such camera in {path} (cameras: {', '.join(known) or 'none'})"
                )
        if job.lidar and not stage.GetPrimAtPath(job.lidar["sensor"]):
            raise JobError(f"{job.source}: lidar.sensor {job.lidar['sensor']}: no such prim in {path}")
        from .randomizers import check_prims

        check_prims(job, stage, path)


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)
