"""Polygon triangulation for USD meshes (no pxr here: numpy in, numpy out).

Convex faces (the vast majority: triangles, quads, regular n-gons) are split
into fans, vectorised per face size.  Every other face (concave, or with a
collinear vertex, where a fan could produce zero-area or outside triangles) is
ear-clipped in its best-fit plane (Newell normal).  Every output triangle winds
the same way as its polygon: counter-clockwise around the polygon's Newell
normal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A corner whose sine of turning angle (relative to the edge lengths) is below
#: this counts as collinear, not convex: fans and ears never use it as an apex,
#: so no zero-area sliver triangles come out of a polygon with collinear vertices.
COLLINEAR_SINE = 1e-9

#: The exterior angles of a simple convex polygon sum to exactly 2*pi; a star
#: polygon (self-intersecting, all turns one way) sums to a multiple of it.
#: Tolerance on that sum, in radians.
TURNING_SUM_TOL = 1e-6


@dataclass(frozen=True)
class FaceTriangulation:
    """Triangles of a polygon mesh.

    Attributes:
        triangles: [T, 3] int64 vertex (point) indices, CCW around each face's normal.
        face: [T] int64 index of the source face (into faceVertexCounts).
        corners: [T, 3] int64 face-vertex index of each triangle corner (index into
            faceVertexIndices; this is how faceVarying primvars are addressed).
        degenerate_faces: [D] int64 faces with fewer than 3 vertices (skipped).
    """

    triangles: np.ndarray
    face: np.ndarray
    corners: np.ndarray
    degenerate_faces: np.ndarray

    @property
    def num_triangles(self) -> int:
        return int(self.triangles.shape[0])


def newell_normals(polys: np.ndarray) -> np.ndarray:
    """Newell normals of polygons: [F, K, 3] -> [F, 3]; length = 2 * vector area."""
    centred = polys - polys.mean(axis=1, keepdims=True)
    nxt = np.roll(centred, -1, axis=1)
    return np.cross(centred, nxt).sum(axis=1)


def convex_mask(polys: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Which polygons are strictly convex and simple around their normal: [F, K, 3] -> [F] bool."""
    e_in = polys - np.roll(polys, 1, axis=1)
    e_out = np.roll(polys, -1, axis=1) - polys
    n_len = np.linalg.norm(normals, axis=1)
    unit_n = normals / np.where(n_len > 0.0, n_len, 1.0)[:, None]
    sin_term = np.einsum("fkc,fc->fk", np.cross(e_in, e_out), unit_n)
    cos_term = np.einsum("fkc,fkc->fk", e_in, e_out)
    scale = np.linalg.norm(e_in, axis=2) * np.linalg.norm(e_out, axis=2)
    strictly_left = np.all(sin_term > COLLINEAR_SINE * scale, axis=1)
    turning = np.arctan2(sin_term, cos_term).sum(axis=1)
    simple = np.abs(turning - 2.0 * np.pi) < TURNING_SUM_TOL
    return strictly_left & simple & (n_len > 0.0)


def plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (u, v) with (u, v, normal) right-handed and orthogonal."""
    n = normal / np.linalg.norm(normal)
    helper = np.eye(3)[int(np.argmin(np.abs(n)))]
    u = np.cross(helper, n)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def _cross2(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Twice the signed area of the 2D triangle abc (positive = CCW)."""
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _is_convex_corner(p: np.ndarray, a: int, b: int, c: int) -> bool:
    pa, pb, pc = p[a], p[b], p[c]
    scale = np.linalg.norm(pb - pa) * np.linalg.norm(pc - pb)
    return _cross2(pa, pb, pc) > COLLINEAR_SINE * scale


def _any_inside(p: np.ndarray, a: int, b: int, c: int, candidates: list[int]) -> bool:
    """Whether any candidate vertex lies inside or on the triangle abc (2D, CCW)."""
    others = [i for i in candidates if i not in (a, b, c)]
    if not others:
        return False
    q = p[others]
    pa, pb, pc = p[a], p[b], p[c]
    # Vertices at the same position as a corner (touching polygons) do not block.
    same = np.all(q == pa, axis=1) | np.all(q == pb, axis=1) | np.all(q == pc, axis=1)
    d1 = (pb[0] - pa[0]) * (q[:, 1] - pa[1]) - (pb[1] - pa[1]) * (q[:, 0] - pa[0])
    d2 = (pc[0] - pb[0]) * (q[:, 1] - pb[1]) - (pc[1] - pb[1]) * (q[:, 0] - pb[0])
    d3 = (pa[0] - pc[0]) * (q[:, 1] - pc[1]) - (pa[1] - pc[1]) * (q[:, 0] - pc[0])
    inside = (d1 >= 0.0) & (d2 >= 0.0) & (d3 >= 0.0) & ~same
    return bool(inside.any())


