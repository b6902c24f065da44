#!/usr/bin/env python
"""Write warp_rt's example stages (``stages/*.usda``) with pxr, reproducibly.

Usage::

    python tools/make_stages.py            # rewrite stages/ in the repository
    python tools/make_stages.py --out DIR  # write the three .usda files into DIR

Every stage is Y up with ``metersPerUnit`` 1, has ``/World`` as its default
prim, one ``UsdGeom.Camera`` at ``/World/Camera`` (the first camera in
traversal order and the target of the render settings' ``camera``
relationship), a ``UsdRender.Settings`` prim at ``/Render/Settings`` named by
the stage's ``renderSettingsPrimPath`` metadata, UsdPreviewSurface materials
bound with ``UsdShade.MaterialBindingAPI`` and ``semantics:labels:class``
labels (``UsdSemantics.LabelsAPI``) on the main objects.

The output is deterministic: same usd-core, same bytes (the instancing stage's
random placements come from a seeded ``numpy.random.Generator``).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import harness
import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdRender, UsdSemantics, UsdShade, Vt

DEFAULT_OUT = harness.STAGES

#: Focal length authored on every camera (tenths of a scene unit, like the apertures;
#: only the aperture/focal-length ratio matters for a pinhole camera).
FOCAL_LENGTH = 35.0
#: Decimals kept in generated coordinates and angles, so the .usda stays readable.
DECIMALS = 6
#: Seed of the instancing stage's random rotations, scales and prototype choice.
INSTANCING_SEED = 20240611
#: Semantic taxonomy used on every labelled prim.
TAXONOMY = "class"

# Mitsuba 3's ``mi.cornell_box()`` (src/python/python/util.py): diffuse reflectances
# and the area light's radiance, in linear RGB.
CBOX_WHITE = (0.885809, 0.698859, 0.666422)
CBOX_RED = (0.570068, 0.0430135, 0.0443706)
CBOX_GREEN = (0.105421, 0.37798, 0.076425)
CBOX_LIGHT_RADIANCE = (18.387, 13.9873, 6.75357)
#: Mitsuba's sensor: ``fov`` 39.3077 deg on the smaller axis of a square film.
CBOX_VERTICAL_FOV_DEG = 39.3077


# ---------------------------------------------------------------------------
# Stage-level helpers
# ---------------------------------------------------------------------------


def new_stage(path: Path) -> Usd.Stage:
    """Create an empty stage at ``path``: Y up, metres, ``/World`` as default prim."""
    if path.exists():
        path.unlink()  # CreateNew refuses to overwrite an existing layer
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.LinearUnits.meters)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    UsdGeom.Scope.Define(stage, "/World/Looks")
    return stage


def add_render_settings(stage: Usd.Stage, camera_path: str, resolution: tuple[int, int]) -> None:
    """Define ``/Render/Settings`` (resolution [px], camera) and point the stage metadata at it."""
    UsdGeom.Scope.Define(stage, "/Render")
    settings = UsdRender.Settings.Define(stage, "/Render/Settings")
    settings.CreateResolutionAttr(Gf.Vec2i(*resolution))
    settings.CreatePixelAspectRatioAttr(1.0)
    settings.CreateCameraRel().SetTargets([Sdf.Path(camera_path)])
    stage.SetMetadata("renderSettingsPrimPath", "/Render/Settings")


def look_at_angles(eye: tuple[float, float, float], target: tuple[float, float, float]) -> tuple[float, float]:
    """(yaw, pitch) [deg] that turn USD's camera view (-Z, Y up) from ``eye`` toward ``target``.

    Applied as ``xformOpOrder = [translate, rotateY (yaw), rotateX (pitch)]``:
    the view direction is ``Ry(yaw) @ Rx(pitch) @ (0, 0, -1)``.
    """
    d = np.asarray(target, float) - np.asarray(eye, float)
    d /= np.linalg.norm(d)
    yaw = math.degrees(math.atan2(-d[0], -d[2]))
    pitch = math.degrees(math.asin(d[1]))
    return round(yaw, 4), round(pitch, 4)


def add_camera(
    stage: Usd.Stage,
    eye: tuple[float, float, float],
    target: tuple[float, float, float],
    vertical_fov_deg: float,
    aspect: float,
    clipping_range: tuple[float, float],
) -> UsdGeom.Camera:
    """Define ``/World/Camera`` at ``eye`` [m] looking at ``target`` [m].

    The apertures are derived from ``FOCAL_LENGTH`` so that the vertical field of
    view is ``vertical_fov_deg`` and horizontal/vertical aperture = ``aspect``
    (width / height of the render settings' resolution).
    """
    camera = UsdGeom.Camera.Define(stage, "/World/Camera")
    camera.CreateProjectionAttr(UsdGeom.Tokens.perspective)
    vertical = 2.0 * FOCAL_LENGTH * math.tan(math.radians(vertical_fov_deg) / 2.0)
    camera.CreateFocalLengthAttr(FOCAL_LENGTH)
    camera.CreateVerticalApertureAttr(vertical)
    camera.CreateHorizontalApertureAttr(vertical * aspect)
    camera.CreateClippingRangeAttr(Gf.Vec2f(*clipping_range))
    yaw, pitch = look_at_angles(eye, target)
    camera.AddTranslateOp().Set(Gf.Vec3d(*eye))
    if yaw != 0.0:
        camera.AddRotateYOp().Set(yaw)
    if pitch != 0.0:
        camera.AddRotateXOp().Set(pitch)
    return camera


# ---------------------------------------------------------------------------
# Materials and labels
# ---------------------------------------------------------------------------


def add_material(
    stage: Usd.Stage,
    name: str,
    diffuse: tuple[float, float, float],
    emissive: tuple[float, float, float] = (0.0, 0.0, 0.0),
    lambert: bool = True,
    roughness: float = 1.0,
) -> UsdShade.Material:
    """Define ``/World/Looks/<name>``: a UsdPreviewSurface with constant inputs.

    ``lambert=True`` gives a pure Lambertian surface (specular workflow with a black
    specular colour and roughness 1), the reflection model of Mitsuba's ``diffuse``.
    """
    material = UsdShade.Material.Define(stage, f"/World/Looks/{name}")
    shader = UsdShade.Shader.Define(stage, f"/World/Looks/{name}/PreviewSurface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*diffuse))
    if max(emissive) > 0.0:
        shader.CreateInput("emissiveColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*emissive))
    if lambert:
        shader.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
        shader.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.0, 0.0, 0.0))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return material


def add_surface(stage: Usd.Stage, name: str, **inputs: object) -> UsdShade.Material:
    """Define ``/World/Looks/<name>``: a UsdPreviewSurface with the given constant inputs.

    Keyword names are UsdPreviewSurface input names; floats, ints and 3-tuples
    (colours) are accepted.
    """
    material = UsdShade.Material.Define(stage, f"/World/Looks/{name}")
    shader = UsdShade.Shader.Define(stage, f"/World/Looks/{name}/PreviewSurface")
    shader.CreateIdAttr("UsdPreviewSurface")
    for key, value in inputs.items():
        if isinstance(value, tuple):
            shader.CreateInput(key, Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*value))
        elif isinstance(value, int):
            shader.CreateInput(key, Sdf.ValueTypeNames.Int).Set(value)
        else:
            shader.CreateInput(key, Sdf.ValueTypeNames.Float).Set(float(value))
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return material


def bind(prim: Usd.Prim, material: UsdShade.Material) -> None:
    """Bind ``material`` to ``prim`` (all purposes)."""
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)


def label(prim: Usd.Prim, *labels: str) -> None:
    """Author ``semantics:labels:class = [labels]`` through UsdSemantics.LabelsAPI."""
    UsdSemantics.LabelsAPI.Apply(prim, TAXONOMY).CreateLabelsAttr(Vt.TokenArray(list(labels)))


def set_extent(gprim: UsdGeom.Boundable) -> None:
    """Author the gprim's extent as its schema computes it (at the default time)."""
    extent = UsdGeom.Boundable.ComputeExtentFromPlugins(gprim, Usd.TimeCode.Default())
    gprim.CreateExtentAttr(extent)


# ---------------------------------------------------------------------------
# Meshes
# ---------------------------------------------------------------------------


def add_mesh(
    stage: Usd.Stage,
    path: str,
    points: np.ndarray,
    face_counts: list[int],
    face_indices: list[int],
    normals: np.ndarray | None = None,
) -> UsdGeom.Mesh:
    """Define a polygonal (``subdivisionScheme = none``) mesh.

    Args:
        points: [V, 3] vertex positions [m].
        face_counts: vertices per face.
        face_indices: flattened vertex indices, counter-clockwise around the outward normal.
        normals: optional [V, 3] unit vertex normals (``vertex`` interpolation).
    """
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    pts = np.round(np.asarray(points, np.float64), DECIMALS)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray(face_counts))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([int(i) for i in face_indices]))
    if normals is not None:
        nrm = np.round(np.asarray(normals, np.float64), DECIMALS).astype(np.float32)
        mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(nrm))
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    set_extent(mesh)
    return mesh


