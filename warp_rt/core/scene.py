"""Host-side scene: plain numpy arrays and frozen dataclasses, no pxr, no Warp.

The importer (``warp_rt.usd``) fills a :class:`Scene`; the device builder
(``warp_rt.rendering.device_scene``) turns it into Warp meshes, BVHs and tables.  Data
flows one way: nothing here knows USD or kernels.

Conventions:
    * Matrices are 4x4 float64 in the column-vector convention:
      ``p_world = M @ [x, y, z, 1]``.  (USD's Gf matrices are row-vector; the
      importer transposes.)
    * All lengths are in scene units (the stage's units; see ``metersPerUnit``).
    * Colours are linear RGB.
    * Triangles wind counter-clockwise around their geometric normal
      (right-handed).  The importer flips ``leftHanded`` meshes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from .errors import StageError

# ---------------------------------------------------------------------------
# Tags
# ---------------------------------------------------------------------------


class ShapeKind(IntEnum):
    """Analytic shapes intersected in closed form (canonical frame, axis = local +Z)."""

    SPHERE = 1  # radius r about the origin
    CYLINDER = 2  # radius r, height h along Z centred on the origin, with caps
    PLANE = 3  # z = 0, |x| <= width/2, |y| <= length/2, normal +Z


class LightKind(IntEnum):
    """UsdLux light types.  Local frames follow UsdLux: lights emit along local -Z."""

    POINT = 0  # SphereLight with treatAsPoint or radius 0
    SPHERE = 1
    RECT = 2  # width along X, height along Y, emits toward -Z
    DISK = 3  # radius, in the XY plane, emits toward -Z
    DISTANT = 4  # emits toward local -Z, angle = angular diameter [deg]
    DOME = 5  # constant colour environment
    CYLINDER = 6  # radius, length along local X
    LINE = 7  # CylinderLight treatAsLine: the segment of length along local X (warp_rt.rendering.lights.line)


class Projection(IntEnum):
    PERSPECTIVE = 0
    ORTHOGRAPHIC = 1


# ---------------------------------------------------------------------------
# Parts
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Material:
    """UsdPreviewSurface inputs as constants.  Defaults are the spec's defaults."""

    path: str = "<default>"  # prim path of the UsdShade.Material
    diffuse_color: tuple[float, float, float] = (0.18, 0.18, 0.18)
    emissive_color: tuple[float, float, float] = (0.0, 0.0, 0.0)
    use_specular_workflow: bool = False
    specular_color: tuple[float, float, float] = (0.0, 0.0, 0.0)
    metallic: float = 0.0
    roughness: float = 0.5
    clearcoat: float = 0.0
    clearcoat_roughness: float = 0.01
    opacity: float = 1.0
    opacity_threshold: float = 0.0
    ior: float = 1.5
    occlusion: float = 1.0  # UsdPreviewSurface occlusion (an AOV only; no shading effect)
    texture_inputs: tuple["TextureBinding", ...] = ()  # inputs read from textures (override the constants)
    # -- what it was read as (warp_rt.usd.shading) ------------------------------
    model: str = "UsdPreviewSurface"  # shading model read: "OmniPBR", "MaterialX standard_surface", ...
    unmapped: tuple[str, ...] = ()  # authored inputs not mapped or only approximated, "name (why)"
    # -- lobes beyond UsdPreviewSurface (warp_rt.rendering.bsdf.dielectric, warp_rt.rendering.bsdf.sheen,
    # warp_rt.rendering.bsdf.oren_nayar) -----------------------------------------------------------
    # The defaults reproduce the UsdPreviewSurface look: no sheen, a white coat of index
    # 1.5, clear solid transmission, Lambertian diffuse.
    sheen: float = 0.0  # sheen (fuzz) lobe weight in [0, 1]
    sheen_color: tuple[float, float, float] = (1.0, 1.0, 1.0)  # linear RGB in [0, 1]
    sheen_roughness: float = 0.3  # in [0, 1]
    coat_color: tuple[float, float, float] = (1.0, 1.0, 1.0)  # clearcoat absorption tint, linear RGB
    coat_ior: float = 1.5  # clearcoat index: its F0 = ((ior - 1) / (ior + 1))^2
    thin_walled: bool = False  # transmission through a thin shell (no refraction) instead of a solid
    rough_transmission: bool = False  # the dielectric layer refracts through ``roughness`` (GGX); False: smooth
    transmission_color: tuple[float, float, float] = (1.0, 1.0, 1.0)  # at transmission_depth, linear RGB
    transmission_depth: float = 0.0  # [scene units] distance at which transmission_color is reached; 0: at the surface
    diffuse_roughness: float = 0.0  # Oren-Nayar roughness of the diffuse lobe in [0, 1] (0: Lambert)

    @property
    def is_emissive(self) -> bool:
        return max(self.emissive_color) > 0.0

    def textured(self, name: str) -> bool:
        """Whether the UsdPreviewSurface input ``name`` comes from a texture."""
        return any(b.input == name for b in self.texture_inputs)


