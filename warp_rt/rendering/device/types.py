"""@wp.struct tables: the device scene, materials, lights, camera, hit records.

Kernels take one ``SceneData`` and one ``CameraData`` instead of dozens of arrays.
"""

from __future__ import annotations

import warp as wp

from ...core.scene import PRIMVAR_TEXTURE, ShapeKind, WrapMode

#: Object kinds in the top-level table: 0 = mesh instance, else the analytic ShapeKind (derived, not restated).
OBJ_MESH = wp.constant(0)
OBJ_SPHERE = wp.constant(int(ShapeKind.SPHERE))
OBJ_CYLINDER = wp.constant(int(ShapeKind.CYLINDER))
OBJ_PLANE = wp.constant(int(ShapeKind.PLANE))
assert OBJ_MESH not in {int(k) for k in ShapeKind}, "tag 0 is the mesh instance"

#: Light kinds are warp_rt.core.scene.LightKind itself: the generated dispatch (warp_rt.rendering.lights.registry)
#: compares LightData.kind with each kind module's KIND.

#: TexBindingData.texture of an input read by a primvar reader (scene.PRIMVAR_TEXTURE): Surface.primvar.
TEX_PRIMVAR = wp.constant(PRIMVAR_TEXTURE)

#: Texture wrap modes: warp_rt.core.scene.WrapMode.
WRAP_BLACK = wp.constant(int(WrapMode.BLACK))
WRAP_CLAMP = wp.constant(int(WrapMode.CLAMP))
WRAP_REPEAT = wp.constant(int(WrapMode.REPEAT))
WRAP_MIRROR = wp.constant(int(WrapMode.MIRROR))

#: UsdPreviewSurface inputs a texture binding can feed (TexBindingData.input: the index here, derived below).
TEXTURE_INPUTS = ("diffuseColor", "emissiveColor", "specularColor", "metallic", "roughness", "clearcoat",
                  "clearcoatRoughness", "opacity", "ior", "normal", "occlusion")
IN_DIFFUSE = wp.constant(TEXTURE_INPUTS.index("diffuseColor"))
IN_EMISSIVE = wp.constant(TEXTURE_INPUTS.index("emissiveColor"))
IN_SPECULAR = wp.constant(TEXTURE_INPUTS.index("specularColor"))
IN_METALLIC = wp.constant(TEXTURE_INPUTS.index("metallic"))
IN_ROUGHNESS = wp.constant(TEXTURE_INPUTS.index("roughness"))
IN_CLEARCOAT = wp.constant(TEXTURE_INPUTS.index("clearcoat"))
IN_CLEARCOAT_ROUGHNESS = wp.constant(TEXTURE_INPUTS.index("clearcoatRoughness"))
IN_OPACITY = wp.constant(TEXTURE_INPUTS.index("opacity"))
IN_IOR = wp.constant(TEXTURE_INPUTS.index("ior"))
IN_NORMAL = wp.constant(TEXTURE_INPUTS.index("normal"))
IN_OCCLUSION = wp.constant(TEXTURE_INPUTS.index("occlusion"))


@wp.struct
class MaterialData:
    """UsdPreviewSurface constants (see warp_rt.core.scene.Material)."""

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
    occlusion: float  # UsdPreviewSurface occlusion (AOV only)
    # -- lobes beyond UsdPreviewSurface (warp_rt.rendering.bsdf.dielectric; every zero value is neutral) --
    coat_absorb: wp.vec3  # 1 - coat_color: what one pass through the clearcoat absorbs
    coat_f0: float  # clearcoat normal-incidence reflectance from coat_ior; 0: CLEARCOAT_F0 (index 1.5)
    thin_walled: int  # 1: the dielectric layer is a thin shell (two interfaces, no bend)
    rough_transmission: int  # 1: the dielectric layer refracts through roughness (GGX); 0: smooth
    trans_absorb: wp.vec3  # 1 - transmission_color where it tints at the surface (transmission_depth 0)
    sigma_a: wp.vec3  # [1/scene unit] Beer-Lambert absorption inside a solid dielectric
    sheen: wp.vec3  # sheen weight x sheen_color, normalised (warp_rt.rendering.bsdf.sheen); 0: no sheen lobe
    sheen_loss: float  # what the sheen takes from the base below it (the base is scaled by 1 - sheen_loss)
    sheen_roughness: float  # Charlie r
    diffuse_roughness: float  # energy-preserving Oren-Nayar roughness in [0, 1] (warp_rt.rendering.bsdf.oren_nayar); 0: Lambert


