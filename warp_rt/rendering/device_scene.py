"""Scene (host data) -> DeviceScene: the composition of the per-part builders.

Each builder fills its own fields of the one ``SceneData`` struct the kernels take
(``warp_rt.rendering.device.types``): geometry, materials, emitters, textures, environment,
motion.  Every array they create is appended to ``keep`` so it lives as long as the
DeviceScene.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import warp as wp

from .device.types import SceneData
from ..core.memo import per_object
from ..core.scene import Scene
from .lights.upload import build_emitters
from .lights.environment import build_environment
from .accel.upload import build_geometry, without_cut_outs
from .materials.upload import build_materials
from .motion.upload import deform_rows, motion_rows, upload_motion
from .materials.textures import build_textures


@dataclass(eq=False)
class DeviceScene:
    """Device-resident scene.  Keeps every Warp object alive as long as ``data`` is used."""

    data: SceneData
    device: str
    meshes: list  # wp.Mesh per prototype (None for empty prototypes)
    bvh: wp.Bvh
    keep: list  # every array referenced by ``data``
    num_objects: int
    memory_bytes: int  # device memory of the geometry tables (meshes, BVH rows, normals)
    texture_bytes: int = 0  # device memory of the texture atlas (all mip levels), bindings and dome CDFs
    camera_keys: dict | None = None  # camera path -> (first, count) rows of data.motion (moving cameras)

    def data_array(self) -> wp.array:
        """``data`` as a one-element array, made now (so it sees any change to ``data``): kernels with
        one thread per ray take the scene this way and pass ``scenes[0]`` on by reference instead
        of copying the 3 KB struct into every thread (device.cast.cast_kernel)."""
        from .arrays import struct_array

        return struct_array([self.data], SceneData, self.device)


def build_device_scene(scene: Scene, device: str = "cpu", flat: bool = True) -> DeviceScene:
    """Upload a Scene: prototype meshes, object table, top-level BVH, materials, lights, textures, motion.

    ``flat=False`` never bakes the mesh objects into one world-space BVH (``geom.flat_mesh``): a live scene
    (warp_rt.live) moves objects by rewriting their rows and refitting the top level.
    """
    keep: list = []
    scene = without_cut_outs(scene)
    data = SceneData()
    geo = build_geometry(scene, data, device, keep, flat)
    build_materials(scene, data, device, keep)
    table, camera_keys, light_keys = motion_rows(scene.motion, geo.inst_rows, geo.n_shape,
                                                 [c.path for c in scene.cameras], [l.path for l in scene.lights])
    build_emitters(scene, data, geo.inst_rows, geo.n_shape, device, keep, light_keys)
    tex_bytes = build_textures(scene, data, device, keep) + build_environment(scene, data, device, keep)
    data.motion = upload_motion(table, device, keep, deform_rows(scene.motion, scene.prototypes, device, keep))
    data.geom.single_mesh = geo.single_mesh
    return DeviceScene(data, device, geo.meshes, geo.bvh, keep, geo.num_objects, geo.memory_bytes, tex_bytes,
                       camera_keys)


@per_object
def device_scene_for(scene: Scene, device: str) -> DeviceScene:
    """Build the device scene once per (Scene, device) and reuse it across renders."""
    return build_device_scene(scene, device)


#: Device scenes built so far, per Scene and device (released with their Scene).
_DEVICE_SCENES: "weakref.WeakKeyDictionary[Scene, dict]" = device_scene_for.cache


def scene_on_device(scene: Scene, device: str | None = None) -> bool:
    """Whether ``scene`` has a device scene (on ``device``; None: on any device)."""
    try:
        per_scene = _DEVICE_SCENES.get(scene, {})
    except TypeError:  # not weak-referenceable: not a Scene
        return False
    return bool(per_scene) if device is None else device in per_scene
