"""The render plan: RenderSettings resolved once, before anything is allocated or launched.

``plan_render(scene, settings)`` validates the settings, chooses the resolution and the camera, adds the
default light rig to a stage without lights, builds the host camera model, computes the Features, estimates
the memory (refusing a render that cannot fit) and writes the EXR header values, all exactly once, into a
frozen :class:`RenderPlan`.  The launch (``renderer.execute``, ``tiles.render_tiled``), the writers (through
``Film.metadata`` and ``Film.plan``) and the applications (datasets, the ray debugger) read the plan instead
of resolving the settings again.  Nothing here touches the device.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

import numpy as np

from ..core import __version__
from ..core.camera_model import CameraModel, camera_model
from ..core.errors import SettingsError
from ..core.scene import Camera, Projection, Scene
from ..core.settings import RenderSettings
from .features import Features, compute_features

log = logging.getLogger("warp_rt")

#: Fallback resolution when neither the settings nor the stage's RenderSettings give one.
DEFAULT_RESOLUTION = (640, 480)


@dataclass(frozen=True, eq=False)
class RenderPlan:
    """Everything a render decides before it launches.

    Attributes:
        scene: the Scene as rendered (with the default light rig when the stage has no light).
        settings: the validated RenderSettings.
        width, height: the image size [px].
        camera: the camera rendered from (the stage's, or the automatic one).
        model: its host camera model (projection window, camera_to_world, clipping range).
        features: what the render calls for (the camera kernel's key).
        memory: the memory estimate the render was checked against (warp_rt.rendering.resources).
        metadata: the EXR header values (camera matrices, stage, settings, features, lens calibration).
        record_pixels: the pixels whose rays are recorded (None: no recording).
        max_segments: ray segments recorded per pixel at most.
        rows: rows per band of a tiled render (None: the whole image at once).
    """

    scene: Scene
    settings: RenderSettings
    width: int
    height: int
    camera: Camera
    model: CameraModel
    features: Features
    memory: object
    metadata: Mapping[str, object]
    record_pixels: tuple[tuple[int, int], ...] | None = None
    max_segments: int = 512
    rows: int | None = None


def resolve_resolution(scene: Scene, settings: RenderSettings) -> tuple[int, int]:
    """--width/--height, else the stage's RenderSettings, else the camera's calibrated lens imageSize, else
    640x480 (aspect kept when one is given)."""
    from .camera.features import render_camera

    cam = render_camera(scene, settings)
    lens_size = cam.lens.image_size if cam is not None and cam.lens is not None else None
    base = scene.render_resolution or lens_size or DEFAULT_RESOLUTION
    w, h = settings.width, settings.height
    if w is None and h is None:
        return int(base[0]), int(base[1])
    if w is None:
        w = max(1, round(h * base[0] / base[1]))
    if h is None:
        h = max(1, round(w * base[1] / base[0]))
    return int(w), int(h)


def select_camera(scene: Scene, settings: RenderSettings, width: int, height: int) -> Camera:
    """--camera PRIM_PATH, else the first camera, else an automatic camera framing the bounds."""
    if settings.camera is not None:
        for cam in scene.cameras:
            if cam.path == settings.camera:
                return cam
        known = ", ".join(c.path for c in scene.cameras) or "none"
        raise SettingsError(f"--camera {settings.camera}: no such camera in {scene.source} (cameras: {known})")
    if scene.cameras:
        return scene.cameras[0]
    from ..core.auto_camera import auto_camera

    lo, hi = scene.bounds()
    log.warning("%s: no camera in the stage; using an automatic camera framing the scene bounds", scene.source)
    return auto_camera(lo, hi, scene.metrics.up_axis, width, height)


def film_metadata(scene: Scene, settings: RenderSettings, camera: Camera, model, features: Features) -> dict:
    """EXR header values: camera matrices (EXR's row-vector convention), stage, settings, version."""
    cam_to_world = np.asarray(model.camera_to_world, np.float64)
    world_to_camera = np.linalg.inv(cam_to_world)
    return {
        "worldToCamera": world_to_camera.T.astype(np.float32),
        "cameraToWorld": cam_to_world.T.astype(np.float32),
        "stage": scene.source,
        "camera": camera.path,
        "timeCode": float(scene.time),
        "metersPerUnit": float(scene.metrics.meters_per_unit),
        "upAxis": scene.metrics.up_axis,
        "integrator": settings.integrator.value,
        "spp": float(settings.spp),
        "seed": float(settings.seed),
        "maxDepth": float(settings.max_depth),
        "exposureScale": float(camera.exposure_scale),  # beauty = radiance * this (ComputeLinearExposureScale)
        "exposureTime": float(camera.exposure_time),  # [s] exposure:time
        "projection": "orthographic" if model.projection == Projection.ORTHOGRAPHIC else "perspective",
        "cameraWindow": [float(v) for v in model.window],  # (xmin, xmax, ymin, ymax), see warp_rt.core.camera_model
        "features": "; ".join(features.describe()),
        "warp_rt_version": __version__,
    }


def plan_render(scene: Scene, settings: RenderSettings, features: Features | None = None, record_pixels=None,
                max_segments: int = 512, rows: int | None = None) -> RenderPlan:
    """Resolve ``settings`` for ``scene`` once (see the module docstring).

    Args:
        features: an explicit Features value (None: computed from the scene and settings); forcing more than the
            scene calls for compiles the general kernel (benchmarks and tests compare it with the specialised one).
        record_pixels: (x, y) pixels whose rays are recorded (warp-rt rays); None: none.
        max_segments: recorded segments per pixel at most.
        rows: rows per band of a tiled render (the memory estimate holds one band).

    Raises:
        SettingsError: settings that are not RenderSettings or do not validate, an unknown camera.
        ResourceError: the render does not fit in memory.
    """
    from .device_scene import scene_on_device

    if not isinstance(settings, RenderSettings):
        raise SettingsError(f"render() needs a warp_rt.RenderSettings, got {type(settings).__name__}")
    settings = settings.validate()
    if not isinstance(scene, Scene) or not scene_on_device(scene):  # checked once per Scene
        from ..core.scene_checks import check_scene

        check_scene(scene)
    width, height = resolve_resolution(scene, settings)
    camera = select_camera(scene, settings, width, height)
    from ..core.default_light import with_default_light

    scene = with_default_light(scene, camera)  # a stage without lights: headlight + dim dome
    model = camera_model(camera, width, height, scene.conform_policy)
    features = features or compute_features(scene, settings)
    if record_pixels:
        features = dataclasses.replace(features, record=True)
    from .resources import check_render_memory

    memory = check_render_memory(scene, settings, width, height, record_pixels, max_segments,
                                 scene_on_device=scene_on_device(scene, settings.device), rows=rows)
    if settings.denoise and not features.denoise_guides:
        features = dataclasses.replace(features, denoise_guides=True)
    metadata = film_metadata(scene, settings, camera, model, features)
    from .camera.thin_lens import camera_metadata

    metadata.update(camera_metadata(camera, model, settings))
    pixels = tuple((int(x), int(y)) for x, y in record_pixels) if record_pixels else None
    return RenderPlan(scene=scene, settings=settings, width=width, height=height, camera=camera, model=model,
                      features=features, memory=memory, metadata=MappingProxyType(metadata),
                      record_pixels=pixels, max_segments=max_segments, rows=rows)
