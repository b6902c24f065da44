"""Lidar simulation on USD stages: scan patterns, returns, intensity, noise, motion distortion.

API::

    scene = warp_rt.load_stage("street.usda", time=0.0)
    points = warp_rt.sensors.lidar.scan(scene, "/World/Lidar", LidarSettings(preset="velodyne_vlp16", time=0.0))
    write_ply("cloud.ply", points)

``points`` is a numpy structured array with the fields of :data:`POINT_DTYPE`:
``x y z`` [m] (sensor frame, or world with ``frame="world"``), ``intensity`` (raw received power, see
``intensity.py``), ``reflectivity`` (range-compensated), ``ring``, ``azimuth`` / ``elevation`` [rad]
(nominal beam angles), ``time`` [s] (firing time from the scan's start), ``return`` (echo index by
range, 0 = nearest), ``instance_id``, ``semantic_id`` (as the renderer's AOVs).

Sensor frame (ROS REP 103): +X forward (azimuth 0), +Y left, +Z up, azimuth counter-clockwise about
+Z.  Coordinates are metres whatever the stage's metersPerUnit.  A point is measured in the sensor's
frame at its own firing time (the raw, motion-distorted cloud a real sensor outputs); ``frame="world"``
places each point with the pose at its firing time (the motion-compensated cloud).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...core.errors import SettingsError
from . import noise as _noise
from .patterns import direction_from_angles
from .presets import LidarSpec, beams_for, builtin_presets, generic_spec, load_preset, spec_from_omni_attributes
from .returns import RETURN_MODES, check_mode, group_returns

__all__ = ["LidarSettings", "LidarSpec", "POINT_DTYPE", "RETURN_MODES", "ScanResult", "builtin_presets",
           "generic_spec", "load_preset", "scan", "scan_frame", "scan_frames", "write_ply", "write_range_image"]

#: One point of the cloud (PLY vertex properties in this order).
POINT_DTYPE = np.dtype([
    ("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4"), ("reflectivity", "<f4"), ("ring", "<u2"),
    ("azimuth", "<f4"), ("elevation", "<f4"), ("time", "<f8"), ("return", "u1"), ("instance_id", "<u4"),
    ("semantic_id", "<u4"),
])
FRAMES = ("sensor", "world")
AXES = ("rep103", "camera")
#: Pose knots per scan (plus every authored time sample inside the scan).
DEFAULT_POSE_KNOTS = 33


@dataclass(frozen=True)
class LidarSettings:
    """How to scan.  ``validate()`` raises SettingsError naming the option."""

    preset: str | None = None  # built-in name or .toml path; None: the prim's omni:sensor:Core attributes
    spec: LidarSpec | None = None  # an explicit sensor (wins over preset)
    returns: str = "strongest"  # first | last | strongest | dual
    noise: bool = True  # False: no range noise, jitter or random dropout (--no-noise)
    intensity: bool = True  # False: no intensity model (intensity / reflectivity are 0) -- faster
    seed: int = 0
    frame: str = "sensor"  # sensor | world
    axes: str = "rep103"  # the prim's local frame: rep103 (+X forward) or camera (-Z forward, +Y up)
    time: float | None = None  # time code of the first scan's start; None: the scene's time (static if unset)
    min_range_m: float | None = None  # overrides of the preset
    max_range_m: float | None = None
    sub_ray_rings: int | None = None
    pose_knots: int = DEFAULT_POSE_KNOTS
    object_slices: int = 1  # >1: moving objects re-read at the middle of this many parts of each scan
    threads: int | None = None
    device: str = "cpu"
    radial_velocity: bool = False  # FMCW lidar: a per-point radial_velocity [m/s] field (velocity.py)

    def validate(self) -> "LidarSettings":
        check_mode(self.returns)
        if self.frame not in FRAMES:
            raise SettingsError(f"--frame {self.frame}: expected sensor or world")
        if self.axes not in AXES:
            raise SettingsError(f"--sensor-axes {self.axes}: expected rep103 or camera")
        for name in ("min_range_m", "max_range_m"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0):
                opt = name.replace("_m", "").replace("_", "-")
                raise SettingsError(f"--{opt} must be a finite range >= 0 m, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise SettingsError(f"--seed must be an integer >= 0, got {self.seed!r}")
        if self.time is not None and not math.isfinite(self.time):
            raise SettingsError(f"--time must be finite, got {self.time!r}")
        if isinstance(self.object_slices, bool) or not isinstance(self.object_slices, int) or self.object_slices < 1:
            raise SettingsError(f"--object-slices must be an integer >= 1, got {self.object_slices!r}")
        if self.pose_knots < 2:
            raise SettingsError(f"pose_knots must be >= 2, got {self.pose_knots}")
        return self


@dataclass(frozen=True, eq=False)
class ScanResult:
    """One scan: the points, and the organized range image (first reported return per beam).

    Attributes:
        points: [M] POINT_DTYPE.
        range_image: [rings, columns] float32 range [m] of each beam's first reported return, 0: none.
        intensity_image, reflectivity_image: [rings, columns] float32 of the same return.
        instance_image: [rings, columns] uint32.
        world_xyz: [M, 3] float64 the points in world coordinates [scene units] (for views).
        spec: the sensor scanned.
        start_time: time code of the scan's start (NaN: the default time).
        sensor_to_world: [4, 4] float64 the sensor's rigid pose at the scan's start (scene units, REP 103 axes).
        time_codes_per_second: the stage's clock (24 for a sensor given as a matrix or track).
        t0_seconds: frame / rate [s] (the stamp at the default time).
    """

    points: np.ndarray
    range_image: np.ndarray
    intensity_image: np.ndarray
    reflectivity_image: np.ndarray
    instance_image: np.ndarray
    world_xyz: np.ndarray
    spec: LidarSpec
    start_time: float
    sensor_to_world: np.ndarray | None = None
    time_codes_per_second: float = 24.0
    t0_seconds: float = 0.0  # frame / rate: the scan's start counted from frame 0 [s]

    @property
    def stamp_seconds(self) -> float:
        """The scan's start on the stage's clock [s]: time code / timeCodesPerSecond; at the default time
        frame k starts k revolutions after 0 (k / rate)."""
        return self.start_time / self.time_codes_per_second if math.isfinite(self.start_time) else self.t0_seconds


def resolve_spec(settings: LidarSettings, omni_attrs: dict | None = None, prim: str = "") -> LidarSpec:
    """The sensor: settings.spec, else the preset, else the prim's omni:sensor:Core attributes."""
    if settings.spec is not None:
        spec = settings.spec.validate()
    elif settings.preset is not None:
        spec = load_preset(settings.preset)
    elif omni_attrs:
        spec = spec_from_omni_attributes(omni_attrs, prim)
    else:
        raise SettingsError(f"--sensor {prim or '?'}: no --preset given and the prim has no omni:sensor:Core "
                            "lidar attributes")
    changes = {}
    if settings.min_range_m is not None:
        changes["min_range_m"] = float(settings.min_range_m)
    if settings.max_range_m is not None:
        changes["max_range_m"] = float(settings.max_range_m)
    if settings.sub_ray_rings is not None:
        changes["sub_ray_rings"] = int(settings.sub_ray_rings)
    return spec.replace(**changes).validate() if changes else spec


