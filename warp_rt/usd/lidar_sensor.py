"""Lidar sensor prims: poses at firing times, Omniverse ``omni:sensor:Core:*`` attributes, and the
``primvars:warp_rt:lidarReflectance`` of what a lidar can hit (pxr stays in warp_rt.usd).

The sensor is any Xformable prim.  Its local frame is the lidar's frame (ROS REP 103: +X forward, +Y
left, +Z up) unless ``axes="camera"`` says it follows the USD camera convention (-Z forward, +Y up), as
some authoring tools place sensors.
"""

from __future__ import annotations

import math

import numpy as np
from pxr import Gf, Usd, UsdGeom

from ..core.errors import StageError
from ..core.scene import WarningLog
from .stage import open_stage

OMNI_CORE_PREFIX = "omni:sensor:Core:"
REFLECTANCE_PRIMVAR = "primvars:warp_rt:lidarReflectance"
#: Camera frame (-Z forward, +Y up, +X right) -> REP 103 (+X forward, +Y left, +Z up): columns are the
#: REP 103 axes written in camera coordinates.
CAMERA_TO_REP103 = np.array([[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


class SensorStage:
    """An opened stage and its sensor prim (opened once per scan command)."""

    def __init__(self, path: str, prim_path: str):
        self.path = str(path)
        self.stage = open_stage(self.path, WarningLog())
        prim = self.stage.GetPrimAtPath(prim_path) if prim_path.startswith("/") else Usd.Prim()
        if not prim or not prim.IsValid():
            raise StageError(f"--sensor {prim_path}: no such prim in {self.path}")
        if not prim.IsA(UsdGeom.Xformable):
            raise StageError(f"--sensor {prim_path}: {prim.GetTypeName() or 'typeless prim'} is not Xformable in "
                             f"{self.path}")
        self.prim = prim
        self.prim_path = prim_path
        self.time_codes_per_second = float(self.stage.GetTimeCodesPerSecond()) or 24.0

    def omni_attributes(self, time: float | None) -> dict:
        """``omni:sensor:Core:*`` values (prefix stripped; arrays as lists), empty when there are none."""
        tc = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)
        out = {}
        for attr in self.prim.GetAttributes():
            name = attr.GetName()
            if name.startswith(OMNI_CORE_PREFIX) and attr.HasAuthoredValue():
                value = attr.Get(tc)
                if hasattr(value, "__len__") and not isinstance(value, str):
                    value = [float(v) if not isinstance(v, str) else v for v in value]
                out[name[len(OMNI_CORE_PREFIX):]] = value
        return out

    def _world(self, tc: Usd.TimeCode) -> np.ndarray:
        m = np.array(UsdGeom.Xformable(self.prim).ComputeLocalToWorldTransform(tc), np.float64).T
        if not np.all(np.isfinite(m)):
            raise StageError(f"{self.path}: {self.prim_path}: transform contains NaN or Inf")
        return m

    def sample_times(self, start: float, end: float) -> list[float]:
        """Authored xform time samples of the prim and its ancestors strictly inside (start, end)."""
        interval = Gf.Interval(start, end, False, False)
        out: set[float] = set()
        p = self.prim
        while p and not p.IsPseudoRoot():
            if p.IsA(UsdGeom.Xformable):
                for op in UsdGeom.Xformable(p).GetOrderedXformOps():
                    out.update(op.GetAttr().GetTimeSamplesInInterval(interval))
            p = p.GetParent()
        return sorted(out)

    def pose_knots(self, start: float | None, duration_s: float, knots: int, axes: str = "rep103"):
        """(times [K] s from the scan start, sensor-to-world [K, 4, 4]) over the scan.

        ``start`` None: the default time (no motion; one knot).  Else K evenly spaced knots over
        [start, start + duration] in time codes, plus the authored samples inside.
        """
        fix = CAMERA_TO_REP103 if axes == "camera" else np.eye(4)
        if start is None or duration_s <= 0.0:
            tc = Usd.TimeCode.Default() if start is None else Usd.TimeCode(start)
            return np.zeros(1), (self._world(tc) @ fix)[None]
        if not math.isfinite(start):
            raise StageError(f"--time {start}: must be finite")
        end = start + duration_s * self.time_codes_per_second
        codes = sorted(set(np.linspace(start, end, max(2, knots)).tolist()) | set(self.sample_times(start, end)))
        mats = np.stack([self._world(Usd.TimeCode(c)) @ fix for c in codes])
        return (np.asarray(codes) - start) / self.time_codes_per_second, mats

    def reflectance_table(self, instance_paths: dict, time: float | None) -> np.ndarray:
        """[max instance id + 1] float32 reflectance per instance id; -1 where none is authored.

        The primvar is looked up on the instance's prim and its ancestors (constant primvars inherit down
        the namespace).  On a PointInstancer an array value gives one reflectance per instance index.
        """
        if not instance_paths:
            return np.full(1, -1.0, np.float32)
        tc = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)
        table = np.full(max(instance_paths) + 1, -1.0, np.float32)
        cache: dict[str, object] = {}
        for iid, (path, index) in instance_paths.items():
            if path not in cache:
                cache[path] = self._find_reflectance(path, tc)
            value = cache[path]
            if value is None:
                continue
            if isinstance(value, list):
                if not value:
                    continue
                value = value[index] if 0 <= index < len(value) else value[0]
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                raise StageError(f"{self.path}: {path}: {REFLECTANCE_PRIMVAR} must be in [0, 1], got {value!r}")
            table[iid] = value
        return table

    def _find_reflectance(self, path: str, tc: Usd.TimeCode):
        p = self.stage.GetPrimAtPath(path)
        while p and not p.IsPseudoRoot():
            attr = p.GetAttribute(REFLECTANCE_PRIMVAR)
            if attr and attr.HasAuthoredValue():
                value = attr.Get(tc)
                if hasattr(value, "__len__"):
                    return [float(v) for v in value]
                try:
                    return float(value)
                except (TypeError, ValueError):
                    raise StageError(f"{self.path}: {path}: {REFLECTANCE_PRIMVAR} is not a number") from None
            p = p.GetParent()
        return None
