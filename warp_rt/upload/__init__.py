"""Host -> device builders: numpy tables of a Scene become the Warp arrays, meshes and BVHs of ``SceneData``.

``warp_rt.device`` holds only device code (``@wp.func``, ``@wp.struct``, kernels and the
constants they embed); everything that runs on the host to fill those structs lives here,
one builder per part of the device scene:

- ``geometry``     prototype meshes (``padded_mesh``), object table, ``bounds``, top-level BVH
- ``materials``    the material table (``ggx_albedo``: the generator of the device's albedo table)
- ``emitters``     lights, IES rows, the light BVH, emissive triangles (one function: ``build_emitters``)
- ``textures``     corner UVs and primvars, the mip-mapped atlas (``texture_atlas``), bindings
- ``environment``  DomeLights: constant radiance, the textured dome and its CDFs
- ``motion``       transform keys, deforming meshes, the camera's shutter fields
- ``film``, ``record``  the per-render output buffers (FilmBuffers, RayRecord) and their read-back
- ``device_scene`` ``build_device_scene``: the composition, and ``DeviceScene``
"""

from .device_scene import DeviceScene, build_device_scene

__all__ = ["DeviceScene", "build_device_scene"]