DEFAULT_MATERIAL = Material()

#: Material fields read from MDL / MaterialX / RenderMan surfaces that the BSDF does not
#: render yet; their defaults leave the look unchanged.  Empty: coat_color, coat_ior, thin_walled,
#: transmission_color and transmission_depth are rendered by warp_rt.rendering.bsdf.dielectric, sheen,
#: sheen_color and sheen_roughness by warp_rt.rendering.bsdf.sheen, diffuse_roughness by
#: warp_rt.rendering.bsdf.oren_nayar (energy-preserving Oren-Nayar).
NOT_RENDERED: tuple[str, ...] = ()
#: ``TextureBinding.texture`` of an input read by a UsdPrimvarReader_*: the value is the
#: prototype's ``corner_primvars`` (channels ``TextureBinding.channels``) at the hit.
PRIMVAR_TEXTURE = -2


class WrapMode(IntEnum):
    """UsdUVTexture wrapS / wrapT (useMetadata is resolved by the importer)."""

    BLACK = 0
    CLAMP = 1
    REPEAT = 2
    MIRROR = 3


@dataclass(frozen=True, eq=False)
class Texture:
    """A decoded image, linear float32 (sRGB already decoded when ``color_space`` is "sRGB").

    Attributes:
        path: resolved asset path (``pkg.usdz[inner.png]`` inside a package).
        pixels: [H, W, C] float32, row 0 is the TOP of the image (as viewed); C in 1..4.
        color_space: "sRGB" (decoded to linear on load) or "raw".
        source_bits: bits per channel in the file (8, 16 or 32).
    """

    path: str
    pixels: np.ndarray
    color_space: str = "raw"
    source_bits: int = 8

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def channels(self) -> int:
        return int(self.pixels.shape[2])


@dataclass(frozen=True)
class TextureBinding:
    """One UsdPreviewSurface input fed by a UsdUVTexture (through optional UsdTransform2d / primvar reader).

    value = texel(st') * scale + bias, per channel, where st' = transform2d(st) and
    ``st`` is the prototype's ``corner_uvs`` (or ``st_fallback`` when the mesh has none).
    A texture that could not be read has ``texture == -1``: the value is ``fallback``.
    An input fed by a ``UsdPrimvarReader_*`` has ``texture == PRIMVAR_TEXTURE``: its value
    is read from the mesh's ``corner_primvars`` at ``channels`` (``primvar`` is the
    primvar's name, ``fallback`` the reader's fallback); scale and bias do not apply.

    Attributes:
        input: UsdPreviewSurface input name (diffuseColor, normal, opacity, ...).
        texture: index into ``Scene.textures``; -1: use ``fallback``.
        channels: texel components delivered, in order: (0, 1, 2) for rgb, (3,) for a, ...
            after the spec's expansion (1-channel: rgb = c0, a = 1; 2-channel: rgb = c0, a = c1).
        scale, bias, fallback: UsdUVTexture inputs (RGBA).
        wrap_s, wrap_t: :class:`WrapMode`.
        transform: [2, 3] row-major affine UsdTransform2d matrix (st' = A @ (s, t, 1)).
        primvar: texture coordinate primvar name ("" when ``st`` is a constant).
        st_fallback: st used where the mesh has no such primvar (the reader's fallback).
        shader: prim path of the UsdUVTexture.
    """

    input: str
    texture: int
    channels: tuple[int, ...]
    scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    bias: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    fallback: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    wrap_s: int = WrapMode.BLACK
    wrap_t: int = WrapMode.BLACK
    transform: tuple[tuple[float, float, float], tuple[float, float, float]] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    primvar: str = "st"
    st_fallback: tuple[float, float] = (0.0, 0.0)
    shader: str = ""


