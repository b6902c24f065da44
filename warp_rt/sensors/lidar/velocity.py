"""FMCW lidar radial velocity (as Aeva's sensors report): per point, d(range)/dt [m/s] from the hit
point's velocity (the object's animated transform around the scan time, warp_rt.usd.velocity) and the
sensor's own velocity (its pose track at the firing time); negative when the point approaches."""

from __future__ import annotations

import os

import numpy as np

#: Step of the sensor track's finite difference [s].
TRACK_STEP_S = 1.0e-3


def with_field(points: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``points`` with a ``radial_velocity`` float32 field appended (the PLY gains that property)."""
    dtype = np.dtype(points.dtype.descr + [("radial_velocity", "<f4")])
    out = np.zeros(len(points), dtype)
    for name in points.dtype.names:
        out[name] = points[name]
    out["radial_velocity"] = values
    return out


def radial_velocities(scene, stage, track, times_s: np.ndarray, world: np.ndarray, instance_id: np.ndarray,
                      start: float | None) -> np.ndarray:
    """[M] float32 radial velocity [m/s] of points ``world`` [M, 3] (scene units) fired at ``times_s`` [M].

    Args:
        stage: the sensor's pxr stage (None: open scene.source when it is a file; else objects are static).
        track: the sensor's motion.PoseTrack.  start: time code of the scan's start (None: all static).
    """
    n = len(world)
    if n == 0:
        return np.zeros(0, np.float32)
    mpu = float(scene.metrics.meters_per_unit) or 1.0
    _, pos = track.at(times_s)
    if track.times.shape[0] > 1:  # forward difference inside the track, backward at its end
        t_end = float(track.times[-1])
        lo = np.minimum(times_s, t_end - TRACK_STEP_S)
        _, p_hi = track.at(lo + TRACK_STEP_S)
        _, p_lo = track.at(lo)
        v_sensor = (np.asarray(p_hi) - np.asarray(p_lo)) / TRACK_STEP_S
    else:
        v_sensor = np.zeros((n, 3))
    v_obj = np.zeros((n, 3))
    if start is not None:
        if stage is None and isinstance(scene.source, str) and os.path.isfile(scene.source):
            from ...usd.radar_sensor import RadarStage

            st = RadarStage(scene.source)
            stage, tcps = st.stage, st.time_codes_per_second
        elif stage is not None:
            tcps = float(stage.GetTimeCodesPerSecond()) or 24.0
        if stage is not None:
            from ...usd.velocity import velocity_tables

            vm, vo = velocity_tables(stage, tcps, scene.instance_paths, start)
            ids = np.minimum(instance_id.astype(np.int64), len(vm) - 1)
            v_obj = np.einsum("nij,nj->ni", vm[ids].astype(np.float64), world) + vo[ids]
            v_obj[instance_id.astype(np.int64) >= len(vm)] = 0.0
    los = world - np.asarray(pos)
    los /= np.maximum(np.linalg.norm(los, axis=1, keepdims=True), 1e-30)
    return (np.sum((v_obj - v_sensor) * los, axis=1) * mpu).astype(np.float32)
