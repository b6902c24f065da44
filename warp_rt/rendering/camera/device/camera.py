"""Camera rays on the device: the same math as warp_rt.core.camera_model.generate_rays."""

from __future__ import annotations

import functools

import warp as wp

from ...device.types import CameraData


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


# ---------------------------------------------------------------------------
# The camera sample: produced in ONE place (warp_rt.rendering.integrators.shell) and
# turned into the primary ray by ONE function (generate_camera_ray).
# ---------------------------------------------------------------------------


@wp.struct
class CameraSample:
    """Where and when one camera sample looks, and which random stream it owns.

    The shell (warp_rt.rendering.integrators.shell.make_camera_kernel) fills it; every integrator
    receives it with the primary ray and draws its own dimensions from (seed, index).

    Camera models plug in here: ``lens`` (the thin lens's aperture sample) and ``time``
    (motion blur, rolling shutter) are drawn by the shell from the dimensions
    ``DIM_LENS_U``/``DIM_LENS_V``/``DIM_TIME`` (warp_rt.rendering.integrators.shell) and read
    by the camera's generate_camera_ray (:func:`make_generate_camera_ray`).
    """

    p_film: wp.vec2  # continuous pixel coordinates [px]; (0, 0) is the top-left corner of the image
    lens: wp.vec2  # uniform aperture sample in [0, 1)^2; (0.5, 0.5) = lens centre (unused without depth of field)
    time: float  # [time codes from the render time]: set by timed kernels (shutter_time), 0 otherwise
    seed: wp.uint32  # the pixel's random seed (warp_rt.rendering.device.sobol.pixel_seed)
    index: int  # sample index within the pixel: a pure function of it gives the sample's random numbers
    pixel: int  # y * width + x


#: Below this cosine to the view axis a ray is not clipped by the near/far planes but by spheres of
#: those radii (rays of fisheye lenses at or beyond 90 degrees).
CLIP_PLANE_MIN_COS = wp.constant(1.0e-6)

def make_camera_ray_lens(features):
    """``camera_ray_lens(cam, px, py, lu, lv)`` for a camera with a lens model and/or depth of field.

    Only the code of ``features.lens_model`` (warp_rt.core.lens.LensModel) and, when
    ``features.depth_of_field``, the thin lens are compiled.  ``(lu, lv)`` in [0, 1)^2 is the
    aperture sample (the sampler's camera dimensions); (0.5, 0.5) is the lens centre (the chief
    ray, used for the AOVs).  Pixel coordinates as :func:`camera_ray` ((0, 0) = top-left corner).
    A pixel outside the lens's field of view gets an empty ray (``t_max`` = 0: it hits nothing).
    """
    return make_camera_ray_lens_of(int(features.lens_model), bool(features.depth_of_field))


@functools.cache
def make_camera_ray_lens_of(model: int, dof: bool):
    from .lens import (
        lens_dir_ftheta,
        lens_dir_kannala_brandt,
        lens_dir_opencv_fisheye,
        lens_dir_opencv_pinhole,
        polygon_aperture,
    )
    from ...device.sampling import concentric_disk

    @wp.func
    def camera_ray_lens(cam: CameraData, px: float, py: float, lu: float, lv: float) -> CameraRay:
        if cam.orthographic != 0:
            return camera_ray(cam, px, py)
        valid = float(1.0)
        d_cam = wp.vec3(0.0, 0.0, -1.0)  # USD camera axes (x right, y up, looking down -z)
        if wp.static(model == 0):
            fx = px / float(cam.width)
            fy = py / float(cam.height)
            d_cam = wp.normalize(wp.vec3(cam.window[0] + fx * (cam.window[1] - cam.window[0]),
                                         cam.window[3] - fy * (cam.window[3] - cam.window[2]), -1.0))
        else:
            q = wp.vec4(0.0, 0.0, 1.0, 1.0)
            if wp.static(model == 1):
                q = lens_dir_opencv_pinhole(cam, px - 0.5, py - 0.5)
            if wp.static(model == 2):
                q = lens_dir_opencv_fisheye(cam, px - 0.5, py - 0.5)
            if wp.static(model == 3):
                q = lens_dir_ftheta(cam, px - 0.5, py - 0.5)
            if wp.static(model == 4):
                q = lens_dir_kannala_brandt(cam, px - 0.5, py - 0.5)
            d_cam = wp.normalize(wp.vec3(q[0], -q[1], -q[2]))  # OpenCV axes -> USD axes
            valid = q[3]
        o_cam = wp.vec3(0.0, 0.0, 0.0)
        if wp.static(dof):
            if cam.lens_radius > 0.0 and d_cam[2] < -CLIP_PLANE_MIN_COS:
                disk = wp.vec2(0.0, 0.0)
                if cam.aperture_blades >= 3:
                    disk = polygon_aperture(lu, lv, cam.aperture_blades)
                else:
                    disk = concentric_disk(lu, lv)
                focus = d_cam * (cam.focus_distance / -d_cam[2])  # on the plane z = -focusDistance
                o_cam = wp.vec3(disk[0] * cam.lens_radius, disk[1] * cam.lens_radius, 0.0)
                d_cam = wp.normalize(focus - o_cam)
        m = cam.camera_to_world
        r = CameraRay()
        r.d = wp.normalize(wp.transform_vector(m, d_cam))
        eye = wp.transform_point(m, o_cam)
        cos_axis = -d_cam[2]
        if cos_axis > CLIP_PLANE_MIN_COS:
            r.t_near = cam.near / cos_axis
            r.t_max = (cam.far - cam.near) / cos_axis
        else:
            r.t_near = cam.near
            r.t_max = cam.far - cam.near
        if valid < 0.5:
            r.t_max = 0.0
        r.o = eye + r.t_near * r.d
        return r

    return camera_ray_lens


def make_generate_camera_ray(features):
    """``generate_camera_ray(cam, cs) -> CameraRay`` for the camera of ``features``.

    The single place a camera model turns a CameraSample into a primary ray (world space,
    clipped to the clipping range): the lens model (``features.lens_model``: OpenCV
    pinhole/fisheye, f-theta, Kannala-Brandt K3) and the thin lens (``features.depth_of_field``, aperture
    sample ``cs.lens``) are compiled in under ``wp.static`` only where the camera has them;
    otherwise it is exactly :func:`camera_ray` (so ``fStop`` 0 and ``--no-dof`` render the
    pinhole image bit for bit).  No integrator contains camera code: the shell
    (warp_rt.rendering.integrators.shell) calls this and starts the ray at the scene box.
    """
    lens = bool(features.lens_distortion or features.depth_of_field)
    if not lens:
        return make_generate_camera_ray_of(None)
    return make_generate_camera_ray_of((int(features.lens_model), bool(features.depth_of_field)))


@functools.cache
def make_generate_camera_ray_of(key: tuple[int, bool] | None):
    lens = key is not None
    lens_ray = make_camera_ray_lens_of(*key) if lens else camera_ray_lens_unused

    @wp.func
    def generate_camera_ray(cam: CameraData, cs: CameraSample) -> CameraRay:
        if wp.static(lens):
            return lens_ray(cam, cs.p_film[0], cs.p_film[1], cs.lens[0], cs.lens[1])
        return camera_ray(cam, cs.p_film[0], cs.p_film[1])

    return generate_camera_ray


@wp.func
def camera_ray_lens_unused(cam: CameraData, px: float, py: float, lu: float, lv: float) -> CameraRay:
    """Placeholder lens ray of a pinhole camera (never called: ``wp.static`` drops the branch)."""
    return camera_ray(cam, px, py)
