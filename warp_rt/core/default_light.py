"""The default light rig of a stage that has no light and no emissive material (like usdview's).

usdview and usdrecord light such a stage with a camera headlight.  The closest
equivalent with the light kinds warp_rt has:

* a **headlight**: a DistantLight shining along the render camera's view direction,
  irradiance :data:`HEADLIGHT_IRRADIANCE` on a surface facing the camera, so that a
  white Lambertian surface facing the camera has radiance 0.9;
* a **dim dome**: a constant DomeLight of radiance :data:`DOME_RADIANCE`, so that
  surfaces facing away from the camera are not black (a white unoccluded surface
  receives radiance 0.1 from it; it is also the background seen by camera rays).

The importer sets ``Scene.default_light`` (with a warning that says so) unless
``StageOptions.default_light`` / ``--no-default-light`` turns it off; the renderer
adds the rig once it knows the camera (:func:`with_default_light`).
"""

from __future__ import annotations

import math

import numpy as np

from .memo import per_object
from .scene import Camera, Light, LightKind, Scene

#: Irradiance of the headlight on a surface facing the camera [W/m^2] (white Lambertian: radiance 0.9).
HEADLIGHT_IRRADIANCE = 0.9 * math.pi
#: Radiance of the dim constant dome [W/(m^2 sr)].
DOME_RADIANCE = 0.1

#: Path names of the rig's lights (as listed by ``warp-rt info`` of a rendered scene).
HEADLIGHT_PATH = "<default headlight>"
DOME_PATH = "<default dome>"

#: The warning the importer records when it sets ``Scene.default_light``.
DEFAULT_LIGHT_WARNING = ("no light and no emissive material: default light rig used (camera headlight "
                         "+ dim dome, see docs/usd.md); --no-default-light turns it off")
#: The warning recorded when the rig is turned off and the stage has nothing that emits.
NO_LIGHT_WARNING = "no light and no emissive material: renders black except AOVs (default light turned off)"

def has_emitters(lights, materials) -> bool:
    """Whether anything emits: a light, or a material with an emissive colour or texture."""
    return bool(lights) or any(m.is_emissive or m.textured("emissiveColor") for m in materials)


def default_lights(camera: Camera | None) -> tuple[Light, Light]:
    """(headlight, dome) for a render through ``camera`` (see module docstring).

    ``camera`` None: the headlight looks down -Z of the world (for :func:`rig_for_features`,
    where only the kinds of the rig's lights matter, not their direction).
    """
    from .camera_model import orthonormalize

    # DistantLight emits along its local -Z: the view direction
    frame = np.eye(4) if camera is None else orthonormalize(camera.camera_to_world)
    head = Light(path=HEADLIGHT_PATH, kind=LightKind.DISTANT, object_to_world=frame,
                 radiance=(HEADLIGHT_IRRADIANCE,) * 3)
    dome = Light(path=DOME_PATH, kind=LightKind.DOME, object_to_world=np.eye(4), radiance=(DOME_RADIANCE,) * 3)
    return head, dome


def rig_for_features(scene: Scene) -> Scene:
    """``scene`` with the rig's lights in some direction when ``scene.default_light`` is set, else ``scene``.

    Features (``warp_rt.rendering.features.compute_features``) depend on the kinds of the lights only, not
    on where the headlight points: this lets them be computed before the camera is known, so
    ``warp-rt info``, a caller of ``render_with_features`` and the renderer agree on a lightless
    stage (the rig's distant light and dome switch ``lights``, ``environment`` and ``shadows`` on).
    """
    if not scene.default_light:
        return scene
    return scene.replace(lights=scene.lights + default_lights(None), default_light=False)


def with_default_light(scene: Scene, camera: Camera) -> Scene:
    """``scene`` with the default rig for ``camera`` when ``scene.default_light`` is set, else ``scene``.

    The same (scene, camera) gives the same Scene object, so its device scene is built once.
    """
    if not scene.default_light:
        return scene
    return _lit(scene, camera)


@per_object(key=lambda camera: np.asarray(camera.camera_to_world, np.float64).tobytes())
def _lit(scene: Scene, camera: Camera) -> Scene:
    """``scene`` lit by the rig for ``camera``, once per (Scene, camera pose): the device scene cache is keyed
    by the Scene object."""
    return scene.replace(lights=scene.lights + default_lights(camera), default_light=False)
