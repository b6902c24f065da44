"""Lidar sensor descriptions (:class:`LidarSpec`): built-in TOML presets, user TOML files, the generic
rotating lidar of the command line, and Omniverse ``omni:sensor:Core:*`` attributes.

A preset file (see ``presets/*.toml``; every number there carries its source in a comment)::

    name = "my_lidar"
    pattern = "rotating"          # rotating | rosette | grid | pinhole
    [pattern_params]              # the arguments of the pattern function (warp_rt.sensors.lidar.patterns)
    elevation_deg = [...]         # rotating: a table, or uniform_vfov_deg = [first, last] + channels
    rate_hz = 10.0                # and columns = N, or column_period_us; optional firing_step_us,
                                  # firing_offset_us = [...], azimuth_offset_deg = [...], direction
    [range]       min_m, max_m
    [beam]        divergence_h_mrad, divergence_v_mrad (full 1/e^2 angles), sub_ray_rings,
                  min_echo_separation_m, wavelength_nm
    [noise]       range_sigma_m, range_sigma_per_m, azimuth_sigma_deg, elevation_sigma_deg
    [intensity]   attenuation_per_m, dropout_rate, dropout_intensity_limit, dropout_zero_intensity

Missing sections take the defaults of :class:`LidarSpec`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...core.errors import SettingsError
from ...core.preset_files import read_preset_toml
from . import patterns

PRESET_DIR = Path(__file__).with_name("presets")
PATTERNS = ("rotating", "rosette", "grid", "pinhole")


@dataclass(frozen=True, eq=False)
class LidarSpec:
    """What a lidar is: its scan pattern and its physics.  Lengths in metres, angles as named.

    ``pattern_params`` are the keyword arguments of the pattern (see :func:`beams_for`).
    """

    name: str
    pattern: str
    pattern_params: dict = field(default_factory=dict)
    min_range_m: float = 0.0
    max_range_m: float = 100.0
    divergence_h_rad: float = 0.0  # full 1/e^2 beam divergence, horizontal
    divergence_v_rad: float = 0.0  # and vertical
    sub_ray_rings: int = 1  # rings of 6, 12, ... sub-rays around the centre ray (only with divergence)
    min_echo_separation_m: float = 1.0  # echoes closer than this along a beam merge into one return
    wavelength_nm: float = 905.0
    range_sigma_m: float = 0.0  # Gaussian range noise: sigma = range_sigma_m + range_sigma_per_m * range
    range_sigma_per_m: float = 0.0
    azimuth_sigma_deg: float = 0.0  # angular jitter of the fired beam
    elevation_sigma_deg: float = 0.0
    attenuation_per_m: float = 0.0  # atmospheric extinction alpha: power * exp(-2 alpha r)
    dropout_rate: float = 0.0  # CARLA dropoff_general_rate
    dropout_intensity_limit: float = 0.0  # CARLA dropoff_intensity_limit (raw intensity units)
    dropout_zero_intensity: float = 0.0  # CARLA dropoff_zero_intensity
    rate_hz: float = 10.0  # frames per second (revolutions for rotating lidars)

    def validate(self) -> "LidarSpec":
        where = f"lidar {self.name}"
        if self.pattern not in PATTERNS:
            raise SettingsError(f"{where}: unknown pattern {self.pattern!r} (one of {', '.join(PATTERNS)})")
        for name in ("min_range_m", "max_range_m", "divergence_h_rad", "divergence_v_rad", "min_echo_separation_m",
                     "range_sigma_m", "range_sigma_per_m", "azimuth_sigma_deg", "elevation_sigma_deg",
                     "attenuation_per_m", "dropout_intensity_limit"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise SettingsError(f"{where}: {name} must be a finite number >= 0, got {value!r}")
        if not self.max_range_m > self.min_range_m:
            raise SettingsError(f"{where}: max range {self.max_range_m} m must exceed min range {self.min_range_m} m")
        for name in ("dropout_rate", "dropout_zero_intensity"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise SettingsError(f"{where}: {name} must be in [0, 1], got {getattr(self, name)!r}")
        if not (self.rate_hz > 0 and math.isfinite(self.rate_hz)):
            raise SettingsError(f"{where}: rate must be > 0 Hz, got {self.rate_hz!r}")
        if self.pattern == "rotating":
            p = self.pattern_params
            channels = int(p.get("channels", 0)) if "uniform_vfov_deg" in p else len(p.get("elevation_deg", ()))
            if channels <= 0:
                raise SettingsError(f"{where}: zero channels (no elevation table)")
        if not (isinstance(self.sub_ray_rings, int) and 0 <= self.sub_ray_rings <= 8):
            raise SettingsError(f"{where}: sub_ray_rings must be an integer in 0..8, got {self.sub_ray_rings!r}")
        return self

    @property
    def has_divergence(self) -> bool:
        return self.sub_ray_rings > 0 and (self.divergence_h_rad > 0.0 or self.divergence_v_rad > 0.0)

    def replace(self, **changes) -> "LidarSpec":
        return dataclasses.replace(self, **changes)


def builtin_presets() -> list[str]:
    """Names of the presets shipped in ``presets/`` (plus ``generic``, built from options)."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.toml"))


