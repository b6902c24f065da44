"""Case 5 and 9 for subdivision surfaces: degenerate cages refine without NaN; bad subdivision
attributes are one warning-summary entry (or a one-line error) naming the prim.

Hard cages: zero-area faces, a face that repeats a vertex, valence-1 and valence-2 vertices,
non-manifold edges (three faces on one edge), a bow-tie vertex, faces of fewer than three
vertices, unused points, inconsistent winding; every scheme and boundary rule.
"""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

import warp_rt
from warp_rt import SettingsError
from warp_rt.cli import main
from warp_rt.geometry.subdiv import BOUNDARY_MODES, FVAR_MODES, Creases, Refiner

SQUARE = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]

HARD_CAGES = {
    # name: (points, counts, indices)
    "zero_area_quad": ([(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0), (0, 1, 0)], [4, 3], [0, 1, 2, 3, 0, 1, 4]),
    "repeated_vertex": (SQUARE, [4, 4], [0, 1, 2, 2, 0, 2, 3, 3]),
    "all_points_equal": ([(1, 1, 1)] * 4, [4], [0, 1, 2, 3]),
    "valence_2_interior": ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0.5, 0.5, 1)], [4, 4],
                           [0, 1, 2, 3, 0, 3, 2, 1]),  # two faces glued back to back: every vertex valence 2
    "non_manifold_edge": ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (1, -1, 0), (0, -1, 0), (0.5, 0.5, 1),
                           (0.5, -0.5, 1)], [4, 4, 4], [0, 1, 2, 3, 1, 0, 5, 4, 0, 1, 7, 6]),
    "bowtie_vertex": ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (-1, 0, 0), (-1, -1, 0)], [3, 3], [0, 1, 2, 0, 3, 4]),
    "dangling_face_and_points": (SQUARE + [(5, 5, 5), (6, 6, 6)], [4, 2, 1, 0], [0, 1, 2, 3, 4, 5, 4]),
    "flipped_neighbour": ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)], [4, 4],
                          [0, 1, 2, 3, 1, 2, 5, 4]),  # second face wound the other way
    "single_triangle": ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [3], [0, 1, 2]),
    "pole_valence_12": ([(0, 0, 0)] + [(np.cos(a), np.sin(a), 0.1 * np.sin(3 * a))
                                       for a in np.linspace(0, 2 * np.pi, 12, endpoint=False)],
                        [3] * 12, [i for k in range(12) for i in (0, 1 + k, 1 + (k + 1) % 12)]),
}


def _triangulated(points, counts, indices):
    from warp_rt.geometry.triangulate import triangulate_faces

    tri = triangulate_faces(np.asarray(points, float), np.asarray(counts), np.asarray(indices))
    return np.full(tri.num_triangles, 3), tri.triangles.ravel(), tri.face, tri.corners


@pytest.mark.parametrize("name", sorted(HARD_CAGES))
@pytest.mark.parametrize("scheme", ["catmullClark", "loop", "bilinear"])
def test_hard_cages_refine_to_finite_surfaces(name, scheme):
    points, counts, indices = HARD_CAGES[name]
    points = np.asarray(points, float)
    counts, indices = np.asarray(counts), np.asarray(indices)
    tri = _triangulated(points, counts, indices) if scheme == "loop" else None
    for boundary in BOUNDARY_MODES:
        creases = Creases(np.array([[0, 1]]), np.array([2.5]), np.array([0]), np.array([0.5]))
        r = Refiner(counts, indices, len(points), scheme, 2, interpolate_boundary=boundary, creases=creases,
                    triangulated=tri)
        limit, normals = r.points(points)
        assert np.all(np.isfinite(limit))
        assert normals is None or (np.all(np.isfinite(normals)) and np.allclose(np.linalg.norm(normals, axis=1), 1))
        assert len(r.indices) == int(r.counts.sum())
        assert len(r.indices) == 0 or r.indices.max() < len(limit)
        uv = r.face_varying(np.asarray(points)[indices][:, :2] if tri is None else points[indices][:, :2])
        assert uv.shape == (len(r.indices), 2) and np.all(np.isfinite(uv))
        # the limit surface stays inside the cage's bounding box (convex hull property)
        used = np.unique(indices)
        assert np.all(limit[r.indices] >= points[used].min(0) - 1e-9)
        assert np.all(limit[r.indices] <= points[used].max(0) + 1e-9)