@wp.struct
class TextureData:
    """One texture of the atlas: its mip levels are rows first_level .. first_level + num_levels - 1."""

    first_level: int
    num_levels: int
    channels: int  # 1..4, texels interleaved
    width: int  # level 0
    height: int


@wp.struct
class TexLevelData:
    """One mip level: texel (x, y) channel c is tex_pixels[offset + (y * width + x) * channels + c]; y = 0 is the top row."""

    offset: int
    width: int
    height: int


@wp.struct
class TexBindingData:
    """A material input read from a texture (see warp_rt.core.scene.TextureBinding)."""

    input: int  # IN_*
    texture: int  # row of SceneData.tex.textures, -1: fallback
    channel: int  # first RGBA component delivered (0 for rgb, 3 for a)
    count: int  # components delivered (1 or 3)
    wrap_s: int
    wrap_t: int
    scale: wp.vec4
    bias: wp.vec4
    fallback: wp.vec4
    xf_s: wp.vec3  # s' = dot(xf_s, (s, t, 1))  (UsdTransform2d)
    xf_t: wp.vec3
    st_fallback: wp.vec2  # st where the mesh has no texture coordinates
    det: float  # |det| of the 2x2 part of the transform (texel-density factor for mip selection)


@wp.struct
class LightData:
    """One UsdLux light (see warp_rt.core.scene.Light); frame columns are world axes."""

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
    texture: int  # RECT texture:file: row of SceneData.tex.textures, -1 none (see lights.rect.texture_factor)
    shaping: int  # 1: ShapingAPI factor applies (warp_rt.rendering.lights.shaping), 0: none
    cone_angle: float  # [rad] in [0, pi]
    cone_softness: float  # [0, 1]
    focus: float  # >= 0
    focus_tint: wp.vec3
    ies_first: int  # first entry of SceneData.light.ies_table of this light's profile, -1 none
    ies_nv: int  # vertical angles of the profile
    ies_nh: int  # horizontal angles of the profile
    ies_angle_scale: float  # shaping:ies:angleScale
    link_row: int  # ies_table offset of the bitset of instances it does not light, -1 none (lights.linking)
    shadow_row: int  # ies_table offset of the bitset of instances casting none of its shadows, -1 none
    key_first: int  # object_to_world keys in SceneData.motion (a light moving over the shutter), -1: static
    key_count: int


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
    obj: int  # object row of its placement: a moving one poses the row (device.motion.emitter_at)


@wp.struct
class SceneBox:
    """The union of the top-level boxes, and the near box around it (traverse.scene_entry)."""

    lower: wp.vec3  # lower > upper: no objects
    upper: wp.vec3
    size: float  # diagonal of the objects' bounds
    near_lower: wp.vec3  # the box grown by SCENE_ENTRY_SHIFT_DIAGONALS sizes: origins in it are not moved
    near_upper: wp.vec3