def _find_ear(p: np.ndarray, ring: list[int]) -> int:
    """Position in ``ring`` of a clippable ear; falls back to the largest convex corner."""
    m = len(ring)
    reflex = [ring[j] for j in range(m) if not _is_convex_corner(p, ring[j - 1], ring[j], ring[(j + 1) % m])]
    best, best_area = 0, -np.inf
    for j in range(m):
        a, b, c = ring[j - 1], ring[j], ring[(j + 1) % m]
        if not _is_convex_corner(p, a, b, c):
            continue
        if not _any_inside(p, a, b, c, reflex):
            return j
        area = _cross2(p[a], p[b], p[c])
        if area > best_area:
            best, best_area = j, area
    # No true ear (self-intersecting or numerically degenerate polygon).
    return best


def ear_clip_2d(p: np.ndarray) -> np.ndarray:
    """Ear-clip a simple CCW polygon given as [N, 2] points -> [N-2, 3] local indices."""
    ring = list(range(len(p)))
    tris = []
    while len(ring) > 3:
        j = _find_ear(p, ring)
        tris.append((ring[j - 1], ring[j], ring[(j + 1) % len(ring)]))
        del ring[j]
    tris.append(tuple(ring))
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


def triangulate_polygon(points: np.ndarray) -> np.ndarray:
    """Triangulate one planar-ish polygon.

    Args:
        points: [N, 3] vertex positions (N >= 3), in order.

    Returns:
        [N-2, 3] int64 indices into ``points``, CCW around the polygon's Newell normal.
    """
    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    if n == 3:
        return np.array([[0, 1, 2]], dtype=np.int64)
    normal = newell_normals(points[None])[0]
    if np.linalg.norm(normal) == 0.0:  # zero area: any split preserves it
        return np.stack([np.zeros(n - 2, np.int64), np.arange(1, n - 1), np.arange(2, n)], axis=1)
    if convex_mask(points[None], normal[None])[0]:
        return _fan(n)
    u, v = plane_basis(normal)
    centred = points - points.mean(axis=0)
    return ear_clip_2d(np.stack([centred @ u, centred @ v], axis=1))


def _fan(k: int) -> np.ndarray:
    """Fan triangles (0, i, i+1) of a k-gon: [k-2, 3]."""
    i = np.arange(1, k - 1, dtype=np.int64)
    return np.stack([np.zeros_like(i), i, i + 1], axis=1)


def _triangulate_size_group(points: np.ndarray, indices: np.ndarray, starts: np.ndarray, k: int) -> np.ndarray:
    """Local corner triangles for all faces with k vertices: [F, k-2, 3] offsets into each face."""
    fan = _fan(k)
    local = np.broadcast_to(fan, (len(starts), k - 2, 3)).copy()
    if k == 3:
        return local
    polys = points[indices[starts[:, None] + np.arange(k)]]
    convex = convex_mask(polys, newell_normals(polys))
    for f in np.nonzero(~convex)[0]:
        local[f] = triangulate_polygon(polys[f])
    return local


def triangulate_faces(
    points: np.ndarray,
    counts: np.ndarray,
    indices: np.ndarray,
    holes: np.ndarray | None = None,
) -> FaceTriangulation:
    """Triangulate a polygon mesh given in USD's faceVertexCounts/faceVertexIndices form.

    Args:
        points: [V, 3] vertex positions.
        counts: [F] vertices per face.
        indices: [sum(counts)] point index of each face-vertex (caller checks ranges).
        holes: face indices to drop (``holeIndices``), or None.

    Returns:
        A :class:`FaceTriangulation` in face order (triangles of face 0 first).
    """
    points = np.asarray(points, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64) if len(counts) else counts
    keep = np.ones(len(counts), dtype=bool)
    if holes is not None and len(holes):
        holes = np.asarray(holes, dtype=np.int64)
        keep[holes[(holes >= 0) & (holes < len(counts))]] = False
    degenerate = np.nonzero(keep & (counts < 3))[0]
    keep &= counts >= 3

    faces, corners = [], []
    for k in np.unique(counts[keep]):
        group = np.nonzero(keep & (counts == k))[0]
        local = _triangulate_size_group(points, indices, starts[group], int(k))  # [F, k-2, 3]
        corners.append((starts[group][:, None, None] + local).reshape(-1, 3))
        faces.append(np.repeat(group, int(k) - 2))
    if not faces:
        empty = np.zeros((0, 3), np.int64)
        return FaceTriangulation(empty, np.zeros(0, np.int64), empty, degenerate)
    face = np.concatenate(faces)
    corner = np.concatenate(corners)
    order = np.argsort(face, kind="stable")
    face, corner = face[order], corner[order]
    return FaceTriangulation(indices[corner], face, corner, degenerate)
