"""Bridge from warp_rt's host Scene to Mitsuba 3, the independent reference renderer.

:func:`mitsuba_scene_dict` turns the SAME host data warp_rt renders (a
:class:`warp_rt.core.scene.Scene` and one of its cameras) into a Mitsuba 3 scene
dictionary for ``mi.load_dict``; :func:`render_mitsuba` renders it to an
[H, W, C] float32 array.  Nothing here reads USD: geometry, materials, lights
and the camera all come from the Scene, so a disagreement between the two
renderers points at warp_rt's kernels (or at a mapping documented below), never
at two different importers.

Geometry:
    * Mesh placements: prototype points and corner normals are transformed to world
      space (float64) and written as one Mitsuba ``mesh`` per (placement, material),
      built from numpy with ``mi.Mesh``.  The mesh is un-indexed (each triangle has
      its own three vertices) because warp_rt's normals are per triangle corner and
      Mitsuba's are per vertex.  A mirroring transform (negative determinant)
      reverses the winding so the geometric normal stays the inverse-transpose
      normal, as in warp_rt.  Corner normals are flipped onto the geometric normal's
      side (warp_rt flips the interpolated normal; the same away from sign changes
      inside a triangle) and zero ones are replaced by the geometric normal.
    * SPHERE -> ``sphere`` (to_world = object_to_world x radius; Mitsuba refuses
      non-uniform scale, so such a sphere raises ValueError); CYLINDER ->
      ``cylinder`` (open tube) plus two ``disk`` caps; PLANE -> ``rectangle``
      scaled to width x length.
    * Cutout: a material with ``opacityThreshold > 0`` and ``opacity <
      opacityThreshold`` leaves its geometry out (UsdPreviewSurface: invisible).

Materials (UsdPreviewSurface constants; texture inputs are not mapped: the
constant is used and a warning names the material; F0 = specularColor in the specular
workflow, ((ior - 1) / (ior + 1))^2 blended to diffuseColor by metallic in the
metallic workflow):
    * Lambert (opaque, F0 = 0, metallic 0, clearcoat 0) -> ``diffuse`` with
      reflectance = diffuseColor.  Exact.
    * Smooth clear glass (opacity 0, roughness 0, metallic 0, clearcoat 0) ->
      ``dielectric`` with int_ior = ior, ext_ior = 1.  Exact Fresnel, where
      UsdPreviewSurface implementations often use Schlick's curve.
    * Everything else -> ``principled``: base_color = diffuseColor, metallic,
      roughness (Mitsuba's alpha = max(roughness^2, 0.001), GGX), eta = ior
      (specular workflow: eta from F0 = mean(specularColor), since principled has
      no coloured F0), spec_trans = 1 - opacity, clearcoat, clearcoat_gloss =
      1 - clearcoatRoughness.  Differences from UsdPreviewSurface: the diffuse lobe
      is Burley's (retro-reflective at grazing angles, depends on roughness), not
      Lambert; the dielectric specular lobe uses exact Fresnel (the metallic lobe
      is Schlick from base_color, as UsdPreviewSurface); the clearcoat is GTR1, not
      GGX.  So comparisons involving these materials are approximate; pure
      Lambert, glass and emitters are exact.  (A plain ``roughconductor`` would
      have constant reflectance instead of Schlick's rise to 1 at grazing, which is
      further from UsdPreviewSurface than principled with metallic 1.)
    * doubleSided on an opaque material -> ``twosided`` wrapper; transmissive
      BSDFs are two-sided by nature.  A single-sided surface is black from behind
      in Mitsuba (USD lets renderers cull back faces).
    * emissiveColor > 0 -> an ``area`` emitter of radiance emissiveColor on the
      shape.  Mitsuba's area emitter is one-sided (the geometric normal's side);
      warp_rt emits from both sides of a doubleSided emitter, which is reported
      with a warning and rendered one-sided here.

Lights (``scene.lights``, radiometric quantities already resolved by the importer):
    * POINT -> ``point`` with intensity = radiance [W/sr].
    * SPHERE -> ``sphere`` shape + ``area`` emitter of radiance L.
    * RECT -> ``rectangle`` + ``area``; DISK -> ``disk`` + ``area``.  UsdLux emits
      toward local -Z and Mitsuba's planar shapes toward +Z, so they are turned
      180 degrees about X (keeps the handedness, flips the normal).
    * CYLINDER -> ``cylinder`` (no caps) along local X + ``area``.
    * DISTANT -> ``directional`` with irradiance E along the light's world -Z
      axis.  An angle > 0 is rendered as angle 0 (a warning): irradiance matches,
      penumbrae do not.
    * DOME without a texture -> one ``constant`` emitter with the summed radiance.
    * DOME with a latlong ``texture:file`` -> ``envmap`` (:func:`dome_emitter`): the
      decoded pixels times the light's radiance as a ``bitmap``, to_world = the dome's
      frame (nearest rotation of its transform, as warp_rt uses).  UsdLux's latlong
      (OpenEXR convention, warp_rt/lights/dome.py: u = 0.5 - atan2(x, z) / 2pi,
      v = acos(y) / pi) and Mitsuba's envmap (src/emitters/envmap.cpp:
      u = atan2(x, -z) / 2pi, v = acos(y) / pi) are the same mapping, so no extra
      rotation is needed.  (Mitsuba places texel rows at v = j / (H - 1), pole to
      pole, warp_rt at texel centres (j + 0.5) / H: a sub-texel vertical offset.)
    RECT ``texture:file`` and non-latlong dome formats are not mapped (a warning).
    Light shapes are opaque and black (BSDF ``diffuse`` with reflectance 0): they
    are seen by camera and bounce rays and they cast shadows, like emissive
    geometry.

Camera: :func:`warp_rt.core.camera_model.camera_model` gives the conformed window;
perspective -> ``perspective`` with fov_axis 'x', fov = 2 atan(half window width)
and the window centre as ``principal_point_offset_x/y`` (fractions of the film
width / height, y down); orthographic -> ``orthographic`` with the window scale in
to_world.  Mitsuba cameras look down +Z with +Y up and USD cameras down -Z, so
to_world = camera_to_world x diag(-1, 1, -1).  Mitsuba starts camera rays on the
near plane, so its ``depth`` AOV is the distance beyond the near plane, not from
the eye (use the ``position`` AOV to compare distances).

Film ``hdrfilm`` (box filter), sampler ``independent``, integrator ``path`` with
``max_depth`` (same convention as warp_rt's --max-depth: 1 = only what the camera
sees directly) and ``hide_emitters`` false.
"""

