"""warp_rt.core.motion_keys: the one home of transform-key interpolation (motion blur and lidar poses)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from warp_rt.core.motion_keys import interpolate, make_keys, rigid_poses_at
from warp_rt.sensors.lidar.motion import PoseTrack


def _track(n: int = 6, seed: int = 3):
    rng = np.random.default_rng(seed)
    m = np.tile(np.eye(4), (n, 1, 1))
    m[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    m[:, :3, 3] = rng.normal(size=(n, 3)) * 5
    return np.sort(rng.uniform(0, 1, n)), m, rng


def test_rigid_poses_equal_scipy_slerp_and_the_scalar_interpolation():
    times, m, rng = _track()
    t = rng.uniform(times[0] - 0.2, times[-1] + 0.2, 500)  # inside and clamped outside
    rot, pos = rigid_poses_at(make_keys(times, m), t)
    tc = np.clip(t, times[0], times[-1])
    np.testing.assert_allclose(rot, Slerp(times, Rotation.from_matrix(m[:, :3, :3]))(tc).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(pos, np.stack([np.interp(tc, times, m[:, i, 3]) for i in range(3)], -1), atol=1e-12)
    keys = make_keys(times, m)
    for j in range(0, 500, 50):
        full = interpolate(keys, float(t[j]))
        np.testing.assert_allclose(full[:3, :3], rot[j], atol=1e-12)
        np.testing.assert_allclose(full[:3, 3], pos[j], atol=1e-12)


def test_lidar_pose_track_uses_the_same_interpolation():
    times, m, rng = _track(4, seed=9)
    t = rng.uniform(times[0], times[-1], 64)
    rot, pos = PoseTrack(times, m).at(t)
    ref_rot, ref_pos = rigid_poses_at(make_keys(times, m), t)
    np.testing.assert_array_equal(rot, ref_rot)
    np.testing.assert_array_equal(pos, ref_pos)


def test_nearly_equal_keys_do_not_divide_by_zero():
    m = np.tile(np.eye(4), (2, 1, 1))
    m[1, :3, :3] = Rotation.from_rotvec([0, 0, 1e-9]).as_matrix()
    rot, _ = rigid_poses_at(make_keys([0.0, 1.0], m), np.linspace(0, 1, 5))
    assert np.all(np.isfinite(rot))
    np.testing.assert_allclose(rot, np.broadcast_to(np.eye(3), rot.shape), atol=1e-8)