@wp.struct
class MotionData:
    """Transform keys of moving objects and cameras (warp_rt.rendering.motion.upload; one-row placeholders when static)."""

    key_time: wp.array(dtype=float)  # [K] time-code offsets from the render time
    key_translation: wp.array(dtype=wp.vec3)  # [K]
    key_rotation: wp.array(dtype=wp.quat)  # [K] unit, consecutive keys of one object in one hemisphere
    key_stretch: wp.array(dtype=wp.mat33)  # [K] symmetric scale/shear
    obj_key_first: wp.array(dtype=int)  # [O] first key row, -1: static
    obj_key_count: wp.array(dtype=int)  # [O]
    # deforming meshes: a triangle BVH over the union of the keys' boxes, vertices blended per ray
    proto_deform_bvh: wp.array(dtype=wp.uint64)  # [P] wp.Bvh over triangles, 0: rigid prototype
    proto_deform_time_first: wp.array(dtype=int)  # [P] first row of deform_time
    proto_deform_time_count: wp.array(dtype=int)  # [P] keys K
    proto_deform_point_first: wp.array(dtype=int)  # [P] first row of deform_points (key 0, vertex 0)
    proto_deform_num_points: wp.array(dtype=int)  # [P] N: key k vertex j is row first + k * N + j
    proto_deform_tri_first: wp.array(dtype=int)  # [P] first row of deform_tris
    deform_time: wp.array(dtype=float)
    deform_points: wp.array(dtype=wp.vec3)
    deform_tris: wp.array(dtype=int)  # 3 vertex indices per triangle


@wp.struct
class WideMesh:
    """A 4-wide BVH over one mesh's triangles (accel.wide_bvh builds it, accel.device.wide_bvh traverses it)."""

    boxes: wp.array(dtype=wp.vec4)  # [6 W] per wide node lo_x, lo_y, lo_z, hi_x, hi_y, hi_z of its 4 children
    children: wp.array(dtype=int)  # [4 W] >= 0 wide node, < -1 leaf -(2 + 8 start + count), -1 empty
    tri_face: wp.array(dtype=int)  # [T] the mesh's triangle index of each leaf slot (leaves from multiples of 4; -1 pads)
    tri_soa: wp.array(dtype=wp.vec4)  # [9 T / 4] exact vertices per 4 leaf slots: a.x, a.y, a.z, b.x, ..., c.z side by side


@wp.struct
class GeometryTables:
    """SceneData.geom: objects (the top level) and prototype meshes: traversal and hit resolution (upload.geometry)."""

    bvh: wp.uint64  # top-level BVH over objects (world space), boxes padded (upload.bounds)
    box: SceneBox  # where camera rays from afar start (traverse.scene_entry)
    obj_kind: wp.array(dtype=int)  # [O] OBJ_*
    obj_proto: wp.array(dtype=int)  # [O] prototype index (meshes) or -1
    obj_world_to_object: wp.array(dtype=wp.mat44)  # [O]
    obj_params: wp.array(dtype=wp.vec4)  # [O] analytic shape sizes (scene.AnalyticShapes.params)
    obj_material: wp.array(dtype=int)  # [O] material of analytic shapes; -1 for meshes
    obj_double_sided: wp.array(dtype=int)  # [O]
    obj_instance_id: wp.array(dtype=wp.uint32)  # [O]
    obj_semantic_id: wp.array(dtype=wp.uint32)  # [O]
    proto_mesh: wp.array(dtype=wp.uint64)  # [P] wp.Mesh ids (padded BVH: warp_rt.rendering.accel.padded_mesh)
    proto_tri_offset: wp.array(dtype=int)  # [P] first row of the prototype in the triangle tables
    proto_has_normals: wp.array(dtype=int)  # [P]
    corner_normals: wp.array(dtype=wp.vec3)  # [3 * T_total] prototype-local shading normals
    tri_material: wp.array(dtype=int)  # [T_total]
    proto_material: wp.array(dtype=int)  # [P] the material every triangle of prototype p has, -1: not one for all
    obj_object_to_world: wp.array(dtype=wp.mat44)  # [O] (for world-space texture derivatives)
    single_mesh: int  # 1 when the scene is one mesh object without cut-outs: traversal skips the top level
    flat_mesh: wp.uint64  # every mesh object's triangles in world space, one BVH (upload.geometry.flat_world_mesh); 0: none
    flat_faces: wp.array(dtype=wp.vec2i)  # [T_flat] (object row, prototype triangle) of each flat_mesh triangle
    wide_on: int  # 1: the single_mesh / flat_mesh fast path traces ``wide`` instead (accel.wide_bvh.wide_allowed)
    wide: WideMesh  # that mesh's triangles in a 4-wide BVH, same faces, same padded boxes
    proto_wide_on: wp.array(dtype=int)  # [P] 1: the per-object tests of prototype p trace proto_wide[p]
    proto_wide: wp.array(dtype=WideMesh)  # [P] per-prototype 4-wide BVHs (upload.attach_proto_wide; empty where off)