@dataclass(frozen=True, eq=False)
class MeshPrototype:
    """One triangle mesh in its own (prototype-local) frame; drawn by instances.

    Attributes:
        path: prim path of the source ``UsdGeom.Mesh`` (or implicit shape it tessellates).
        points: [V, 3] float32 vertex positions.
        triangles: [T, 3] int32 vertex indices, counter-clockwise (right-handed).
        corner_normals: [T, 3, 3] float32 shading normal at each triangle corner
            (prototype-local, unnormalised allowed), or None for faceted shading.
        triangle_materials: [T] int32 index into ``Scene.materials``.
        double_sided: the gprim's ``doubleSided``.
        corner_uvs: [T, 3, 2] float32 texture coordinates (st) at each corner, or None.  One
            set per mesh: the primvar named by the first UsdPrimvarReader_float2 feeding a
            texture of the mesh's materials (``uv_primvar``).
        uv_primvar: name of the primvar ``corner_uvs`` was read from ("" when None).
        corner_primvars: [T, 3, 4] float32 values of the primvars read by the
            ``UsdPrimvarReader_*`` inputs of each triangle's material, packed at the
            channels of its bindings (the reader's fallback where the mesh lacks the
            primvar), or None when no material of the mesh reads a primvar.
        subdivision: how a subdivision surface was refined, e.g. "catmullClark level 2 (limit
            surface)"; "" for a mesh drawn as authored.
    """

    path: str
    points: np.ndarray
    triangles: np.ndarray
    corner_normals: np.ndarray | None
    triangle_materials: np.ndarray
    double_sided: bool = False
    corner_uvs: np.ndarray | None = None
    uv_primvar: str = ""
    corner_primvars: np.ndarray | None = None
    subdivision: str = ""

    @property
    def num_triangles(self) -> int:
        return int(self.triangles.shape[0])

    def emits(self, materials) -> bool:
        """Whether any of its triangles has an emissive material (of ``materials``, Scene.materials)."""
        mats = np.unique(np.asarray(self.triangle_materials, np.int64))
        return any(materials[int(m)].is_emissive for m in mats if 0 <= m < len(materials))


@dataclass(frozen=True, eq=False)
class Instances:
    """Placements of mesh prototypes (structure of arrays; one row per placement).

    A prim drawn once is one row; a PointInstancer or an instanceable prim adds
    one row per (instance, prototype mesh).  Rows of one rendered instance share
    its ``instance_id``.

    Attributes:
        prototype: [N] int32 index into ``Scene.prototypes``.
        object_to_world: [N, 4, 4] float64.
        instance_id: [N] uint32 >= 1 (0 is the background).
        semantic_id: [N] uint32 index into ``Scene.semantic_labels`` (0 = unlabelled).
    """

    prototype: np.ndarray
    object_to_world: np.ndarray
    instance_id: np.ndarray
    semantic_id: np.ndarray

    @staticmethod
    def empty() -> "Instances":
        return Instances(
            np.zeros(0, np.int32), np.zeros((0, 4, 4)), np.zeros(0, np.uint32), np.zeros(0, np.uint32)
        )

    def __len__(self) -> int:
        return int(self.prototype.shape[0])


@dataclass(frozen=True, eq=False)
class AnalyticShapes:
    """Implicit shapes intersected analytically (structure of arrays).

    The importer bakes the USD ``axis`` into ``object_to_world`` so that every
    shape's axis is its local +Z.

    Attributes:
        kind: [S] int32 :class:`ShapeKind`.
        object_to_world: [S, 4, 4] float64.
        params: [S, 4] float32: SPHERE (radius, 0, 0, 0); CYLINDER (radius, height, 0, 0);
            PLANE (width, length, 0, 0).
        material: [S] int32 index into ``Scene.materials``.
        double_sided: [S] bool.
        instance_id: [S] uint32 >= 1.
        semantic_id: [S] uint32.
        path: prim path per shape.
    """

    kind: np.ndarray
    object_to_world: np.ndarray
    params: np.ndarray
    material: np.ndarray
    double_sided: np.ndarray
    instance_id: np.ndarray
    semantic_id: np.ndarray
    path: tuple[str, ...]

    @staticmethod
    def empty() -> "AnalyticShapes":
        return AnalyticShapes(
            np.zeros(0, np.int32),
            np.zeros((0, 4, 4)),
            np.zeros((0, 4), np.float32),
            np.zeros(0, np.int32),
            np.zeros(0, bool),
            np.zeros(0, np.uint32),
            np.zeros(0, np.uint32),
            (),
        )

    def __len__(self) -> int:
        return int(self.kind.shape[0])


