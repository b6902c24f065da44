"""Camera rays on the device: the same math as warp_rt.camera_model.generate_rays."""

from __future__ import annotations

import warp as wp

from .types import CameraData


@wp.struct
class CameraRay:
    """A camera ray clipped to the clipping range.

    The ray starts on the near plane: ``o = eye + t_near * d``; hits lie in
    ``0 <= t < t_max`` and their distance from the eye is ``t_near + t``.
    """

    o: wp.vec3
    d: wp.vec3  # unit, world space
    t_near: float
    t_max: float


@wp.func
def camera_ray(cam: CameraData, px: float, py: float) -> CameraRay:
    """Ray through continuous pixel coordinates (px, py); (0, 0) is the top-left corner."""
    fx = px / float(cam.width)
    fy = py / float(cam.height)
    sx = cam.window[0] + fx * (cam.window[1] - cam.window[0])
    sy = cam.window[3] - fy * (cam.window[3] - cam.window[2])
    m = cam.camera_to_world
    r = CameraRay()
    if cam.orthographic != 0:
        eye = wp.transform_point(m, wp.vec3(sx, sy, 0.0))
        dz = wp.transform_vector(m, wp.vec3(0.0, 0.0, -1.0))
        scale = wp.length(dz)  # world length of one camera-space unit along the view axis
        r.d = dz / scale
        r.t_near = cam.near * scale
        r.o = eye + r.t_near * r.d
        r.t_max = (cam.far - cam.near) * scale
        return r
    eye = wp.transform_point(m, wp.vec3(0.0, 0.0, 0.0))
    dc = wp.transform_vector(m, wp.vec3(sx, sy, -1.0))
    length = wp.length(dc)
    r.d = dc / length
    # the near and far planes are at camera-space z = -near, -far: along this ray at t = near * |dc|
    r.t_near = cam.near * length
    r.o = eye + r.t_near * r.d
    r.t_max = (cam.far - cam.near) * length
    return r


@wp.func
def camera_forward(cam: CameraData) -> wp.vec3:
    """Unit world-space view direction (camera -Z)."""
    return wp.normalize(wp.transform_vector(cam.camera_to_world, wp.vec3(0.0, 0.0, -1.0)))


@wp.func
def camera_eye(cam: CameraData) -> wp.vec3:
    return wp.transform_point(cam.camera_to_world, wp.vec3(0.0, 0.0, 0.0))
