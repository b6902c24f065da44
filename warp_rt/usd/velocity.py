"""Velocities of what a stage holds, from its animated transforms (radar Doppler, FMCW lidar).

The velocity of a world point x on a rigidly moving prim is V x + v0, with
[V | v0] = (M(t + h) - M(t)) M(t)^-1 / h the forward difference of its local-to-world matrix M, per
second: exact inside a segment of USD's linear interpolation between time samples, and at a sample the
motion that follows it (so a scan at the first sample sees the motion, not USD's held value before it).
"""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom

#: Step of the forward difference [time codes].
VELOCITY_STEP = 1.0e-2
#: Entries of a velocity field are clipped to +-this [1/s, scene units/s] before the float32 tables.
MAX_FIELD = 1.0e30


def velocity_tables(stage, time_codes_per_second: float, instance_paths: dict,
                    time: float | None) -> tuple[np.ndarray, np.ndarray]:
    """(V [I, 3, 3], v0 [I, 3]) float32 per instance id [scene units / s]; zero at the default time.

    A PointInstancer's instances move with the instancer (their own index motion is not differentiated).
    """
    size = max(instance_paths) + 1 if instance_paths else 1
    vm = np.zeros((size, 3, 3), np.float32)
    vo = np.zeros((size, 3), np.float32)
    if time is None:
        return vm, vo
    cache: dict[str, np.ndarray | None] = {}
    for iid, (path, _index) in instance_paths.items():
        if path not in cache:
            prim = stage.GetPrimAtPath(path)
            cache[path] = velocity_field(prim, time, time_codes_per_second) \
                if prim and prim.IsA(UsdGeom.Xformable) else None
        a = cache[path]
        if a is not None:  # clipped to what float32 holds (absurd stages: fuzz finding with --radar, seed 34)
            a = np.clip(a, -MAX_FIELD, MAX_FIELD)
            vm[iid], vo[iid] = a[:3, :3], a[:3, 3]
    return vm, vo


def velocity_field(prim, time: float, time_codes_per_second: float) -> np.ndarray | None:
    """[4, 4] (V | v0) of an Xformable prim at ``time`` [per second]; None when static or singular."""
    xf = UsdGeom.Xformable(prim)

    def world(t: float) -> np.ndarray:
        return np.array(xf.ComputeLocalToWorldTransform(Usd.TimeCode(t)), np.float64).T

    m = world(time)
    try:
        inv = np.linalg.inv(m)
    except np.linalg.LinAlgError:
        return None
    a = (world(time + VELOCITY_STEP) - m) @ inv
    a *= time_codes_per_second / VELOCITY_STEP
    return a if np.any(a != 0.0) and np.all(np.isfinite(a)) else None
