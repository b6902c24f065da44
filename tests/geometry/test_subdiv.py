"""Subdivision surfaces (warp_rt.geometry.subdiv) against closed forms, and their import from USD.

Closed forms used: the Catmull-Clark limit of a vertex of valence n,
``(n^2 v + 4 sum e_i + sum d_i) / (n (n + 5))``; the uniform bicubic B-spline of a regular
grid (and its derivatives for the normals); the Loop limit of a tetrahedron's vertex,
``(v + 4 c) / 5`` (valence 3: beta = 3/16, chi = 1/5); the cubic B-spline boundary curve
``(p[i-1] + 4 p[i] + p[i+1]) / 6``; bilinear interpolation for the bilinear scheme.
"""

from __future__ import annotations

import numpy as np
import pytest

from warp_rt.geometry.subdiv import Creases, Refiner, default_level

CUBE_POINTS = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], float) - 0.5
CUBE_FACES = np.array([[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]])
CUBE_EDGES = np.array(sorted({tuple(sorted((f[i], f[(i + 1) % 4]))) for f in CUBE_FACES for i in range(4)}))


def cube(level, **kw):
    return Refiner(np.full(6, 4), CUBE_FACES.ravel(), 8, "catmullClark", level, **kw)


def grid(n: int, seed: int = 0):
    """(points [(n+1)^2, 3] with x, y on the integer lattice and random heights, quads [n*n, 4])."""
    rng = np.random.default_rng(seed)
    ys, xs = np.mgrid[0:n + 1, 0:n + 1]
    z = rng.uniform(-0.5, 0.5, size=xs.shape)
    points = np.stack([xs.ravel(), ys.ravel(), z.ravel()], 1).astype(float)
    i = (ys[:-1, :-1] * (n + 1) + xs[:-1, :-1]).ravel()
    return points, z, np.stack([i, i + 1, i + n + 2, i + n + 1], 1)


def bspline_basis(t: np.ndarray, d: int = 0) -> np.ndarray:
    """[len(t), 4] uniform cubic B-spline basis (or its d-th derivative) at t in [0, 1]."""
    if d == 0:
        b = [(1 - t) ** 3, 3 * t ** 3 - 6 * t ** 2 + 4, -3 * t ** 3 + 3 * t ** 2 + 3 * t + 1, t ** 3]
        return np.stack(b, 1) / 6
    return np.stack([-3 * (1 - t) ** 2, 9 * t ** 2 - 12 * t, -9 * t ** 2 + 6 * t + 3, 3 * t ** 2], 1) / 6


def bspline_height(z: np.ndarray, x: np.ndarray, y: np.ndarray, dx: int = 0, dy: int = 0) -> np.ndarray:
    """Bicubic uniform B-spline of control heights z[row=y, col=x] (or a partial derivative) at (x, y)."""
    i = np.minimum(np.floor(x).astype(int), z.shape[1] - 3)
    j = np.minimum(np.floor(y).astype(int), z.shape[0] - 3)
    bu, bv = bspline_basis(x - i, dx), bspline_basis(y - j, dy)
    out = np.zeros(len(x))
    for a in range(4):
        for b in range(4):
            out += bv[:, b] * bu[:, a] * z[j - 1 + b, i - 1 + a]
    return out


# ---------------------------------------------------------------------------
# Catmull-Clark
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("level", [1, 2, 3])
def test_01_cube_corner_limit_is_the_valence_3_formula(level):
    r = cube(level)
    limit, normals = r.points(CUBE_POINTS)
    for v in range(8):
        faces = [f for f in CUBE_FACES if v in f]
        nbrs = {int(b) for e in CUBE_EDGES for a, b in (e, e[::-1]) if a == v}
        diag = [f[(list(f).index(v) + 2) % 4] for f in faces]
        n = 3
        expect = (n * n * CUBE_POINTS[v] + 4 * CUBE_POINTS[list(nbrs)].sum(0) + CUBE_POINTS[diag].sum(0))
        expect /= n * (n + 5)
        np.testing.assert_allclose(limit[r.point_index[v]], expect, atol=1e-12)  # = 0.25 * sign(v)
    # face centres: two hand-derived steps (level-1 ring of a face point), 34/81 of the half size
    assert np.isclose(np.abs(limit).max(), 34.0 / 81.0, atol=1e-12)
    # corner normals point along the diagonal by symmetry
    corner = r.point_index[7]
    at = r.indices == corner
    np.testing.assert_allclose(normals[at], np.tile(np.ones(3) / np.sqrt(3), (at.sum(), 1)), atol=1e-12)


