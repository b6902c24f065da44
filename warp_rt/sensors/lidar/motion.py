"""Sensor poses at firing times: a track of (time, sensor-to-world) knots, interpolated per beam.

The USD reader (``warp_rt.usd.lidar_sensor``) evaluates the sensor prim's world transform at the scan's
knots (evenly spaced over the scan plus every authored time sample inside it); between knots the
translation is interpolated linearly and the rotation by spherical linear interpolation, by the
renderer's own key interpolation (``warp_rt.core.motion_keys``, as motion blur does), which is what USD's
linear interpolation of a translate/rotate stack gives to within the knot spacing.  Scale is removed (polar decomposition): rays keep unit directions in world units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...core.motion_keys import rigid_part


#: The rotation + translation part of an affine 4x4 (scale and shear removed): motion_keys.rigid_part.
rigid = rigid_part


@dataclass(frozen=True, eq=False)
class PoseTrack:
    """Sensor-to-world rigid transforms at knot times.

    Attributes:
        times: [K] float64 seconds from the scan's start, increasing.
        matrices: [K, 4, 4] float64 sensor-to-world (scene units, column convention).
    """

    times: np.ndarray
    matrices: np.ndarray

    @staticmethod
    def static(matrix: np.ndarray) -> "PoseTrack":
        return PoseTrack(np.zeros(1), rigid(matrix)[None])

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rotations [N, 3, 3] and positions [N, 3] at times t [N] (clamped to the knots)."""
        t = np.asarray(t, np.float64)
        if self.times.shape[0] == 1:
            m = self.matrices[0]
            return np.broadcast_to(m[:3, :3], (t.shape[0], 3, 3)), np.broadcast_to(m[:3, 3], (t.shape[0], 3))
        from ...core.motion_keys import make_keys, rigid_poses_at

        return rigid_poses_at(make_keys(self.times, self.matrices), t)
