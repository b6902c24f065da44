"""Thin lens (depth of field) in USD's units, and the camera's lens data for the device.

USD (``UsdGeomCamera``, ``GfCamera``): ``focalLength`` and the apertures are in tenths of a scene
unit, ``focusDistance`` in scene units, ``fStop`` the f-number (0 = pinhole).  The aperture
diameter is ``focalLength * 0.1 / fStop`` scene units.

Model (as pbrt's and Hydra renderers'): the pinhole image stays the image of the plane in focus,
rays start on a disk (or a polygon of ``aperture_blades``) of that diameter about the camera
origin and pass through the pinhole ray's point on the plane ``z = -focusDistance``.  A point at
distance ``d`` along the axis then blurs to a circle of confusion of diameter

    c = A |d - d_f| / (d d_f)   [tangent units on the z = -1 plane]
      = c * width / (xmax - xmin)   [pixels]

with A the aperture diameter and d_f the focus distance (:func:`circle_of_confusion_px`).
"""

from __future__ import annotations

import math

import numpy as np

from ...core.camera_model import APERTURE_UNIT
from ...core.scene import Camera, Projection


def aperture_diameter(camera: Camera) -> float:
    """Entrance pupil diameter [scene units]: focal length / f-number (0 for a pinhole)."""
    if camera.f_stop <= 0.0 or camera.projection != Projection.PERSPECTIVE:
        return 0.0
    return camera.focal_length * APERTURE_UNIT / camera.f_stop


def circle_of_confusion_px(camera: Camera, model, depth: float) -> float:
    """Blur circle diameter [px] of a point at ``depth`` [scene units] along the view axis."""
    a = aperture_diameter(camera)
    df = camera.focus_distance
    xmin, xmax, _, _ = model.window
    return a * abs(depth - df) / (depth * df) * model.width / (xmax - xmin)


def dof_enabled(camera: Camera, settings) -> bool:
    return aperture_diameter(camera) > 0.0 and (settings is None or settings.dof is not False)


def fill_camera_lens(cam, camera: Camera | None, model, settings) -> None:
    """Write the lens model and thin-lens fields of a CameraData struct (zeros when unused or no camera)."""
    import warp as wp

    zero = wp.vec4(0.0, 0.0, 0.0, 0.0)
    cam.lens_fc, cam.lens_k0, cam.lens_k1, cam.lens_k2 = zero, zero, zero, zero
    cam.lens_max_theta = float(math.pi)
    cam.lens_radius, cam.focus_distance, cam.aperture_blades = 0.0, 0.0, 0
    if camera is None:
        return
    lens = scaled_lens(camera, model)
    if lens is not None:
        c = list(lens.coeffs) + [0.0] * (12 - len(lens.coeffs))
        cam.lens_fc = wp.vec4(float(lens.fx), float(lens.fy), float(lens.cx), float(lens.cy))
        cam.lens_k0 = wp.vec4(*[float(v) for v in c[0:4]])
        cam.lens_k1 = wp.vec4(*[float(v) for v in c[4:8]])
        cam.lens_k2 = wp.vec4(*[float(v) for v in c[8:12]])
        cam.lens_max_theta = float(min(math.radians(lens.max_fov) * 0.5, math.pi))
    cam.lens_radius = 0.5 * aperture_diameter(camera) if dof_enabled(camera, settings) else 0.0
    cam.focus_distance = float(camera.focus_distance)
    cam.aperture_blades = int(getattr(settings, "aperture_blades", 0) or 0)


def scaled_lens(camera: Camera, model):
    """The camera's lens at the render size, or None (no lens model, or not perspective)."""
    if camera.lens is None or camera.projection != Projection.PERSPECTIVE:
        return None
    return camera.lens.scaled(model.width, model.height)


def camera_metadata(camera: Camera, model, settings) -> dict:
    """EXR header entries: the calibration (OpenCV conventions) and the thin lens."""
    from ...core.lens import calibration

    out: dict = {}
    if model.projection == Projection.PERSPECTIVE:
        calib = calibration(model, scaled_lens(camera, model))
        out["calibration"] = calib  # JSON string in the header; also OUT.camera.json
        out["cameraModel"] = calib["model"]
        k = np.asarray(calib["K"], np.float64)
        if np.all(np.abs(k) <= np.finfo(np.float32).max):  # a float32 cast would overflow (raw numpy warning)
            out["K"] = k.astype(np.float32)
        else:
            import logging

            logging.getLogger("warp_rt").warning("%s: intrinsics K beyond the float32 range (a tiny aperture or "
                                                 "huge focal length): left out of the EXR header", camera.path)
        out["worldToCameraCV"] = np.asarray(calib["world_to_camera"], np.float32)
    if dof_enabled(camera, settings):
        out.update({"fStop": float(camera.f_stop), "focusDistance": float(camera.focus_distance),
                    "apertureDiameter": aperture_diameter(camera),
                    "apertureBlades": float(getattr(settings, "aperture_blades", 0))})
    return out