def test_02_regular_grid_limit_is_the_bicubic_bspline():
    points, z, quads = grid(8)
    r = Refiner(np.full(len(quads), 4), quads.ravel(), len(points), "catmullClark", 3)
    limit, normals = r.points(points)
    inner = np.all((limit[:, :2] >= 2) & (limit[:, :2] <= 6), axis=1)
    assert inner.sum() > 500
    x, y = limit[inner, 0], limit[inner, 1]
    # x, y are reproduced exactly (linear precision), z is the B-spline of the control heights
    assert np.all(np.abs(x * 8 - np.round(x * 8)) < 1e-9)
    np.testing.assert_allclose(limit[inner, 2], bspline_height(z, x, y), atol=1e-5)
    # limit normals: cross product of the B-spline's partial derivatives
    hx, hy = bspline_height(z, x, y, dx=1), bspline_height(z, x, y, dy=1)
    expect = np.stack([-hx, -hy, np.ones_like(hx)], 1)
    expect /= np.linalg.norm(expect, axis=1, keepdims=True)
    vert_normal = np.zeros_like(limit)
    vert_normal[r.indices] = normals
    np.testing.assert_allclose(vert_normal[inner], expect, atol=1e-5)


def test_03_limit_normals_match_finite_differences_of_the_limit_surface():
    """The limit normal at a valence-5 vertex vs the tangent plane fitted to limit points of a much
    finer level around it (the limit point itself does not move with the level)."""
    ang = np.arange(5) * 2 * np.pi / 5
    ring = np.stack([np.cos(ang), np.sin(ang), 0.3 * np.cos(2 * ang)], 1)
    mids = np.stack([1.7 * np.cos(ang + np.pi / 5), 1.7 * np.sin(ang + np.pi / 5), 0.4 * np.sin(ang)], 1)
    points = np.vstack([[[0.1, -0.05, 0.25]], ring, mids])
    faces = [[0, 1 + i, 6 + i, 1 + (i + 1) % 5] for i in range(5)]
    coarse = Refiner(np.full(5, 4), np.ravel(faces), 11, "catmullClark", 2)
    fine = Refiner(np.full(5, 4), np.ravel(faces), 11, "catmullClark", 6)
    lim_c, nrm_c = coarse.points(points)
    lim_f, _ = fine.points(points)
    centre_c, centre_f = coarse.point_index[0], fine.point_index[0]
    topo = fine.topology
    ring_f = np.unique(topo.edges[np.any(topo.edges == centre_f, axis=1)].ravel())
    d = lim_f[ring_f] - lim_f[centre_f]
    _, _, vt = np.linalg.svd(d[np.linalg.norm(d, axis=1) > 0])
    fd_normal = vt[2] * np.sign(vt[2][2])
    n0 = nrm_c[coarse.indices == centre_c]
    assert len(n0) == 5
    np.testing.assert_allclose(n0, np.tile(fd_normal, (5, 1)), atol=2e-3)
    np.testing.assert_allclose(lim_c[centre_c], lim_f[centre_f], atol=1e-12)


def test_04_infinitely_sharp_creases_keep_the_cage_edges():
    pairs = CUBE_EDGES
    creases = Creases(pairs, np.full(len(pairs), 10.0))
    r = cube(3, creases=creases)
    limit, normals = r.points(CUBE_POINTS)
    # every limit point is on the cube's surface, and the ones on cage edges are exactly on them
    assert np.allclose(np.abs(limit).max(1), 0.5, atol=1e-12)
    on_edges = (np.isclose(np.abs(limit), 0.5, atol=1e-12).sum(1) >= 2)
    assert on_edges.sum() == 12 * 7 + 8  # 7 interior points per edge at level 3, plus the corners
    np.testing.assert_allclose(limit[r.point_index], CUBE_POINTS, atol=1e-15)
    # faces are flat: every normal is an axis
    assert np.allclose(np.abs(normals).max(1), 1.0, atol=1e-9)