from __future__ import annotations

import math
import os
import sys
import warnings

import numpy as np

from warp_rt.core.camera_model import CameraModel, camera_model
from warp_rt.core.scene import Camera, Light, LightKind, Material, Projection, Scene, ShapeKind

#: Environment variable that may ask for another Mitsuba variant.
VARIANT_ENV = "WARP_RT_MITSUBA_VARIANT"
#: Variant used unless VARIANT_ENV names another one (CPU, no JIT, always loads).
DEFAULT_VARIANT = "scalar_rgb"
#: Variants this bridge supports: RGB (warp_rt renders RGB), CPU.
SUPPORTED_VARIANTS = ("scalar_rgb", "llvm_ad_rgb")

#: USD camera frame (-Z forward, +Y up) to Mitsuba's (+Z forward, +Y up): x and z negated.
USD_TO_MITSUBA_CAMERA = np.diag([-1.0, 1.0, -1.0, 1.0])
#: UsdLux planar lights emit toward -Z, Mitsuba's rectangle/disk toward +Z: a half
#: turn about X flips the normal and keeps the frame right-handed.
FLIP_PLANAR_EMITTER = np.diag([1.0, -1.0, -1.0, 1.0])
#: Local X <- local Z (cyclic permutation, a proper rotation): Mitsuba's cylinder runs
#: along +Z, UsdLux's CylinderLight along X.
Z_TO_X_AXIS = np.array([[0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])

#: Relative spread of a 3x3 matrix's singular values still called a uniform scale
#: (float32 transforms authored in USD carry ~1e-7 noise).
UNIFORM_SCALE_TOLERANCE = 1.0e-5
#: Mitsuba's perspective projection divides by the near distance: a near plane of 0
#: (allowed by USD) becomes this fraction of the far distance.
MIN_NEAR_FRACTION_OF_FAR = 1.0e-7
#: principled's Fresnel needs eta > 1; an F0 of 0 with a clearcoat maps to this eta.
MIN_PRINCIPLED_ETA = 1.0 + 1.0e-4
#: Largest F0 mapped to an eta (F0 -> 1 means eta -> infinity).
MAX_F0 = 0.99

_BLACK = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}}


