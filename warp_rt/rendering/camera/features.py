"""Which physical-camera effects a render calls for, and why (joins warp_rt.rendering.features.Features).

A plain pinhole camera calls for none: its Features, and so its kernels, are those of a scene
without any camera effect.
"""

from __future__ import annotations

from ...core.scene import Projection, Scene


def render_camera(scene: Scene, settings):
    """The scene camera a render will use (None: the automatic camera, a plain pinhole)."""
    if settings.camera is not None:
        for cam in scene.cameras:
            if cam.path == settings.camera:
                return cam
        return None  # the renderer reports the unknown camera
    return scene.cameras[0] if scene.cameras else None


def camera_features(scene: Scene, settings) -> tuple[dict, dict]:
    """(Features field -> value, field -> reason) for the lens model and depth of field."""
    on: dict = {}
    reasons: dict = {}
    cam = render_camera(scene, settings)
    if cam is None or cam.projection != Projection.PERSPECTIVE:
        return on, reasons
    if cam.lens is not None:
        on["lens_model"] = int(cam.lens.model)
        on["lens_distortion"] = True
        reasons["lens_distortion"] = f"camera {cam.path}: omni:lensdistortion:model = {cam.lens.token}"
    if cam.f_stop > 0.0 and settings.dof is not False:
        on["depth_of_field"] = True
        reasons["depth_of_field"] = (f"camera {cam.path}: fStop {cam.f_stop:g}, focusDistance {cam.focus_distance:g}"
                                     + (" (--no-dof turns it off)" if settings.dof is None else ""))
    return on, reasons