def test_05_semi_sharp_creases_decay_monotonically():
    """A crease of sharpness s sits between the smooth (s = 0) and the sharp (s = inf) surface, the
    higher s the closer to the cage; s >= 10 is infinite."""
    dist = []
    for s in (0.0, 0.5, 1.0, 2.0, 3.5, 10.0, np.inf):
        r = cube(4, creases=Creases(CUBE_EDGES, np.full(len(CUBE_EDGES), s)))
        limit, _ = r.points(CUBE_POINTS)
        dist.append(float(np.abs(limit[r.point_index[7]]).max()))
    assert dist[0] == pytest.approx(0.25)
    assert all(a < b for a, b in zip(dist[:5], dist[1:6]))
    assert dist[5] == dist[6] == 0.5


def test_05b_semi_sharp_rules_by_definition():
    """DeRose et al.: sharpness 1 is one level of sharp rules, then smooth ones; sharpness 1/2 puts
    the first edge point halfway between the smooth edge point and the midpoint."""
    creases = lambda s: Creases(CUBE_EDGES, np.full(len(CUBE_EDGES), s))  # noqa: E731
    semi = cube(3, creases=creases(1.0))
    sharp_once = cube(1, creases=creases(np.inf))
    level1 = sharp_once.topology
    rest = Refiner(level1.counts, level1.indices, level1.num_vertices, "catmullClark", 2)
    np.testing.assert_allclose(semi.points(CUBE_POINTS)[0], rest.points(sharp_once.refined(CUBE_POINTS))[0],
                               atol=1e-12)
    half = cube(1, creases=Creases(np.array([[6, 7]]), np.array([0.5]))).refined(CUBE_POINTS)
    smooth = cube(1).refined(CUBE_POINTS)
    e = 6 + int(np.nonzero((CUBE_EDGES == [6, 7]).all(1))[0][0])  # child vertices: faces, then edges
    mid = (CUBE_POINTS[6] + CUBE_POINTS[7]) / 2
    np.testing.assert_allclose(half[e], 0.5 * smooth[e] + 0.5 * mid, atol=1e-12)


def test_06_corner_sharpness_pins_the_vertex():
    r = cube(3, creases=Creases(corner_vertices=np.array([7]), corner_sharpness=np.array([10.0])))
    limit, _ = r.points(CUBE_POINTS)
    np.testing.assert_allclose(limit[r.point_index[7]], CUBE_POINTS[7], atol=1e-15)
    np.testing.assert_allclose(limit[r.point_index[0]], -0.25 * np.ones(3), atol=1e-12)  # far corner smooth


