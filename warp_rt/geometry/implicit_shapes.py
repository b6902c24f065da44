"""Analytic implicit shapes as triangle meshes, at a chosen level of detail.

``tessellate_analytic(scene, level)`` replaces every row of ``Scene.shapes``
(SPHERE, CYLINDER, PLANE in their canonical frames, axis local +Z; see
:class:`warp_rt.core.scene.AnalyticShapes`) by a :class:`~warp_rt.core.scene.MeshPrototype`
drawn by one :class:`~warp_rt.core.scene.Instances` row with the shape's transform,
instance id, semantic id, material and ``doubleSided``.  The cost study uses it to
measure what analytic intersection buys over triangles.

Level of detail: ``BASE_SEGMENTS * 2**level`` segments around the axis (sphere:
half as many latitude bands), so each level halves the chord angle and quarters the
sagitta ``r * (1 - cos(pi / segments))``, the largest distance from the true surface.
Vertices lie on the true surface (an inscribed polyhedron); sphere corners and the
cylinder side carry the exact smooth normals, the cylinder caps their flat ones.
A plane is exact at every level (two triangles).
"""

from __future__ import annotations

import numpy as np

from ..core.errors import SettingsError
from ..core.scene import AnalyticShapes, Instances, MeshPrototype, Scene, ShapeKind

#: Segments around the axis at level 0: the coarsest polygon that still reads as round
#: (an octagon; its sagitta is 7.6 % of the radius).
BASE_SEGMENTS = 8
#: Highest level accepted: 8 * 2**7 = 1024 segments, a sphere of ~1M triangles.
MAX_LEVEL = 7


def segments_for_level(level: int) -> int:
    """Segments around the axis at ``level`` (>= 0)."""
    return BASE_SEGMENTS * 2**level


def sagitta(radius: float, level: int) -> float:
    """Largest distance [scene units] between a circle of ``radius`` and its inscribed polygon at ``level``."""
    return float(radius * (1.0 - np.cos(np.pi / segments_for_level(level))))


def _orient_outward(points: np.ndarray, tris: np.ndarray, outward: np.ndarray) -> np.ndarray:
    """Flip triangles whose right-handed normal points against ``outward`` ([T, 3] direction per triangle)."""
    p = points[tris]
    ng = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    flip = np.einsum("ij,ij->i", ng, outward) < 0.0
    tris = tris.copy()
    tris[flip] = tris[flip][:, ::-1]
    return tris