# ---------------------------------------------------------------------------
# Variant
# ---------------------------------------------------------------------------


def mitsuba_variant():
    """Import Mitsuba, select the variant (scalar_rgb, or $WARP_RT_MITSUBA_VARIANT) and return the module.

    Mitsuba objects belong to the variant they were made in, so the scene dict and
    the render must use the same one; both call this.  ``llvm_ad_rgb`` needs a
    libLLVM >= 16 on the machine (Dr.Jit's code for LLVM 15 aborts the process) and
    must not share a process with warp_rt's CPU renderer (two LLVMs in one process
    crash); the tests use ``scalar_rgb`` and run the llvm variant in a subprocess.

    Raises:
        ValueError: the environment variable names an unsupported variant.
        ImportError: mitsuba is not installed.
    """
    import mitsuba as mi

    wanted = os.environ.get(VARIANT_ENV, DEFAULT_VARIANT)
    if wanted not in SUPPORTED_VARIANTS:
        raise ValueError(f"${VARIANT_ENV}={wanted!r}: supported variants are {', '.join(SUPPORTED_VARIANTS)}")
    if wanted.startswith("llvm") and "warp" in sys.modules:
        warnings.warn(f"Mitsuba {wanted} in a process that imported Warp: two LLVMs may crash it", stacklevel=2)
    if mi.variant() != wanted:
        try:
            mi.set_variant(wanted)
        except (ImportError, AttributeError):  # llvm_ad_rgb needs libLLVM at run time
            if wanted == DEFAULT_VARIANT:
                raise
            warnings.warn(f"Mitsuba variant {wanted} does not load here; using {DEFAULT_VARIANT}", stacklevel=2)
            mi.set_variant(DEFAULT_VARIANT)
    return mi


def _transform(mi, m: np.ndarray):
    """A [4, 4] column-convention matrix as a Mitsuba ScalarTransform4f."""
    return mi.ScalarTransform4f(np.asarray(m, np.float64).tolist())


def _rgb(value) -> dict:
    return {"type": "rgb", "value": [float(v) for v in value]}


def _scale(x: float, y: float, z: float) -> np.ndarray:
    return np.diag([float(x), float(y), float(z), 1.0])