def test_07_boundary_rules():
    points, z, quads = grid(6)
    counts = np.full(len(quads), 4)
    edge_only = Refiner(counts, quads.ravel(), len(points), "catmullClark", 3, interpolate_boundary="edgeOnly")
    lim, _ = edge_only.points(points)
    p = points.reshape(7, 7, 3)
    # boundary vertex (3, 0): the cubic B-spline curve of the boundary row
    np.testing.assert_allclose(lim[edge_only.point_index[3]], (p[0, 2] + 4 * p[0, 3] + p[0, 4]) / 6, atol=1e-12)
    # corner (0, 0) under edgeOnly: crease rule through its two boundary neighbours
    np.testing.assert_allclose(lim[edge_only.point_index[0]], (p[0, 1] + 4 * p[0, 0] + p[1, 0]) / 6, atol=1e-12)
    corner = Refiner(counts, quads.ravel(), len(points), "catmullClark", 3, interpolate_boundary="edgeAndCorner")
    lim2, _ = corner.points(points)
    np.testing.assert_allclose(lim2[corner.point_index[0]], points[0], atol=1e-15)
    none = Refiner(counts, quads.ravel(), len(points), "catmullClark", 2, interpolate_boundary="none")
    assert len(none.counts) == (4 * 4) * 16  # the ring of boundary faces is dropped
    assert set(np.unique(none.face_parent)) == {f for f in range(36) if 0 < f % 6 < 5 and 0 < f // 6 < 5}


def test_08_holes_are_dropped_and_do_not_move_their_neighbours():
    points, _, quads = grid(5)
    counts = np.full(len(quads), 4)
    full = Refiner(counts, quads.ravel(), len(points), "catmullClark", 2)
    holed = Refiner(counts, quads.ravel(), len(points), "catmullClark", 2, holes=np.array([12, 99]))
    assert len(holed.counts) == len(full.counts) - 16
    assert 12 not in holed.face_parent
    np.testing.assert_array_equal(holed.points(points)[0], full.points(points)[0])


# ---------------------------------------------------------------------------
# Loop and bilinear
# ---------------------------------------------------------------------------


def test_09_loop_tetrahedron_limit():
    rng = np.random.default_rng(3)
    points = rng.normal(size=(4, 3))
    tris = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    if np.dot(np.cross(points[2] - points[0], points[1] - points[0]), points[0] - points[3]) < 0:
        tris = tris[:, [0, 2, 1]]
    centroid = points.mean(0)
    for level in (1, 2, 4):
        r = Refiner(np.full(4, 3), tris.ravel(), 4, "loop", level)
        limit, normals = r.points(points)
        assert len(r.counts) == 4 * 4 ** level and np.all(r.counts == 3)
        np.testing.assert_allclose(limit[r.point_index], (points + 4 * centroid) / 5, atol=1e-12)
        assert np.all(np.isfinite(normals))
    # regular tetrahedron: the limit normal at a vertex points away from the centroid
    reg = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    tris = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    r = Refiner(np.full(4, 3), tris.ravel(), 4, "loop", 3)
    limit, normals = r.points(reg)
    if np.dot(normals[0], limit[r.indices[0]]) < 0:  # winding given inside-out: flip expectation
        normals = -normals
    for v in range(4):
        np.testing.assert_allclose(normals[r.indices == r.point_index[v]], np.tile(reg[v] / np.sqrt(3), (3, 1)),
                                   atol=1e-12)


def test_10_bilinear_is_bilinear_interpolation():
    quad = np.array([[0, 0, 0], [2, 0, 1], [2, 3, 0], [0, 3, 2]], float)
    r = Refiner([4], [0, 1, 2, 3], 4, "bilinear", 3)
    pts, normals = r.points(quad)
    assert normals is None and len(r.counts) == 64
    u, v = pts[:, 0] / 2, pts[:, 1] / 3
    expect_z = (1 - u) * (1 - v) * 0 + u * (1 - v) * 1 + u * v * 0 + (1 - u) * v * 2
    np.testing.assert_allclose(pts[:, 2], expect_z, atol=1e-12)
    assert np.all(np.abs(u * 8 - np.round(u * 8)) < 1e-12)


# ---------------------------------------------------------------------------
# Face-varying and other primvars
# ---------------------------------------------------------------------------


def test_11_face_varying_affine_uvs_follow_the_control_points():
    """UVs that are an affine function of the points, with no seams, refine like the points
    (affine invariance of every mask)."""
    points, _, quads = grid(4)
    r = Refiner(np.full(len(quads), 4), quads.ravel(), len(points), "catmullClark", 2)
    uv_of = lambda p: np.stack([0.25 * p[:, 0] + 0.1, 0.5 - 0.25 * p[:, 1]], 1)  # noqa: E731
    uvs = r.face_varying(uv_of(points[quads.ravel()]))
    np.testing.assert_allclose(uvs, uv_of(r.refined(points)[r.indices]), atol=1e-12)


@pytest.mark.parametrize("mode, exact_square", [("cornersOnly", True), ("cornersPlus1", True), ("boundaries", True),
                                                ("all", True), ("none", False)])
def test_12_face_varying_islands(mode, exact_square):
    """Every cube face is its own UV island (the unit square): seams are channel boundaries.
    Sharpened corners keep each island the exact square, bilinearly subdivided; mode none
    rounds the island's corners."""
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    r = cube(2, fvar_linear=mode)
    uvs = r.face_varying(np.tile(square, (6, 1)), value_indices=np.arange(24))  # indexed: 24 distinct values
    assert uvs.shape == (6 * 16 * 4, 2)
    if exact_square:
        assert np.all((uvs >= -1e-12) & (uvs <= 1 + 1e-12))
        assert np.all(np.abs(uvs * 4 - np.round(uvs * 4)) < 1e-12)
        assert len(np.unique(np.round(uvs * 4), axis=0)) == 25
    else:
        assert uvs.min() > 0.0 and uvs.max() < 1.0  # corners pulled inside by the boundary curve
        assert np.all(np.isfinite(uvs))


def test_13_vertex_varying_uniform_primvars():
    points, _, quads = grid(3)
    r = Refiner(np.full(len(quads), 4), quads.ravel(), len(points), "catmullClark", 2)
    lim, _ = r.points(points)
    np.testing.assert_allclose(r.vertex(points), lim)  # vertex primvars: the same limit masks
    # varying primvars are refined bilinearly: a bilinear function x*y is reproduced exactly at the
    # bilinear scheme's refined positions
    lin = r.varying(points[:, 0] * points[:, 1])
    bil = Refiner(np.full(len(quads), 4), quads.ravel(), len(points), "bilinear", 2).refined(points)
    assert lin.shape == (len(lim),)
    np.testing.assert_allclose(lin, bil[:, 0] * bil[:, 1], atol=1e-12)
    assert np.array_equal(r.uniform(np.arange(9)), r.face_parent)


def test_14_default_level_rule():
    from warp_rt.geometry.subdiv import DEFAULT_MAX_FACES, DEFAULT_TARGET_FACES, level_for

    assert default_level(24, "catmullClark") == 4  # a cube: 24 * 4^3 = 1536 faces, capped at level 4
    assert default_level(4944, "catmullClark") == 2  # the teapot: 4944 * 4 = 19776 >= 16000
    assert default_level(4000, "catmullClark") == 2 and default_level(3999, "catmullClark") == 3  # 16000 at level 2
    assert default_level(10 * DEFAULT_MAX_FACES, "catmullClark") == 1  # never below 1
    assert default_level(DEFAULT_MAX_FACES // 2, "catmullClark") == 1  # level 2 would pass DEFAULT_MAX_FACES
    assert DEFAULT_TARGET_FACES == 16_000
    assert default_level(100, "loop") == 4  # 100 * 4^3 = 6400 < 16000: capped at level 4
    assert default_level(1000, "loop") == 2  # 1000 * 4^2 = 16000
    assert level_for(None, np.array([4, 4, 2]), "catmullClark") == default_level(8, "catmullClark")
    assert level_for(0, np.array([4]), "loop") == 0


# ---------------------------------------------------------------------------
# USD import (warp_rt.load_stage)
# ---------------------------------------------------------------------------


def _cube_stage(tmp_path, name="cube.usda", **attrs) -> str:
    from pxr import Gf, Usd, UsdGeom, Vt

    stage = Usd.Stage.CreateNew(str(tmp_path / name))
    mesh = UsdGeom.Mesh.Define(stage, "/Cube")
    mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, p)) for p in CUBE_POINTS]))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([4] * 6))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([int(i) for i in CUBE_FACES.ravel()]))
    for key, value in attrs.items():
        getattr(mesh, f"Create{key}Attr")(value)
    stage.GetRootLayer().Save()
    return str(tmp_path / name)