def _num(table: dict, key: str, default: float, where: str) -> float:
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SettingsError(f"{where}: {key} must be a number, got {value!r}")
    return float(value)


def spec_from_toml(data: dict, where: str) -> LidarSpec:
    """A LidarSpec from a parsed preset (``where`` names the file in errors)."""
    pattern = data.get("pattern")
    if pattern not in PATTERNS:
        raise SettingsError(f"{where}: pattern must be one of {', '.join(PATTERNS)}, got {pattern!r}")
    params = dict(data.get("pattern_params", {}))
    rng, beam, noise, inten = (data.get(k, {}) for k in ("range", "beam", "noise", "intensity"))
    rings = beam.get("sub_ray_rings", 1)
    if isinstance(rings, bool) or not isinstance(rings, int):
        raise SettingsError(f"{where}: beam.sub_ray_rings must be an integer, got {rings!r}")
    spec = LidarSpec(
        name=str(data.get("name", Path(where).stem)),
        pattern=pattern,
        pattern_params=params,
        min_range_m=_num(rng, "min_m", 0.0, where),
        max_range_m=_num(rng, "max_m", 100.0, where),
        divergence_h_rad=_num(beam, "divergence_h_mrad", 0.0, where) * 1e-3,
        divergence_v_rad=_num(beam, "divergence_v_mrad", 0.0, where) * 1e-3,
        sub_ray_rings=rings,
        min_echo_separation_m=_num(beam, "min_echo_separation_m", 1.0, where),
        wavelength_nm=_num(beam, "wavelength_nm", 905.0, where),
        range_sigma_m=_num(noise, "range_sigma_m", 0.0, where),
        range_sigma_per_m=_num(noise, "range_sigma_per_m", 0.0, where),
        azimuth_sigma_deg=_num(noise, "azimuth_sigma_deg", 0.0, where),
        elevation_sigma_deg=_num(noise, "elevation_sigma_deg", 0.0, where),
        attenuation_per_m=_num(inten, "attenuation_per_m", 0.0, where),
        dropout_rate=_num(inten, "dropout_rate", 0.0, where),
        dropout_intensity_limit=_num(inten, "dropout_intensity_limit", 0.0, where),
        dropout_zero_intensity=_num(inten, "dropout_zero_intensity", 0.0, where),
        rate_hz=_num(params, "rate_hz", 10.0, where),
    )
    spec.validate()
    beams_for(spec)  # check the pattern parameters now (one line naming the file), not at scan time
    return spec


def load_preset(name_or_path: str) -> LidarSpec:
    """A built-in preset by name, or a user preset by .toml path.

    Raises:
        SettingsError: unknown name, unreadable or invalid file (names it).
    """
    path, data = read_preset_toml(str(name_or_path), PRESET_DIR, "--preset",
                                  f"unknown preset (built-in: {', '.join(builtin_presets())}, generic, or a .toml file)")
    return spec_from_toml(data, str(path))


def generic_spec(channels: int, vfov_deg: tuple[float, float], hres_deg: float, rate_hz: float,
                 min_range_m: float = 0.1, max_range_m: float = 100.0) -> LidarSpec:
    """The generic rotating lidar (``--channels N --vfov LOW HIGH --hres DEG --rate HZ``), ideal beams."""
    if isinstance(channels, bool) or not isinstance(channels, int) or channels <= 0:
        raise SettingsError(f"--channels must be a positive integer, got {channels!r}")
    elevations = patterns.uniform_elevations(channels, float(vfov_deg[0]), float(vfov_deg[1]))
    if not (hres_deg > 0 and math.isfinite(hres_deg)):
        raise SettingsError(f"--hres must be > 0 degrees, got {hres_deg!r}")
    spec = LidarSpec(
        name=f"generic_{channels}", pattern="rotating",
        pattern_params={"elevation_deg": elevations.tolist(), "columns": max(1, int(round(360.0 / hres_deg))),
                        "rate_hz": float(rate_hz), "direction": "ccw"},
        min_range_m=min_range_m, max_range_m=max_range_m, sub_ray_rings=0, min_echo_separation_m=0.5,
        rate_hz=float(rate_hz),
    ).validate()
    beams_for(spec)
    return spec


