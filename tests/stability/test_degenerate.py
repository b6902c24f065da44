"""Case 5: degenerate geometry.  Zero-area triangles, duplicated vertices, non-manifold edges and
coincident faces: no NaN, no crash, a deterministic result.

Known answers where the geometry allows one: zero-area triangles are invisible (the image equals
the image without them, even when they are emissive), a quad built from duplicated vertices
renders exactly like the indexed one.  Where there is none (coincident faces), the result must be
the same on every render and for every thread count.
"""

from __future__ import annotations

import numpy as np
import pytest
from scene_builders import CYLINDER, PLANE, SPHERE, camera, make_scene, point_light, translate

import warp_rt
from warp_rt.core.scene import Light, LightKind, Material, MeshPrototype

from .helpers import WHITE, render

RED = Material(path="/red", diffuse_color=(0.9, 0.1, 0.1), roughness=0.6)
BLUE = Material(path="/blue", diffuse_color=(0.1, 0.1, 0.9), roughness=0.3)
GLOW = Material(path="/glow", diffuse_color=(0.0, 0.0, 0.0), emissive_color=(3.0, 3.0, 3.0))
INTEGRATORS = ("raycast", "whitted", "path")


def proto(points, tris, materials=None, path="/M", normals=None) -> MeshPrototype:
    tris = np.asarray(tris, np.int32).reshape(-1, 3)
    mats = np.zeros(len(tris), np.int32) if materials is None else np.asarray(materials, np.int32)
    return MeshPrototype(path, np.asarray(points, np.float32), tris, normals, mats)


QUAD = [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]
QUAD_TRIS = [[0, 1, 2], [0, 2, 3]]


def scene_with(prototypes, materials=(WHITE, RED, BLUE, GLOW), shapes=()):
    lights = [point_light((1.0, -1.5, 3.0), (30.0,) * 3),
              Light("/Rect", LightKind.RECT, translate(-1.0, 1.0, 3.0), (4.0,) * 3, width=0.5, height=0.5)]
    return make_scene(prototypes=prototypes, placements=[(i, np.eye(4)) for i in range(len(prototypes))],
                      shapes=list(shapes), materials=materials, lights=lights,
                      cameras=[camera(eye=(0.3, -3.0, 3.0), target=(0, 0, 0), focal=30.0)])


def render_all(scene, **kw):
    return {i: render(scene, integrator=i, spp=4 if i == "path" else 1, max_depth=4,
                      aovs=("instance_id", "normals", "distance_to_camera", "albedo"), **kw) for i in INTEGRATORS}


