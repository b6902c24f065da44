"""Annotations computed from a Film and its Scene: 2D boxes, occlusion, 3D boxes, camera.

Conventions:

* Pixel boxes are inclusive pixel indices ``(x_min, y_min, x_max, y_max)`` with
  (0, 0) the top-left pixel, as Replicator's ``bounding_box_2d_*`` annotators.
* The tight box is the bounds of the instance's pixels in the ``instance_id`` AOV.
* The loose box is the projection of the instance's geometry (its triangles; an
  analytic sphere or cylinder as a 64-segment tessellation, within 0.12 % of its
  radius), clipped to the near plane and to the image: ``loose_extent`` is the
  continuous extent in pixel coordinates, ``loose`` the pixels it touches.
* ``visible_fraction`` = visible pixels / pixels of the instance traced alone (the
  same camera, the scene holding only that instance; both in the image).
  Replicator's ``occlusionRatio`` is ``1 - visible_fraction``.
* 3D boxes: the instance's local axis-aligned box ``(lo, hi)`` and its
  ``object_to_world`` (column convention); ``object_to_camera`` = world_to_camera @
  object_to_world, camera frame USD's (+X right, +Y up, looking down -Z).  An
  instance drawn from several meshes (a multi-mesh prototype) gets its world
  axis-aligned box with an identity rotation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.memo import per_object
from ..core.scene import AnalyticShapes, Instances, Scene, shape_local_bounds, transform_bounds


@dataclass(frozen=True)
class InstanceAnnotation:
    """One visible instance of an image."""

    instance_id: int  # the instance_id AOV value
    prim: str  # prim path
    semantic_id: int  # Scene.semantic_labels index (0 = unlabelled)
    label: str  # its label string ("" = unlabelled)
    visible_pixels: int
    alone_pixels: int  # pixels of the instance traced alone (>= visible_pixels)
    tight: tuple[int, int, int, int]  # inclusive pixel box
    loose: tuple[int, int, int, int]  # inclusive pixel box of the projected geometry
    loose_extent: tuple[float, float, float, float]  # continuous (u_min, v_min, u_max, v_max) [px]
    box_lo: np.ndarray  # [3] local box min [scene units]
    box_hi: np.ndarray  # [3] local box max
    object_to_world: np.ndarray  # [4, 4] column convention
    object_to_camera: np.ndarray  # [4, 4]

    @property
    def visible_fraction(self) -> float:
        return self.visible_pixels / self.alone_pixels if self.alone_pixels else 1.0


#: Tessellation level of analytic shapes for the loose box (8 * 2**3 = 64 segments around).
OUTLINE_LEVEL = 3


@dataclass(frozen=True)
class _Piece:
    lo: np.ndarray
    hi: np.ndarray
    object_to_world: np.ndarray
    points: np.ndarray  # [P, 3] local vertices of the geometry whose projection is the loose box
    edges: np.ndarray  # [E, 2] vertex index pairs (triangle edges), for clipping at the near plane


def _edges(triangles: np.ndarray) -> np.ndarray:
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def instance_pieces(scene: Scene) -> dict[int, list[_Piece]]:
    """instance id -> its mesh placements and analytic shapes (local box, transform, outline points)."""
    pieces: dict[int, list[_Piece]] = {}
    inst = scene.instances
    for row in range(len(inst)):
        proto = scene.prototypes[int(inst.prototype[row])]
        pts = np.asarray(proto.points, np.float64)
        pieces.setdefault(int(inst.instance_id[row]), []).append(
            _Piece(pts.min(0), pts.max(0), inst.object_to_world[row], pts, _edges(proto.triangles))
        )
    shapes = scene.shapes
    from ..geometry.implicit_shapes import shape_prototype

    for row in range(len(shapes)):
        lo, hi = shape_local_bounds(int(shapes.kind[row]), shapes.params[row])
        outline = shape_prototype(shapes, row, OUTLINE_LEVEL)
        pieces.setdefault(int(shapes.instance_id[row]), []).append(_Piece(
            lo, hi, shapes.object_to_world[row], outline.points.astype(np.float64), _edges(outline.triangles)
        ))
    return pieces


def projected_extent(
    model, piece_points: list[tuple[np.ndarray, np.ndarray]]
) -> tuple[float, float, float, float] | None:
    """Continuous pixel extent (u0, v0, u1, v1) of geometry clipped to the near plane (not to the image).

    Args:
        model: the CameraModel.
        piece_points: per piece ([P, 3] world vertices, [E, 2] edges).

    Returns:
        The extent, or None when everything is behind the near plane.
    """
    from ..core.scene import Projection

    w2c = np.linalg.inv(model.camera_to_world)
    xmin, xmax, ymin, ymax = model.window
    tx_all, ty_all = [], []
    for world, edges in piece_points:
        p = world @ w2c[:3, :3].T + w2c[:3, 3]
        if model.projection == Projection.ORTHOGRAPHIC:
            tx_all.append(p[:, 0])
            ty_all.append(p[:, 1])
            continue
        near = max(float(model.near), 1e-9)
        depth = -p[:, 2]
        front = depth >= near
        tx_all.append(p[front, 0] / depth[front])
        ty_all.append(p[front, 1] / depth[front])
        if edges.size and not front.all():
            a, b = edges[:, 0], edges[:, 1]
            cross = front[a] != front[b]
            a, b = a[cross], b[cross]
            t = (near - depth[a]) / (depth[b] - depth[a])
            q = p[a] + t[:, None] * (p[b] - p[a])  # on the near plane
            tx_all.append(q[:, 0] / near)
            ty_all.append(q[:, 1] / near)
    tx, ty = np.concatenate(tx_all), np.concatenate(ty_all)
    if tx.size == 0:
        return None
    u = (tx - xmin) / (xmax - xmin) * model.width
    v = (ymax - ty) / (ymax - ymin) * model.height
    return float(u.min()), float(v.min()), float(u.max()), float(v.max())


def loose_pixels(extent: tuple[float, float, float, float], tight: tuple[int, int, int, int],
                 width: int, height: int) -> tuple[int, int, int, int]:
    """The inclusive pixel box ``(x_min, y_min, x_max, y_max)`` that a continuous extent touches, in the image.

    Args:
        extent: ``(u0, v0, u1, v1)`` [px], already clipped to ``[0, width] x [0, height]``.
        tight: the instance's tight pixel box; the loose box always holds it (a projection rounded at huge
            coordinates, or an extent that lies on the image's edge, can miss a visible pixel).
        width, height: the image size [px].

    An extent on the right or bottom edge (``u0 == width``) touches no pixel of its own; its pixel indices are
    clamped to the last column or row, so the box never leaves the image.
    """
    u0, v0, u1, v1 = extent
    x0, y0 = min(int(np.floor(u0)), width - 1), min(int(np.floor(v0)), height - 1)
    x1 = min(max(int(np.ceil(u1)) - 1, x0), width - 1)
    y1 = min(max(int(np.ceil(v1)) - 1, y0), height - 1)
    return min(x0, tight[0]), min(y0, tight[1]), max(x1, tight[2]), max(y1, tight[3])


def semantic_of_instances(scene: Scene) -> dict[int, int]:
    out: dict[int, int] = {}
    for ids, sems in ((scene.instances.instance_id, scene.instances.semantic_id),
                      (scene.shapes.instance_id, scene.shapes.semantic_id)):
        for i, s in zip(ids, sems):
            out.setdefault(int(i), int(s))
    return out


@per_object
def scene_with_only(scene: Scene, instance_id: int) -> Scene:
    """The scene holding only the rows of ``instance_id`` (same materials, lights, cameras); cached per Scene,
    so a worker rendering many items of one (unrandomized) Scene builds each instance's device scene once."""
    inst = scene.instances
    rows = np.nonzero(inst.instance_id == instance_id)[0]
    used = sorted({int(p) for p in inst.prototype[rows]})
    remap = {old: new for new, old in enumerate(used)}
    instances = Instances(
        np.array([remap[int(p)] for p in inst.prototype[rows]], np.int32),
        inst.object_to_world[rows], inst.instance_id[rows], inst.semantic_id[rows],
    )
    sh = scene.shapes
    srows = np.nonzero(sh.instance_id == instance_id)[0]
    shapes = AnalyticShapes(
        sh.kind[srows], sh.object_to_world[srows], sh.params[srows], sh.material[srows], sh.double_sided[srows],
        sh.instance_id[srows], sh.semantic_id[srows], tuple(sh.path[int(i)] for i in srows),
    )
    motion = scene.motion
    if motion is not None:  # its rows and prototypes renumbered as the tables' (others' keys dropped)
        import dataclasses

        row_of = {int(old): new for new, old in enumerate(rows)}
        srow_of = {int(old): new for new, old in enumerate(srows)}
        motion = dataclasses.replace(
            motion,
            instances={row_of[r]: k for r, k in motion.instances.items() if r in row_of},
            shapes={srow_of[r]: k for r, k in motion.shapes.items() if r in srow_of},
            prototypes={remap[p]: k for p, k in motion.prototypes.items() if p in remap},
        )
    return scene.replace(prototypes=tuple(scene.prototypes[i] for i in used), instances=instances, shapes=shapes,
                         motion=motion)