@pytest.mark.parametrize("mode", FVAR_MODES)
def test_face_varying_modes_on_seams_are_finite(mode):
    """A cube whose UVs have seams (indexed, a cross layout), every faceVaryingLinearInterpolation."""
    faces = np.array([[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]])
    rng = np.random.default_rng(1)
    ids = rng.integers(0, 14, size=24)
    values = rng.uniform(size=(14, 2))[ids]
    r = Refiner(np.full(6, 4), faces.ravel(), 8, "catmullClark", 2, fvar_linear=mode)
    uv = r.face_varying(values, value_indices=ids)
    assert np.all(np.isfinite(uv)) and uv.min() >= values.min() - 1e-12 and uv.max() <= values.max() + 1e-12


# ---------------------------------------------------------------------------
# USD: bad subdivision attributes
# ---------------------------------------------------------------------------


def _stage(tmp_path, **attrs) -> str:
    stage = Usd.Stage.CreateNew(str(tmp_path / "s.usda"))
    mesh = UsdGeom.Mesh.Define(stage, "/Cage")
    pts = [(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)]
    mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, p)) for p in pts]))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([4] * 6))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([0, 2, 3, 1, 4, 5, 7, 6, 0, 1, 5, 4, 2, 6, 7, 3, 0, 4, 6, 2,
                                                  1, 3, 7, 5]))
    for name, value in attrs.items():
        getattr(mesh, f"Create{name}Attr")(value)
    stage.GetRootLayer().Save()
    return str(tmp_path / "s.usda")


BAD = {
    "crease_out_of_range": (dict(CreaseIndices=Vt.IntArray([0, 99]), CreaseLengths=Vt.IntArray([2]),
                                 CreaseSharpnesses=Vt.FloatArray([3.0])),
                            "creaseIndices out of range for 8 points (creases ignored)"),
    "crease_lengths_mismatch": (dict(CreaseIndices=Vt.IntArray([0, 1, 3]), CreaseLengths=Vt.IntArray([2]),
                                     CreaseSharpnesses=Vt.FloatArray([3.0])),
                                "creaseLengths sum to 2 but there are 3 creaseIndices (creases ignored)"),
    "crease_sharpness_count": (dict(CreaseIndices=Vt.IntArray([0, 1, 3]), CreaseLengths=Vt.IntArray([3]),
                                    CreaseSharpnesses=Vt.FloatArray([1.0, 2.0, 3.0])),
                               "creaseSharpnesses has 3 values for 1 creases of 2 edges (creases ignored)"),
    "negative_sharpness": (dict(CreaseIndices=Vt.IntArray([0, 1]), CreaseLengths=Vt.IntArray([2]),
                                CreaseSharpnesses=Vt.FloatArray([-2.0])),
                           "creaseSharpnesses negative or NaN (treated as 0, smooth)"),
    "crease_not_an_edge": (dict(CreaseIndices=Vt.IntArray([0, 7]), CreaseLengths=Vt.IntArray([2]),
                                CreaseSharpnesses=Vt.FloatArray([2.0])),
                           "crease edges that are not edges of the mesh (ignored)"),
    "corner_out_of_range": (dict(CornerIndices=Vt.IntArray([-1]), CornerSharpnesses=Vt.FloatArray([2.0])),
                            "cornerIndices out of range for 8 points (corners ignored)"),
    "corner_nan": (dict(CornerIndices=Vt.IntArray([3]), CornerSharpnesses=Vt.FloatArray([float("nan")])),
                   "cornerSharpnesses negative or NaN (treated as 0, smooth)"),
    "unknown_boundary": (dict(InterpolateBoundary="sometimes"),
                         "interpolateBoundary sometimes unknown (edgeAndCorner used)"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_subdivision_attributes_are_one_warning_naming_the_prim(case, tmp_path):
    attrs, reason = BAD[case]
    scene = warp_rt.load_stage(_stage(tmp_path, **attrs), subdiv_level=1)
    assert scene.warnings.entries.get(reason) == ["/Cage"], scene.warnings.entries
    (proto,) = scene.prototypes
    assert proto.num_triangles == 2 * 24 and np.all(np.isfinite(proto.points))
    assert np.all(np.isfinite(proto.corner_normals))


@pytest.mark.parametrize("level", [-1, 9, 1.5, True, "2"])
def test_bad_subdiv_level_is_a_settings_error(level, tmp_path):
    with pytest.raises(SettingsError, match="--subdiv-level"):
        warp_rt.load_stage(_stage(tmp_path), subdiv_level=level)
    with pytest.raises(SettingsError, match="--subdiv-level"):
        warp_rt.RenderSettings(subdiv_level=level).validate()


def test_cli_refuses_a_bad_subdiv_level(tmp_path, capsys):
    out = tmp_path / "o.exr"
    code = main(["render", _stage(tmp_path), "--subdiv-level", "12", "--width", "8", "--height", "6", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.strip().count("\n") == 0 and "--subdiv-level must be an integer in 0..8" in err
    assert not out.exists()


@pytest.mark.parametrize("scheme", ["catmullClark", "loop"])
def test_hard_cages_through_usd_render_finite(scheme, tmp_path):
    """Every hard cage as one USD stage: loaded, refined at the default level, rendered (raycast) with
    the suite's invariants (finite outputs, unit normals, identical for 1 and 2 threads)."""
    from .helpers import render

    stage = Usd.Stage.CreateNew(str(tmp_path / "hard.usda"))
    for k, name in enumerate(sorted(HARD_CAGES)):
        points, counts, indices = HARD_CAGES[name]
        mesh = UsdGeom.Mesh.Define(stage, f"/{name}")
        mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(float(x) + 3 * k, float(y), float(z)) for x, y, z in points]))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray([int(c) for c in counts]))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([int(i) for i in indices]))
        mesh.CreateSubdivisionSchemeAttr(scheme)
    stage.GetRootLayer().Save()
    scene = warp_rt.load_stage(str(tmp_path / "hard.usda"))
    assert all(p.subdivision.startswith(scheme) for p in scene.prototypes)
    film = render(scene, width=32, height=12, aovs=("normals", "instance_id"))
    assert (film.aovs["instance_id"] > 0).any()