class _Sensor:
    """Where the sensor is: a prim of the scene's stage, or a fixed / tracked pose given directly."""

    def __init__(self, scene, sensor, settings: LidarSettings):
        from .motion import PoseTrack

        self.stage = None
        self.track = None
        self.name = "<pose>"
        if isinstance(sensor, str):
            from ...usd.lidar_sensor import SensorStage

            self.stage = SensorStage(scene.source, sensor)
            self.name = sensor
            self.tcps = self.stage.time_codes_per_second
        elif isinstance(sensor, PoseTrack):
            self.track = sensor
            self.tcps = 24.0
        else:
            m = np.asarray(sensor, np.float64)
            if m.shape != (4, 4) or not np.all(np.isfinite(m)):
                raise SettingsError("scan: sensor must be a prim path, a PoseTrack or a finite 4x4 sensor-to-world "
                                    "matrix")
            self.track = PoseTrack.static(m)
            self.tcps = 24.0

    def omni_attributes(self, time):
        return self.stage.omni_attributes(time) if self.stage is not None else {}

    def track_for(self, start: float | None, duration_s: float, settings: LidarSettings):
        from .motion import PoseTrack, rigid

        if self.track is not None:
            return self.track
        times, mats = self.stage.pose_knots(start, duration_s, settings.pose_knots, settings.axes)
        return PoseTrack(times, np.stack([rigid(m) for m in mats]))

    def reflectance(self, scene, time) -> np.ndarray:
        if self.stage is None:
            return np.full(1, -1.0, np.float32)
        return self.stage.reflectance_table(scene.instance_paths, time)