def add_quad(stage: Usd.Stage, path: str, corners: list[tuple[float, float, float]]) -> UsdGeom.Mesh:
    """A one-quad mesh; ``corners`` [4 x 3] wind counter-clockwise seen from the lit side."""
    return add_mesh(stage, path, np.array(corners, float), [4], [0, 1, 2, 3])


def unit_cube() -> tuple[np.ndarray, list[int], list[int]]:
    """The cube [-1, 1]^3 (Mitsuba's ``cube``): 8 points, 6 outward-facing quads."""
    points = np.array([[x, y, z] for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)], float)
    # point index = x_bit + 2*y_bit + 4*z_bit
    quads = [
        [0, 2, 3, 1],  # -Z
        [4, 5, 7, 6],  # +Z
        [0, 4, 6, 2],  # -X
        [1, 3, 7, 5],  # +X
        [0, 1, 5, 4],  # -Y
        [2, 6, 7, 3],  # +Y
    ]
    return points, [4] * 6, [i for q in quads for i in q]


def torus(major: float, minor: float, n_major: int, n_minor: int) -> tuple[np.ndarray, np.ndarray, list, list]:
    """A quad torus about the Y axis: ``n_major * n_minor`` quads (twice as many triangles).

    Returns:
        points [V, 3], vertex normals [V, 3], face counts, face indices (outward CCW).
    """
    u = 2.0 * np.pi * np.arange(n_major) / n_major  # around the Y axis
    v = 2.0 * np.pi * np.arange(n_minor) / n_minor  # around the tube
    uu, vv = np.meshgrid(u, v, indexing="ij")
    ring = major + minor * np.cos(vv)
    points = np.stack([ring * np.cos(uu), minor * np.sin(vv), -ring * np.sin(uu)], -1).reshape(-1, 3)
    normals = np.stack([np.cos(vv) * np.cos(uu), np.sin(vv), -np.cos(vv) * np.sin(uu)], -1).reshape(-1, 3)
    indices = []
    for i in range(n_major):
        for j in range(n_minor):
            a = i * n_minor + j
            b = ((i + 1) % n_major) * n_minor + j
            c = ((i + 1) % n_major) * n_minor + (j + 1) % n_minor
            d = i * n_minor + (j + 1) % n_minor
            indices += [a, b, c, d]
    return points, normals, [4] * (n_major * n_minor), indices


