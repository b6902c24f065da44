"""Host side of a live scene: which object rows a prim path moves, and transform checking and conversion.

Every 4x4 matrix given to a live scene is USD's row-vector convention (``Gf.Matrix4d``: translation in the
last row, ``p_world = p_local * M``); inside, warp_rt keeps column-convention float64 matrices
(``Scene.instances.object_to_world``), so a given matrix enters transposed.
"""

from __future__ import annotations

import functools

from dataclasses import dataclass

import numpy as np

from ..core.errors import SettingsError
from ..core.scene import Scene

#: A 3x3 part whose |det| is below this fraction of the cube of its largest column norm is singular.
SINGULAR_RELATIVE_DET = 1.0e-12
#: float32 limit: an object matrix (or its inverse) beyond it cannot be uploaded.
FLOAT32_MAX = float(np.finfo(np.float32).max)


def under(path: str, root: str) -> bool:
    """Whether ``path`` is ``root`` or a descendant of it in the USD namespace."""
    return path == root or root == "/" or path.startswith(root.rstrip("/") + "/")


@dataclass(eq=False)
class PrimRows:
    """What a prim path moves: rows of ``Scene.instances``, ``Scene.shapes``, lights and cameras under it,
    each with its transform relative to the prim at load (None where it is the prim's own transform)."""

    path: str
    world0: np.ndarray  # [4, 4] column-convention local-to-world of the prim at load
    inst: np.ndarray  # [n] rows of Scene.instances
    inst_rel: list  # per row: [4, 4] prim-relative matrix, or None (the row's matrix is the prim's)
    shapes: np.ndarray
    shape_rel: list
    lights: np.ndarray  # rows of Scene.lights
    light_rel: list
    cameras: np.ndarray  # rows of Scene.cameras
    camera_rel: list

    @functools.cached_property
    def world0_inverse(self) -> np.ndarray:
        """[4, 4] inverse of ``world0`` (computed once: every move of the prim's sensors divides by it)."""
        return np.linalg.inv(self.world0)


def _relative(world0: np.ndarray, m: np.ndarray):
    """``m`` relative to ``world0`` (None when equal: the moved matrix is then used as given, bit for bit)."""
    if np.array_equal(m, world0):
        return None
    return np.linalg.solve(world0, m)


def compose(world: np.ndarray, rel) -> np.ndarray:
    """The new column-convention matrix of a row: the prim's new ``world`` times the row's relative matrix."""
    return world if rel is None else world @ rel


class PrimIndex:
    """Prim path -> PrimRows of a Scene (its stage opened once with pxr for the transforms of prims that hold
    no geometry themselves, such as an Xform parent)."""

    def __init__(self, scene: Scene, session_layer=None):
        self.scene = scene
        self.session_layer = session_layer  # the Sdf.Layer the scene was loaded with (None: none)
        self.inst_paths = [scene.instance_paths.get(int(i), ("", -1))[0] for i in scene.instances.instance_id]
        self._stage = None
        self._cache: dict[str, PrimRows] = {}

    def _stage_world(self, path: str) -> np.ndarray | None:
        """The prim's local-to-world at the scene's time from its stage (column convention), None if unknown."""
        try:
            from pxr import Usd, UsdGeom

            if self._stage is None:
                from ..core.scene import WarningLog
                from ..usd.stage import open_stage

                self._stage = open_stage(self.scene.source, WarningLog(), session_layer=self.session_layer)
            prim = self._stage.GetPrimAtPath(path)
        except Exception:  # noqa: BLE001 - an in-memory scene without a readable stage: rows only
            return None
        if not prim or not prim.IsValid() or not prim.IsA(UsdGeom.Xformable):
            return None
        t = self.scene.time
        tc = Usd.TimeCode.Default() if t is None or not np.isfinite(t) else Usd.TimeCode(t)
        return np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(tc), np.float64).T

    def rows(self, path: str) -> PrimRows:
        """PrimRows of ``path``; SettingsError naming it when it is not an Xformable prim of the stage."""
        if not isinstance(path, str) or not path.startswith("/"):
            raise SettingsError(f"live scene: prim path must be an absolute path such as /World/Ball, got {path!r}")
        if path in self._cache:
            return self._cache[path]
        s = self.scene
        inst = np.array([i for i, p in enumerate(self.inst_paths) if under(p, path)], np.int64)
        shapes = np.array([i for i, p in enumerate(s.shapes.path) if under(p, path)], np.int64)
        lights = np.array([i for i, l in enumerate(s.lights) if under(l.path, path)], np.int64)
        cameras = np.array([i for i, c in enumerate(s.cameras) if under(c.path, path)], np.int64)
        world0 = self._stage_world(path)
        if world0 is None:  # no stage: the prim must be a geometry prim of its own, its rows sharing one matrix
            own = [s.instances.object_to_world[i] for i in inst if self.inst_paths[i] == path]
            own += [s.shapes.object_to_world[i] for i, p in enumerate(s.shapes.path) if p == path]
            if not own:
                raise SettingsError(f"live scene: {path}: no such Xformable prim in {s.source}")
            world0 = np.asarray(own[0], np.float64)
        rows = PrimRows(path, world0,
                        inst, [_relative(world0, s.instances.object_to_world[i]) for i in inst],
                        shapes, [_relative(world0, s.shapes.object_to_world[i]) for i in shapes],
                        lights, [_relative(world0, s.lights[i].object_to_world) for i in lights],
                        cameras, [_relative(world0, s.cameras[i].camera_to_world) for i in cameras])
        self._cache[path] = rows
        return rows


