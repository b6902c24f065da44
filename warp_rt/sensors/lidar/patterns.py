"""Scan patterns as pure functions: parameters -> :class:`Beams` (no Warp, no USD).

Sensor frame (ROS REP 103): +X forward (azimuth 0), +Y left, +Z up; azimuth is counter-clockwise about
+Z seen from above (toward +Y), elevation is positive above the XY plane.  A beam's unit direction is
``(cos(el) cos(az), cos(el) sin(az), sin(el))``.  Angles are radians, times seconds from the start of
the scan, origins metres in the sensor frame.

Every pattern is deterministic: the same arguments give the same beams (the rosette is non-repetitive
across frames only through its ``t0`` argument).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...core.errors import SettingsError


@dataclass(frozen=True, eq=False)
class Beams:
    """The beams of one scan, in firing order within an organized (rings x columns) grid.

    Attributes:
        direction: [N, 3] float64 unit directions, sensor frame.
        origin: [N, 3] float64 beam origins [m], sensor frame (zero for a single-point sensor).
        time: [N] float64 firing time [s] from the scan's start.
        ring: [N] int32 channel (row of the range image).
        column: [N] int32 column of the range image.
        azimuth: [N] float64 nominal azimuth [rad], (-pi, pi].
        elevation: [N] float64 nominal elevation [rad].
        rings, columns: shape of the organized range image (ring, column) -> beam.
    """

    direction: np.ndarray
    origin: np.ndarray
    time: np.ndarray
    ring: np.ndarray
    column: np.ndarray
    azimuth: np.ndarray
    elevation: np.ndarray
    rings: int
    columns: int

    def __len__(self) -> int:
        return int(self.direction.shape[0])


def direction_from_angles(azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """[..., 3] unit vectors for azimuth/elevation [rad] (REP 103, azimuth CCW about +Z from +X)."""
    ce = np.cos(elevation)
    return np.stack([ce * np.cos(azimuth), ce * np.sin(azimuth), np.sin(elevation)], axis=-1)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles [rad] wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(a, np.float64), 2.0 * np.pi)


def _beams(az: np.ndarray, el: np.ndarray, time: np.ndarray, ring: np.ndarray, column: np.ndarray,
           origin: np.ndarray | None, rings: int, columns: int) -> Beams:
    az = wrap_angle(az.reshape(-1))
    el = el.reshape(-1).astype(np.float64)
    n = az.shape[0]
    org = np.zeros((n, 3)) if origin is None else np.ascontiguousarray(origin.reshape(n, 3), np.float64)
    return Beams(direction_from_angles(az, el), org, time.reshape(-1).astype(np.float64),
                 ring.reshape(-1).astype(np.int32), column.reshape(-1).astype(np.int32), az, el, rings, columns)


def rotating_pattern(
    elevation_deg,
    rate_hz: float,
    columns: int | None = None,
    column_period_s: float | None = None,
    azimuth_offset_deg=None,
    firing_offset_s=None,
    vertical_offset_m=None,
    direction: str = "ccw",
    start_azimuth_deg: float = 0.0,
) -> Beams:
    """A spinning multi-beam lidar: one column of C channels fired every column period.

    Column j starts at ``t_j = j * column_period_s``; channel k fires at ``t_j + firing_offset_s[k]``,
    when the head has turned to ``start + sign * 360 deg * rate_hz * t`` (sign +1 for ``ccw``, -1 for
    ``cw``), plus the channel's fixed ``azimuth_offset_deg[k]``.  Its elevation is ``elevation_deg[k]``.

    Args:
        elevation_deg: [C] channel elevations [deg], in channel (ring) order.
        rate_hz: revolutions per second.
        columns: columns per revolution (default: ``floor(1 / (rate_hz * column_period_s))``).
        column_period_s: time between column starts [s] (default ``1 / (rate_hz * columns)``).
        azimuth_offset_deg: [C] fixed azimuth offsets [deg] (default 0).
        firing_offset_s: [C] firing delay of each channel within its column [s] (default 0).
        vertical_offset_m: [C] height of each channel's origin above the sensor origin [m] (default 0).
        direction: ``ccw`` or ``cw`` seen from above (+Z).
        start_azimuth_deg: azimuth of column 0 [deg].

    Raises:
        SettingsError: no channels, a non-positive rate or column count, table lengths that differ.
    """
    el = np.asarray(elevation_deg, np.float64).reshape(-1)
    c = el.shape[0]
    if c == 0:
        raise SettingsError("lidar pattern: zero channels (the elevation table is empty)")
    if not (rate_hz > 0.0 and math.isfinite(rate_hz)):
        raise SettingsError(f"lidar pattern: rotation rate must be > 0 Hz, got {rate_hz!r}")
    if columns is None:
        if column_period_s is None or not column_period_s > 0.0:
            raise SettingsError("lidar pattern: give columns or a positive column period")
        columns = int(math.floor(1.0 / (rate_hz * column_period_s) + 1e-9))
    columns = int(columns)
    if columns <= 0:
        raise SettingsError(f"lidar pattern: columns must be > 0, got {columns}")
    period = float(column_period_s) if column_period_s else 1.0 / (rate_hz * columns)
    if direction not in ("ccw", "cw"):
        raise SettingsError(f"lidar pattern: direction must be 'ccw' or 'cw', got {direction!r}")

    def table(values, name: str) -> np.ndarray:
        if values is None:
            return np.zeros(c)
        arr = np.asarray(values, np.float64).reshape(-1)
        if arr.shape[0] != c:
            raise SettingsError(f"lidar pattern: {name} has {arr.shape[0]} entries for {c} channels")
        return arr

    az_off = np.radians(table(azimuth_offset_deg, "azimuth_offset_deg"))
    fire = table(firing_offset_s, "firing_offset")
    vert = table(vertical_offset_m, "vertical_offset_m")
    sign = 1.0 if direction == "ccw" else -1.0
    col = np.arange(columns)
    t = col[None, :] * period + fire[:, None]  # [C, W]
    az = math.radians(start_azimuth_deg) + sign * 2.0 * math.pi * rate_hz * t + az_off[:, None]
    elv = np.broadcast_to(np.radians(el)[:, None], (c, columns))
    ring = np.broadcast_to(np.arange(c)[:, None], (c, columns))
    column = np.broadcast_to(col[None, :], (c, columns))
    origin = np.zeros((c, columns, 3))
    origin[..., 2] = vert[:, None]
    return _beams(az, elv, t, ring, column, origin, c, columns)


def uniform_elevations(channels: int, low_deg: float, high_deg: float) -> np.ndarray:
    """[channels] elevations [deg] evenly spaced from low to high (both included; one channel: their mean)."""
    if channels <= 0:
        raise SettingsError(f"--channels must be > 0, got {channels}")
    if not (math.isfinite(low_deg) and math.isfinite(high_deg)) or low_deg > high_deg:
        raise SettingsError(f"--vfov {low_deg} {high_deg}: needs LOW <= HIGH (degrees)")
    if channels == 1:
        return np.array([0.5 * (low_deg + high_deg)])
    return np.linspace(low_deg, high_deg, channels)


def generic_rotating(channels: int, vfov_deg: tuple[float, float], hres_deg: float, rate_hz: float,
                     direction: str = "ccw") -> Beams:
    """A generic spinning lidar: ``channels`` evenly spaced over ``vfov_deg``, ``hres_deg`` between columns."""
    if not (hres_deg > 0.0 and math.isfinite(hres_deg)):
        raise SettingsError(f"--hres must be > 0 degrees, got {hres_deg!r}")
    columns = max(1, int(round(360.0 / hres_deg)))
    return rotating_pattern(uniform_elevations(channels, *vfov_deg), rate_hz, columns=columns, direction=direction)


def rosette_pattern(points: int, fov_deg: float, rate_hz: float, w1_hz: float, w2_hz: float,
                    t0: float = 0.0) -> Beams:
    """A non-repetitive solid-state rosette (Risley prism pair, as Livox sensors scan).

    Two prisms rotating at ``w1_hz`` and ``-w2_hz`` deflect the beam by the sum of two equal rotating
    vectors: ``(a, b) = R/2 * (cos(2 pi w1 t) + cos(2 pi w2 t), sin(2 pi w1 t) - sin(2 pi w2 t))`` with R
    the FOV's half-angle, so the trace is a rose curve that never closes when w1 / w2 is irrational
    (Liu et al., "Livox Mid-40 ... non-repetitive scanning", and Li, "Risley prism beam steering").
    ``points`` samples are taken evenly over one frame (1 / rate_hz seconds) starting at absolute time
    ``t0`` [s]: consecutive frames (t0 = k / rate_hz) cover new parts of the FOV.

    The beam points along +X deflected by (a, b): azimuth a, elevation b (small-angle parametrisation of
    the prism deflection).  One ring; columns = points.
    """
    if points <= 0:
        raise SettingsError(f"rosette pattern: points must be > 0, got {points}")
    if not (rate_hz > 0.0 and fov_deg > 0.0):
        raise SettingsError("rosette pattern: rate and FOV must be > 0")
    t = np.arange(points) / (points * rate_hz)
    ta = t0 + t
    half = math.radians(fov_deg) / 2.0
    a = 0.5 * half * (np.cos(2 * math.pi * w1_hz * ta) + np.cos(2 * math.pi * w2_hz * ta))
    b = 0.5 * half * (np.sin(2 * math.pi * w1_hz * ta) - np.sin(2 * math.pi * w2_hz * ta))
    zeros = np.zeros(points, np.int32)
    return _beams(a, b, t, zeros, np.arange(points), None, 1, points)


def grid_pattern(resolution_m: float, size_m: tuple[float, float],
                 direction: tuple[float, float, float] = (0.0, 0.0, -1.0)) -> Beams:
    """Isaac Lab's ``GridPatternCfg``: parallel rays from a grid of origins in the sensor's XY plane.

    Origins at ``x = -L/2 .. L/2``, ``y = -W/2 .. W/2`` every ``resolution_m`` (Isaac Lab's ``xy``
    ordering: x varies fastest), all rays along ``direction`` (default straight down).  ring = y index,
    column = x index; all fired at t = 0.
    """
    if not (resolution_m > 0.0):
        raise SettingsError(f"grid pattern: resolution must be > 0 m, got {resolution_m!r}")
    length, width = float(size_m[0]), float(size_m[1])
    if length < 0 or width < 0:
        raise SettingsError("grid pattern: size must be >= 0")
    x = np.arange(-length / 2.0, length / 2.0 + 1.0e-9, resolution_m)
    y = np.arange(-width / 2.0, width / 2.0 + 1.0e-9, resolution_m)
    gy, gx = np.meshgrid(y, x, indexing="ij")
    d = np.asarray(direction, np.float64)
    if not np.linalg.norm(d) > 0:
        raise SettingsError("grid pattern: direction must not be zero")
    d = d / np.linalg.norm(d)
    n = gx.size
    az = np.full(n, math.atan2(d[1], d[0]))
    el = np.full(n, math.asin(np.clip(d[2], -1.0, 1.0)))
    origin = np.stack([gx.reshape(-1), gy.reshape(-1), np.zeros(n)], axis=-1)
    ring = np.broadcast_to(np.arange(len(y))[:, None], gx.shape)
    col = np.broadcast_to(np.arange(len(x))[None, :], gx.shape)
    beams = _beams(az, el, np.zeros(n), ring, col, origin, len(y), len(x))
    return Beams(np.broadcast_to(d, (n, 3)).copy(), beams.origin, beams.time, beams.ring, beams.column,
                 beams.azimuth, beams.elevation, beams.rings, beams.columns)


def pinhole_pattern(width: int, height: int, focal_length_mm: float = 24.0,
                    horizontal_aperture_mm: float = 20.955) -> Beams:
    """Isaac Lab's ``PinholeCameraPatternCfg``: one ray per pixel centre of a pinhole camera looking along +X.

    Pixel (u, v) (u right, v down) maps to the sensor-frame direction ``normalize(f, -(u + 0.5 - W/2) p,
    -(v + 0.5 - H/2) p)`` with p = horizontal_aperture / W (square pixels, Isaac Lab's defaults: 24 mm focal
    length, 20.955 mm aperture).  ring = row v, column = u; all fired at t = 0.
    """
    if width <= 0 or height <= 0:
        raise SettingsError(f"pinhole pattern: width and height must be > 0, got {width}x{height}")
    if not (focal_length_mm > 0 and horizontal_aperture_mm > 0):
        raise SettingsError("pinhole pattern: focal length and aperture must be > 0")
    p = horizontal_aperture_mm / width
    v, u = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    y = -(u + 0.5 - width / 2.0) * p
    z = -(v + 0.5 - height / 2.0) * p
    d = np.stack([np.full(u.shape, focal_length_mm), y, z], axis=-1).reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    az = np.arctan2(d[:, 1], d[:, 0])
    el = np.arcsin(np.clip(d[:, 2], -1, 1))
    return _beams(az, el, np.zeros(d.shape[0]), v, u, None, height, width)
