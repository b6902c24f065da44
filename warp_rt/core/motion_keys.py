"""Transform keys for motion blur (host side, numpy): decomposition, interpolation, swept bounds.

A moving object, camera or light carries ``TransformKeys``: its object-to-world matrix at the authored
time samples inside the shutter interval (and at the interval's ends), each decomposed as
``M = T R S`` (translation, a unit quaternion, a symmetric stretch from the polar decomposition,
as pbrt's AnimatedTransform does).  Between keys the translation and the stretch are blended
linearly and the rotation by quaternion slerp along the shorter arc (``GfSlerp``); outside the
keys the nearest key holds.  ``warp_rt.rendering.motion.device`` is the device copy of ``interpolate``.

Times are time-code offsets from the render time (``Scene.time``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Sub-steps per key segment when sweeping a box along its motion (swept_bounds).
SWEEP_STEPS = 16


@dataclass(frozen=True)
class TransformKeys:
    """Object-to-world transforms at K >= 2 increasing times.

    Attributes:
        times: [K] time-code offsets from the render time, strictly increasing.
        translation: [K, 3].
        rotation: [K, 4] unit quaternions (x, y, z, w), consecutive ones in the same hemisphere.
        stretch: [K, 3, 3] symmetric (scale and shear).
    """

    times: np.ndarray
    translation: np.ndarray
    rotation: np.ndarray
    stretch: np.ndarray


@dataclass
class SceneMotion:
    """What moves in a scene over the widest camera shutter (``warp_rt.usd.motion.read_motion``).

    Attributes:
        instances: row of ``Scene.instances`` -> its keys.
        shapes: row of ``Scene.shapes`` -> its keys.
        cameras: camera prim path -> its keys (camera_to_world, orthonormalised).
        lights: UsdLux light prim path -> its keys (object_to_world; every kind but the DomeLight and
            PortalLights, which keep their pose at the render time).
        prototypes: index of ``Scene.prototypes`` -> its time-sampled points (deforming meshes).
        shutters: camera prim path -> its authored CameraShutter (every camera).
        interval: (open, close) time-code offsets the keys cover.
        time_codes_per_second: the stage's (rolling-shutter line times are in seconds).
    """

    instances: dict[int, TransformKeys] = field(default_factory=dict)
    shapes: dict[int, TransformKeys] = field(default_factory=dict)
    cameras: dict[str, TransformKeys] = field(default_factory=dict)
    lights: dict[str, TransformKeys] = field(default_factory=dict)
    prototypes: dict[int, "PointKeys"] = field(default_factory=dict)
    shutters: dict = field(default_factory=dict)  # camera path -> warp_rt.core.shutter.CameraShutter
    interval: tuple[float, float] = (0.0, 0.0)
    time_codes_per_second: float = 24.0

    @property
    def moving(self) -> bool:
        return bool(self.instances or self.shapes or self.cameras or self.prototypes or self.lights)


@dataclass(frozen=True)
class PointKeys:
    """A deforming mesh's vertices at K >= 2 increasing times (prototype frame), blended linearly.

    Attributes:
        times: [K] time-code offsets from the render time.
        points: [K, N, 3] float32, N the prototype's vertex count.
    """

    times: np.ndarray
    points: np.ndarray

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """[3], [3]: the box of every key's vertices (a linear blend stays inside it)."""
        return self.points.min(axis=(0, 1)).astype(np.float64), self.points.max(axis=(0, 1)).astype(np.float64)


