"""@wp.struct tables: the device scene, materials, lights, camera, hit records.

Kernels take one ``SceneData`` and one ``CameraData`` instead of dozens of arrays.
"""

from __future__ import annotations

import warp as wp

#: Object kinds in the top-level table (mesh instance or analytic shape tag).
OBJ_MESH = wp.constant(0)
OBJ_SPHERE = wp.constant(1)  # == ShapeKind.SPHERE
OBJ_CYLINDER = wp.constant(2)  # == ShapeKind.CYLINDER
OBJ_PLANE = wp.constant(3)  # == ShapeKind.PLANE

#: Light kinds, equal to warp_rt.scene.LightKind.
LIGHT_POINT = wp.constant(0)
LIGHT_SPHERE = wp.constant(1)
LIGHT_RECT = wp.constant(2)
LIGHT_DISK = wp.constant(3)
LIGHT_DISTANT = wp.constant(4)
LIGHT_DOME = wp.constant(5)
LIGHT_CYLINDER = wp.constant(6)


@wp.struct
class MaterialData:
    """UsdPreviewSurface constants (see warp_rt.scene.Material)."""

    diffuse: wp.vec3
    emissive: wp.vec3
    specular: wp.vec3
    use_specular_workflow: int
    metallic: float
    roughness: float
    clearcoat: float
    clearcoat_roughness: float
    opacity: float
    opacity_threshold: float
    ior: float


@wp.struct
class LightData:
    """One UsdLux light (see warp_rt.scene.Light); frame columns are world axes."""

    kind: int
    position: wp.vec3  # world origin of the light's frame
    axis_x: wp.vec3  # world images of the local axes (scaled by the transform)
    axis_y: wp.vec3
    axis_z: wp.vec3
    radiance: wp.vec3  # see scene.Light
    radius: float
    width: float
    height: float
    length: float
    angle: float  # DISTANT: angular diameter [rad]


@wp.struct
class EmitterData:
    """One emissive triangle in world space (meshes whose material has emissiveColor)."""

    v0: wp.vec3
    e1: wp.vec3  # v1 - v0
    e2: wp.vec3  # v2 - v0
    normal: wp.vec3  # unit, right-handed winding: the emitting side unless double-sided
    area: float
    radiance: wp.vec3
    double_sided: int


@wp.struct
class SceneData:
    """Everything a kernel needs to trace rays and shade hits.

    Objects (the top level): one row per mesh placement or analytic shape, in one
    ``wp.Bvh`` over their world bounds.  Meshes are shared by placements: one
    ``wp.Mesh`` per prototype, never a copy per instance.
    """

    bvh: wp.uint64  # top-level BVH over objects (world space)
    obj_kind: wp.array(dtype=int)  # [O] OBJ_*
    obj_proto: wp.array(dtype=int)  # [O] prototype index (meshes) or -1
    obj_world_to_object: wp.array(dtype=wp.mat44)  # [O]
    obj_params: wp.array(dtype=wp.vec4)  # [O] analytic shape sizes (scene.AnalyticShapes.params)
    obj_material: wp.array(dtype=int)  # [O] material of analytic shapes; -1 for meshes
    obj_double_sided: wp.array(dtype=int)  # [O]
    obj_instance_id: wp.array(dtype=wp.uint32)  # [O]
    obj_semantic_id: wp.array(dtype=wp.uint32)  # [O]
    proto_mesh: wp.array(dtype=wp.uint64)  # [P] wp.Mesh ids
    proto_tri_offset: wp.array(dtype=int)  # [P] first row of the prototype in the triangle tables
    proto_has_normals: wp.array(dtype=int)  # [P]
    corner_normals: wp.array(dtype=wp.vec3)  # [3 * T_total] prototype-local shading normals
    tri_material: wp.array(dtype=int)  # [T_total]
    materials: wp.array(dtype=MaterialData)  # [M]
    lights: wp.array(dtype=LightData)  # [L] (at least one row; num_lights may be 0)
    num_lights: int
    emitters: wp.array(dtype=EmitterData)  # [E] (at least one row; num_emitters may be 0)
    emitter_cdf: wp.array(dtype=float)  # [E] cumulative selection probability (by power)
    num_emitters: int
    obj_emitter_base: wp.array(dtype=int)  # [O] first emitter row of a placement, -1 if none
    tri_emitter_rank: wp.array(dtype=int)  # [T_total] rank among the prototype's emissive triangles, -1
    background: wp.vec3  # radiance seen where nothing is hit (DomeLight colour, else black)


@wp.struct
class CameraData:
    """Pinhole or orthographic camera (see warp_rt.camera_model.CameraModel)."""

    camera_to_world: wp.mat44
    orthographic: int
    window: wp.vec4  # xmin, xmax, ymin, ymax on the z = -1 plane (perspective) or z = 0 (ortho)
    near: float
    far: float
    width: int
    height: int


@wp.struct
class Hit:
    """Closest hit of a ray: which object, where along the ray, object-space normal."""

    t: float  # ray parameter (distance when the world direction is unit)
    obj: int  # object row, -1 on a miss
    face: int  # triangle of the prototype (meshes)
    u: float  # barycentrics: p = u * p0 + v * p1 + (1 - u - v) * p2
    v: float
    n_obj: wp.vec3  # geometric normal in object space (unnormalised allowed)


@wp.struct
class Surface:
    """A hit resolved to world-space shading data."""

    p: wp.vec3  # world position
    ng: wp.vec3  # unit geometric normal, as authored (right-handed winding / outward)
    ns: wp.vec3  # unit shading normal, on the same side as ng
    front: int  # 1 when the ray arrives on the side ng points to
    material: int
    instance_id: wp.uint32
    semantic_id: wp.uint32
    double_sided: int