@wp.struct
class MaterialTables:
    """SceneData.mat: the material rows (upload.materials)."""

    materials: wp.array(dtype=MaterialData)  # [M]


@wp.struct
class EmitterTables:
    """SceneData.light: UsdLux lights, emissive triangles, the BVH of lights, IES profiles, links, portals (upload.emitters)."""

    lights: wp.array(dtype=LightData)  # [L] (at least one row; num_lights may be 0)
    num_lights: int
    emitters: wp.array(dtype=EmitterData)  # [E] (at least one row; num_emitters may be 0)
    emitter_cdf: wp.array(dtype=float)  # [E] cumulative selection probability (by power)
    num_emitters: int
    obj_emitter_base: wp.array(dtype=int)  # [O] first emitter row of a placement, -1 if none
    tri_emitter_rank: wp.array(dtype=int)  # [T_total] rank among the prototype's emissive triangles, -1
    light_bvh: wp.uint64  # BVH over the world boxes of lights with a surface (warp_rt.rendering.lights.hits); 0 if none
    num_bounded_lights: int
    light_bvh_rows: wp.array(dtype=int)  # [B] light row of each BVH item
    unbounded_lights: wp.array(dtype=int)  # [U] hittable lights without a box (DistantLights with an angle)
    num_unbounded_lights: int
    ies_table: wp.array(dtype=float)  # IES profiles: per light [V vertical deg, H horizontal deg, H * V candela],
    # then the light/shadow-link bitsets (24 bits per float, exact: warp_rt.rendering.lights.linking)
    num_portals: int  # the dome's PortalLights: RECT rows lights[num_lights:num_lights + num_portals] (lights.dome)


@wp.struct
class TextureTables:
    """SceneData.tex: texture atlas, bindings, uvs, primvar-reader values and opacity cut-outs (upload.textures)."""

    num_textures: int
    tex_pixels: wp.array(dtype=float)  # every texel of every mip level of every texture
    textures: wp.array(dtype=TextureData)  # [NT]
    tex_levels: wp.array(dtype=TexLevelData)  # [sum of levels]
    tex_bindings: wp.array(dtype=TexBindingData)  # [NB], grouped by material
    mat_tex_first: wp.array(dtype=int)  # [M] first binding row of a material
    mat_tex_count: wp.array(dtype=int)  # [M] bindings of a material (0: constants only)
    proto_has_uvs: wp.array(dtype=int)  # [P]
    corner_uvs: wp.array(dtype=wp.vec2)  # [3 * T_total] st at triangle corners (zeros without uvs)
    has_corner_primvars: int  # 1 when corner_primvars holds every triangle (a material reads a primvar)
    corner_primvars: wp.array(dtype=wp.vec4)  # [3 * T_total] primvar-reader values at triangle corners
    alpha_cutouts: int  # 1 when any material has one (traversal then checks candidate hits)
    mat_cutout_binding: wp.array(dtype=int)  # [M] row of tex_bindings of the opacity texture, -1 none


@wp.struct
class EnvironmentData:
    """SceneData.env: the background and the textured dome's sampling tables (upload.environment)."""

    background: wp.vec3  # radiance seen where nothing is hit (DomeLight colour, else black)
    env_const: wp.vec3  # summed radiance of DomeLights without a texture
    env_texture: int  # row of textures of the textured DomeLight, -1 none
    env_radiance: wp.vec3  # that DomeLight's colour (multiplies the texture)
    env_world_to_light: wp.mat33  # direction into the dome's frame (+Y pole)
    env_light_to_world: wp.mat33
    env_marginal_cdf: wp.array(dtype=float)  # [H + 1] over rows of the sampling grid
    env_conditional_cdf: wp.array(dtype=float)  # [H * (W + 1)] per row
    env_width: int  # sampling grid (level 0 of env_texture)
    env_height: int