def decompose(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """[4, 4] column-convention affine -> (translation [3], quaternion xyzw [4], stretch [3, 3]).

    Polar decomposition by SVD: ``A = U S V^T = (U V^T)(V S V^T)``; a mirror goes into the
    stretch (``R -> -R``, ``S -> -S``) so that R stays a proper rotation.
    """
    from scipy.spatial.transform import Rotation

    m = np.asarray(m, np.float64)
    a = m[:3, :3]
    u, s, vt = np.linalg.svd(a)
    r = u @ vt
    p = vt.T @ np.diag(s) @ vt
    if np.linalg.det(r) < 0.0:
        r, p = -r, -p
    return m[:3, 3].copy(), Rotation.from_matrix(r).as_quat(), p


def compose(t: np.ndarray, q: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Inverse of decompose: [4, 4]."""
    from scipy.spatial.transform import Rotation

    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat(q).as_matrix() @ s
    out[:3, 3] = t
    return out


def make_keys(times, matrices) -> TransformKeys:
    """TransformKeys from [K] times and [K, 4, 4] matrices (quaternions made hemisphere-consistent)."""
    times = np.asarray(times, np.float64)
    parts = [decompose(m) for m in matrices]
    t = np.array([p[0] for p in parts])
    q = np.array([p[1] for p in parts])
    s = np.array([p[2] for p in parts])
    for k in range(1, len(q)):
        if np.dot(q[k - 1], q[k]) < 0.0:
            q[k] = -q[k]
    return TransformKeys(times, t, q, s)


#: Above this |q0 . q1| the keys nearly coincide: normalised lerp instead of slerp (no division by sin 0).
SLERP_NLERP_DOT = 0.9995


def slerp(q0: np.ndarray, q1: np.ndarray, a) -> np.ndarray:
    """Shorter-arc quaternion slerp of q0, q1 [..., 4] by a (a scalar or [...]); nlerp where the keys
    (nearly) coincide.  The one host slerp (device.motion.key_slerp is its device copy)."""
    q0 = np.asarray(q0, np.float64)
    q1 = np.asarray(q1, np.float64)
    a = np.asarray(a, np.float64)[..., None]
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0.0, -q1, q1)
    d = np.abs(d)
    near = d > SLERP_NLERP_DOT
    lerp = q0 + a * (q1 - q0)
    lerp = lerp / np.linalg.norm(lerp, axis=-1, keepdims=True)
    theta = np.arccos(np.minimum(d, 1.0))
    sin_t = np.where(near, 1.0, np.sin(theta))
    return np.where(near, lerp, (np.sin((1.0 - a) * theta) * q0 + np.sin(a * theta) * q1) / sin_t)


def rigid_part(m: np.ndarray) -> np.ndarray:
    """Rigid part of an affine [4, 4] matrix (column convention): rotation + translation.

    The rotation is the nearest proper rotation (polar decomposition via SVD), so scale and shear are
    removed; a mirrored matrix keeps its handedness flip out (the last singular axis is flipped).
    """
    m = np.asarray(m, np.float64)
    u, _, vt = np.linalg.svd(m[:3, :3])
    r = u @ vt
    if np.linalg.det(r) < 0.0:
        u[:, -1] = -u[:, -1]
        r = u @ vt
    out = np.eye(4)
    out[:3, :3] = r
    out[:3, 3] = m[:3, 3]
    return out


def interpolate(keys: TransformKeys, time: float) -> np.ndarray:
    """The [4, 4] object-to-world matrix at ``time`` (clamped to the keys)."""
    times = keys.times
    if time <= times[0]:
        return compose(keys.translation[0], keys.rotation[0], keys.stretch[0])
    if time >= times[-1]:
        return compose(keys.translation[-1], keys.rotation[-1], keys.stretch[-1])
    k = int(np.searchsorted(times, time, side="right")) - 1
    a = (time - times[k]) / (times[k + 1] - times[k])
    t = (1.0 - a) * keys.translation[k] + a * keys.translation[k + 1]
    s = (1.0 - a) * keys.stretch[k] + a * keys.stretch[k + 1]
    return compose(t, slerp(keys.rotation[k], keys.rotation[k + 1], a), s)


def rigid_poses_at(keys: TransformKeys, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations [N, 3, 3] and translations [N, 3] at ``times`` [N] (clamped to the keys), vectorised.

    The same interpolation as :func:`interpolate` (translations linearly, rotations by the keys'
    shorter-arc slerp, nlerp for nearly equal keys) without the stretch: for rigid tracks such as a
    sensor's pose (``warp_rt.sensors.lidar.motion``).
    """
    from scipy.spatial.transform import Rotation

    t = np.clip(np.asarray(times, np.float64), keys.times[0], keys.times[-1])
    if len(keys.times) == 1:
        rot = np.broadcast_to(Rotation.from_quat(keys.rotation[0]).as_matrix(), (len(t), 3, 3))
        return rot, np.broadcast_to(keys.translation[0], (len(t), 3))
    k = np.clip(np.searchsorted(keys.times, t, side="right") - 1, 0, len(keys.times) - 2)
    a = ((t - keys.times[k]) / (keys.times[k + 1] - keys.times[k]))[:, None]
    q = slerp(keys.rotation[k], keys.rotation[k + 1], a[:, 0])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    pos = (1.0 - a) * keys.translation[k] + a * keys.translation[k + 1]
    return Rotation.from_quat(q).as_matrix(), pos


def swept_bounds(lo: np.ndarray, hi: np.ndarray, keys: TransformKeys) -> tuple[np.ndarray, np.ndarray]:
    """World box [3], [3] covering the local box (lo, hi) over the whole motion.

    The box's corners are carried to SWEEP_STEPS poses per key segment; the union is grown by the
    largest corner displacement between neighbouring poses (a point's displacement under two affine
    poses is affine in the point, so its maximum over the box is at a corner; between neighbouring
    poses the path stays within that distance of one of them for rotations under ~90 deg a step).
    """
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])],
                       np.float64)
    steps = [keys.times[0]]
    for k in range(len(keys.times) - 1):
        steps += list(np.linspace(keys.times[k], keys.times[k + 1], SWEEP_STEPS + 1)[1:])
    prev = None
    world_lo = np.full(3, np.inf)
    world_hi = np.full(3, -np.inf)
    pad = 0.0
    for t in steps:
        m = interpolate(keys, float(t))
        p = corners @ m[:3, :3].T + m[:3, 3]
        world_lo = np.minimum(world_lo, p.min(0))
        world_hi = np.maximum(world_hi, p.max(0))
        if prev is not None:
            pad = max(pad, float(np.linalg.norm(p - prev, axis=1).max()))
        prev = p
    return world_lo - pad, world_hi + pad