@dataclass(frozen=True)
class LightShaping:
    """UsdLux ShapingAPI values of one light, validated (see warp_rt.rendering.lights.shaping).

    ``cone_angle`` [deg] in [0, 180] (180: no cone), ``cone_softness`` in [0, 1],
    ``focus`` >= 0, ``focus_tint`` RGB.  IES: ``ies_candela`` [H, V] candela table
    (already divided by its maximum, or by the profile's mean intensity when
    ``shaping:ies:normalize``), ``ies_vertical`` [V] and ``ies_horizontal`` [H] angles
    [deg], ascending; ``ies_angle_scale`` as authored.  None: no profile.
    """

    cone_angle: float = 180.0
    cone_softness: float = 0.0
    focus: float = 0.0
    focus_tint: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ies_candela: np.ndarray | None = None
    ies_vertical: np.ndarray | None = None
    ies_horizontal: np.ndarray | None = None
    ies_angle_scale: float = 0.0


@dataclass(frozen=True)
class Light:
    """A UsdLux light converted to physical quantities.

    ``radiance`` is the emitted radiance of the light's surface (for DOME: the
    environment radiance), already multiplied by intensity, 2**exposure, color and
    colour temperature, and divided by the light's area when ``normalize`` is on.
    For POINT it is the radiant intensity [W/sr] instead.  For DISTANT it is the
    irradiance E [W/m^2] on a surface facing the light (for an unnormalized light
    with angle > 0: the disc radiance times the disc's solid angle), so that angle 0
    is well defined.
    """

    path: str
    kind: LightKind
    object_to_world: np.ndarray  # [4, 4] float64
    radiance: tuple[float, float, float]
    radius: float = 0.0  # SPHERE, DISK, CYLINDER
    width: float = 0.0  # RECT
    height: float = 0.0  # RECT
    length: float = 0.0  # CYLINDER, LINE
    angle: float = 0.0  # DISTANT: angular diameter [deg]
    texture: int = -1  # DOME / RECT texture:file: index into Scene.textures (radiance multiplies it)
    texture_format: str = "latlong"  # DOME: texture:format as rendered
    shaping: LightShaping | None = None  # ShapingAPI with an effect (cone, focus, IES); None: none
    unlit_instances: frozenset = frozenset()  # instance ids outside collection:lightLink (lights.linking)
    shadowless_instances: frozenset = frozenset()  # instance ids outside collection:shadowLink
    portals: tuple = ()  # DOME: (object_to_world [4, 4], width, height) per PortalLight of its portals


@dataclass(frozen=True)
class Camera:
    """A UsdGeom.Camera.  Local frame: Y up, looking down -Z.

    Apertures and offsets are in scene units / 10 (USD's "tenths of a scene unit"),
    exactly as authored, as is ``focal_length``.
    """

    path: str
    camera_to_world: np.ndarray  # [4, 4] float64
    projection: Projection = Projection.PERSPECTIVE
    focal_length: float = 50.0
    horizontal_aperture: float = 20.955
    vertical_aperture: float = 15.2908
    horizontal_aperture_offset: float = 0.0
    vertical_aperture_offset: float = 0.0
    clipping_range: tuple[float, float] = (1.0, 1_000_000.0)
    exposure_scale: float = 1.0  # UsdGeom.Camera.ComputeLinearExposureScale(): beauty = radiance * this
    exposure_time: float = 0.0  # exposure:time [s] (the sensor's dark-current integration time)
    f_stop: float = 0.0  # lens f-number; 0 = pinhole (no depth of field)
    focus_distance: float = 0.0  # [scene units] distance of the plane in focus
    lens: object = None  # warp_rt.core.lens.LensDistortion when omni:lensdistortion:model is authored


@dataclass(frozen=True)
class StageMetrics:
    meters_per_unit: float = 0.01
    up_axis: str = "Y"
    time_codes_per_second: float = 24.0  # the stage's clock (stamps of recordings: time code / this)


@dataclass
class WarningLog:
    """Everything skipped or approximated, grouped by reason, reported once."""

    entries: dict[str, list[str]] = field(default_factory=dict)

    def add(self, reason: str, prim_path: str) -> None:
        self.entries.setdefault(reason, []).append(prim_path)

    def summary(self, max_paths: int = 5) -> list[str]:
        """One line per reason: ``reason: N prim(s): /a, /b, ...``."""
        lines = []
        for reason, paths in sorted(self.entries.items()):
            shown = ", ".join(paths[:max_paths]) + (", ..." if len(paths) > max_paths else "")
            lines.append(f"{reason}: {len(paths)} prim(s): {shown}")
        return lines

    def __bool__(self) -> bool:
        return bool(self.entries)


