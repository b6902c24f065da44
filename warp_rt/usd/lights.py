"""Read UsdLux lights into :class:`warp_rt.core.scene.Light` (emitted radiance per light).

UsdLux semantics used here (sources: the UsdLux "Quantities and Units" clarification,
OpenUSD-proposals ``proposals/usdlux-clarification/README.md``, merged into the
UsdLuxLightAPI documentation by OpenUSD PR #3182; UsdLux ``schema.usda`` for the
attribute fallbacks; ``UsdLuxBlackbodyTemperatureAsRgb`` in ``usdLux/blackbody.cpp``):

* Emission is luminance in nits; with an RGB renderer the emitted "radiance" of a
  light is the RGB tristimulus value ``L``:

      L = intensity * 2**exposure * color * T(colorTemperature) / sizeFactor

  where ``T`` = ``UsdLux.BlackbodyTemperatureAsRgb(colorTemperature)`` (Rec. 709
  linear RGB normalised to luminance 1; a Catmull-Rom spline through Walker's
  blackbody table, 1000-10000 K, clamped) when ``enableColorTemperature`` is on,
  else (1, 1, 1).
* ``sizeFactor`` is 1 unless ``normalize`` is on.  With ``normalize`` on:
    - area lights (Rect, Disk, Sphere, Cylinder): the light's *world-space*
      emitting surface area, including its transform's scale.  A Cylinder emits from
      its side only (no end caps): area 2*pi*r*length.  A Disk/Rect is one-sided.
    - DistantLight: with theta = clamp(radians(angle) / 2, 0, pi):
      1 if theta = 0; pi * sin(theta)**2 if theta <= pi/2; (2 - sin(theta)**2) * pi
      otherwise.  ``intensity`` then is the illuminance [lux] on a surface facing
      the light.
    - DomeLight: ignored (1).
* Lights emit along their local -Z (Rect, Disk, Distant).  Sizes (radius, width,
  height, length) are stored in the light's local frame; ``object_to_world`` carries
  the transform (scale included).

Interpretations where UsdLux is silent (documented choices):

* POINT (SphereLight with ``treatAsPoint``, or radius 0): ``Light.radiance`` is the
  radiant intensity I [per sr].  For radius r > 0, I is the intensity of the sphere it
  replaces seen from afar, I = L * A_world / 4 (A_world = world area; 4*pi*r**2 * s**2
  for uniform scale s), so toggling ``treatAsPoint`` changes shadows, not power.
  With ``normalize`` (L divided by A_world) that is I = L_unnormalised / 4 for any
  radius, 0 included.  For radius 0 without ``normalize`` (zero area, no defined
  power) I = L_unnormalised, i.e. sizeFactor 1, like the DistantLight rule below.
* DistantLight with angle 0 (a perfectly parallel source has no solid angle):
  ``radiance`` holds the irradiance on a surface facing the light (sizeFactor 1, the
  normalize rule for theta = 0), whether or not ``normalize`` is on.
* LINE (CylinderLight with ``treatAsLine``, warp_rt.rendering.lights.line): ``Light.radiance`` is the
  radiant intensity per unit world length seen broadside, I_l = 2 r L (the far-field
  intensity of the cylinder it replaces), so toggling ``treatAsLine`` changes shadows, not
  power; normalized, I_l = emission / (pi length_world) for any radius.
* Negative intensity or colour components are clamped to 0 with a warning; NaN/Inf
  values, negative sizes and a negative angle raise StageError naming the prim.

ShapingAPI (cone, softness, focus, focusTint, IES profiles): ``read_shaping``; the
falloff itself is warp_rt.rendering.lights.shaping.  Light and shadow linking (``collection:lightLink``,
``collection:shadowLink``) are resolved after placement by warp_rt.usd.light_links.resolve_links.

Not supported yet (warned once per light, grouped by reason): ShadowAPI,
light filters, diffuse/specular multipliers, Rect/Dome light textures
when no TextureLibrary is given, VolumeLightAPI, GeometryLight,
PortalLight, PluginLight.  Invisible lights (``ComputeVisibility``) are skipped.
"""

from __future__ import annotations

import math

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdLux

from ..core.errors import StageError
from ..core.ies import IesError, read_ies
from ..core.scene import Light, LightKind, LightShaping, WarningLog
from .textures import TextureLibrary