def sphere_mesh(radius: float, level: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A UV sphere about the origin.

    Returns:
        points [V, 3] float64, triangles [T, 3] int64 (CCW seen from outside),
        corner normals [T, 3, 3] float64 (the exact unit normals of the sphere).
    """
    n = segments_for_level(level)
    m = n // 2  # latitude bands, pole to pole
    theta = 2.0 * np.pi * np.arange(n) / n
    phi = np.pi * np.arange(1, m) / m  # inner rings (poles are single points)
    ring = np.stack(
        [np.outer(np.sin(phi), np.cos(theta)), np.outer(np.sin(phi), np.sin(theta)),
         np.repeat(np.cos(phi)[:, None], n, axis=1)], axis=-1,
    ).reshape(-1, 3)
    unit = np.concatenate([[[0.0, 0.0, 1.0]], ring, [[0.0, 0.0, -1.0]]])
    north, south = 0, len(unit) - 1

    def vid(i: int, j: np.ndarray) -> np.ndarray:  # ring i (0-based among inner rings), column j
        return 1 + i * n + (j % n)

    j = np.arange(n)
    tris = [np.stack([np.full(n, north), vid(0, j), vid(0, j + 1)], axis=1)]
    for i in range(m - 2):
        a, b, c, d = vid(i, j), vid(i, j + 1), vid(i + 1, j + 1), vid(i + 1, j)
        tris += [np.stack([a, d, c], axis=1), np.stack([a, c, b], axis=1)]
    tris.append(np.stack([vid(m - 2, j), np.full(n, south), vid(m - 2, j + 1)], axis=1))
    tris = np.concatenate(tris).astype(np.int64)
    tris = _orient_outward(unit, tris, unit[tris].mean(axis=1))
    return unit * radius, tris, unit[tris]


def cylinder_mesh(radius: float, height: float, level: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A capped cylinder along Z centred on the origin.

    Returns:
        points [V, 3] float64, triangles [T, 3] int64 (CCW seen from outside),
        corner normals [T, 3, 3] float64 (radial on the side, +-Z on the caps).
    """
    n = segments_for_level(level)
    theta = 2.0 * np.pi * np.arange(n) / n
    circle = np.stack([np.cos(theta), np.sin(theta), np.zeros(n)], axis=1)
    h2 = 0.5 * height
    bottom = circle * radius + [0.0, 0.0, -h2]
    top = circle * radius + [0.0, 0.0, h2]
    points = np.concatenate([bottom, top, [[0.0, 0.0, -h2], [0.0, 0.0, h2]]])
    cb, ct = 2 * n, 2 * n + 1
    j = np.arange(n)
    k = (j + 1) % n
    side = np.concatenate([np.stack([j, k, n + k], axis=1), np.stack([j, n + k, n + j], axis=1)])
    caps_b = np.stack([np.full(n, cb), k, j], axis=1)
    caps_t = np.stack([np.full(n, ct), n + j, n + k], axis=1)
    side_out = np.concatenate([circle[j] + circle[k]] * 2)
    side = _orient_outward(points, side, side_out)
    caps_b = _orient_outward(points, caps_b, np.tile([0.0, 0.0, -1.0], (n, 1)))
    caps_t = _orient_outward(points, caps_t, np.tile([0.0, 0.0, 1.0], (n, 1)))
    radial = np.concatenate([circle, circle, np.zeros((2, 3))])
    normals = np.concatenate([
        radial[side],
        np.broadcast_to([0.0, 0.0, -1.0], (n, 3, 3)),
        np.broadcast_to([0.0, 0.0, 1.0], (n, 3, 3)),
    ])
    return points, np.concatenate([side, caps_b, caps_t]), normals


def plane_mesh(width: float, length: float) -> tuple[np.ndarray, np.ndarray, None]:
    """The z = 0 rectangle |x| <= width/2, |y| <= length/2 (normal +Z): two triangles, faceted."""
    w, l = 0.5 * width, 0.5 * length
    points = np.array([[-w, -l, 0.0], [w, -l, 0.0], [w, l, 0.0], [-w, l, 0.0]])
    return points, np.array([[0, 1, 2], [0, 2, 3]], np.int64), None


def shape_prototype(shapes: AnalyticShapes, i: int, level: int) -> MeshPrototype:
    """Row ``i`` of ``shapes`` as a prototype in its canonical (local) frame."""
    kind, params = int(shapes.kind[i]), shapes.params[i].astype(np.float64)
    if kind == ShapeKind.SPHERE:
        points, tris, normals = sphere_mesh(params[0], level)
    elif kind == ShapeKind.CYLINDER:
        points, tris, normals = cylinder_mesh(params[0], params[1], level)
    elif kind == ShapeKind.PLANE:
        points, tris, normals = plane_mesh(params[0], params[1])
    else:
        raise ValueError(f"{shapes.path[i]}: unknown shape kind {kind}")
    return MeshPrototype(
        path=shapes.path[i],
        points=points.astype(np.float32),
        triangles=tris.astype(np.int32),
        corner_normals=None if normals is None else np.ascontiguousarray(normals, np.float32),
        triangle_materials=np.full(len(tris), int(shapes.material[i]), np.int32),
        double_sided=bool(shapes.double_sided[i]),
    )


def tessellate_analytic(scene: Scene, level: int) -> Scene:
    """A copy of ``scene`` whose analytic shapes are triangle meshes at ``level``.

    Args:
        scene: any Scene; its meshes, lights, cameras and materials are kept as they are.
        level: 0 .. MAX_LEVEL; ``BASE_SEGMENTS * 2**level`` segments around each axis.

    Returns:
        A new Scene with ``shapes`` empty, one prototype and one Instances row per former
        shape (same transform, instance id, semantic id, material, doubleSided), and the
        shape paths appended to ``tessellated``.

    Raises:
        SettingsError: ``level`` is out of range.
    """
    if not isinstance(level, int) or not 0 <= level <= MAX_LEVEL:
        raise SettingsError(f"tessellation level must be an integer in 0..{MAX_LEVEL}, got {level!r}")
    shapes = scene.shapes
    if len(shapes) == 0:
        return scene
    first = len(scene.prototypes)
    protos = tuple(shape_prototype(shapes, i, level) for i in range(len(shapes)))
    inst = scene.instances
    instances = Instances(
        prototype=np.concatenate([inst.prototype, np.arange(first, first + len(shapes), dtype=np.int32)]),
        object_to_world=np.concatenate([inst.object_to_world.reshape(-1, 4, 4), shapes.object_to_world]),
        instance_id=np.concatenate([inst.instance_id, shapes.instance_id]).astype(np.uint32),
        semantic_id=np.concatenate([inst.semantic_id, shapes.semantic_id]).astype(np.uint32),
    )
    return scene.replace(
        prototypes=scene.prototypes + protos,
        instances=instances,
        shapes=AnalyticShapes.empty(),
        tessellated=scene.tessellated + tuple(shapes.path),
    )