def intrinsics(model) -> np.ndarray:
    """[3, 3] pinhole matrix K (OpenCV convention: x right, y down, z forward) [px]."""
    xmin, xmax, ymin, ymax = model.window
    fx = model.width / (xmax - xmin)
    fy = model.height / (ymax - ymin)
    return np.array([[fx, 0.0, -xmin * fx], [0.0, fy, ymax * fy], [0.0, 0.0, 1.0]])


def annotate(scene: Scene, film, model, settings) -> list[InstanceAnnotation]:
    """Every instance with visible pixels, in instance-id order (see the module conventions).

    ``settings`` is the item's RenderSettings; the alone renders use the raycast
    integrator at 1 spp with the instance_id AOV only (pixel-centre rays, as the film's AOVs).
    """
    from ..sensors.camera_sensor import render_with_sensor as render
    from ..core.settings import Integrator

    ids = film.aovs["instance_id"]
    height, width = ids.shape
    pieces = instance_pieces(scene)
    semantics = semantic_of_instances(scene)
    labels = scene.semantic_labels
    w2c = np.linalg.inv(model.camera_to_world)
    alone_settings = settings.replace(integrator=Integrator.RAYCAST, spp=1, aovs=("instance_id",), progress=False,
                                      time_budget=None, target_error=None)
    out = []
    for iid in sorted(int(i) for i in np.unique(ids) if i != 0):
        ys, xs = np.nonzero(ids == iid)
        tight = (int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max()))
        parts = pieces.get(iid, [])
        if len(parts) == 1:
            lo, hi, o2w = parts[0].lo, parts[0].hi, np.asarray(parts[0].object_to_world, np.float64)
        else:
            boxes = [transform_bounds(p.lo, p.hi, p.object_to_world) for p in parts]
            lo, hi, o2w = np.min([b[0] for b in boxes], 0), np.max([b[1] for b in boxes], 0), np.eye(4)
        world = [(p.points @ p.object_to_world[:3, :3].T + p.object_to_world[:3, 3], p.edges) for p in parts]
        full = projected_extent(model, world) or (0.0, 0.0, float(width), float(height))
        u0, u1 = (float(np.clip(x, 0.0, width)) for x in (full[0], full[2]))
        v0, v1 = (float(np.clip(y, 0.0, height)) for y in (full[1], full[3]))
        extent = (u0, v0, u1, v1)
        loose = loose_pixels(extent, tight, width, height)
        alone = render(scene_with_only(scene, iid), alone_settings)
        alone_pixels = int(np.count_nonzero(alone.aovs["instance_id"] == iid))
        visible = int(xs.size)
        sem = semantics.get(iid, 0)
        out.append(InstanceAnnotation(
            instance_id=iid,
            prim=scene.instance_paths.get(iid, (f"/instance_{iid}", -1))[0],
            semantic_id=sem,
            label=labels[sem] if sem < len(labels) else "",
            visible_pixels=visible,
            alone_pixels=max(alone_pixels, visible),
            tight=tight,
            loose=loose,
            loose_extent=extent,
            box_lo=np.asarray(lo, np.float64),
            box_hi=np.asarray(hi, np.float64),
            object_to_world=o2w,
            object_to_camera=w2c @ o2w,
        ))
    return out