#: DomeLight texture:format values rendered ("automatic" is taken as latlong, as HdEmbree does).
DOME_FORMATS = ("automatic", "latlong")


def _rotate_x_90() -> np.ndarray:
    """[4, 4] rotation by +90 deg about X: local +Y (the dome's pole) onto +Z."""
    m = np.eye(4)
    m[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]
    return m

#: Gauss-Legendre nodes in cos(theta) and uniform nodes in phi for the world area of
#: a non-uniformly scaled sphere/cylinder (the integrand is smooth and periodic in
#: phi; 48 x 96 nodes integrate spheroids of axis ratio 10 to ~1e-7 relative).
AREA_QUAD_THETA = 48
AREA_QUAD_PHI = 96

#: Largest finite float32: the device stores light radiance and frames in float32.
FLOAT32_MAX = float(np.finfo(np.float32).max)

#: DistantLight angle is assumed in [0, 360) degrees (UsdLux); larger values are clipped.
MAX_DISTANT_ANGLE_DEG = 360.0


def _matrix(gf: Gf.Matrix4d) -> np.ndarray:
    """Gf row-vector matrix -> [4, 4] float64 column-vector matrix."""
    return np.array(gf, dtype=np.float64).T


# ---------------------------------------------------------------------------
# World-space areas
# ---------------------------------------------------------------------------


