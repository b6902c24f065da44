"""Radar sensor prims and what a radar needs from the stage (pxr stays in warp_rt.usd): the prim's
Omniverse radar attributes, the relative permittivity of what it can hit
(``primvars:warp_rt:radarPermittivity``), and the rigid velocity field of every instance and of the
sensor around the scan time.

The sensor prim is handled as the lidar's (:class:`warp_rt.usd.lidar_sensor.SensorStage`): any
Xformable, its local frame REP 103 (+X forward, +Y left, +Z up) unless ``axes="camera"``.
"""

from __future__ import annotations

import math

import numpy as np
from pxr import Usd

from ..core.errors import StageError
from .lidar_sensor import CAMERA_TO_REP103, SensorStage
from .velocity import VELOCITY_STEP

PERMITTIVITY_PRIMVAR = "primvars:warp_rt:radarPermittivity"
OMNI_RADAR_PREFIX = "omni:sensor:"


class RadarStage:
    """An opened stage and the radar's per-instance tables (no sensor prim needed: RCS computations)."""

    def __init__(self, path: str):
        from ..core.scene import WarningLog
        from .stage import open_stage

        self.path = str(path)
        self.stage = open_stage(self.path, WarningLog())
        self.time_codes_per_second = float(self.stage.GetTimeCodesPerSecond()) or 24.0

    def velocity_tables(self, instance_paths: dict, time: float | None) -> tuple[np.ndarray, np.ndarray]:
        """Per-instance velocity fields (:func:`warp_rt.usd.velocity.velocity_tables`)."""
        from .velocity import velocity_tables

        return velocity_tables(self.stage, self.time_codes_per_second, instance_paths, time)

    def permittivity_table(self, instance_paths: dict, time: float | None) -> np.ndarray:
        """[max instance id + 1] float32: eps_r per instance id, -1 for a perfect conductor (an authored
        ``inf``), 0 where none is authored (the kernel's material-class default).

        Raises:
            StageError: a value that is not a number or is <= 0 (names the prim).
        """
        if not instance_paths:
            return np.zeros(1, np.float32)
        tc = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)
        table = np.zeros(max(instance_paths) + 1, np.float32)
        cache: dict[str, object] = {}
        for iid, (path, index) in instance_paths.items():
            if path not in cache:
                cache[path] = self._find_permittivity(path, tc)
            value = cache[path]
            if isinstance(value, list):
                value = (value[index] if 0 <= index < len(value) else value[0]) if value else None
            if value is None:
                continue
            if math.isnan(value) or value <= 0.0:
                raise StageError(f"{self.path}: {path}: {PERMITTIVITY_PRIMVAR} must be > 0 (inf: a perfect "
                                 f"conductor), got {value!r}")
            table[iid] = -1.0 if math.isinf(value) else value
        return table

    def _find_permittivity(self, path: str, tc: Usd.TimeCode):
        p = self.stage.GetPrimAtPath(path)
        while p and not p.IsPseudoRoot():
            attr = p.GetAttribute(PERMITTIVITY_PRIMVAR)
            if attr and attr.HasAuthoredValue():
                value = attr.Get(tc)
                try:
                    if hasattr(value, "__len__") and not isinstance(value, str):
                        return [float(v) for v in value]
                    return float(value)
                except (TypeError, ValueError):
                    raise StageError(f"{self.path}: {path}: {PERMITTIVITY_PRIMVAR} is not a number") from None
            p = p.GetParent()
        return None


class RadarSensorStage(SensorStage, RadarStage):
    """An opened stage, its radar prim (as the lidar's SensorStage), and the radar's per-instance tables."""

    def omni_radar_attributes(self, time: float | None) -> dict:
        """Authored ``omni:sensor:*`` attributes of the prim (full names; arrays as lists)."""
        tc = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)
        out = {}
        for attr in self.prim.GetAttributes():
            name = attr.GetName()
            if name.startswith(OMNI_RADAR_PREFIX) and attr.HasAuthoredValue():
                value = attr.Get(tc)
                if hasattr(value, "__len__") and not isinstance(value, str):
                    value = list(value)
                out[name] = value
        return out

    def pose(self, time: float | None, axes: str = "rep103") -> np.ndarray:
        """Sensor-to-world [4, 4] at ``time`` (None: the default time)."""
        fix = CAMERA_TO_REP103 if axes == "camera" else np.eye(4)
        return self._world(Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)) @ fix

    def sensor_velocity(self, time: float | None) -> np.ndarray:
        """Velocity [scene units / s] of the sensor's origin at ``time`` (0 at the default time)."""
        if time is None:
            return np.zeros(3)
        a = self._world(Usd.TimeCode(time + VELOCITY_STEP))[:3, 3]
        b = self._world(Usd.TimeCode(time))[:3, 3]
        return (a - b) / VELOCITY_STEP * self.time_codes_per_second  # forward: as usd.velocity
