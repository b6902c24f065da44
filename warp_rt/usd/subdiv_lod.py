"""Subdivision level from the projected size (``--subdiv-level auto``, the default).

A subdivision surface is refined until its edges project to about
:data:`AUTO_EDGE_PIXELS` pixels in the render camera: for a mesh whose cage edges
have mean length ``e`` [scene units] (world space, scaled by its placement), seen
from distance ``d`` (camera to the nearest point of the placement's bounding
sphere) with a focal length of ``f`` pixels, the cage edge covers
``p = e * f / d`` pixels (orthographic: ``e * pixels_per_unit``); each level
halves the edges, so the level is the smallest ``L`` with ``p / 2**L <= N``::

    L = clamp(ceil(log2(p / N)), AUTO_MIN_LEVEL, AUTO_MAX_LEVEL)

lowered while the refined mesh would exceed ``subdiv.DEFAULT_MAX_FACES`` faces.
Every placement of the mesh counts (the nearest one decides); placements at
different levels get their own prototypes.  Levels start at 1, not 0: from level 1
on the vertices lie on the limit surface and shading uses its limit normals, while
level 0 draws the control cage, which is not the surface the asset describes.

The render camera is the one the renderer will use: ``StageOptions.view_camera``
(``--camera``), else the stage's first camera, else the automatic camera framing the
stage's bounds (``warp_rt.core.auto_camera``, on UsdGeom.BBoxCache's bounds of the cages,
which contain the limit surfaces); the image size is ``StageOptions.view_resolution``
(``--width``/``--height``), else the stage's RenderSettings resolution, else
RenderSettings' default 640x480.

Written here (no library chooses a refinement level from a camera): a few lines of
numpy over the cage and its placements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import StageError
from ..core.scene import Camera, Projection
from ..geometry import subdiv
from . import subdiv_mesh

#: Target projected length of a refined edge [pixels].
AUTO_EDGE_PIXELS = 4.0
#: Levels the automatic rule chooses from (an explicit ``--subdiv-level`` may go up to settings.MAX_SUBDIV_LEVEL).
AUTO_MIN_LEVEL = 1
AUTO_MAX_LEVEL = 5
#: Image size when neither the caller nor the stage gives one (RenderSettings' default) [pixels].
FALLBACK_RESOLUTION = (640, 480)
#: Nearest distance a placement counts at [scene units * camera near]: a camera inside a mesh's
#: bounding sphere sees it at its clipping distance, not at zero.
_MIN_DISTANCE = 1e-6


@dataclass(frozen=True)
class SubdivView:
    """Where the render camera sees from, for the level rule.

    Attributes:
        camera: path of the camera (``<auto>`` for the automatic one).
        eye: [3] camera position in world space [scene units].
        focal_pixels: perspective: focal length in pixels (``focalLength / horizontalAperture * width``);
            orthographic: pixels per scene unit.
        orthographic: whether ``focal_pixels`` is pixels per unit (no division by distance).
        near: the camera's near clipping distance [scene units].
        resolution: (width, height) [pixels].
    """

    camera: str
    eye: np.ndarray
    focal_pixels: float
    orthographic: bool
    near: float
    resolution: tuple[int, int]

    def describe(self) -> str:
        w, h = self.resolution
        return (f"auto: refined edges ~{AUTO_EDGE_PIXELS:g} px from {self.camera} at {w}x{h}, "
                f"levels {AUTO_MIN_LEVEL}..{AUTO_MAX_LEVEL}")


def view_of(camera: Camera, resolution: tuple[int, int]) -> SubdivView:
    """The :class:`SubdivView` of ``camera`` rendering an image of ``resolution`` (width, height)."""
    width = int(resolution[0])
    aperture = max(float(camera.horizontal_aperture), 1e-12)  # tenths of a scene unit, as the focal length
    ortho = camera.projection == Projection.ORTHOGRAPHIC
    focal = width / (aperture / 10.0) if ortho else float(camera.focal_length) / aperture * width
    eye = np.asarray(camera.camera_to_world, np.float64)[:3, 3].copy()
    return SubdivView(camera.path, eye, focal, ortho, max(float(camera.clipping_range[0]), _MIN_DISTANCE),
                      (width, int(resolution[1])))


def mean_edge_length(points: np.ndarray, counts: np.ndarray, indices: np.ndarray) -> float:
    """Mean length of the cage's face edges (each face's consecutive vertex pairs) [scene units]."""
    counts = np.asarray(counts, np.int64)
    indices = np.asarray(indices, np.int64)
    if not len(indices):
        return 0.0
    start = np.repeat(np.cumsum(counts) - counts, counts)
    local = np.arange(len(indices)) - start
    nxt = start + (local + 1) % np.repeat(counts, counts)
    edges = points[indices[nxt]] - points[indices]
    return float(np.linalg.norm(edges, axis=1).mean())


def projected_edge_pixels(points: np.ndarray, counts: np.ndarray, indices: np.ndarray, worlds: np.ndarray,
                          view: SubdivView) -> float:
    """Largest projected cage edge length over the placements ``worlds`` [N, 4, 4] [pixels]."""
    points = np.asarray(points, np.float64)
    if not len(points) or not len(worlds):
        return 0.0
    edge = mean_edge_length(points, counts, indices)
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre_local, radius_local = 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))
    worlds = np.asarray(worlds, np.float64).reshape(-1, 4, 4)
    scale = np.linalg.norm(worlds[:, :3, :3], ord=2, axis=(1, 2))  # largest stretch of each placement
    centre = np.einsum("nij,j->ni", worlds[:, :3, :3], centre_local) + worlds[:, :3, 3]
    if view.orthographic:
        return float((edge * scale).max() * view.focal_pixels)
    distance = np.linalg.norm(centre - view.eye, axis=1) - radius_local * scale
    distance = np.maximum(distance, view.near)
    return float((edge * scale * view.focal_pixels / distance).max())


def auto_level(pixels: float, counts: np.ndarray, scheme: str) -> int:
    """The level for a cage whose edges project to ``pixels``, within the caps (module docstring)."""
    level = math.ceil(math.log2(pixels / AUTO_EDGE_PIXELS)) if pixels > AUTO_EDGE_PIXELS else 0
    level = min(max(level, AUTO_MIN_LEVEL), AUTO_MAX_LEVEL)
    counts = np.asarray(counts)[np.asarray(counts) >= 3]
    base = max(int(counts.sum()) if scheme != "loop" else int((counts - 2).sum()), 1)
    refined = (lambda lv: base * 4 ** (lv - 1)) if scheme != "loop" else (lambda lv: base * 4 ** lv)
    while level > AUTO_MIN_LEVEL and refined(level) > subdiv.DEFAULT_MAX_FACES:
        level -= 1
    return level


def stage_view(stage, cameras: tuple[Camera, ...], time, purposes: tuple, up_axis: str,
               camera_path: str | None = None, resolution: tuple[int, int] | None = None) -> SubdivView | None:
    """The render camera's :class:`SubdivView` for a composed stage (see the module docstring).

    Args:
        stage: the ``Usd.Stage``.
        cameras: the stage's cameras (``warp_rt.usd.camera.read_cameras``).
        time: the ``Usd.TimeCode`` read at.
        purposes: the drawn purposes (bounds of the automatic camera).
        up_axis: the stage's up axis ("Y" or "Z").
        camera_path: ``--camera``; None: the first camera, else the automatic one.
        resolution: (width, height) of the render; None: the stage's RenderSettings, else 640x480.

    Returns:
        None when there is nothing to frame (no camera, and empty bounds or bounds no automatic camera
        can frame): the importer then uses ``subdiv.default_level``.
    """
    from pxr import UsdGeom

    from .render_settings import read_render_resolution

    if resolution is None:
        resolution = read_render_resolution(stage) or FALLBACK_RESOLUTION
    chosen = next((c for c in cameras if c.path == camera_path), None) or (cameras[0] if cameras else None)
    if chosen is None:
        from ..core.auto_camera import auto_camera

        cache = UsdGeom.BBoxCache(time, list(purposes), useExtentsHint=False)
        box = cache.ComputeWorldBound(stage.GetPseudoRoot()).ComputeAlignedRange()
        if box.IsEmpty():
            return None
        lo, hi = np.array(box.GetMin(), np.float64), np.array(box.GetMax(), np.float64)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            return None
        try:
            chosen = auto_camera(lo, hi, up_axis if up_axis in ("Y", "Z") else "Y", int(resolution[0]),
                                 int(resolution[1]))
        except StageError:  # bounds beyond float32 (prims that will not be drawn): no view, the fallback rule
            return None
    return view_of(chosen, resolution)


def mesh_level(prim, time, worlds: np.ndarray, view: SubdivView, where: str) -> int | None:
    """The automatic level of a UsdGeom.Mesh placed at ``worlds`` [N, 4, 4]; None when it is not subdivided."""
    from pxr import UsdGeom

    from .geometry import read_points, read_topology

    mesh = UsdGeom.Mesh(prim)
    scheme = subdiv_mesh._token(mesh.GetSubdivisionSchemeAttr(), subdiv.SCHEMES, "catmullClark", time)
    if scheme not in subdiv.SCHEMES:
        return None
    points = read_points(mesh, time, where)
    counts, indices, _ = read_topology(mesh, time, len(points), where)
    return auto_level(projected_edge_pixels(points, counts, indices, worlds, view), counts, scheme)
