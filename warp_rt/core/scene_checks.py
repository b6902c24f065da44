"""Checks that a host Scene can be rendered, for Scenes that did not come from ``load_stage``.

``warp_rt.load_stage`` refuses bad USD content prim by prim; a Scene built by hand
through the Python API skips that importer, so ``render`` runs :func:`check_scene`
first.  Every problem raises :class:`~warp_rt.core.errors.StageError` with one line naming
the prim (the path stored in the Scene) and the value, never a numpy or Warp error
from deep inside the device build.  The checks are O(size of the scene's tables),
far below one render's cost.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .errors import StageError
from .scene import Camera, Light, Material, Scene

#: Largest finite float32: the device holds points, transforms and bounds in float32.
FLOAT32_MAX = float(np.finfo(np.float32).max)


def drawable_transforms(worlds: np.ndarray) -> np.ndarray:
    """[N] bool: which object-to-world matrices [N, 4, 4] the renderer can use.

    Rays are carried into an object's frame by the inverse matrix in float32, so a
    matrix is drawable when it is finite, its 3x3 part is invertible, and both it and
    its inverse fit in float32.  A zero scale on any axis (a flattened object) is not:
    it has no inverse.
    """
    m = np.asarray(worlds, np.float64).reshape(-1, 4, 4)
    with np.errstate(invalid="ignore", over="ignore"):
        ok = np.all(np.isfinite(m) & (np.abs(m) <= FLOAT32_MAX), axis=(1, 2))
        det = np.linalg.det(np.where(ok[:, None, None], m, np.eye(4))[:, :3, :3])
        ok &= np.isfinite(det) & (det != 0.0)
        if np.any(ok):
            inv = np.linalg.inv(np.where(ok[:, None, None], m, np.eye(4)))
            ok &= np.all(np.isfinite(inv) & (np.abs(inv) <= FLOAT32_MAX), axis=(1, 2))
    return ok


def _finite_numbers(obj, names: tuple[str, ...]) -> str | None:
    """The first of the dataclass fields ``names`` that is not a finite number (or tuple of them)."""
    for name in names:
        value = getattr(obj, name)
        items = value if isinstance(value, (tuple, list)) else (value,)
        for item in items:
            if isinstance(item, bool) or not isinstance(item, (int, float, np.floating, np.integer)):
                return f"{name} must be a number, got {value!r}"
            if not math.isfinite(float(item)):
                return f"{name} is NaN or Inf"
    return None


def check_material(mat: Material, where: str) -> None:
    numeric = tuple(f.name for f in dataclasses.fields(Material)
                    if f.name not in ("path", "use_specular_workflow", "texture_inputs", "model", "unmapped",
                                      "thin_walled", "rough_transmission"))
    problem = _finite_numbers(mat, numeric)
    if problem:
        raise StageError(f"{where}: material {mat.path}: {problem}")
    if mat.ior <= 0.0:
        raise StageError(f"{where}: material {mat.path}: ior must be positive, got {mat.ior}")


def check_light(light: Light, where: str) -> None:
    problem = _finite_numbers(light, ("radiance", "radius", "width", "height", "length", "angle"))
    if problem:
        raise StageError(f"{where}: light {light.path}: {problem}")
    for name in ("radius", "width", "height", "length", "angle"):
        if getattr(light, name) < 0.0:
            raise StageError(f"{where}: light {light.path}: negative {name} {getattr(light, name)}")
    if min(light.radiance) < 0.0:
        raise StageError(f"{where}: light {light.path}: negative radiance {light.radiance}")
    if max(light.radiance) > FLOAT32_MAX:
        raise StageError(f"{where}: light {light.path}: radiance {max(light.radiance):g} beyond the float32 range")
    m = np.asarray(light.object_to_world, np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)) or np.any(np.abs(m) > FLOAT32_MAX):
        raise StageError(f"{where}: light {light.path}: transform is not a finite 4x4 matrix in float32 range")


def check_camera(cam: Camera, where: str) -> None:
    problem = _finite_numbers(cam, ("focal_length", "horizontal_aperture", "vertical_aperture",
                                    "horizontal_aperture_offset", "vertical_aperture_offset", "clipping_range"))
    if problem:
        raise StageError(f"{where}: camera {cam.path}: {problem}")
    if cam.focal_length <= 0.0 or cam.horizontal_aperture <= 0.0 or cam.vertical_aperture <= 0.0:
        raise StageError(f"{where}: camera {cam.path}: focal length and apertures must be positive")
    near, far = cam.clipping_range
    if not 0.0 <= near < far:
        raise StageError(f"{where}: camera {cam.path}: clipping range must satisfy 0 <= near < far, got {near}, {far}")
    m = np.asarray(cam.camera_to_world, np.float64)
    if m.shape != (4, 4) or not drawable_transforms(m)[0]:
        raise StageError(f"{where}: camera {cam.path}: transform is not finite or is singular")


def check_scene(scene) -> None:
    """Raise StageError naming the culprit when ``scene`` cannot be rendered.

    Covers what :meth:`Scene.validate` checks (geometry present, finite points,
    indices in range, finite transforms and sizes) plus degenerate transforms
    (zero scale, beyond float32), non-finite or negative material, light and camera
    values, and prototype arrays of the wrong shape.
    """
    if not isinstance(scene, Scene):
        raise StageError(f"render() needs a warp_rt Scene (from warp_rt.load_stage), got {type(scene).__name__}")
    where = scene.source
    for proto in scene.prototypes:
        points = np.asarray(proto.points)
        tris = np.asarray(proto.triangles)
        if points.ndim != 2 or points.shape[1:] != (3,) or tris.ndim != 2 or tris.shape[1:] != (3,):
            raise StageError(f"{where}: {proto.path}: points must be [V, 3] and triangles [T, 3], "
                             f"got {points.shape} and {tris.shape}")
        if len(proto.triangle_materials) != len(tris):
            raise StageError(f"{where}: {proto.path}: {len(proto.triangle_materials)} triangle materials "
                             f"for {len(tris)} triangles")
        mats = np.asarray(proto.triangle_materials)
        if mats.size and (mats.min() < 0 or mats.max() >= len(scene.materials)):
            raise StageError(f"{where}: {proto.path}: triangle material index out of range")
        if np.any(np.abs(points) > FLOAT32_MAX):
            raise StageError(f"{where}: {proto.path}: points beyond the float32 range")
    scene.validate()
    inst = scene.instances
    if len(inst) and (inst.prototype.min() < 0 or inst.prototype.max() >= len(scene.prototypes)):
        raise StageError(f"{where}: an instance refers to a prototype that does not exist")
    bad = np.nonzero(~drawable_transforms(inst.object_to_world))[0]
    if bad.size:
        path = scene.instance_paths.get(int(inst.instance_id[bad[0]]), ("instance row %d" % bad[0],))[0]
        raise StageError(f"{where}: {path}: transform is singular (zero scale) or beyond the float32 range")
    bad = np.nonzero(~drawable_transforms(scene.shapes.object_to_world))[0]
    if bad.size:
        raise StageError(f"{where}: {scene.shapes.path[bad[0]]}: transform is singular (zero scale) or beyond "
                         "the float32 range")
    shape_mats = np.asarray(scene.shapes.material)
    if shape_mats.size and (shape_mats.min() < 0 or shape_mats.max() >= len(scene.materials)):
        raise StageError(f"{where}: an implicit shape's material index is out of range")
    for mat in scene.materials:
        check_material(mat, where)
    for light in scene.lights:
        check_light(light, where)
    for cam in scene.cameras:
        check_camera(cam, where)