def icosphere(radius: float, subdivisions: int) -> tuple[np.ndarray, np.ndarray, list, list]:
    """A geodesic sphere: an icosahedron split ``subdivisions`` times (20 * 4**n triangles).

    Returns:
        points [V, 3], vertex normals [V, 3], face counts, face indices (outward CCW).
    """
    t = (1.0 + 5.0**0.5) / 2.0
    verts = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
             [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]  # fmt: skip
    faces = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
             [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
             [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]  # fmt: skip
    verts = [list(np.array(v, float) / np.linalg.norm(v)) for v in verts]
    for _ in range(subdivisions):
        midpoint_of: dict[tuple[int, int], int] = {}

        def midpoint(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in midpoint_of:
                m = np.add(verts[a], verts[b])
                verts.append(list(m / np.linalg.norm(m)))
                midpoint_of[key] = len(verts) - 1
            return midpoint_of[key]

        new_faces = []
        for a, b, c in faces:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            new_faces += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        faces = new_faces
    normals = np.array(verts)
    return radius * normals, normals, [3] * len(faces), [i for f in faces for i in f]


# ---------------------------------------------------------------------------
# The stages
# ---------------------------------------------------------------------------


def make_cornell_box(path: Path) -> None:
    """Mitsuba 3's ``cornell_box()`` layout: a 2 m box centred on the origin, open toward +Z."""
    stage = new_stage(path)
    white = add_material(stage, "White", CBOX_WHITE)
    red = add_material(stage, "Red", CBOX_RED)
    green = add_material(stage, "Green", CBOX_GREEN)
    light = add_material(stage, "Light", (0.0, 0.0, 0.0), emissive=CBOX_LIGHT_RADIANCE)

    UsdGeom.Xform.Define(stage, "/World/CornellBox")
    walls = [  # (name, corners CCW seen from inside, material, label)
        ("Floor", [(-1, -1, 1), (1, -1, 1), (1, -1, -1), (-1, -1, -1)], white, "floor"),
        ("Ceiling", [(-1, 1, -1), (1, 1, -1), (1, 1, 1), (-1, 1, 1)], white, "ceiling"),
        ("BackWall", [(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1)], white, "wall"),
        ("LeftWall", [(-1, -1, 1), (-1, -1, -1), (-1, 1, -1), (-1, 1, 1)], red, "wall"),
        ("RightWall", [(1, -1, -1), (1, -1, 1), (1, 1, 1), (1, 1, -1)], green, "wall"),
    ]
    for name, corners, material, tag in walls:
        mesh = add_quad(stage, f"/World/CornellBox/{name}", corners)
        bind(mesh.GetPrim(), material)
        label(mesh.GetPrim(), tag)

    # Mitsuba: rectangle [-1,1]^2 scaled (0.23, 0.19), rotated +90 deg about X (normal -Y),
    # translated to (0, 0.99, 0.01): x in [-0.23, 0.23], z in [-0.18, 0.20], y = 0.99.
    x0, x1, z0, z1, y = -0.23, 0.23, -0.18, 0.20, 0.99
    lamp = add_quad(stage, "/World/CornellBox/Light", [(x0, y, z0), (x1, y, z0), (x1, y, z1), (x0, y, z1)])
    bind(lamp.GetPrim(), light)
    label(lamp.GetPrim(), "light")

    # Mitsuba: cube [-1,1]^3 with to_world = translate @ rotate_y @ scale.
    points, counts, indices = unit_cube()
    blocks = [
        ("ShortBlock", (0.335, -0.7, 0.38), -17.0, (0.3, 0.3, 0.3)),
        ("TallBlock", (-0.33, -0.4, -0.28), 18.25, (0.3, 0.61, 0.3)),
    ]
    for name, translate, angle, scale in blocks:
        mesh = add_mesh(stage, f"/World/CornellBox/{name}", points, counts, indices)
        mesh.AddTranslateOp().Set(Gf.Vec3d(*translate))
        mesh.AddRotateYOp().Set(angle)
        mesh.AddScaleOp().Set(Gf.Vec3f(*scale))
        bind(mesh.GetPrim(), white)
        label(mesh.GetPrim(), "box")

    add_camera(stage, (0.0, 0.0, 3.9), (0.0, 0.0, 0.0), CBOX_VERTICAL_FOV_DEG, 1.0, (0.01, 100.0))
    add_render_settings(stage, "/World/Camera", (512, 512))
    stage.GetRootLayer().Save()


def add_floor(stage: Usd.Stage, size: float) -> UsdGeom.Plane:
    """``/World/Shapes/Floor``: a ``size`` x ``size`` plane facing +Y."""
    floor = UsdGeom.Plane.Define(stage, "/World/Shapes/Floor")
    floor.CreateAxisAttr(UsdGeom.Tokens.y)
    floor.CreateWidthAttr(size)
    floor.CreateLengthAttr(size)
    return floor


def add_sphere(stage: Usd.Stage, path: str, radius: float, at: tuple[float, float, float]) -> UsdGeom.Sphere:
    """A sphere of ``radius`` translated to ``at``."""
    sphere = UsdGeom.Sphere.Define(stage, path)
    sphere.CreateRadiusAttr(radius)
    sphere.AddTranslateOp().Set(Gf.Vec3d(*at))
    return sphere


def make_primitives(path: Path) -> None:
    """Analytic gprims on a 10 m plane, lit by a sphere light, a sun and a dim dome."""
    stage = new_stage(path)
    UsdGeom.Xform.Define(stage, "/World/Shapes")

    floor = add_floor(stage, 10.0)

    sphere = add_sphere(stage, "/World/Shapes/Sphere", 0.5, (-1.5, 0.5, 0.0))

    cube = UsdGeom.Cube.Define(stage, "/World/Shapes/Cube")
    cube.CreateSizeAttr(0.8)
    cube.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.4, 0.0))
    cube.AddRotateYOp().Set(30.0)

    cylinder = UsdGeom.Cylinder.Define(stage, "/World/Shapes/Cylinder")  # lying on the floor
    cylinder.CreateAxisAttr(UsdGeom.Tokens.x)
    cylinder.CreateRadiusAttr(0.3)
    cylinder.CreateHeightAttr(1.2)
    cylinder.AddTranslateOp().Set(Gf.Vec3d(1.5, 0.3, 0.0))

    cone = UsdGeom.Cone.Define(stage, "/World/Shapes/Cone")
    cone.CreateAxisAttr(UsdGeom.Tokens.y)
    cone.CreateRadiusAttr(0.4)
    cone.CreateHeightAttr(1.0)
    cone.AddTranslateOp().Set(Gf.Vec3d(-0.75, 0.5, 1.2))

    capsule = UsdGeom.Capsule.Define(stage, "/World/Shapes/Capsule")
    capsule.CreateAxisAttr(UsdGeom.Tokens.y)
    capsule.CreateRadiusAttr(0.25)
    capsule.CreateHeightAttr(0.8)  # cylinder part; total height 0.8 + 2 * 0.25
    capsule.AddTranslateOp().Set(Gf.Vec3d(0.75, 0.65, 1.2))

    shapes = [
        (floor, "Grey", (0.5, 0.5, 0.5), "floor"),
        (sphere, "Red", (0.8, 0.1, 0.1), "sphere"),
        (cube, "Blue", (0.1, 0.2, 0.8), "cube"),
        (cylinder, "Green", (0.1, 0.7, 0.2), "cylinder"),
        (cone, "Orange", (0.9, 0.5, 0.1), "cone"),
        (capsule, "Purple", (0.6, 0.2, 0.7), "capsule"),
    ]
    for gprim, material_name, colour, tag in shapes:
        set_extent(gprim)
        bind(gprim.GetPrim(), add_material(stage, material_name, colour))
        label(gprim.GetPrim(), tag)

    UsdGeom.Xform.Define(stage, "/World/Lights")
    lamp = UsdLux.SphereLight.Define(stage, "/World/Lights/SphereLight")
    lamp.CreateRadiusAttr(0.2)
    lamp.CreateIntensityAttr(30.0)
    lamp.AddTranslateOp().Set(Gf.Vec3d(1.0, 3.0, 2.0))
    add_sun_and_sky(stage)

    add_camera(stage, (0.0, 2.2, 6.0), (0.0, 0.5, 0.4), 35.0, 4.0 / 3.0, (0.1, 1000.0))
    add_render_settings(stage, "/World/Camera", (640, 480))
    stage.GetRootLayer().Save()