def check_matrices(ms, path: str, what: str = "transform") -> np.ndarray:
    """[n, 4, 4] USD row-convention matrices -> [n, 4, 4] float64 column convention, or SettingsError naming
    the prim: wrong shape, NaN/Inf, not affine, a singular 3x3 part, beyond float32."""
    try:
        m = np.asarray(ms, np.float64)
    except (TypeError, ValueError):
        raise SettingsError(f"live scene: {path}: {what} must be a 4x4 numeric matrix, got "
                            f"{type(ms).__name__}") from None
    if m.ndim != 3 or m.shape[1:] != (4, 4):
        got = m.shape[1:] if m.ndim == 3 else m.shape
        raise SettingsError(f"live scene: {path}: {what} must have shape (4, 4) per env, got {got}")
    if not np.all(np.isfinite(m)):
        raise SettingsError(f"live scene: {path}: {what} contains NaN or Inf")
    if np.any(np.abs(m) > FLOAT32_MAX):
        raise SettingsError(f"live scene: {path}: {what} has entries beyond float32 ({FLOAT32_MAX:.3g})")
    if not np.array_equal(m[:, :, 3], np.broadcast_to([0.0, 0.0, 0.0, 1.0], m[:, :, 3].shape)):
        raise SettingsError(f"live scene: {path}: {what} is not affine (last column must be 0, 0, 0, 1 in USD's "
                            "row-vector convention)")
    a = m[:, :3, :3]
    scale = np.linalg.norm(a, axis=1).max(axis=1)
    with np.errstate(over="ignore", invalid="ignore"):
        det = np.linalg.det(a)
        bad = ~(np.abs(det) > SINGULAR_RELATIVE_DET * scale**3) | (scale == 0)
    if np.any(bad):
        k = int(np.nonzero(bad)[0][0])
        raise SettingsError(f"live scene: {path}: {what} (env {k}) has a singular 3x3 part (det {det[k]:.3g})")
    return np.ascontiguousarray(np.transpose(m, (0, 2, 1)))


def quat_to_matrix(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """wp.transform rows (p [n, 3], q [n, 4] as x, y, z, w) -> [n, 4, 4] float64 column-convention matrices,
    as ``wp.transform_point`` applies them (q normalised)."""
    q = np.asarray(q, np.float64)
    n = np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = (q / np.where(n > 0, n, 1.0)).T
    m = np.zeros((len(q), 4, 4))
    m[:, 0, 0] = 1 - 2 * (y * y + z * z)
    m[:, 0, 1] = 2 * (x * y - z * w)
    m[:, 0, 2] = 2 * (x * z + y * w)
    m[:, 1, 0] = 2 * (x * y + z * w)
    m[:, 1, 1] = 1 - 2 * (x * x + z * z)
    m[:, 1, 2] = 2 * (y * z - x * w)
    m[:, 2, 0] = 2 * (x * z - y * w)
    m[:, 2, 1] = 2 * (y * z + x * w)
    m[:, 2, 2] = 1 - 2 * (x * x + y * y)
    m[:, :3, 3] = p
    m[:, 3, 3] = 1.0
    bad = ~np.isfinite(n[:, 0]) | (n[:, 0] == 0)
    return m, bad
