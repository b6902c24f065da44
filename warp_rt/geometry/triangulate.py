"""Polygon triangulation for USD meshes (no pxr here: numpy in, numpy out).

Convex faces (the vast majority: triangles, quads, regular n-gons) are split
into fans, vectorised per face size.  Every other face (concave, or with a
collinear vertex, where a fan could produce zero-area or outside triangles) is
ear-clipped in its best-fit plane (Newell normal).  Every output triangle winds
the same way as its polygon: counter-clockwise around the polygon's Newell
normal.
"""

from __future__ import annotations

import math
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
    nx, ny, nz = (float(c) for c in normal)
    length = math.sqrt(nx * nx + ny * ny + nz * nz)
    nx, ny, nz = nx / length, ny / length, nz / length
    # u = helper x n with helper the axis least aligned with n (never parallel to it)
    if abs(nx) <= abs(ny) and abs(nx) <= abs(nz):
        u = (0.0, -nz, ny)
    elif abs(ny) <= abs(nz):
        u = (nz, 0.0, -nx)
    else:
        u = (-ny, nx, 0.0)
    ul = math.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)
    ux, uy, uz = u[0] / ul, u[1] / ul, u[2] / ul
    v = (ny * uz - nz * uy, nz * ux - nx * uz, nx * uy - ny * ux)
    return np.array([ux, uy, uz]), np.array(v)


class _EarClipper:
    """Ear clipping of one simple CCW 2D polygon, in plain Python floats.

    Polygons are small (USD n-gons rarely exceed a few dozen vertices), so per-call
    numpy overhead would dominate; the work is O(N^2) in the vertex count.
    """

    def __init__(self, p: np.ndarray):
        self.x = p[:, 0].tolist()
        self.y = p[:, 1].tolist()

    def cross(self, a: int, b: int, c: int) -> float:
        """Twice the signed area of triangle abc (positive = CCW)."""
        x, y = self.x, self.y
        return (x[b] - x[a]) * (y[c] - y[a]) - (y[b] - y[a]) * (x[c] - x[a])

    def convex(self, a: int, b: int, c: int) -> bool:
        """Strictly convex corner at b (collinear corners are not)."""
        x, y = self.x, self.y
        scale = math.hypot(x[b] - x[a], y[b] - y[a]) * math.hypot(x[c] - x[b], y[c] - y[b])
        return self.cross(a, b, c) > COLLINEAR_SINE * scale

    def blocked(self, a: int, b: int, c: int, candidates: list[int]) -> bool:
        """Whether a candidate vertex lies inside or on triangle abc (a vertex at the
        same position as a corner, as where a polygon touches itself, does not block)."""
        x, y = self.x, self.y
        corners = {(x[a], y[a]), (x[b], y[b]), (x[c], y[c])}
        for q in candidates:
            if q in (a, b, c) or (x[q], y[q]) in corners:
                continue
            if self.cross(a, b, q) >= 0.0 and self.cross(b, c, q) >= 0.0 and self.cross(c, a, q) >= 0.0:
                return True
        return False

    def find_ear(self, ring: list[int]) -> int:
        """Position in ``ring`` of a clippable ear; falls back to the largest convex corner."""
        m = len(ring)
        corners = [(ring[j - 1], ring[j], ring[(j + 1) % m]) for j in range(m)]
        convex = [self.convex(*abc) for abc in corners]
        reflex = [ring[j] for j in range(m) if not convex[j]]
        best, best_area = 0, -math.inf
        for j, abc in enumerate(corners):
            if not convex[j]:
                continue
            if not self.blocked(*abc, reflex):
                return j
            area = self.cross(*abc)
            if area > best_area:
                best, best_area = j, area
        return best  # no true ear: self-intersecting or numerically degenerate polygon

    def triangulate(self) -> list[tuple[int, int, int]]:
        ring = list(range(len(self.x)))
        tris = []
        while len(ring) > 3:
            j = self.find_ear(ring)
            tris.append((ring[j - 1], ring[j], ring[(j + 1) % len(ring)]))
            del ring[j]
        tris.append((ring[0], ring[1], ring[2]))
        return tris


def ear_clip_2d(p: np.ndarray) -> np.ndarray:
    """Ear-clip a simple CCW polygon given as [N, 2] points -> [N-2, 3] local indices."""
    return np.asarray(_EarClipper(np.asarray(p, np.float64)).triangulate(), dtype=np.int64).reshape(-1, 3)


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
    if convex_mask(points[None], normal[None])[0]:
        return _fan(n)
    return _triangulate_nonconvex(points, normal)


def _triangulate_nonconvex(points: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Ear-clip [N, 3] points in the plane of their Newell normal -> [N-2, 3] local indices."""
    if not np.any(normal):  # zero area: any split preserves it
        return _fan(len(points))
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
    normals = newell_normals(polys)
    convex = convex_mask(polys, normals)
    for f in np.nonzero(~convex)[0]:
        local[f] = _triangulate_nonconvex(polys[f], normals[f])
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