@wp.struct
class SceneData:
    """Everything a kernel needs to trace rays and shade hits: one sub-struct per part of the scene, each
    filled by its own builder in ``warp_rt.rendering.device_scene`` (``scene.geom.obj_kind``, ``scene.light.lights``, ...).

    Objects (the top level): one row per mesh placement or analytic shape, in one
    ``wp.Bvh`` over their world bounds.  Meshes are shared by placements: one
    ``wp.Mesh`` per prototype, never a copy per instance.
    """

    geom: GeometryTables  # objects (the top level) and prototype meshes: traversal and hit resolution (upload.geometry)
    mat: MaterialTables  # the material rows (upload.materials)
    light: EmitterTables  # UsdLux lights, emissive triangles, the BVH of lights, IES profiles, links, portals (upload.emitters)
    tex: TextureTables  # texture atlas, bindings, uvs, primvar-reader values and opacity cut-outs (upload.textures)
    env: EnvironmentData  # the background and the textured dome's sampling tables (upload.environment)
    motion: MotionData  # moving objects (read only by kernels compiled with motion_blur)


@wp.struct
class CameraData:
    """Pinhole or orthographic camera (see warp_rt.core.camera_model.CameraModel)."""

    camera_to_world: wp.mat44
    orthographic: int
    window: wp.vec4  # xmin, xmax, ymin, ymax on the z = -1 plane (perspective) or z = 0 (ortho)
    near: float
    far: float
    width: int
    height: int
    # physical camera (warp_rt.rendering.camera.device.lens; read only by kernels whose Features ask for it)
    lens_fc: wp.vec4  # fx, fy, cx, cy [px] at the render size, OpenCV pixel convention
    lens_k0: wp.vec4  # opencvPinhole: k1 k2 p1 p2; opencvFisheye: k1 k2 k3 k4; ftheta, kannalaBrandtK3: k0 k1 k2 k3
    lens_k1: wp.vec4  # opencvPinhole: k3 k4 k5 k6; ftheta: k4
    lens_k2: wp.vec4  # opencvPinhole: s1 s2 s3 s4
    lens_max_theta: float  # largest angle from the optical axis [rad]
    lens_radius: float  # thin-lens aperture radius [scene units]; 0 = pinhole
    focus_distance: float  # [scene units] along the view axis
    aperture_blades: int  # 0: circular aperture; >= 3: a regular polygon
    # shutter (warp_rt.core.shutter.Shutter; read only with the motion_blur feature) ---------
    shutter_open: float  # time codes from the render time
    exposure: float  # per line [time codes]
    line_time: float  # [time codes] from one scan line's start to the next
    scan_order: int  # ScanOrder
    blur: int  # 0: each line at the middle of its exposure
    key_first: int  # camera_to_world keys in SceneData.motion, -1: static camera
    key_count: int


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
    obj: int  # object row
    tri: int  # row of the triangle tables (meshes), -1 for analytic shapes
    has_uv: int  # 1 when uv, dpdu, dpdv are set (mesh with texture coordinates)
    uv: wp.vec2  # interpolated texture coordinates (st)
    dpdu: wp.vec3  # world-space dp/ds of the triangle (tangent)
    dpdv: wp.vec3  # world-space dp/dt (bitangent)
    cos_view: float  # |cos| between the ray and ng (for the texture footprint)
    cone_width: float  # ray-cone width at the hit [scene units]; 0: finest mip level
    offset: float  # how far secondary rays start off the surface [scene units] (traverse.spawn_ray_origin)
    primvar: wp.vec4  # interpolated corner_primvars (meshes of materials with primvar readers), else zero