def _translate(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


# ---------------------------------------------------------------------------
# Materials
# ---------------------------------------------------------------------------


def material_f0(mat: Material) -> np.ndarray:
    """[3] normal-incidence reflectance of a UsdPreviewSurface (its specular F0)."""
    if mat.use_specular_workflow:
        return np.asarray(mat.specular_color, np.float64)
    dielectric = ((mat.ior - 1.0) / (mat.ior + 1.0)) ** 2
    return (1.0 - mat.metallic) * dielectric + mat.metallic * np.asarray(mat.diffuse_color, np.float64)


def is_cut_out(mat: Material) -> bool:
    """True when opacityThreshold removes the whole surface (constant opacity below it)."""
    return mat.opacity_threshold > 0.0 and mat.opacity < mat.opacity_threshold


def effective_opacity(mat: Material) -> float:
    """Opacity after opacityThreshold: a kept cutout surface is fully opaque."""
    return 1.0 if mat.opacity_threshold > 0.0 else float(mat.opacity)


def _eta_from_f0(f0: float) -> float:
    s = math.sqrt(min(max(f0, 0.0), MAX_F0))
    return max((1.0 + s) / (1.0 - s), MIN_PRINCIPLED_ETA)


def material_bsdf(mat: Material, double_sided: bool) -> dict:
    """The Mitsuba BSDF dict of a UsdPreviewSurface (see the module docstring for the mapping)."""
    opacity = effective_opacity(mat)
    metallic = float(mat.metallic) if not mat.use_specular_workflow else 0.0
    if opacity >= 1.0 and metallic == 0.0 and mat.clearcoat == 0.0 and not np.any(material_f0(mat) > 0.0):
        bsdf = {"type": "diffuse", "reflectance": _rgb(mat.diffuse_color)}
    elif opacity == 0.0 and mat.roughness == 0.0 and metallic == 0.0 and mat.clearcoat == 0.0:
        return {"type": "dielectric", "int_ior": float(mat.ior), "ext_ior": 1.0}
    elif (opacity == 0.0 and getattr(mat, "rough_transmission", False) and metallic == 0.0
          and mat.clearcoat == 0.0 and not getattr(mat, "thin_walled", False)):
        # warp_rt's rough dielectric layer (GGX, alpha = roughness^2) is Mitsuba's roughdielectric
        return {"type": "roughdielectric", "distribution": "ggx", "alpha": max(float(mat.roughness) ** 2, 1e-4),
                "int_ior": float(mat.ior), "ext_ior": 1.0, "sample_visible": True}
    else:
        if mat.use_specular_workflow:
            eta = _eta_from_f0(float(np.mean(material_f0(mat))))
        else:
            eta = max(float(mat.ior), MIN_PRINCIPLED_ETA)
        bsdf = {
            "type": "principled",
            "base_color": _rgb(mat.diffuse_color),
            "metallic": metallic,
            "roughness": float(mat.roughness),
            "eta": eta,
            "spec_trans": 1.0 - opacity,
            "clearcoat": float(mat.clearcoat),
            "clearcoat_gloss": 1.0 - float(mat.clearcoat_roughness),
        }
        if opacity < 1.0:
            return bsdf
    return {"type": "twosided", "bsdf": bsdf} if double_sided else bsdf


def _shape_extras(mat: Material, double_sided: bool, where: str) -> dict:
    """BSDF and (for emissive materials) area emitter entries of a shape dict."""
    if getattr(mat, "texture_inputs", ()):
        inputs = ", ".join(sorted({b.input for b in mat.texture_inputs}))
        warnings.warn(f"{mat.path}: textured inputs ({inputs}) rendered with their constants in Mitsuba",
                      stacklevel=3)
    out = {"bsdf": material_bsdf(mat, double_sided)}
    if mat.is_emissive:
        out["emitter"] = {"type": "area", "radiance": _rgb(mat.emissive_color)}
        if double_sided:
            warnings.warn(f"{where}: double-sided emission rendered one-sided in Mitsuba", stacklevel=3)
    return out


# ---------------------------------------------------------------------------
# Meshes
# ---------------------------------------------------------------------------


def world_triangles(
    points: np.ndarray, triangles: np.ndarray, corner_normals: np.ndarray | None, object_to_world: np.ndarray
) -> tuple[np.ndarray, np.ndarray | None]:
    """Un-indexed world-space triangles of one mesh placement.

    Args:
        points: [V, 3] prototype-local positions.
        triangles: [T, 3] vertex indices, counter-clockwise.
        corner_normals: [T, 3, 3] prototype-local corner normals, or None.
        object_to_world: [4, 4] column-convention matrix.

    Returns:
        (corners [T, 3, 3] float64, normals [T, 3, 3] float64 unit or None), wound
        counter-clockwise around the inverse-transpose normal (reversed under a
        mirroring transform), normals on the geometric normal's side.
    """
    m = np.asarray(object_to_world, np.float64)
    a = m[:3, :3]
    world = np.asarray(points, np.float64) @ a.T + m[:3, 3]
    corners = world[np.asarray(triangles, np.int64)]
    normals = None
    if corner_normals is not None:
        normals = np.asarray(corner_normals, np.float64) @ np.linalg.inv(a)  # rows: n^T A^-1 = (A^-T n)^T
    if np.linalg.det(a) < 0.0:
        corners = corners[:, [0, 2, 1]]
        normals = None if normals is None else normals[:, [0, 2, 1]]
    if normals is not None:
        ng = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        ng_len = np.linalg.norm(ng, axis=1, keepdims=True)
        ng = np.divide(ng, ng_len, out=np.zeros_like(ng), where=ng_len > 0.0)
        length = np.linalg.norm(normals, axis=2, keepdims=True)
        normals = np.where(length > 0.0, normals / np.where(length > 0.0, length, 1.0), ng[:, None, :])
        side = np.sign(np.einsum("tcj,tj->tc", normals, ng))[..., None]
        normals = np.where(side < 0.0, -normals, normals)
    return corners, normals


def make_mitsuba_mesh(mi, name: str, corners: np.ndarray, normals: np.ndarray | None, extras: dict):
    """An un-indexed ``mi.Mesh`` with BSDF/emitter from numpy [T, 3, 3] corners (and normals)."""
    props = mi.Properties()
    for key, value in extras.items():
        props[key] = mi.load_dict(value)
    count = int(corners.shape[0])
    mesh = mi.Mesh(name, 3 * count, count, props=props, has_vertex_normals=normals is not None)
    params = mi.traverse(mesh)
    params["vertex_positions"] = type(params["vertex_positions"])(corners.astype(np.float32).ravel())
    params["faces"] = type(params["faces"])(np.arange(3 * count, dtype=np.uint32))
    if normals is not None:
        params["vertex_normals"] = type(params["vertex_normals"])(normals.astype(np.float32).ravel())
    params.update()
    return mesh


def mesh_entries(mi, scene: Scene) -> dict:
    """``name -> mi.Mesh`` for every mesh placement, one mesh per material used."""
    out = {}
    for row in range(len(scene.instances)):
        proto = scene.prototypes[int(scene.instances.prototype[row])]
        corners, normals = world_triangles(
            proto.points, proto.triangles, proto.corner_normals, scene.instances.object_to_world[row]
        )
        for mat_index in np.unique(proto.triangle_materials):
            mat = scene.materials[int(mat_index)]
            if is_cut_out(mat):
                continue
            sel = np.nonzero(proto.triangle_materials == mat_index)[0]
            extras = _shape_extras(mat, proto.double_sided, proto.path)
            name = f"mesh_{row}_{int(mat_index)}"
            out[name] = make_mitsuba_mesh(mi, name, corners[sel], None if normals is None else normals[sel], extras)
    return out


# ---------------------------------------------------------------------------
# Analytic shapes
# ---------------------------------------------------------------------------


def uniform_scale(a: np.ndarray) -> float | None:
    """The scale factor of a similarity 3x3 matrix, or None when the scale is not uniform."""
    s = np.linalg.svd(np.asarray(a, np.float64), compute_uv=False)
    return float(s[0]) if s[0] > 0.0 and (s[0] - s[-1]) <= UNIFORM_SCALE_TOLERANCE * s[0] else None


def _sphere_to_world(m: np.ndarray, radius: float, where: str) -> np.ndarray:
    if uniform_scale(m[:3, :3]) is None:
        raise ValueError(f"{where}: Mitsuba spheres need a uniform scale (got a non-uniform transform)")
    return m @ _scale(radius, radius, radius)


def shape_entries(scene: Scene) -> dict:
    """``name -> shape dict`` for the analytic shapes (cylinders as tube + two cap disks)."""
    out = {}
    shapes = scene.shapes
    for i in range(len(shapes)):
        mat = scene.materials[int(shapes.material[i])]
        if is_cut_out(mat):
            continue
        kind = int(shapes.kind[i])
        m = np.asarray(shapes.object_to_world[i], np.float64)
        p = [float(v) for v in shapes.params[i]]
        where = shapes.path[i]
        extras = _shape_extras(mat, bool(shapes.double_sided[i]), where)
        if kind == ShapeKind.SPHERE:
            out[f"shape_{i}"] = {"type": "sphere", "to_world": _sphere_to_world(m, p[0], where), **extras}
        elif kind == ShapeKind.CYLINDER:
            r, h = p[0], p[1]
            out[f"shape_{i}"] = {"type": "cylinder", "to_world": m @ _translate(0, 0, -0.5 * h) @ _scale(r, r, h),
                                 **extras}
            out[f"shape_{i}_top"] = {"type": "disk", "to_world": m @ _translate(0, 0, 0.5 * h) @ _scale(r, r, 1),
                                     **extras}
            out[f"shape_{i}_bottom"] = {
                "type": "disk",
                "to_world": m @ _translate(0, 0, -0.5 * h) @ _scale(r, r, 1) @ FLIP_PLANAR_EMITTER,
                **extras,
            }
        elif kind == ShapeKind.PLANE:
            out[f"shape_{i}"] = {"type": "rectangle", "to_world": m @ _scale(0.5 * p[0], 0.5 * p[1], 1), **extras}
        else:
            raise ValueError(f"{where}: unknown shape kind {kind}")
    return out


# ---------------------------------------------------------------------------
# Lights
# ---------------------------------------------------------------------------


def nearest_rotation(m: np.ndarray) -> np.ndarray:
    """[4, 4] rotation nearest (polar decomposition) to the 3x3 part of ``m``; no translation."""
    u, _, vt = np.linalg.svd(np.asarray(m, np.float64)[:3, :3])
    r = np.eye(4)
    r[:3, :3] = u @ vt
    if np.linalg.det(r[:3, :3]) < 0.0:  # a mirroring dome transform: keep a proper rotation
        r[:3, :3] = u @ np.diag([1.0, 1.0, -1.0]) @ vt
    return r


def dome_emitter(light: Light, scene: Scene) -> dict:
    """Mitsuba ``envmap`` dict of a DomeLight with a latlong texture (see the module docstring).

    Args:
        light: a DOME light with ``texture >= 0`` and ``texture_format == "latlong"``.
        scene: the Scene holding ``scene.textures[light.texture]`` ([H, W, C] linear float32).

    Returns:
        ``{"type": "envmap", "bitmap": mi.Bitmap, "to_world": [4, 4] numpy}``; the radiance
        (colour x intensity, RGB) multiplies the pixels, so Mitsuba's ``scale`` stays 1.
    """
    mi = mitsuba_variant()
    pixels = np.asarray(scene.textures[light.texture].pixels, np.float32)
    rgb = pixels[..., :3] if pixels.shape[2] >= 3 else np.repeat(pixels[..., :1], 3, axis=2)
    rgb = np.ascontiguousarray(rgb * np.asarray(light.radiance, np.float32))
    return {"type": "envmap", "bitmap": mi.Bitmap(rgb), "scale": 1.0,
            "to_world": nearest_rotation(light.object_to_world)}


def light_entries(lights: tuple[Light, ...], scene: Scene | None = None) -> dict:
    """``name -> emitter or shape dict`` for the UsdLux lights (untextured domes summed into one).

    ``scene`` supplies the textures of textured domes (:func:`dome_emitter`); without it
    a textured dome is rendered as its constant radiance (a warning).
    """
    out: dict = {}
    dome = np.zeros(3)
    for i, light in enumerate(lights):
        textured = getattr(light, "texture", -1) >= 0
        if (textured and light.kind == LightKind.DOME and scene is not None
                and getattr(light, "texture_format", "latlong") == "latlong"):
            out[f"light_{i}"] = dome_emitter(light, scene)
            continue
        if textured:
            warnings.warn(f"{light.path}: light texture not mapped; constant radiance in Mitsuba", stacklevel=2)
        m = np.asarray(light.object_to_world, np.float64)
        area = {"type": "area", "radiance": _rgb(light.radiance)}
        name = f"light_{i}"
        if light.kind == LightKind.POINT:
            out[name] = {"type": "point", "position": [float(v) for v in m[:3, 3]], "intensity": _rgb(light.radiance)}
        elif light.kind == LightKind.SPHERE:
            out[name] = {"type": "sphere", "to_world": _sphere_to_world(m, light.radius, light.path),
                         "bsdf": _BLACK, "emitter": area}
        elif light.kind == LightKind.RECT:
            to_world = m @ _scale(0.5 * light.width, 0.5 * light.height, 1) @ FLIP_PLANAR_EMITTER
            out[name] = {"type": "rectangle", "to_world": to_world, "bsdf": _BLACK, "emitter": area}
        elif light.kind == LightKind.DISK:
            to_world = m @ _scale(light.radius, light.radius, 1) @ FLIP_PLANAR_EMITTER
            out[name] = {"type": "disk", "to_world": to_world, "bsdf": _BLACK, "emitter": area}
        elif light.kind == LightKind.CYLINDER:
            r, length = light.radius, light.length
            to_world = m @ Z_TO_X_AXIS @ _translate(0, 0, -0.5 * length) @ _scale(r, r, length)
            out[name] = {"type": "cylinder", "to_world": to_world, "bsdf": _BLACK, "emitter": area}
        elif light.kind == LightKind.DISTANT:
            if light.angle > 0.0:
                warnings.warn(f"{light.path}: DistantLight angle {light.angle} deg rendered as 0 in Mitsuba",
                              stacklevel=2)
            direction = -m[:3, 2] / np.linalg.norm(m[:3, 2])
            out[name] = {"type": "directional", "direction": [float(v) for v in direction],
                         "irradiance": _rgb(light.radiance)}
        elif light.kind == LightKind.DOME:
            dome += np.asarray(light.radiance, np.float64)
        else:
            raise ValueError(f"{light.path}: unknown light kind {light.kind}")
    if np.any(dome > 0.0):
        out["dome"] = {"type": "constant", "radiance": _rgb(dome)}
    return out


# ---------------------------------------------------------------------------
# Camera
# ---------------------------------------------------------------------------


def sensor_dict(model: CameraModel, spp: int) -> dict:
    """Mitsuba ``perspective``/``orthographic`` sensor (hdrfilm, box filter, independent sampler)."""
    xmin, xmax, ymin, ymax = model.window
    w_win, h_win = xmax - xmin, ymax - ymin
    cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
    far = float(model.far)
    near = max(float(model.near), MIN_NEAR_FRACTION_OF_FAR * far)
    sensor = {
        "near_clip": near,
        "far_clip": far,
        "film": {
            "type": "hdrfilm",
            "width": int(model.width),
            "height": int(model.height),
            "rfilter": {"type": "box"},
            "pixel_format": "rgba",
            "component_format": "float32",
        },
        "sampler": {"type": "independent", "sample_count": int(spp)},
    }
    if model.projection == Projection.PERSPECTIVE:
        sensor.update(
            type="perspective",
            fov_axis="x",
            fov=math.degrees(2.0 * math.atan(0.5 * w_win)),
            # window centre in film fractions; Mitsuba's film y runs down, USD's window y up
            principal_point_offset_x=cx / w_win,
            principal_point_offset_y=-cy / h_win,
            to_world=model.camera_to_world @ USD_TO_MITSUBA_CAMERA,
        )
    else:
        # Mitsuba's orthographic film spans x in [-1, 1], y in [-1/aspect, 1/aspect] before to_world
        sensor.update(
            type="orthographic",
            to_world=model.camera_to_world @ _translate(cx, cy, 0) @ USD_TO_MITSUBA_CAMERA
            @ _scale(0.5 * w_win, 0.5 * w_win, 1),
        )
    return sensor


# ---------------------------------------------------------------------------
# Scene
# ---------------------------------------------------------------------------


def _to_transforms(mi, d):
    """Replace numpy [4, 4] ``to_world`` values (recursively) by ScalarTransform4f."""
    if isinstance(d, dict):
        return {k: (_transform(mi, v) if k == "to_world" else _to_transforms(mi, v)) for k, v in d.items()}
    return d


def mitsuba_scene_dict(
    scene: Scene,
    camera: Camera,
    width: int,
    height: int,
    spp: int,
    max_depth: int,
    conform_policy: str = "expandAperture",
    integrator: dict | None = None,
) -> dict:
    """A Mitsuba 3 scene dict (for ``mi.load_dict``) of warp_rt's host scene.

    Args:
        scene: the host Scene (from ``warp_rt.load_stage`` or tests/scene_builders.py).
        camera: the camera to render through (e.g. ``scene.cameras[0]``).
        width: image width [pixels].
        height: image height [pixels].
        spp: samples per pixel.
        max_depth: path segments from the camera (Mitsuba's and warp_rt's convention).
        conform_policy: aspectRatioConformPolicy (``scene.conform_policy`` for a stage).
        integrator: an integrator dict replacing the default ``path`` one (e.g. ``aov``).

    Returns:
        The dict; meshes are ``mi.Mesh`` objects of the variant :func:`mitsuba_variant` chose.
    """
    mi = mitsuba_variant()
    model = camera_model(camera, width, height, conform_policy)
    out: dict = {"type": "scene"}
    out["integrator"] = integrator or {"type": "path", "max_depth": int(max_depth), "hide_emitters": False}
    out["sensor"] = sensor_dict(model, spp)
    out.update(mesh_entries(mi, scene))
    out.update(shape_entries(scene))
    out.update(light_entries(scene.lights, scene))
    return _to_transforms(mi, out)


def render_mitsuba(scene_dict: dict, seed: int = 0) -> np.ndarray:
    """Render a dict from :func:`mitsuba_scene_dict`.

    Returns:
        [H, W, 3] float32 linear RGB for the ``path`` integrator; [H, W, C] with every
        film channel for other integrators (e.g. ``aov``: the AOVs in their order,
        after Mitsuba's own RGBA when the aov integrator wraps one).
    """
    mi = mitsuba_variant()
    mscene = mi.load_dict(scene_dict)
    image = np.array(mi.render(mscene, seed=seed), dtype=np.float32)
    if scene_dict.get("integrator", {}).get("type", "path") == "path":
        return image[..., :3]
    return image


def pixel_centre_hits(scene_dict: dict) -> tuple[np.ndarray, np.ndarray]:
    """Trace Mitsuba's own camera ray through every pixel centre (no jitter).

    Distances follow warp_rt's ``distance_to_camera``: eye-to-hit length for a
    perspective camera, depth along the view axis for an orthographic one (Mitsuba
    starts its rays on the near plane, so its ``si.t`` is not used).

    Returns:
        (distance [H, W] float32, +inf on a miss; normal [H, W, 3] float32: the
        shading normal turned to face the ray, 0 on a miss).
    """
    mi = mitsuba_variant()
    mscene = mi.load_dict(scene_dict)
    sensor = mscene.sensors()[0]
    to_world = np.array(scene_dict["sensor"]["to_world"].matrix, np.float64)
    eye = to_world[:3, 3]
    forward = to_world[:3, 2] / np.linalg.norm(to_world[:3, 2])
    orthographic = scene_dict["sensor"]["type"] == "orthographic"
    width, height = (int(v) for v in sensor.film().size())
    jj, ii = np.mgrid[0:height, 0:width]
    u = ((ii + 0.5) / width).ravel()
    v = ((jj + 0.5) / height).ravel()
    if mi.variant().startswith("scalar"):
        valid = np.zeros(u.size, bool)
        p = np.zeros((u.size, 3))
        n = np.zeros((u.size, 3))
        d = np.zeros((u.size, 3))
        for k in range(u.size):
            ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(float(u[k]), float(v[k])), mi.Point2f(0.5, 0.5))
            si = mscene.ray_intersect(ray)
            valid[k] = bool(si.is_valid())
            p[k], n[k], d[k] = np.array(si.p), np.array(si.sh_frame.n), np.array(ray.d)
    else:
        ray, _ = sensor.sample_ray(mi.Float(0.0), mi.Float(0.5), mi.Point2f(u, v), mi.Point2f(0.5, 0.5))
        si = mscene.ray_intersect(ray)
        valid = np.array(si.is_valid(), dtype=bool)
        p, n, d = (np.array(x, np.float64).T for x in (si.p, si.sh_frame.n, ray.d))
    offset = p - eye
    dist = offset @ forward if orthographic else np.linalg.norm(offset, axis=1)
    dist = np.where(valid, dist, np.inf)
    n = np.where((np.einsum("ij,ij->i", n, d) > 0.0)[:, None], -n, n)
    n = np.where(valid[:, None], n, 0.0)
    return dist.reshape(height, width).astype(np.float32), n.reshape(height, width, 3).astype(np.float32)