def add_sun_and_sky(stage: Usd.Stage) -> None:
    """A normalized DistantLight (0.53 deg, the sun's angular diameter) and a dim constant DomeLight."""
    sun = UsdLux.DistantLight.Define(stage, "/World/Lights/Sun")
    sun.CreateAngleAttr(0.53)
    sun.CreateIntensityAttr(2.0)
    sun.CreateNormalizeAttr(True)  # intensity is then the illuminance on a facing surface
    sun.AddRotateYOp().Set(-30.0)
    sun.AddRotateXOp().Set(-50.0)  # emits along local -Z: tilted 50 deg below the horizon
    sky = UsdLux.DomeLight.Define(stage, "/World/Lights/Sky")
    sky.CreateColorAttr(Gf.Vec3f(0.6, 0.7, 1.0))
    sky.CreateIntensityAttr(0.1)


def make_mirror_glass(path: Path) -> None:
    """A mirror sphere, a glass sphere and a glossy gold torus over a floor, with a rect and a point light."""
    stage = new_stage(path)
    UsdGeom.Xform.Define(stage, "/World/Shapes")
    floor = add_floor(stage, 12.0)
    mirror = add_sphere(stage, "/World/Shapes/Mirror", 0.6, (-1.4, 0.6, 0.0))
    glass = add_sphere(stage, "/World/Shapes/Glass", 0.6, (0.1, 0.6, 0.9))
    points, normals, counts, indices = torus(0.45, 0.18, 48, 24)
    gold = add_mesh(stage, "/World/Shapes/GoldTorus", points, counts, indices, normals)
    gold.AddTranslateOp().Set(Gf.Vec3d(1.5, 0.18, -0.2))
    back = UsdGeom.Cube.Define(stage, "/World/Shapes/Block")
    back.CreateSizeAttr(0.8)
    back.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.4, -1.6))
    back.AddRotateYOp().Set(20.0)
    shapes = [
        (floor, add_surface(stage, "Checker", diffuseColor=(0.6, 0.6, 0.6), useSpecularWorkflow=1,
                            specularColor=(0.0, 0.0, 0.0), roughness=1.0), "floor"),
        (mirror, add_surface(stage, "Mirror", diffuseColor=(0.95, 0.95, 0.95), metallic=1.0, roughness=0.0), "mirror"),
        (glass, add_surface(stage, "Glass", diffuseColor=(1.0, 1.0, 1.0), opacity=0.0, ior=1.5, roughness=0.0),
         "glass"),
        (gold, add_surface(stage, "Gold", diffuseColor=(1.0, 0.766, 0.336), metallic=1.0, roughness=0.3), "metal"),
        (back, add_surface(stage, "Red", diffuseColor=(0.8, 0.1, 0.1), useSpecularWorkflow=1,
                           specularColor=(0.0, 0.0, 0.0), roughness=1.0), "block"),
    ]
    for gprim, material, tag in shapes:
        set_extent(gprim)
        bind(gprim.GetPrim(), material)
        label(gprim.GetPrim(), tag)
    UsdGeom.Xform.Define(stage, "/World/Lights")
    panel = UsdLux.RectLight.Define(stage, "/World/Lights/Panel")
    panel.CreateWidthAttr(1.5)
    panel.CreateHeightAttr(1.0)
    panel.CreateIntensityAttr(12.0)
    panel.AddTranslateOp().Set(Gf.Vec3d(0.0, 3.5, 0.5))
    panel.AddRotateXOp().Set(-90.0)  # emits along local -Z: now straight down
    bulb = UsdLux.SphereLight.Define(stage, "/World/Lights/Bulb")
    bulb.CreateTreatAsPointAttr(True)
    bulb.CreateRadiusAttr(0.0)
    bulb.CreateIntensityAttr(8.0)
    bulb.AddTranslateOp().Set(Gf.Vec3d(2.5, 2.5, 2.5))
    sky = UsdLux.DomeLight.Define(stage, "/World/Lights/Sky")
    sky.CreateColorAttr(Gf.Vec3f(0.6, 0.7, 1.0))
    sky.CreateIntensityAttr(0.15)
    add_camera(stage, (0.0, 1.8, 5.5), (0.0, 0.5, 0.0), 35.0, 4.0 / 3.0, (0.1, 1000.0))
    add_render_settings(stage, "/World/Camera", (640, 480))
    stage.GetRootLayer().Save()