def _rotate(rot: np.ndarray, v: np.ndarray) -> np.ndarray:
    """rot[n] @ v[n] for [N, 3, 3] rotations (one matmul when all rows are the same broadcast matrix)."""
    if rot.shape[0] and rot.strides[0] == 0:
        return v @ np.ascontiguousarray(rot[0].T)
    return np.matmul(rot, v[:, :, None])[:, :, 0]


def _rows(rot: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """rot[idx], kept a broadcast view when rot is one matrix broadcast over all rows."""
    if rot.shape[0] and rot.strides[0] == 0:
        return np.broadcast_to(rot[0], (len(idx), 3, 3))
    return rot[idx]


def _object_slices(scene, settings: LidarSettings, start: float | None, duration: float, tcps: float) -> list:
    """[(scene, t_lo, t_hi, time code)]: the stage re-read at the middle of each of ``settings.object_slices``
    equal parts of the scan, so that moving objects move during it (one part: the scene as given)."""
    k = int(settings.object_slices)
    if k <= 1 or start is None or duration <= 0.0:
        return [(scene, -np.inf, np.inf, start)]
    from ...usd import load_stage

    edges = np.linspace(0.0, duration, k + 1)
    edges[-1] = np.nextafter(duration, np.inf)
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        code = start + 0.5 * (lo + hi) * tcps
        out.append((load_stage(scene.source, time=code, default_light=False), lo, hi, code))
    return out


def _start_time(scene, settings: LidarSettings, frame: int, rate_hz: float, tcps: float) -> float | None:
    base = settings.time if settings.time is not None else scene.time
    if base is None or not math.isfinite(base):
        return None  # the default time: static
    return float(base) + frame * tcps / rate_hz


def frame_start_time(scene, sensor, settings: LidarSettings, frame: int) -> float | None:
    """Time code at which scan ``frame`` starts (None: the default time, a static sensor)."""
    where = sensor if isinstance(sensor, _Sensor) else _Sensor(scene, sensor, settings)  # live: opened once
    base = settings.time if settings.time is not None else scene.time
    attrs = where.omni_attributes(base if base is not None and math.isfinite(base) else None)
    spec = resolve_spec(settings, attrs, where.name)
    return _start_time(scene, settings, frame, spec.rate_hz, where.tcps)


def _plan(scene, sensor, settings: LidarSettings | None, frame: int, cache: dict | None = None) -> dict:
    """Everything of a scan before tracing: the sensor, spec, beams, their world rays, the random draws made
    so far (the generator goes on in _finish)."""
    from ...core.scene import Scene
    from ...rendering.device import init_warp
    from ...rendering.resources import check_device
    from .kernels import LidarFeatures, sub_ray_offsets

    settings = (settings or LidarSettings()).validate()
    if not isinstance(scene, Scene):
        raise SettingsError(f"scan() needs a warp_rt Scene, got {type(scene).__name__}")
    where = sensor if isinstance(sensor, _Sensor) else _Sensor(scene, sensor, settings)  # live: opened once
    base_time = settings.time if settings.time is not None else scene.time
    cache = {} if cache is None else cache  # spec and beams of a sensor scanned again (warp_rt.live)
    if "spec" not in cache:
        attrs = where.omni_attributes(base_time if base_time is not None and math.isfinite(base_time) else None)
        cache["spec"] = resolve_spec(settings, attrs, where.name)
    spec = cache["spec"]
    start = _start_time(scene, settings, frame, spec.rate_hz, where.tcps)
    t0_abs = frame / spec.rate_hz
    if cache.get("beams_frame") != frame:
        cache["beams"], cache["beams_frame"] = beams_for(spec, t0=t0_abs), frame
    beams = cache["beams"]
    n = len(beams)
    duration = float(beams.time.max()) if n else 0.0
    track = where.track_for(start, duration, settings)
    mpu = float(scene.metrics.meters_per_unit) or 1.0

    # ---- random effects before tracing: angular jitter, general dropout -------------------------------
    rng = _noise.generator(settings.seed, frame)
    fired_dir = beams.direction
    if settings.noise and (spec.azimuth_sigma_deg > 0 or spec.elevation_sigma_deg > 0):
        az, el = _noise.jitter_angles(rng, beams.azimuth, beams.elevation, spec.azimuth_sigma_deg,
                                      spec.elevation_sigma_deg)
        fired_dir = direction_from_angles(az, el)
    keep_beam = _noise.beam_dropout(rng, n, spec.dropout_rate) if settings.noise and spec.dropout_rate > 0 else None

    # ---- beams to the world at their firing times ------------------------------------------------------
    rot, pos = track.at(beams.time)
    origin_w = pos + _rotate(rot, beams.origin / mpu)
    dir_w = _rotate(rot, fired_dir)
    up_w = rot[:, :, 2]

    init_warp()
    check_device(settings.device)
    features = LidarFeatures(sub_rays=spec.has_divergence, intensity=settings.intensity,
                             textures=settings.intensity and any(m.texture_inputs for m in scene.materials))
    offsets = sub_ray_offsets(spec.divergence_h_rad, spec.divergence_v_rad, spec.sub_ray_rings) \
        if features.sub_rays else None
    slices = _object_slices(scene, settings, start, duration, where.tcps)
    return {"scene": scene, "settings": settings, "where": where, "spec": spec, "start": start, "beams": beams,
            "n": n, "rng": rng, "keep_beam": keep_beam, "origin_w": origin_w, "dir_w": dir_w, "up_w": up_w,
            "rot": rot, "pos": pos, "mpu": mpu, "features": features, "offsets": offsets, "slices": slices,
            "track": track, "t0_abs": t0_abs}


def _trace(plan: dict) -> dict:
    """Trace a plan's beams (per object slice) on the scene's device tables."""
    from ...rendering.device_scene import device_scene_for
    from .kernels import trace_beams

    settings, spec, beams, n, offsets = plan["settings"], plan["spec"], plan["beams"], plan["n"], plan["offsets"]
    where, mpu, features = plan["where"], plan["mpu"], plan["features"]
    origin_w, dir_w, up_w = plan["origin_w"], plan["dir_w"], plan["up_w"]
    slices = plan["slices"]
    parts = []
    for slice_scene, lo, hi, slice_time in slices:
        sel = slice(None) if len(slices) == 1 else np.nonzero((beams.time >= lo) & (beams.time < hi))[0]
        refl = where.reflectance(slice_scene, slice_time) if settings.intensity else np.full(1, -1.0, np.float32)
        parts.append((sel, trace_beams(device_scene_for(slice_scene, settings.device), origin_w[sel], dir_w[sel],
                                       up_w[sel], offsets, spec.max_range_m / mpu * (1.0 + 1e-6), mpu, refl,
                                       spec.attenuation_per_m, features, settings.threads)))
    if len(parts) == 1:
        return parts[0][1]
    s = 1 if offsets is None else len(offsets)
    hits = {"range": np.full((n, s), np.inf, np.float32), "power": np.zeros((n, s), np.float32),
            "instance_id": np.zeros((n, s), np.uint32), "semantic_id": np.zeros((n, s), np.uint32)}
    for sel, h in parts:
        for key in hits:
            hits[key][sel] = h[key]
    return hits


def _finish(plan: dict, hits: dict) -> ScanResult:
    """Returns, noise and points of a traced plan."""
    settings, spec, beams = plan["settings"], plan["spec"], plan["beams"]
    rng, keep_beam = plan["rng"], plan["keep_beam"]
    rot, pos, mpu, start = plan["rot"], plan["pos"], plan["mpu"], plan["start"]
    track, where, t0_abs, scene = plan["track"], plan["where"], plan["t0_abs"], plan["scene"]

    # ---- returns, range noise, intensity dropout ---------------------------------------------------------
    echoes = group_returns(hits["range"], hits["power"], hits["instance_id"], hits["semantic_id"], spec.min_range_m,
                           spec.max_range_m, spec.min_echo_separation_m, settings.returns)
    if keep_beam is not None:
        echoes = echoes.take(keep_beam[echoes.beam])
    rng_m = echoes.range_m
    if settings.noise and (spec.range_sigma_m > 0 or spec.range_sigma_per_m > 0):
        rng_m = _noise.range_noise(rng, rng_m, spec.range_sigma_m, spec.range_sigma_per_m)
    from .intensity import reflectivity

    raw = echoes.power if settings.intensity else np.zeros(len(echoes))
    refl_out = reflectivity(raw, echoes.range_m, spec.attenuation_per_m) if settings.intensity else raw
    if settings.noise and spec.dropout_intensity_limit > 0 and spec.dropout_zero_intensity > 0:
        keep = _noise.intensity_dropout(rng, raw, spec.dropout_intensity_limit, spec.dropout_zero_intensity)
        echoes, rng_m, raw, refl_out = echoes.take(keep), rng_m[keep], raw[keep], refl_out[keep]

    # ---- points: measured range along the nominal beam, in the sensor frame at the firing time ----------
    b = echoes.beam
    xyz = beams.origin[b] + rng_m[:, None] * beams.direction[b]
    world = pos[b] + _rotate(_rows(rot, b), xyz / mpu)
    if settings.frame == "world":
        xyz = world * mpu
    pts = np.zeros(len(echoes), POINT_DTYPE)
    pts["x"], pts["y"], pts["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    pts["intensity"] = raw
    pts["reflectivity"] = refl_out
    pts["ring"] = beams.ring[b]
    pts["azimuth"] = beams.azimuth[b]
    pts["elevation"] = beams.elevation[b]
    pts["time"] = beams.time[b]
    pts["return"] = echoes.echo
    pts["instance_id"] = echoes.instance_id
    pts["semantic_id"] = echoes.semantic_id
    if settings.radial_velocity:
        from .velocity import radial_velocities, with_field

        pts = with_field(pts, radial_velocities(scene, where.stage.stage if where.stage is not None else None, track,
                                                beams.time[b], world, echoes.instance_id, start))

    # ---- organized range image: the first reported return of each beam ----------------------------------
    shape = (beams.rings, beams.columns)
    images = [np.zeros(shape, np.float32) for _ in range(3)] + [np.zeros(shape, np.uint32)]
    first = np.ones(len(b), bool)
    if len(b) > 1:
        first[1:] = b[1:] != b[:-1]
    rr, cc = beams.ring[b[first]], beams.column[b[first]]
    for img, values in zip(images, (rng_m, raw, refl_out, echoes.instance_id)):
        img[rr, cc] = values[first]
    rot0, pos0 = track.at(np.zeros(1))
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot0[0], pos0[0]
    return ScanResult(pts, *images, world_xyz=world, spec=spec, start_time=float("nan") if start is None else start,
                      sensor_to_world=pose, time_codes_per_second=float(where.tcps), t0_seconds=float(t0_abs))


def scan_frame(scene, sensor, settings: LidarSettings | None = None, frame: int = 0) -> ScanResult:
    """Scan ``frame`` (0, 1, ...: consecutive revolutions from settings.time) of the sensor in ``scene``.

    Args:
        scene: a :class:`warp_rt.core.scene.Scene`.  Objects stay where the scene has them during the scan, unless
            ``settings.object_slices`` > 1: the stage (``scene.source``) is then re-read at the middle of each
            slice of the scan and the beams fired in a slice see that scene.
        sensor: a prim path of the scene's stage (any Xformable; its omni:sensor:Core attributes are read
            when no preset is given), a 4x4 sensor-to-world matrix (scene units), or a motion.PoseTrack.
        settings: :class:`LidarSettings`.

    Raises:
        SettingsError: unknown preset, bad option values.  StageError: missing sensor prim.
    """
    plan = _plan(scene, sensor, settings, frame)
    return _finish(plan, _trace(plan))


def scan_frames(scenes: list, sensors: list, settings: LidarSettings | None = None, frame: int = 0,
                caches: list | None = None) -> list[ScanResult]:
    """``scan_frame`` of each (scene, sensor) pair, every beam of every pair traced in one launch (the scenes'
    device tables side by side: warp_rt.live's envs).  Each result equals its own ``scan_frame``, bit for bit.

    Pairs scanned with object slices (or a different beam count) are traced one by one.
    """
    from ...rendering.device_scene import device_scene_for
    from .kernels import trace_beams

    caches = caches or [None] * len(scenes)
    plans = [_plan(s, w, settings, frame, c) for s, w, c in zip(scenes, sensors, caches)]
    first = plans[0] if plans else None
    if not plans or any(len(p["slices"]) != 1 or p["n"] != first["n"] for p in plans) or first["n"] == 0:
        return [_finish(p, _trace(p)) for p in plans]
    p0, n = first, first["n"]
    st = p0["settings"]
    refl = p0["where"].reflectance(p0["scene"], p0["slices"][0][3]) if st.intensity else np.full(1, -1.0, np.float32)
    devs = [device_scene_for(p["scene"], st.device) for p in plans]
    envs = len(plans)  # beam b of env e at input row b * envs + e (trace_beams: interleaved)
    rays = [np.stack([p[key] for p in plans], axis=1).reshape(n * envs, -1) for key in ("origin_w", "dir_w", "up_w")]
    hits = trace_beams(devs, *rays, p0["offsets"], p0["spec"].max_range_m / p0["mpu"] * (1.0 + 1e-6), p0["mpu"],
                       refl, p0["spec"].attenuation_per_m, p0["features"], st.threads)
    # the hits come env-major (trace_beams): env e's rows are one contiguous block
    return [_finish(p, {k: v[e * n:(e + 1) * n] for k, v in hits.items()}) for e, p in enumerate(plans)]


def scan(scene, sensor, settings: LidarSettings | None = None, frame: int = 0) -> np.ndarray:
    """The point cloud of one scan as a numpy structured array (:data:`POINT_DTYPE`); see :func:`scan_frame`."""
    return scan_frame(scene, sensor, settings, frame).points


def write_ply(path, points: np.ndarray, binary: bool = True, comments: tuple[str, ...] = ()) -> None:
    """Write points (:data:`POINT_DTYPE` or any structured array) as a PLY vertex element, atomically."""
    from .output import write_ply as _write

    _write(path, points, binary=binary, comments=comments)


def write_range_image(path, result: ScanResult) -> None:
    """Write the organized range image of a scan as an EXR (rings x columns), atomically."""
    from .output import write_range_image as _write

    _write(path, result)