def test_a_huge_ngon_refines_in_linear_memory():
    """One 20,000-gon (a wavy disk): Catmull-Clark costs O(k) per face, not O(k^2)."""
    k = 20_000
    a = np.linspace(0, 2 * np.pi, k, endpoint=False)
    points = np.stack([np.cos(a), np.sin(a), 0.05 * np.sin(7 * a)], 1)
    r = Refiner([k], np.arange(k), k, "catmullClark", 2)
    limit, normals = r.points(points)
    assert len(r.counts) == 4 * k and np.all(np.isfinite(limit)) and np.all(np.isfinite(normals))


def _coloured_cage(tmp_path, interpolation: str, n: int, indices=None) -> str:
    path = _stage(tmp_path)
    stage = Usd.Stage.Open(path)
    pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Cage")).CreatePrimvar(
        "displayColor", Sdf.ValueTypeNames.Color3fArray, interpolation)
    pv.Set(Vt.Vec3fArray([Gf.Vec3f(0.1 + 0.8 * (i % 2), 0.5, 0.9 - 0.8 * (i % 2)) for i in range(n)]))
    if indices is not None:
        pv.SetIndices(Vt.IntArray(indices))
    stage.GetRootLayer().Save()
    return path


@pytest.mark.parametrize("interpolation, n", [("vertex", 5), ("varying", 7), ("uniform", 2), ("faceVarying", 23)])
def test_primvars_that_do_not_fit_the_cage_fall_back_with_one_warning(interpolation, n, tmp_path):
    scene = warp_rt.load_stage(_coloured_cage(tmp_path, interpolation, n), subdiv_level=2)
    reason = f"primvars:displayColor ({interpolation}, {n} values) does not fit the mesh (primvar reader fallback used)"
    assert scene.warnings.entries.get(reason) == ["/Cage"], scene.warnings.entries
    (proto,) = scene.prototypes
    assert proto.corner_primvars.shape == (proto.num_triangles, 3, 4) and np.all(np.isfinite(proto.corner_primvars))


def test_indexed_face_varying_primvar_with_seams_refines_inside_its_values(tmp_path):
    # 2 values, indexed per face-vertex: each face all one value, so every cage edge is a seam
    indices = [f % 2 for f in range(6) for _ in range(4)]
    scene = warp_rt.load_stage(_coloured_cage(tmp_path, "faceVarying", 2, indices), subdiv_level=2)
    assert not any("displayColor" in w for w in scene.warnings.entries)
    (proto,) = scene.prototypes
    rgb = proto.corner_primvars[..., :3].reshape(-1, 3)
    # seams on every edge keep each face its own value (the channel never mixes across faces)
    expected = np.array([[0.1, 0.5, 0.9], [0.9, 0.5, 0.1]], np.float32)
    dist = np.abs(rgb[:, None, :] - expected[None]).max(axis=2)
    assert np.all(dist.min(axis=1) < 1e-6)
    assert {int(i) for i in dist.argmin(axis=1)} == {0, 1}