def _geometric_normals(proto) -> np.ndarray:
    p = proto.points.astype(np.float64)[proto.triangles]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


@pytest.mark.parametrize("orientation", ["rightHanded", "leftHanded"])
def test_15_usd_cube_loads_as_its_limit_surface(tmp_path, orientation):
    from pxr import Vt

    import warp_rt
    from warp_rt.cli.info import describe_scene

    faces = CUBE_FACES if orientation == "rightHanded" else CUBE_FACES[:, ::-1]
    indices = Vt.IntArray([int(i) for i in faces.ravel()])
    path = _cube_stage(tmp_path, Orientation=orientation, FaceVertexIndices=indices)
    scene = warp_rt.load_stage(path, subdiv_level=3)
    (proto,) = scene.prototypes
    assert proto.subdivision == "catmullClark level 3 (limit surface)" and proto.num_triangles == 6 * 64 * 2
    corners = np.isclose(np.abs(proto.points), 0.25, atol=1e-7).all(1)
    assert corners.sum() == 8  # the valence-3 closed form, through the importer
    assert np.abs(proto.points).max() == pytest.approx(34 / 81, abs=1e-7)
    # shading normals agree with the winding the renderer draws
    dots = np.einsum("tc,tkc->tk", _geometric_normals(proto), proto.corner_normals)
    assert np.all(dots > 0)
    assert "/Cube  catmullClark level 3 (limit surface)" in describe_scene(scene)
    from warp_rt.core.default_light import DEFAULT_LIGHT_WARNING

    assert set(scene.warnings.entries) == {DEFAULT_LIGHT_WARNING}  # a lightless stage; nothing about the mesh


def test_16_usd_creases_holes_and_boundary(tmp_path):
    from pxr import Vt

    import warp_rt

    edges = CUBE_EDGES.ravel()
    path = _cube_stage(tmp_path, CreaseIndices=Vt.IntArray([int(i) for i in edges]),
                       CreaseLengths=Vt.IntArray([2] * 12), CreaseSharpnesses=Vt.FloatArray([10.0] * 12),
                       HoleIndices=Vt.IntArray([1]))
    (proto,) = warp_rt.load_stage(path, subdiv_level=2).prototypes
    assert proto.num_triangles == 5 * 16 * 2  # one face is a hole
    used = proto.points[np.unique(proto.triangles)]
    np.testing.assert_allclose(np.abs(used).max(1), 0.5, atol=1e-7)  # infinitely sharp: the cube itself