@dataclass(frozen=True, eq=False)
class Scene:
    """Everything a render needs, as host data."""

    source: str  # stage file path
    time: float  # time code the stage was read at
    metrics: StageMetrics
    materials: tuple[Material, ...]  # index 0 is DEFAULT_MATERIAL
    prototypes: tuple[MeshPrototype, ...]
    instances: Instances
    shapes: AnalyticShapes
    lights: tuple[Light, ...]
    cameras: tuple[Camera, ...]
    semantic_labels: tuple[str, ...]  # index 0 is "" (unlabelled)
    instance_paths: dict[int, tuple[str, int]]  # instance_id -> (prim path, instance index or -1)
    warnings: WarningLog
    render_resolution: tuple[int, int] | None = None  # from RenderSettings, if authored
    conform_policy: str = "expandAperture"  # RenderSettings aspectRatioConformPolicy
    tessellated: tuple[str, ...] = ()  # implicit shapes drawn as triangles (Cube, Cone, Capsule)
    textures: tuple[Texture, ...] = ()  # decoded images referenced by TextureBinding / Light.texture
    default_light: bool = False  # no light, no emitter: the renderer adds warp_rt.core.default_light's rig
    motion: object = None  # warp_rt.core.motion_keys.SceneMotion (shutters, moving objects) or None

    # -- derived -----------------------------------------------------------

    @property
    def num_triangles(self) -> int:
        """Triangles stored (once per prototype)."""
        return sum(p.num_triangles for p in self.prototypes)

    @property
    def num_instanced_triangles(self) -> int:
        """Triangles as rendered (prototype triangles times placements)."""
        counts = np.array([p.num_triangles for p in self.prototypes], dtype=np.int64)
        return int(counts[self.instances.prototype].sum()) if len(self.instances) else 0

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space axis-aligned bounds (lo, hi) of all geometry."""
        los, his = [], []
        for i in range(len(self.instances)):
            proto = self.prototypes[int(self.instances.prototype[i])]
            lo, hi = transform_bounds(proto.points.min(0), proto.points.max(0), self.instances.object_to_world[i])
            los.append(lo)
            his.append(hi)
        for i in range(len(self.shapes)):
            lo, hi = shape_local_bounds(int(self.shapes.kind[i]), self.shapes.params[i])
            lo, hi = transform_bounds(lo, hi, self.shapes.object_to_world[i])
            los.append(lo)
            his.append(hi)
        if not los:
            return np.zeros(3), np.zeros(3)
        return np.min(los, axis=0), np.max(his, axis=0)

    def replace(self, **changes) -> "Scene":
        return dataclasses.replace(self, **changes)

    def validate(self) -> None:
        """Raise StageError naming the prim when the data cannot be rendered."""
        if len(self.instances) == 0 and len(self.shapes) == 0:
            raise StageError(f"{self.source}: no renderable geometry (no visible Mesh, implicit shape, Points or BasisCurves)")
        for proto in self.prototypes:
            if not np.all(np.isfinite(proto.points)):
                raise StageError(f"{self.source}: {proto.path}: points contain NaN or Inf")
            if proto.triangles.size and (proto.triangles.min() < 0 or proto.triangles.max() >= len(proto.points)):
                raise StageError(f"{self.source}: {proto.path}: faceVertexIndices out of range")
        if not np.all(np.isfinite(self.instances.object_to_world)):
            raise StageError(f"{self.source}: a mesh transform contains NaN or Inf")
        if not np.all(np.isfinite(self.shapes.object_to_world)) or not np.all(np.isfinite(self.shapes.params)):
            raise StageError(f"{self.source}: an implicit shape has a NaN or Inf transform or size")
        bad = np.nonzero(np.any(self.shapes.params < 0, axis=1))[0]
        if bad.size:
            raise StageError(f"{self.source}: {self.shapes.path[bad[0]]}: negative radius or size")


def transform_bounds(lo: np.ndarray, hi: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World AABB of the local box [lo, hi] under the affine matrix m (column convention)."""
    lo = np.asarray(lo, np.float64)
    hi = np.asarray(hi, np.float64)
    center = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    c = m[:3, :3] @ center + m[:3, 3]
    h = np.abs(m[:3, :3]) @ half
    return c - h, c + h


def shape_local_bounds(kind: int, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local AABB of an analytic shape in its canonical frame."""
    if kind == ShapeKind.SPHERE:
        r = float(params[0])
        return np.array([-r, -r, -r]), np.array([r, r, r])
    if kind == ShapeKind.CYLINDER:
        r, h = float(params[0]), float(params[1])
        return np.array([-r, -r, -0.5 * h]), np.array([r, r, 0.5 * h])
    if kind == ShapeKind.PLANE:
        w, length = float(params[0]), float(params[1])
        return np.array([-0.5 * w, -0.5 * length, 0.0]), np.array([0.5 * w, 0.5 * length, 0.0])
    raise ValueError(f"unknown shape kind {kind}")