def area_scale(linear: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Area magnification of surface elements with local unit normals under ``linear``.

    For a linear map A, an element dA with unit normal n maps to
    |det A| * |A^-T n| dA (cofactor formula).

    Args:
        linear: [3, 3] local-to-world linear part (column convention).
        normals: [N, 3] unit normals in the local frame.

    Returns:
        [N] factors (0 where A is singular).
    """
    det = float(np.linalg.det(linear))
    if det == 0.0:
        return np.zeros(len(normals))
    inv_t = np.linalg.inv(linear).T
    return abs(det) * np.linalg.norm(normals @ inv_t.T, axis=1)


def world_area(kind: LightKind, linear: np.ndarray, radius: float, width: float, height: float, length: float) -> float:
    """World-space emitting area of an area light [scene units^2]."""
    ez = np.array([[0.0, 0.0, 1.0]])
    if kind == LightKind.RECT:
        return width * height * float(area_scale(linear, ez)[0])
    if kind == LightKind.DISK:
        return math.pi * radius * radius * float(area_scale(linear, ez)[0])
    phi = (np.arange(AREA_QUAD_PHI) + 0.5) * (2.0 * math.pi / AREA_QUAD_PHI)
    if kind == LightKind.CYLINDER:  # side only, axis along local X
        normals = np.stack([np.zeros_like(phi), np.cos(phi), np.sin(phi)], axis=1)
        mean = float(area_scale(linear, normals).mean())
        return 2.0 * math.pi * radius * length * mean
    if kind in (LightKind.SPHERE, LightKind.POINT):
        z, w = np.polynomial.legendre.leggauss(AREA_QUAD_THETA)
        zz, pp = np.meshgrid(z, phi, indexing="ij")
        s = np.sqrt(1.0 - zz * zz)
        normals = np.stack([s * np.cos(pp), s * np.sin(pp), zz], axis=-1).reshape(-1, 3)
        f = area_scale(linear, normals).reshape(zz.shape)
        # integral over the sphere = sum_i w_i * (2 pi / n_phi) * sum_j f_ij
        integral = float((w[:, None] * f).sum()) * (2.0 * math.pi / AREA_QUAD_PHI)
        return radius * radius * integral
    raise ValueError(f"no area for light kind {kind!r}")


def distant_size_factor(angle_deg: float) -> float:
    """UsdLux normalize sizeFactor of a DistantLight with angular diameter ``angle_deg``."""
    theta = min(max(math.radians(angle_deg) / 2.0, 0.0), math.pi)
    if theta == 0.0:
        return 1.0
    s2 = math.sin(theta) ** 2
    if theta <= math.pi / 2.0:
        return math.pi * s2
    return (2.0 - s2) * math.pi


# ---------------------------------------------------------------------------
# Attribute reading
# ---------------------------------------------------------------------------


def _float(attr: Usd.Attribute, time: Usd.TimeCode, path: str) -> float:
    value = attr.Get(time)
    if value is None:
        raise StageError(f"{path}: {attr.GetName()} has no value")
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise StageError(f"{path}: {attr.GetName()} must be a number, got {value!r}") from None
    if not math.isfinite(value):
        raise StageError(f"{path}: {attr.GetName()} is NaN or Inf")
    return value


def _size(attr: Usd.Attribute, time: Usd.TimeCode, path: str) -> float:
    value = _float(attr, time, path)
    if value < 0.0:
        raise StageError(f"{path}: {attr.GetName()} must not be negative, got {value}")
    return value


def _color(attr: Usd.Attribute, time: Usd.TimeCode, path: str, warnings: WarningLog) -> np.ndarray:
    value = attr.Get(time)
    try:
        rgb = np.array([float(value[i]) for i in range(3)], dtype=np.float64)
    except (TypeError, ValueError, IndexError):
        raise StageError(f"{path}: {attr.GetName()} must be a color3f, got {value!r}") from None
    if not np.all(np.isfinite(rgb)):
        raise StageError(f"{path}: {attr.GetName()} is NaN or Inf")
    if np.any(rgb < 0.0):
        warnings.add("negative light color clamped to 0", path)
        rgb = np.maximum(rgb, 0.0)
    return rgb


def emission_rgb(light: UsdLux.LightAPI, time: Usd.TimeCode, path: str, warnings: WarningLog) -> np.ndarray:
    """Unnormalised emission: intensity * 2**exposure * color * blackbody(T), [3] float64."""
    intensity = _float(light.GetIntensityAttr(), time, path)
    if intensity < 0.0:
        warnings.add("negative light intensity clamped to 0", path)
        intensity = 0.0
    exposure = _float(light.GetExposureAttr(), time, path)
    rgb = _color(light.GetColorAttr(), time, path, warnings)
    if bool(light.GetEnableColorTemperatureAttr().Get(time)):
        kelvin = _float(light.GetColorTemperatureAttr(), time, path)
        rgb = rgb * np.array(UsdLux.BlackbodyTemperatureAsRgb(kelvin), dtype=np.float64)
    return intensity * (2.0**exposure) * rgb


# ---------------------------------------------------------------------------
# Unsupported features
# ---------------------------------------------------------------------------


def _asset_authored(attr: Usd.Attribute, time: Usd.TimeCode) -> bool:
    if not attr or not attr.HasAuthoredValue():
        return False
    value = attr.Get(time)
    return value is not None and bool(value.path)


#: ShapingAPI cone angles at or above this [deg] do not restrict emission.
UNRESTRICTED_CONE_ANGLE = 180.0


def _shaping_float(attr: Usd.Attribute, time: Usd.TimeCode, path: str, fallback: float) -> float:
    value = attr.Get(time) if attr else None
    if value is None:
        return fallback
    value = float(value)
    if not math.isfinite(value):
        raise StageError(f"{path}: {attr.GetName()} is NaN or Inf")
    return value


def read_shaping(prim: Usd.Prim, time: Usd.TimeCode, warnings: WarningLog) -> LightShaping | None:
    """The light's ShapingAPI as a LightShaping, or None when it has no effect (or is not applied).

    Validation (the schema's rules where it gives them): softness clamped to [0, 1] and
    focus < 0 ignored (usdLux/schema.usda); negative focusTint components clamped to 0 with a
    warning (as a light's colour); a cone angle >= 180 deg restricts nothing;
    a negative cone angle or NaN/Inf raises StageError naming the prim.  An IES file that
    cannot be resolved, read or parsed is a warning (the light is rendered without it).
    """
    if not prim.HasAPI(UsdLux.ShapingAPI):
        return None
    path = str(prim.GetPath())
    shaping = UsdLux.ShapingAPI(prim)
    cone = _shaping_float(shaping.GetShapingConeAngleAttr(), time, path, 90.0)
    if cone < 0.0:
        raise StageError(f"{path}: negative inputs:shaping:cone:angle {cone:g}")
    softness = min(max(_shaping_float(shaping.GetShapingConeSoftnessAttr(), time, path, 0.0), 0.0), 1.0)
    focus = max(_shaping_float(shaping.GetShapingFocusAttr(), time, path, 0.0), 0.0)
    tint_value = shaping.GetShapingFocusTintAttr().Get(time)
    tint = (0.0, 0.0, 0.0) if tint_value is None else tuple(float(c) for c in tint_value)
    if not all(math.isfinite(c) for c in tint):
        raise StageError(f"{path}: inputs:shaping:focusTint is NaN or Inf")
    if min(tint) < 0.0:  # a colour, like inputs:color: negative components would emit negative light
        warnings.add("negative inputs:shaping:focusTint clamped to 0", path)
        tint = tuple(max(c, 0.0) for c in tint)
    angle_scale = _shaping_float(shaping.GetShapingIesAngleScaleAttr(), time, path, 0.0)
    ies = None
    ies_attr = shaping.GetShapingIesFileAttr()
    if _asset_authored(ies_attr, time):
        asset = ies_attr.Get(time)
        resolved = asset.resolvedPath
        try:
            if not resolved:
                raise IesError(f"{asset.path}: not found")
            ies = read_ies(resolved)
        except IesError as exc:
            warnings.add(f"IES profile unreadable (light rendered without it): {exc}", path)
            ies = None
    focus_active = focus > 0.0 and tint != (1.0, 1.0, 1.0)
    if cone >= UNRESTRICTED_CONE_ANGLE and not focus_active and ies is None:
        return None
    candela = vertical = horizontal = None
    if ies is not None:
        if bool(shaping.GetShapingIesNormalizeAttr().Get(time)):
            scale = ies.mean_intensity()
        else:
            scale = float(ies.candela.max())
        if scale > 0.0:
            candela, vertical, horizontal = ies.candela / scale, ies.vertical, ies.horizontal
        else:
            warnings.add("IES profile all zero (light rendered without it)", path)
    return LightShaping(
        cone_angle=min(cone, UNRESTRICTED_CONE_ANGLE),
        cone_softness=softness,
        focus=focus if focus_active else 0.0,
        focus_tint=tint,
        ies_candela=candela,
        ies_vertical=vertical,
        ies_horizontal=horizontal,
        ies_angle_scale=angle_scale,
    )


def _warn_unsupported(prim: Usd.Prim, light: UsdLux.LightAPI, time: Usd.TimeCode, warnings: WarningLog) -> None:
    path = str(prim.GetPath())
    if prim.HasAPI(UsdLux.ShadowAPI):
        warnings.add("light ShadowAPI not supported yet (ignored)", path)
    if light.GetFiltersRel().GetTargets():
        warnings.add("light filters not supported yet (ignored)", path)
    for attr in (light.GetDiffuseAttr(), light.GetSpecularAttr()):
        value = attr.Get(time)
        if value is not None and float(value) != 1.0:
            warnings.add("light diffuse/specular multipliers not supported (ignored)", path)
            break


def mesh_light_emission(prim: Usd.Prim, time: Usd.TimeCode, warnings: WarningLog) -> np.ndarray:
    """RGB radiance of a mesh with UsdLux MeshLightAPI: the LightAPI emission, / world area with normalize.

    The mesh then renders as an emissive surface (its triangles are sampled as area lights,
    like an emissiveColor material, one-sided unless doubleSided).  The world area is the
    sum of its polygons' areas (fan triangulation) after the prim's local-to-world transform.
    """
    path = str(prim.GetPath())
    light = UsdLux.LightAPI(prim)
    emission = emission_rgb(light, time, path, warnings)
    if bool(light.GetNormalizeAttr().Get(time)):
        mesh = UsdGeom.Mesh(prim)
        pts = np.asarray(mesh.GetPointsAttr().Get(time) or [], np.float64).reshape(-1, 3)
        m = _matrix(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time))
        world = pts @ m[:3, :3].T + m[:3, 3] if len(pts) else pts
        counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], np.int64)
        indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], np.int64)
        area, start = 0.0, 0
        for c in counts:
            face = indices[start:start + c]
            start += c
            if c >= 3 and np.all((face >= 0) & (face < len(world))):
                v = world[face]
                area += 0.5 * float(np.linalg.norm(np.cross(v[1:-1] - v[0], v[2:] - v[0]).sum(axis=0)))
        if area <= 0.0:
            warnings.add("MeshLightAPI mesh with zero area and normalize (not emitting)", path)
            return np.zeros(3)
        emission = emission / area
    if not np.all(np.abs(emission) <= FLOAT32_MAX):
        warnings.add("light radiance beyond the float32 range (skipped)", path)
        return np.zeros(3)
    return emission


# ---------------------------------------------------------------------------
# Per-type conversion
# ---------------------------------------------------------------------------


def read_light(
    prim: Usd.Prim, time: Usd.TimeCode, xform_cache: UsdGeom.XformCache, warnings: WarningLog,
    textures: TextureLibrary | None = None,
) -> Light | None:
    """Convert one UsdLux light prim; None when it is not rendered (warned).

    With ``textures``, DomeLight (latlong) and RectLight ``texture:file`` are decoded
    (colour space auto: 8-bit RGB(A) files are sRGB, float files raw) and the light's
    ``texture`` indexes ``textures.textures``; without it they are warned and ignored.
    A DomeLight_1 whose poleAxis is Z (or "scene" on a Z-up stage) gets a +90 deg
    rotation about X before its transform, so the texture's pole is +Z.
    """
    path = str(prim.GetPath())
    texture_index, texture_format = -1, "latlong"
    light = UsdLux.LightAPI(prim)
    m = _matrix(xform_cache.GetLocalToWorldTransform(prim))
    if not np.all(np.isfinite(m)):
        raise StageError(f"{path}: light transform contains NaN or Inf")
    linear = m[:3, :3]
    normalize = bool(light.GetNormalizeAttr().Get(time))
    radius = width = height = length = angle = 0.0
    portals = ()

    if prim.IsA(UsdLux.SphereLight):
        schema = UsdLux.SphereLight(prim)
        radius = _size(schema.GetRadiusAttr(), time, path)
        treat_as_point = bool(schema.GetTreatAsPointAttr().Get(time))
        kind = LightKind.POINT if (treat_as_point or radius == 0.0) else LightKind.SPHERE
    elif prim.IsA(UsdLux.RectLight):
        schema = UsdLux.RectLight(prim)
        width = _size(schema.GetWidthAttr(), time, path)
        height = _size(schema.GetHeightAttr(), time, path)
        if _asset_authored(schema.GetTextureFileAttr(), time):
            if textures is None:
                warnings.add("RectLight texture not supported yet (constant colour used)", path)
            else:
                texture_index = textures.load(schema.GetTextureFileAttr().Get(time), "auto", path)[0]
        kind = LightKind.RECT
    elif prim.IsA(UsdLux.DiskLight):
        radius = _size(UsdLux.DiskLight(prim).GetRadiusAttr(), time, path)
        kind = LightKind.DISK
    elif prim.IsA(UsdLux.CylinderLight):
        schema = UsdLux.CylinderLight(prim)
        radius = _size(schema.GetRadiusAttr(), time, path)
        length = _size(schema.GetLengthAttr(), time, path)
        kind = LightKind.LINE if bool(schema.GetTreatAsLineAttr().Get(time)) else LightKind.CYLINDER
    elif prim.IsA(UsdLux.DistantLight):
        angle = _size(UsdLux.DistantLight(prim).GetAngleAttr(), time, path)
        if angle >= MAX_DISTANT_ANGLE_DEG:
            warnings.add("DistantLight angle >= 360 clipped", path)
            angle = math.nextafter(MAX_DISTANT_ANGLE_DEG, 0.0)
        kind = LightKind.DISTANT
    elif prim.IsA(UsdLux.DomeLight) or prim.IsA(UsdLux.DomeLight_1):
        texture = UsdLux.DomeLight(prim).GetTextureFileAttr() if prim.IsA(UsdLux.DomeLight) else (
            UsdLux.DomeLight_1(prim).GetTextureFileAttr()
        )
        if _asset_authored(texture, time):
            if textures is None:
                warnings.add("DomeLight texture not supported yet (constant colour used)", path)
            else:
                schema = UsdLux.DomeLight(prim) if prim.IsA(UsdLux.DomeLight) else UsdLux.DomeLight_1(prim)
                token = str(schema.GetTextureFormatAttr().Get(time) or "automatic")
                if token in DOME_FORMATS:
                    texture_index = textures.load(texture.Get(time), "auto", path)[0]
                else:
                    warnings.add(f"DomeLight texture:format {token} not supported (constant colour used)", path)
        if prim.IsA(UsdLux.DomeLight_1):
            pole = str(UsdLux.DomeLight_1(prim).GetPoleAxisAttr().Get(time) or "scene")
            if pole == "Z" or (pole == "scene" and UsdGeom.GetStageUpAxis(prim.GetStage()) == UsdGeom.Tokens.z):
                m = m @ _rotate_x_90()
        kind = LightKind.DOME
        portals = _read_portals(prim, time, xform_cache, warnings)
    else:
        warnings.add(f"light type {prim.GetTypeName() or 'LightAPI'} not supported yet (ignored)", path)
        return None

    _warn_unsupported(prim, light, time, warnings)
    emission = emission_rgb(light, time, path, warnings)

    if kind == LightKind.POINT:
        if radius > 0.0:
            area = world_area(LightKind.SPHERE, linear, radius, 0.0, 0.0, 0.0)
            # I = L * A / 4; normalized: (L0 / A) * A / 4.
            radiance = emission / 4.0 if normalize else emission * area / 4.0
        else:
            radiance = emission / 4.0 if normalize else emission
        radius = 0.0
    elif kind == LightKind.LINE:
        # The intensity per unit world length of the cylinder it replaces, seen broadside:
        # I_l = 2 r L with r the mean world radius A_cylinder / (2 pi length_world).  Normalized
        # (L = emission / A_cylinder) that is emission / (pi length_world) for any radius, 0 included;
        # radius 0 without normalize has no defined power: I_l = emission (sizeFactor 1, as for POINT).
        length_world = length * float(np.linalg.norm(linear[:, 0]))
        if length_world <= 0.0:
            warnings.add("light with zero emitting area (skipped)", path)
            return None
        cyl_area = world_area(LightKind.CYLINDER, linear, radius, 0.0, 0.0, length)
        if normalize:
            radiance = emission / (math.pi * length_world)
        elif radius > 0.0:
            radiance = emission * (cyl_area / (math.pi * length_world))
        else:
            radiance = emission
    elif kind == LightKind.DISTANT:
        # Light.radiance of a DISTANT light is the irradiance E on a facing surface:
        # normalized, intensity is E itself; unnormalized, intensity is the disc's
        # radiance, E = L * sizeFactor (angle 0: sizeFactor 1, E = intensity).
        radiance = emission if normalize else emission * distant_size_factor(angle)
    elif kind == LightKind.DOME:
        radiance = emission
    else:
        area = world_area(kind, linear, radius, width, height, length)
        if area <= 0.0:
            warnings.add("light with zero emitting area (skipped)", path)
            return None
        radiance = emission / area if normalize else emission

    # The device holds lights in float32: a radiance past its range (normalize over a vanishing
    # area, a huge exposure) would be +inf there and every pixel it lights NaN (inf * 0).
    if not np.all(np.abs(np.asarray(radiance, np.float64)) <= FLOAT32_MAX):
        warnings.add("light radiance beyond the float32 range (vanishing area with normalize, or huge "
                     "intensity/exposure; skipped)", path)
        return None
    if not np.all(np.abs(m) <= FLOAT32_MAX):
        warnings.add("light transform beyond the float32 range (skipped)", path)
        return None

    return Light(
        path=path,
        kind=kind,
        object_to_world=m,
        radiance=tuple(float(v) for v in radiance),
        radius=radius,
        width=width,
        height=height,
        length=length,
        angle=angle,
        texture=texture_index,
        texture_format=texture_format,
        shaping=None if kind == LightKind.DOME else read_shaping(prim, time, warnings),
        portals=portals,
    )


def _read_portals(dome: Usd.Prim, time: Usd.TimeCode, xform_cache: UsdGeom.XformCache,
                  warnings: WarningLog) -> tuple:
    """The DomeLight's ``portals`` targets as (object_to_world [4, 4], width, height) (warp_rt.rendering.lights.dome)."""
    schema = UsdLux.DomeLight(dome) if dome.IsA(UsdLux.DomeLight) else UsdLux.DomeLight_1(dome)
    get_rel = getattr(schema, "GetPortalsRel", None)
    out = []
    for target in (get_rel().GetForwardedTargets() if get_rel is not None else []):
        prim = dome.GetStage().GetPrimAtPath(target)
        path = str(target)
        if not prim or not prim.IsA(UsdLux.PortalLight):
            warnings.add("DomeLight portals target that is no PortalLight (ignored)", path)
            continue
        if UsdGeom.Imageable(prim).ComputeVisibility(time) == UsdGeom.Tokens.invisible or not prim.IsActive():
            continue
        portal = UsdLux.PortalLight(prim)
        w = _size(portal.GetWidthAttr(), time, path)
        h = _size(portal.GetHeightAttr(), time, path)
        m = _matrix(xform_cache.GetLocalToWorldTransform(prim))
        if not np.all(np.isfinite(m)):
            raise StageError(f"{path}: PortalLight transform contains NaN or Inf")
        if w <= 0.0 or h <= 0.0:
            warnings.add("PortalLight with zero area (ignored)", path)
            continue
        out.append((m, w, h))
    return tuple(out)


#: Light-like prim types that are recognised but not rendered yet.
_UNSUPPORTED_TYPES = (
    (UsdLux.GeometryLight, "GeometryLight not supported yet (ignored)"),
    (UsdLux.PluginLight, "PluginLight not supported yet (ignored)"),
    (UsdLux.LightFilter, "light filters not supported yet (ignored)"),
)


def read_lights(
    stage: Usd.Stage, time: Usd.TimeCode, xform_cache: UsdGeom.XformCache, warnings: WarningLog,
    textures: TextureLibrary | None = None,
) -> tuple[Light, ...]:
    """All visible, active UsdLux lights of the stage, in traversal order.

    Args:
        stage: the composed stage.
        time: time code to read attributes and transforms at.
        xform_cache: shared transform cache (at ``time``).
        warnings: receives skipped/approximated features.

    Raises:
        StageError: NaN/Inf values or negative sizes (names the prim and attribute).
    """
    predicate = Usd.TraverseInstanceProxies(Usd.PrimIsActive & Usd.PrimIsDefined & ~Usd.PrimIsAbstract)
    lights = []
    portals = []
    for prim in stage.Traverse(predicate):
        path = str(prim.GetPath())
        if prim.IsA(UsdLux.PortalLight):
            portals.append(path)  # read with the DomeLight that names it (_read_portals)
            continue
        if prim.HasAPI(UsdLux.MeshLightAPI):
            continue  # an emissive mesh (mesh_light_emission): its triangles are area lights
        if prim.HasAPI(UsdLux.VolumeLightAPI):
            warnings.add("VolumeLightAPI lights not supported yet (ignored)", path)
            continue
        skipped = next((reason for cls, reason in _UNSUPPORTED_TYPES if prim.IsA(cls)), None)
        if skipped:
            warnings.add(skipped, path)
            continue
        if not (prim.HasAPI(UsdLux.LightAPI) or prim.IsA(UsdLux.BoundableLightBase)
                or prim.IsA(UsdLux.NonboundableLightBase)):
            continue
        if UsdGeom.Imageable(prim).ComputeVisibility(time) == UsdGeom.Tokens.invisible:
            continue
        converted = read_light(prim, time, xform_cache, warnings, textures)
        if converted is not None:
            lights.append(converted)
    used = {str(p) for light in lights if light.kind == LightKind.DOME
            for p in _portal_targets(stage.GetPrimAtPath(light.path))}
    first_dome = next((l for l in lights if l.kind == LightKind.DOME and l.portals), None)
    for path in portals:
        if path not in used:
            warnings.add(PORTAL_UNUSED_WARNING, path)
    for light in lights:
        if light.kind == LightKind.DOME and light.portals and light is not first_dome:
            warnings.add("portals of a second DomeLight not used (the first dome's portals guide sampling)", light.path)
    return tuple(lights)


#: A PortalLight no DomeLight names in its ``portals`` relationship.
PORTAL_UNUSED_WARNING = ("PortalLight not in any DomeLight's portals (ignored: the dome is sampled over the whole "
                         "sphere, unbiased but noisier behind openings)")


def _portal_targets(dome: Usd.Prim) -> list:
    schema = UsdLux.DomeLight(dome) if dome.IsA(UsdLux.DomeLight) else UsdLux.DomeLight_1(dome)
    get_rel = getattr(schema, "GetPortalsRel", None)
    return list(get_rel().GetForwardedTargets()) if get_rel is not None else []
