"""Triangulation: concave polygons, collinear vertices, holes, winding, area."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from warp_rt.geometry.triangulate import newell_normals, triangulate_faces, triangulate_polygon

L_SHAPE = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
COLLINEAR_SQUARE = np.array([[0, 0], [1, 0], [2, 0], [2, 2], [0, 2]], float)
# The L listed from a corner that does not see the whole polygon: a fan from vertex 0 leaves it.
FAN_BREAKER = np.array([[0, 2], [0, 0], [2, 0], [2, 1], [1, 1], [1, 2]], float)


def star(points: int, r_out: float, r_in: float) -> np.ndarray:
    ang = np.arange(2 * points) * np.pi / points
    r = np.where(np.arange(2 * points) % 2 == 0, r_out, r_in)
    return np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)


def shoelace(p2: np.ndarray) -> float:
    x, y = p2[:, 0], p2[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def point_in_polygon(q: np.ndarray, poly: np.ndarray) -> bool:
    """Crossing-number test (q strictly inside; the callers avoid boundary points)."""
    inside = False
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        if (a[1] > q[1]) != (b[1] > q[1]):
            x = a[0] + (q[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
            if x > q[0]:
                inside = not inside
    return inside


def embed(p2: np.ndarray, rotation: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Place 2D points in a 3D plane: (x, y, 0) rotated and translated."""
    p3 = np.concatenate([p2, np.zeros((len(p2), 1))], axis=1)
    return p3 @ rotation.T + offset


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q


def check_triangulation(p2: np.ndarray, tris: np.ndarray) -> None:
    """Invariants for a CCW simple polygon p2 and its triangles (local indices)."""
    n = len(p2)
    assert tris.shape == (n - 2, 3)
    assert set(np.unique(tris)) <= set(range(n))
    a, b, c = p2[tris[:, 0]], p2[tris[:, 1]], p2[tris[:, 2]]
    signed = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    assert np.all(signed > 0.0), f"triangle not CCW or zero area: {signed}"
    assert signed.sum() == pytest.approx(shoelace(p2), rel=1e-12)
    # Points spread over each triangle's interior must all lie inside the polygon.
    bary = np.array([[1, 1, 1], [4, 1, 1], [1, 4, 1], [1, 1, 4], [2, 2, 1], [1, 2, 2], [2, 1, 2]], float)
    bary /= bary.sum(axis=1, keepdims=True)
    for t in tris:
        for q in bary @ p2[t]:
            assert point_in_polygon(q, p2), f"triangle {t} reaches outside the polygon at {q}"


@pytest.mark.parametrize(
    "poly",
    [L_SHAPE, COLLINEAR_SQUARE, FAN_BREAKER, star(5, 2.0, 0.7), star(12, 3.0, 0.4)],
    ids=["L", "collinear", "fan-breaker", "star5", "star12"],
)
def test_polygon_2d_invariants(poly):
    tris = triangulate_polygon(np.concatenate([poly, np.zeros((len(poly), 1))], axis=1))
    check_triangulation(poly, tris)


def test_fan_would_fail_on_fan_breaker():
    """The reference check really catches a fan: a fan from vertex 0 leaves the polygon."""
    fan = np.array([[0, i, i + 1] for i in range(1, len(FAN_BREAKER) - 1)])
    with pytest.raises(AssertionError):
        check_triangulation(FAN_BREAKER, fan)


def test_clockwise_polygon_keeps_its_winding():
    """A polygon listed clockwise (seen from +Z) gives triangles CCW around -Z."""
    cw = L_SHAPE[::-1]
    p3 = np.concatenate([cw, np.zeros((len(cw), 1))], axis=1)
    tris = triangulate_polygon(p3)
    a, b, c = p3[tris[:, 0]], p3[tris[:, 1]], p3[tris[:, 2]]
    assert np.all(np.cross(b - a, c - a)[:, 2] < 0)
    assert -0.5 * np.cross(b - a, c - a)[:, 2].sum() == pytest.approx(3.0)


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(4, 24),
    seed=st.integers(0, 2**31 - 1),
)
def test_random_star_shaped_polygons_in_3d(n, seed):
    rng = np.random.default_rng(seed)
    ang = np.sort(rng.uniform(0.0, 2.0 * np.pi, n))
    ang = ang[np.concatenate([[True], np.diff(ang) > 1e-3])]
    if len(ang) < 3:
        return
    r = rng.uniform(0.2, 2.0, len(ang))
    p2 = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
    if shoelace(p2) <= 1e-6 or not point_in_polygon(np.zeros(2), p2):
        return
    rot = random_rotation(rng)
    p3 = embed(p2, rot, rng.normal(size=3) * 10)
    tris = triangulate_polygon(p3)
    # Back to the polygon's plane coordinates for the 2D invariants.
    local = (p3 - p3.mean(axis=0)) @ rot
    check_triangulation(local[:, :2], tris)
    normal = newell_normals(p3[None])[0]
    a, b, c = p3[tris[:, 0]], p3[tris[:, 1]], p3[tris[:, 2]]
    assert np.all(np.cross(b - a, c - a) @ normal > 0.0)


def test_mesh_faces_holes_and_degenerates():
    # Face 0: quad, face 1: concave L (hole), face 2: a 2-vertex face, face 3: triangle.
    pts = np.concatenate([
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]],
        np.concatenate([L_SHAPE + 5, np.zeros((6, 1))], axis=1),
        [[9, 9, 0], [10, 9, 0], [9, 10, 0]],
    ])
    counts = np.array([4, 6, 2, 3, 6])
    indices = np.concatenate([[0, 1, 2, 3], np.arange(4, 10), [0, 1], [10, 11, 12], np.arange(4, 10)])
    tri = triangulate_faces(pts, counts, indices, holes=np.array([1]))
    assert tri.degenerate_faces.tolist() == [2]
    assert tri.face.tolist() == [0, 0, 3, 4, 4, 4, 4]
    # corners address faceVertexIndices: face 3 starts at 4 + 6 + 2 = 12
    assert tri.corners[2].tolist() == [12, 13, 14]
    assert np.array_equal(tri.triangles, indices[tri.corners])
    area = 0.5 * np.linalg.norm(np.cross(
        pts[tri.triangles[:, 1]] - pts[tri.triangles[:, 0]], pts[tri.triangles[:, 2]] - pts[tri.triangles[:, 0]]
    ), axis=1)
    assert area.sum() == pytest.approx(1.0 + 0.5 + 3.0)
    # Face 4 (the L, not a hole) keeps its concave shape: no triangle covers the notch at (6.5, 6.5).
    notch = np.array([6.5, 6.5])
    for t in tri.triangles[tri.face == 4]:
        check = pts[t, :2]
        assert not point_in_polygon(notch, check)