def make_instancing(path: Path) -> None:
    """A PointInstancer: 20 x 20 tori and icospheres with seeded random rotations and scales."""
    stage = new_stage(path)
    ground = UsdGeom.Plane.Define(stage, "/World/Ground")
    ground.CreateAxisAttr(UsdGeom.Tokens.y)
    ground.CreateWidthAttr(12.0)
    ground.CreateLengthAttr(12.0)
    set_extent(ground)
    bind(ground.GetPrim(), add_material(stage, "Ground", (0.45, 0.45, 0.42)))
    label(ground.GetPrim(), "floor")

    instancer = UsdGeom.PointInstancer.Define(stage, "/World/Instancer")
    UsdGeom.Scope.Define(stage, "/World/Instancer/Prototypes")
    torus_mesh = add_mesh(stage, "/World/Instancer/Prototypes/Torus", *_reorder(torus(0.18, 0.06, 20, 15)))
    ico_mesh = add_mesh(stage, "/World/Instancer/Prototypes/Icosphere", *_reorder(icosphere(0.15, 2)))
    for mesh, name, colour, tag in [
        (torus_mesh, "Torus", (0.85, 0.55, 0.1), "torus"),
        (ico_mesh, "Icosphere", (0.15, 0.45, 0.8), "sphere"),
    ]:
        bind(mesh.GetPrim(), add_material(stage, name, colour))
        label(mesh.GetPrim(), tag)
    instancer.CreatePrototypesRel().SetTargets([torus_mesh.GetPath(), ico_mesh.GetPath()])

    rng = np.random.default_rng(INSTANCING_SEED)
    n = 20
    spacing = 0.5
    count = n * n
    grid = (np.arange(n) - (n - 1) / 2.0) * spacing
    gx, gz = np.meshgrid(grid, grid, indexing="ij")
    proto = rng.integers(0, 2, count)
    scales = rng.uniform(0.6, 1.4, count)
    yaw = rng.uniform(0.0, 2.0 * np.pi, count)
    tilt = rng.uniform(0.0, np.radians(25.0), count)
    resting_height = np.where(proto == 0, 0.06 + 0.18 * np.sin(tilt), 0.15)  # lowest point on y = 0
    positions = np.stack([gx.ravel(), scales * resting_height, gz.ravel()], -1)
    # q = q_yaw(Y) * q_tilt(X): tilt about the prototype's X, then turn about world Y.
    qy = np.stack([np.cos(yaw / 2), np.zeros(count), np.sin(yaw / 2), np.zeros(count)], -1)
    qx = np.stack([np.cos(tilt / 2), np.sin(tilt / 2), np.zeros(count), np.zeros(count)], -1)
    quats = _quat_mul(qy, qx)

    instancer.CreateProtoIndicesAttr(Vt.IntArray([int(i) for i in proto]))
    instancer.CreatePositionsAttr(Vt.Vec3fArray.FromNumpy(np.round(positions, DECIMALS).astype(np.float32)))
    instancer.CreateOrientationsAttr(
        Vt.QuathArray([Gf.Quath(*(float(c) for c in np.round(q, DECIMALS))) for q in quats])
    )
    s3 = np.repeat(np.round(scales, DECIMALS)[:, None], 3, axis=1).astype(np.float32)
    instancer.CreateScalesAttr(Vt.Vec3fArray.FromNumpy(s3))
    instancer.CreateIdsAttr(Vt.Int64Array(list(range(count))))
    set_extent(instancer)

    UsdGeom.Xform.Define(stage, "/World/Lights")
    add_sun_and_sky(stage)
    add_camera(stage, (0.0, 4.5, 8.5), (0.0, 0.0, 0.5), 40.0, 4.0 / 3.0, (0.1, 1000.0))
    add_render_settings(stage, "/World/Camera", (640, 480))
    stage.GetRootLayer().Save()


def _reorder(mesh: tuple) -> tuple:
    """(points, normals, counts, indices) -> (points, counts, indices, normals) for add_mesh."""
    points, normals, counts, indices = mesh
    return points, counts, indices, normals


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of [N, 4] quaternions stored (w, x, y, z)."""
    aw, ax, ay, az = a.T
    bw, bx, by, bz = b.T
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


STAGES = {
    "cornell_box.usda": make_cornell_box,
    "primitives.usda": make_primitives,
    "instancing.usda": make_instancing,
    "mirror_glass.usda": make_mirror_glass,
}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder (default: stages/)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, make in STAGES.items():
        make(args.out / name)
        print(args.out / name)


if __name__ == "__main__":
    main()