def test_17_usd_indexed_face_varying_uvs(tmp_path):
    """An indexed faceVarying st with one island per face reaches corner_uvs exactly bilinear."""
    from pxr import Sdf, UsdGeom, UsdShade, Vt

    import warp_rt

    path = _cube_stage(tmp_path)
    from pxr import Usd

    stage = Usd.Stage.Open(path)
    prim = stage.GetPrimAtPath("/Cube")
    pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
    pv.Set(Vt.Vec2fArray([(0, 0), (1, 0), (1, 1), (0, 1)] * 6))
    pv.SetIndices(Vt.IntArray(list(range(24))))
    mat = UsdShade.Material.Define(stage, "/Mat")
    shader = UsdShade.Shader.Define(stage, "/Mat/Surf")
    shader.CreateIdAttr("UsdPreviewSurface")
    tex = UsdShade.Shader.Define(stage, "/Mat/Tex")
    tex.CreateIdAttr("UsdUVTexture")
    reader = UsdShade.Shader.Define(stage, "/Mat/St")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set("missing.png")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(mat)
    stage.GetRootLayer().Save()
    (proto,) = warp_rt.load_stage(path, subdiv_level=2).prototypes
    assert proto.uv_primvar == "st" and proto.corner_uvs.shape == (6 * 16 * 2, 3, 2)
    uv = proto.corner_uvs.reshape(-1, 2)
    assert np.all(np.abs(uv * 4 - np.round(uv * 4)) < 1e-6) and uv.min() == 0 and uv.max() == 1


def test_18_usd_holes_drop_their_points_and_vertex_primvars_follow(tmp_path):
    from pxr import Vt

    import warp_rt
    from warp_rt.usd import subdiv_mesh

    path = _cube_stage(tmp_path, HoleIndices=Vt.IntArray([0, 1, 2, 3]), InterpolateBoundary="edgeOnly")
    (proto,) = warp_rt.load_stage(path, subdiv_level=2).prototypes
    assert proto.num_triangles == 2 * 16 * 2
    assert len(np.unique(proto.triangles)) == len(proto.points)  # no point left that only holes used
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(path)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Cube"))
    from warp_rt.core.scene import WarningLog

    surface = subdiv_mesh.refine_usd_mesh(mesh, Usd.TimeCode.Default(), CUBE_POINTS, np.full(6, 4), CUBE_FACES.ravel(),
                                     np.array([0, 1, 2, 3]), 2, WarningLog(), "/Cube")
    values, interp = surface.primvar(CUBE_POINTS, "vertex")
    np.testing.assert_allclose(values, surface.points, atol=1e-12)  # vertex primvars = the limit points
    assert surface.primvar(CUBE_POINTS[:3], "vertex") is None  # too few values: does not fit


@pytest.mark.parametrize("level", [1, 2])
def test_19_loop_refinement_matches_vtk(level):
    """Independent implementation: VTK's vtkLoopSubdivisionFilter (through pyvista) gives the same
    refined control points (as a point set; VTK computes in float32), closed and open meshes."""
    pv = pytest.importorskip("pyvista")
    rng = np.random.default_rng(0)
    for mesh, boundary in ((pv.Icosphere(radius=1.0, nsub=1), "edgeAndCorner"),
                           (pv.Plane(i_resolution=4, j_resolution=4).triangulate(), "edgeOnly")):
        pts = np.asarray(mesh.points, float) * (1 + 0.2 * rng.uniform(size=(mesh.n_points, 1)))
        pts[:, 2] += 0.3 * rng.uniform(size=len(pts))
        faces = mesh.faces.reshape(-1, 4)[:, 1:]
        vtk = pv.PolyData(pts, np.hstack([np.full((len(faces), 1), 3), faces]).ravel()).subdivide(level, "loop")
        ours = Refiner(np.full(len(faces), 3), faces.ravel(), len(pts), "loop", level,
                       interpolate_boundary=boundary).refined(pts)
        theirs = np.asarray(vtk.points, float)
        assert len(ours) == len(theirs)
        nearest = np.min(np.linalg.norm(ours[:, None] - theirs[None], axis=2), axis=1)
        assert nearest.max() < 1e-6