def beams_for(spec: LidarSpec, t0: float = 0.0) -> patterns.Beams:
    """The beams of one scan of ``spec`` (``t0``: absolute start time [s], used by non-repetitive patterns)."""
    p = dict(spec.pattern_params)
    where = f"lidar {spec.name}"
    try:
        if spec.pattern == "rotating":
            if "uniform_vfov_deg" in p:
                first, last = p.pop("uniform_vfov_deg")
                channels = int(p.pop("channels"))
                if channels <= 0:
                    raise SettingsError(f"{where}: channels must be > 0, got {channels}")
                p["elevation_deg"] = np.linspace(float(first), float(last), channels)
            step = p.pop("firing_step_us", None)
            if step is not None:
                n = len(p["elevation_deg"])
                p["firing_offset_s"] = np.arange(n) * float(step) * 1e-6
            if "firing_offset_us" in p:
                p["firing_offset_s"] = np.asarray(p.pop("firing_offset_us"), np.float64) * 1e-6
            if "column_period_us" in p:
                p["column_period_s"] = float(p.pop("column_period_us")) * 1e-6
            return patterns.rotating_pattern(**p)
        if spec.pattern == "rosette":
            return patterns.rosette_pattern(t0=t0, **p)
        if spec.pattern == "grid":
            return patterns.grid_pattern(**p)
        return patterns.pinhole_pattern(**p)
    except TypeError as err:  # a misspelt or missing pattern parameter
        raise SettingsError(f"{where}: pattern_params: {err}") from None
    except (KeyError, ValueError) as err:
        raise SettingsError(f"{where}: pattern_params: bad or missing value {err}") from None


def spec_from_omni_attributes(attrs: dict, prim: str) -> LidarSpec:
    """A LidarSpec from an Omniverse lidar prim's ``omni:sensor:Core:*`` attributes (read by
    warp_rt.usd.lidar_sensor; keys without the ``omni:sensor:Core:`` prefix).

    Read: ``scanType`` (ROTARY / SOLID_STATE), ``rotationDirection`` (CW / CCW), ``scanRateBaseHz``,
    ``patternFiringRateHz`` (firings per second: columns = patternFiringRateHz / scanRateBaseHz),
    ``nearRangeM``, ``farRangeM``, ``minDistBetweenEchosM``, ``divergenceHorDeg``/``divergenceVerDeg``,
    and the first emitter state ``emitterState:s001:azimuthDeg``, ``elevationDeg``, ``fireTimeNs``.
    SOLID_STATE is read as one firing of all emitters (one column).
    """
    where = f"{prim}: omni:sensor:Core"
    el = attrs.get("emitterState:s001:elevationDeg")
    if el is None or len(el) == 0:
        raise SettingsError(f"{where}:emitterState:s001:elevationDeg is missing or empty (zero channels)")
    n = len(el)
    az = attrs.get("emitterState:s001:azimuthDeg") or [0.0] * n
    fire = attrs.get("emitterState:s001:fireTimeNs") or [0] * n
    if len(az) != n or len(fire) != n:
        raise SettingsError(f"{where}: emitter state arrays differ in length ({n} elevations)")
    rate = float(attrs.get("scanRateBaseHz", 10.0))
    scan_type = str(attrs.get("scanType", "ROTARY")).upper()
    if scan_type == "ROTARY":
        firing = float(attrs.get("patternFiringRateHz", 0.0))
        columns = max(1, int(round(firing / rate))) if firing > 0 else 1800
        params = {"elevation_deg": [float(v) for v in el], "azimuth_offset_deg": [float(v) for v in az],
                  "firing_offset_s": [float(v) * 1e-9 for v in fire], "columns": columns, "rate_hz": rate,
                  "direction": "cw" if str(attrs.get("rotationDirection", "CW")).upper() == "CW" else "ccw"}
    else:  # solid state: a fixed fan of emitters, fired once per frame
        params = {"elevation_deg": [float(v) for v in el], "azimuth_offset_deg": [float(v) for v in az],
                  "firing_offset_s": [float(v) * 1e-9 for v in fire], "columns": 1, "rate_hz": rate}
    spec = LidarSpec(
        name=prim, pattern="rotating", pattern_params=params,
        min_range_m=float(attrs.get("nearRangeM", 0.3)), max_range_m=float(attrs.get("farRangeM", 200.0)),
        divergence_h_rad=math.radians(float(attrs.get("divergenceHorDeg", 0.0))),
        divergence_v_rad=math.radians(float(attrs.get("divergenceVerDeg", 0.0))),
        min_echo_separation_m=float(attrs.get("minDistBetweenEchosM", 0.4)), rate_hz=rate,
    ).validate()
    beams_for(spec)
    return spec