def reference_hits(film, points, tris, colours, edge_margin: float = 2e-3):
    """The independent answer for the pixel-centre AOVs: every pixel's chief ray (rebuilt from the film's
    cameraToWorld and cameraWindow) against every triangle, float64 Moller-Trumbore in numpy.

    Returns:
        distance [H, W] (inf on a miss), the set of colours [H][W] of the triangles hit at that distance
        (several where faces coincide), and clear [H, W]: pixels whose ray passes no closer than
        ``edge_margin`` (barycentric) to any triangle's edge, where float32 and float64 must agree.
    """
    h, w = film.height, film.width
    c2w = np.asarray(film.metadata["cameraToWorld"], np.float64).T
    x0, x1, y0, y1 = film.metadata["cameraWindow"]
    sx = x0 + (np.arange(w) + 0.5) / w * (x1 - x0)
    sy = y1 - (np.arange(h) + 0.5) / h * (y1 - y0)
    cam_dirs = np.stack(np.broadcast_arrays(sx[None, :], sy[:, None], -1.0), -1).reshape(-1, 3)
    d = cam_dirs @ c2w[:3, :3].T
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = c2w[:3, 3]
    p = np.asarray(points, np.float64)[np.asarray(tris).reshape(-1, 3)]  # [T, 3, 3]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    pv = np.cross(d[:, None, :], e2[None])  # [R, T, 3]
    det = np.einsum("rtk,tk->rt", pv, e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        tv = o - p[:, 0]  # [T, 3]
        u = np.einsum("rtk,tk->rt", pv, tv) * inv
        qv = np.cross(tv, e1)  # [T, 3]
        v = np.einsum("rk,tk->rt", d, qv) * inv
        t = np.einsum("tk,tk->t", e2, qv)[None] * inv
    margin = np.minimum(np.minimum(u, v), 1.0 - u - v)
    hit = (np.abs(det) > 1e-12) & (margin >= 0.0) & (t > 0.0)
    t_hit = np.where(hit, t, np.inf)
    near = np.abs(margin) < edge_margin
    distance = t_hit.min(axis=1)
    ties = np.isfinite(t_hit) & (t_hit <= distance[:, None] * (1.0 + 1e-9))
    clear = ~(near & (t > 0.0)).any(axis=1)
    cols = [{tuple(colours[k]) for k in np.nonzero(row)[0]} for row in ties]
    return distance.reshape(h, w), [cols[r * w:(r + 1) * w] for r in range(h)], clear.reshape(h, w)


def assert_matches_reference(film, points, tris, colours, label):
    """distance_to_camera and albedo at the pixel centres are the brute-force answer (where it is clear)."""
    distance, cols, clear = reference_hits(film, points, tris, colours)
    assert clear.sum() > 0.5 * clear.size, label  # the comparison covers most of the image
    got_d = film.aovs["distance_to_camera"]
    assert np.array_equal(np.isinf(got_d)[clear], np.isinf(distance)[clear]), label
    lit = clear & np.isfinite(distance)
    assert lit.sum() > 20, label
    np.testing.assert_allclose(got_d[lit], distance[lit], rtol=1e-5, err_msg=label)
    albedo = film.aovs["albedo"]
    for y, x in zip(*np.nonzero(lit)):
        assert any(np.allclose(albedo[y, x], c, atol=1e-6) for c in cols[y][x]), (label, y, x, albedo[y, x], cols[y][x])


ZERO_AREA = {
    "collinear": [[-1, -1, 0.5], [0, 0, 0.5], [1, 1, 0.5]],
    "one_point": [[0.2, 0.2, 0.3], [0.2, 0.2, 0.3], [0.2, 0.2, 0.3]],
    "two_equal": [[0.5, -0.5, 0.2], [-0.5, 0.5, 0.4], [0.5, -0.5, 0.2]],
    "sliver": [[-1, 0, 0.1], [1, 0, 0.1], [0, 1e-30, 0.1]],
}


@pytest.mark.parametrize("kind", sorted(ZERO_AREA))
def test_zero_area_triangles_are_invisible(kind):
    """A quad plus a zero-area triangle (also emissive, also with authored normals) renders exactly like
    the quad alone: no hit, no light from a zero-area emitter, no NaN from its normal or its area."""
    pts = QUAD + ZERO_AREA[kind]
    tris = QUAD_TRIS + [[4, 5, 6]]
    normals = np.zeros((3, 3, 3), np.float32)  # zero-length authored normals on every corner
    normals[:2] = [0.0, 0.0, 1.0]
    with_degenerate = scene_with([proto(pts, tris, [0, 0, 3], normals=normals)])
    plain = scene_with([proto(QUAD, QUAD_TRIS, [0, 0], normals=normals[:2])])
    a, b = render_all(with_degenerate), render_all(plain)
    for integrator in INTEGRATORS:
        np.testing.assert_array_equal(a[integrator].aovs["instance_id"], b[integrator].aovs["instance_id"])
        if integrator == "path":
            # an emissive material adds a (powerless) light group: NEE draws other samples, same mean
            ma, mb = a[integrator].beauty[..., :3].mean(), b[integrator].beauty[..., :3].mean()
            assert abs(ma - mb) <= 0.05 * mb, (ma, mb)
            continue
        np.testing.assert_allclose(a[integrator].beauty, b[integrator].beauty, rtol=1e-5, atol=1e-7,
                                   err_msg=integrator)


def test_duplicated_vertices_render_like_shared_ones():
    """The same quad from 6 unshared vertices (and with an extra unused duplicate) is the same surface."""
    unshared = proto([QUAD[0], QUAD[1], QUAD[2], QUAD[0], QUAD[2], QUAD[3], QUAD[3]], [[0, 1, 2], [3, 4, 5]])
    a = render_all(scene_with([unshared]))
    b = render_all(scene_with([proto(QUAD, QUAD_TRIS)]))
    for integrator in INTEGRATORS:
        np.testing.assert_allclose(a[integrator].beauty, b[integrator].beauty, rtol=1e-5, atol=1e-7)


def test_non_manifold_fin_is_deterministic():
    """Three quads sharing one edge (a 'fin', non-manifold) plus a dangling triangle: every pixel-centre
    hit (distance, which face) is the independent brute-force answer, and the image is the same on every
    render and thread count (the second render rebuilds the device scene and runs on one thread)."""
    pts = [[-1, 0, 0], [1, 0, 0], [1, 1, 0], [-1, 1, 0], [1, -0.5, 0.8], [-1, -0.5, 0.8], [1, -0.7, -0.6],
           [-1, -0.7, -0.6], [3, 3, 3]]
    tris = [[0, 1, 2], [0, 2, 3], [0, 1, 4], [0, 4, 5], [1, 0, 7], [1, 7, 6], [8, 2, 3]]
    mats = [0, 0, 1, 1, 2, 2, 0]
    first = render_all(scene_with([proto(pts, tris, mats)]))
    second = render_all(scene_with([proto(pts, tris, mats)]), threads=1)
    colours = [(WHITE, RED, BLUE)[m].diffuse_color for m in mats]
    for integrator in INTEGRATORS:
        assert_matches_reference(first[integrator], pts, tris, colours, integrator)
        np.testing.assert_array_equal(first[integrator].beauty, second[integrator].beauty)
        assert first[integrator].beauty[..., :3].max() > 0


def test_coincident_faces_are_deterministic():
    """Two quads in exactly the same place with different materials (z-fighting), and a copy of the whole
    mesh placed twice: the distance is the brute-force answer and the face one of the coincident ones;
    the choice may be either, but it is the same on every render (the second from a rebuilt device
    scene, on one thread)."""
    pts = QUAD + QUAD
    tris = QUAD_TRIS + [[4, 5, 6], [4, 6, 7]]

    def build():
        return scene_with([proto(pts, tris, [1, 1, 2, 2]), proto(QUAD, QUAD_TRIS, [2, 2], path="/Copy")])

    first = render_all(build())
    second = render_all(build(), threads=1)
    colours = [RED.diffuse_color] * 2 + [BLUE.diffuse_color] * 4  # the pair, then the copy: either may win
    for integrator in INTEGRATORS:
        assert_matches_reference(first[integrator], pts + QUAD, tris + QUAD_TRIS, colours, integrator)
        np.testing.assert_array_equal(first[integrator].beauty, second[integrator].beauty)
        np.testing.assert_array_equal(first[integrator].aovs["instance_id"], second[integrator].aovs["instance_id"])


@pytest.mark.parametrize("shape, params", [(SPHERE, (0.0,)), (CYLINDER, (0.0, 1.0)), (CYLINDER, (1.0, 0.0)),
                                           (CYLINDER, (0.0, 0.0)), (PLANE, (0.0, 2.0)), (PLANE, (0.0, 0.0))])
def test_zero_size_analytic_shapes(shape, params):
    """Analytic shapes of zero radius, height, width or length next to a visible floor: finite images.
    A zero-height cylinder is a flat disc (its two caps coincide) and may be seen; the others are not."""
    floor = (PLANE, translate(0, 0, -0.5), (10.0, 10.0), 0)
    scene = scene_with([], shapes=[floor, (shape, translate(0, 0, 0.2), params, 1)])
    films = render_all(scene)
    flat_disc = shape == CYLINDER and params[0] > 0
    for integrator in INTEGRATORS:
        ids = films[integrator].aovs["instance_id"]
        if not flat_disc:
            assert not np.any(ids == 2), f"{integrator}: a zero-size shape was hit"
        normals = films[integrator].aovs["normals"][ids > 0]
        np.testing.assert_allclose(np.linalg.norm(normals, axis=-1), 1.0, atol=1e-4)


def test_degenerate_usd_faces_are_skipped_with_one_warning(tmp_path):
    """A USD mesh with 1- and 2-vertex faces and a face that repeats an index: those faces are skipped
    (listed once), the rest renders."""
    stage = tmp_path / "degenerate.usda"
    stage.write_text(
        '#usda 1.0\ndef Mesh "m" {\n    int[] faceVertexCounts = [1, 2, 3, 4, 3]\n'
        '    int[] faceVertexIndices = [0, 0, 1, 0, 1, 2, 0, 1, 2, 3, 2, 2, 3]\n'
        '    point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]\n'
        '    uniform token subdivisionScheme = "none"\n}\n')
    scene = warp_rt.load_stage(str(stage))
    lines = scene.warnings.summary()
    assert sum("fewer than 3 vertices" in line for line in lines) == 1, lines
    for integrator in INTEGRATORS:
        film = render(scene, width=12, height=9, integrator=integrator, aovs=("instance_id",))
        assert (film.aovs["instance_id"] > 0).any()
