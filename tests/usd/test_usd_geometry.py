"""USD geometry import: meshes, normals, transforms, visibility, shapes, instancing, errors.

Every stage is authored here with pxr and written to tmp_path; expected values
come from pxr itself (XformCache, ComputeInstanceTransformsAtTime, extents) or
from hand computation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, Vt

from warp_rt.core.errors import StageError
from warp_rt.core.scene import ShapeKind, shape_local_bounds, transform_bounds
from warp_rt.usd import load_stage

DEFAULT = Usd.TimeCode.Default()


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------


@pytest.fixture
def new_stage(tmp_path):
    """Factory: (stage, path) of a fresh .usda file; call save(stage) before loading."""
    counter = [0]

    def make(name: str | None = None):
        counter[0] += 1
        path = tmp_path / (name or f"stage{counter[0]}.usda")
        stage = Usd.Stage.CreateNew(str(path))
        return stage, str(path)

    return make


def save(stage: Usd.Stage) -> None:
    stage.GetRootLayer().Save()


def add_mesh(stage, path, points, counts, indices, scheme="none", **attrs) -> UsdGeom.Mesh:
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, p)) for p in points]))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([int(c) for c in counts]))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([int(i) for i in indices]))
    if scheme is not None:
        mesh.CreateSubdivisionSchemeAttr(scheme)
    for name, value in attrs.items():
        getattr(mesh, f"Create{name}Attr")(value)
    return mesh


def quad_mesh(stage, path, **kw) -> UsdGeom.Mesh:
    return add_mesh(stage, path, [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [4], [0, 1, 2, 3], **kw)


def grid_mesh(stage, path, nx: int, ny: int) -> UsdGeom.Mesh:
    """An nx by ny grid of unit quads in z = 0 (2 * nx * ny triangles)."""
    pts = [(x, y, 0) for y in range(ny + 1) for x in range(nx + 1)]
    idx = []
    for y in range(ny):
        for x in range(nx):
            a = y * (nx + 1) + x
            idx += [a, a + 1, a + nx + 2, a + nx + 1]
    return add_mesh(stage, path, pts, [4] * (nx * ny), idx)


def triangle_normals(proto) -> np.ndarray:
    p = proto.points.astype(np.float64)
    t = proto.triangles
    return np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])


def rows_for(scene, prim_path: str) -> np.ndarray:
    """Placement rows whose prototype was built from prim_path."""
    protos = [i for i, p in enumerate(scene.prototypes) if p.path == prim_path]
    return np.nonzero(np.isin(scene.instances.prototype, protos))[0]


def world_of(stage, path, time=DEFAULT) -> np.ndarray:
    return np.array(UsdGeom.Xformable(stage.GetPrimAtPath(path)).ComputeLocalToWorldTransform(time)).T


def drawn_paths(scene) -> set[str]:
    return {p for p, _ in scene.instance_paths.values()}


# ---------------------------------------------------------------------------
# meshes
# ---------------------------------------------------------------------------


def test_concave_polygon_and_quad_area_and_winding(new_stage):
    stage, path = new_stage()
    # An L-shaped hexagon (area 3) listed from a corner a fan would get wrong, and a quad.
    pts = [(0, 2, 0), (0, 0, 0), (2, 0, 0), (2, 1, 0), (1, 1, 0), (1, 2, 0), (5, 0, 0), (6, 0, 0), (6, 1, 0), (5, 1, 0)]
    add_mesh(stage, "/M", pts, [6, 4], [0, 1, 2, 3, 4, 5, 6, 7, 8, 9])
    save(stage)
    scene = load_stage(path)
    (proto,) = scene.prototypes
    assert proto.num_triangles == 4 + 2
    n = triangle_normals(proto)
    assert np.all(n[:, 2] > 0) and np.allclose(n[:, :2], 0)
    assert 0.5 * n[:, 2].sum() == pytest.approx(3.0 + 1.0)
    # nothing covers the L's notch
    notch = np.array([1.5, 1.5])
    def cross2(u, v):
        return u[0] * v[1] - u[1] * v[0]

    for t in proto.triangles:
        a, b, c = proto.points[t, :2]
        assert not (cross2(b - a, notch - a) > 0 and cross2(c - b, notch - b) > 0 and cross2(a - c, notch - c) > 0)
    assert proto.corner_normals is None
    assert not proto.double_sided
    assert scene.instance_paths == {1: ("/M", -1)}


def test_hole_indices_remove_faces(new_stage):
    stage, path = new_stage()
    grid_mesh(stage, "/G", 3, 1).CreateHoleIndicesAttr(Vt.IntArray([1]))
    save(stage)
    (proto,) = load_stage(path).prototypes
    assert proto.num_triangles == 4
    centroids = proto.points[proto.triangles].mean(axis=1)
    assert not np.any((centroids[:, 0] > 1) & (centroids[:, 0] < 2))


def test_degenerate_faces_skipped_with_warning(new_stage):
    stage, path = new_stage()
    add_mesh(stage, "/M", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [2, 3], [0, 1, 0, 1, 2])
    save(stage)
    scene = load_stage(path)
    assert scene.prototypes[0].num_triangles == 1
    assert scene.warnings.entries["faces with fewer than 3 vertices skipped"] == ["/M"]


def test_left_handed_flips_winding_not_normals(new_stage):
    stage, path = new_stage()
    # Listed clockwise seen from +Z; leftHanded, so the surface faces +Z.
    pts = [(0, 0, 0), (0, 1, 0), (1, 1, 0), (1, 0, 0)]
    m = add_mesh(stage, "/L", pts, [4], [0, 1, 2, 3], Orientation=UsdGeom.Tokens.leftHanded)
    m.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 0, 1)] * 4))
    add_mesh(stage, "/R", pts, [4], [0, 1, 2, 3])  # same order, rightHanded: faces -Z
    save(stage)
    scene = load_stage(path)
    left, right = (next(p for p in scene.prototypes if p.path == q) for q in ("/L", "/R"))
    assert np.all(triangle_normals(left)[:, 2] > 0)
    assert np.all(triangle_normals(right)[:, 2] < 0)
    assert np.allclose(left.corner_normals, [0, 0, 1])


def test_nan_points_raise_naming_prim(new_stage):
    stage, path = new_stage()
    add_mesh(stage, "/World/Bad", [(0, 0, 0), (1, math.nan, 0), (0, 1, 0)], [3], [0, 1, 2])
    save(stage)
    with pytest.raises(StageError, match=r"/World/Bad.*NaN"):
        load_stage(path)


def test_out_of_range_indices_raise(new_stage):
    stage, path = new_stage()
    add_mesh(stage, "/Bad", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [3], [0, 1, 7])
    save(stage)
    with pytest.raises(StageError, match=r"/Bad.*out of range"):
        load_stage(path)


def test_subdivision_applied_including_fallback_scheme(new_stage):
    stage, path = new_stage()
    quad_mesh(stage, "/Fallback", scheme=None)  # unauthored: catmullClark by the schema
    quad_mesh(stage, "/Loop", scheme="loop")
    quad_mesh(stage, "/Poly", scheme="none")
    save(stage)
    scene = load_stage(path, subdiv_level=2)
    by_path = {p.path: p for p in scene.prototypes}
    assert by_path["/Fallback"].subdivision == "catmullClark level 2 (limit surface)"
    assert by_path["/Fallback"].num_triangles == 2 * 16
    assert by_path["/Loop"].subdivision == "loop level 2 (limit surface)"
    assert by_path["/Loop"].num_triangles == 2 * 16  # the quad is triangulated first (warned)
    assert scene.warnings.entries["loop subdivision of non-triangle faces (triangulated first)"] == ["/Loop"]
    assert by_path["/Poly"].subdivision == "" and by_path["/Poly"].num_triangles == 2
    cage = load_stage(path, subdiv_level=0)
    assert all(p.num_triangles == 2 and p.subdivision == "" for p in cage.prototypes)
    assert not any("not applied" in k for k in scene.warnings.entries)


# ---------------------------------------------------------------------------
# normals
# ---------------------------------------------------------------------------

# Two quads sharing the edge (1,0)-(1,1); face 1 is listed from a different corner.
STRIP_POINTS = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)]
STRIP_COUNTS = [4, 4]
STRIP_INDICES = [0, 1, 2, 3, 5, 2, 1, 4]


def _strip_expected(interpolation: str, values: np.ndarray, proto) -> np.ndarray:
    """Expected corner normals, from the topology alone (no triangulation code)."""
    faces = [STRIP_INDICES[:4], STRIP_INDICES[4:]]
    starts = [0, 4]
    out = np.zeros((proto.num_triangles, 3, 3))
    for t, tri in enumerate(proto.triangles):
        f = next(i for i, face in enumerate(faces) if set(tri.tolist()) <= set(face))
        for c, v in enumerate(tri):
            out[t, c] = {
                "constant": lambda: values[0],
                "uniform": lambda: values[f],
                "vertex": lambda: values[v],
                "varying": lambda: values[v],
                "faceVarying": lambda: values[starts[f] + faces[f].index(int(v))],
            }[interpolation]()
    return out


@pytest.mark.parametrize("interpolation, count", [
    ("constant", 1), ("uniform", 2), ("vertex", 6), ("varying", 6), ("faceVarying", 8),
])
@pytest.mark.parametrize("source", ["primvar", "primvar-indexed", "attribute"])
@pytest.mark.parametrize("orientation", ["rightHanded", "leftHanded"])
def test_normals_every_interpolation(new_stage, interpolation, count, source, orientation):
    stage, path = new_stage()
    mesh = add_mesh(stage, "/M", STRIP_POINTS, STRIP_COUNTS, STRIP_INDICES, Orientation=orientation)
    rng = np.random.default_rng(count)
    values = rng.normal(size=(count, 3)) + [0, 0, 3]
    vt = Vt.Vec3fArray([Gf.Vec3f(*v) for v in values])
    if source == "attribute":
        mesh.CreateNormalsAttr(vt)
        mesh.SetNormalsInterpolation(interpolation)
    else:
        pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, interpolation)
        if source == "primvar-indexed":
            # store the values reversed plus an unused one, and index them back
            pv.Set(Vt.Vec3fArray([Gf.Vec3f(1, 2, 3)] + list(vt)[::-1]))
            pv.SetIndices(Vt.IntArray([count - i for i in range(count)]))
        else:
            pv.Set(vt)
    save(stage)
    (proto,) = load_stage(path).prototypes
    assert proto.corner_normals.shape == (proto.num_triangles, 3, 3)
    expected = _strip_expected(interpolation, values.astype(np.float32), proto)
    np.testing.assert_allclose(proto.corner_normals, expected, rtol=0, atol=1e-6)
    # the strip is listed CCW seen from +Z: right-handed faces +Z, left-handed -Z
    facing = np.sign(triangle_normals(proto)[:, 2])
    assert np.all(facing == (1 if orientation == "rightHanded" else -1))


def test_primvar_normals_preferred_over_attribute(new_stage):
    stage, path = new_stage()
    mesh = quad_mesh(stage, "/M")
    mesh.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(1, 0, 0)] * 4))
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, "constant").Set(
        Vt.Vec3fArray([Gf.Vec3f(0, 1, 0)]))
    save(stage)
    (proto,) = load_stage(path).prototypes
    assert np.allclose(proto.corner_normals, [0, 1, 0])


def test_normals_of_wrong_size_are_dropped_with_warning(new_stage):
    stage, path = new_stage()
    mesh = quad_mesh(stage, "/M")
    mesh.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 0, 1)] * 3))  # vertex needs 4
    save(stage)
    scene = load_stage(path)
    assert scene.prototypes[0].corner_normals is None
    assert any("normals (vertex, 3 values)" in k for k in scene.warnings.entries)


# ---------------------------------------------------------------------------
# transforms
# ---------------------------------------------------------------------------


def test_world_transforms_of_many_xform_ops(new_stage):
    stage, path = new_stage()
    a = UsdGeom.Xform.Define(stage, "/A")
    a.AddTranslateOp().Set(Gf.Vec3d(1, 2, 3))
    a.AddRotateXYZOp().Set(Gf.Vec3f(10, 20, 30))
    a.AddScaleOp().Set(Gf.Vec3f(2, 1, 0.5))
    b = UsdGeom.Xform.Define(stage, "/A/B")
    b.AddTranslateOp(opSuffix="pivot").Set(Gf.Vec3d(0.5, -1, 2))
    b.AddOrientOp().Set(Gf.Quatf(0.9, Gf.Vec3f(0.1, 0.3, -0.2)).GetNormalized())
    b.AddRotateZYXOp().Set(Gf.Vec3f(-40, 15, 70))
    b.AddTranslateOp(opSuffix="pivot", isInverseOp=True)
    m1 = quad_mesh(stage, "/A/B/M1")
    rotate = Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(1, 1, 0), 33))
    m1.AddTransformOp().Set(rotate * Gf.Matrix4d().SetTranslate(Gf.Vec3d(4, 5, 6)))
    r = UsdGeom.Xform.Define(stage, "/A/B/Reset")
    r.SetResetXformStack(True)
    r.AddTranslateOp().Set(Gf.Vec3d(-7, 0, 1))
    r.AddRotateYOp().Set(45.0)
    quad_mesh(stage, "/A/B/Reset/M2").AddScaleOp().Set(Gf.Vec3f(3, 3, 3))
    quad_mesh(stage, "/A/M3").AddRotateXOp().Set(90.0)
    save(stage)
    scene = load_stage(path)
    for mesh in ("/A/B/M1", "/A/B/Reset/M2", "/A/M3"):
        (row,) = rows_for(scene, mesh)
        np.testing.assert_allclose(scene.instances.object_to_world[row], world_of(stage, mesh), atol=1e-12)
    # resetXformStack really dropped /A and /A/B: hand-computed world of M2's point (1, 0, 0)
    (row,) = rows_for(scene, "/A/B/Reset/M2")
    p = scene.instances.object_to_world[row] @ [1, 0, 0, 1]
    c = math.cos(math.radians(45))
    np.testing.assert_allclose(p[:3], [-7 + 3 * c, 0, 1 - 3 * c], atol=1e-12)


def test_transform_at_time_code(new_stage):
    stage, path = new_stage()
    x = UsdGeom.Xform.Define(stage, "/X")
    op = x.AddTranslateOp()
    op.Set(Gf.Vec3d(0, 0, 0), 1.0)
    op.Set(Gf.Vec3d(10, 0, 0), 11.0)
    op.Set(Gf.Vec3d(-5, 0, 0))  # default value
    quad_mesh(stage, "/X/M")
    save(stage)
    at4 = load_stage(path, time=4.0)
    assert at4.time == 4.0
    np.testing.assert_allclose(at4.instances.object_to_world[0][:3, 3], [3, 0, 0])
    default = load_stage(path)
    assert math.isnan(default.time)
    np.testing.assert_allclose(default.instances.object_to_world[0][:3, 3], [-5, 0, 0])


# ---------------------------------------------------------------------------
# traversal: visibility, purpose, activity, unsupported types
# ---------------------------------------------------------------------------


def test_visibility_purpose_and_activity(new_stage):
    stage, path = new_stage()
    hidden = UsdGeom.Xform.Define(stage, "/Hidden")
    hidden.MakeInvisible()
    quad_mesh(stage, "/Hidden/Child")  # inherits invisibility
    quad_mesh(stage, "/Visible")
    quad_mesh(stage, "/Invisible").MakeInvisible()
    quad_mesh(stage, "/Guide").CreatePurposeAttr(UsdGeom.Tokens.guide)
    quad_mesh(stage, "/Proxy").CreatePurposeAttr(UsdGeom.Tokens.proxy)
    quad_mesh(stage, "/Render").CreatePurposeAttr(UsdGeom.Tokens.render)
    g = UsdGeom.Scope.Define(stage, "/GuideGroup")
    g.CreatePurposeAttr(UsdGeom.Tokens.guide)
    quad_mesh(stage, "/GuideGroup/Inherits")
    quad_mesh(stage, "/GuideGroup/OwnDefault").CreatePurposeAttr(UsdGeom.Tokens.default_)
    quad_mesh(stage, "/Inactive")
    stage.GetPrimAtPath("/Inactive").SetActive(False)
    save(stage)
    scene = load_stage(path)
    expected = set()
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh):
            img = UsdGeom.Imageable(prim)
            if img.ComputeVisibility() != "invisible" and img.ComputePurpose() in ("default", "render"):
                expected.add(str(prim.GetPath()))
    assert expected == {"/Visible", "/Render", "/GuideGroup/OwnDefault"}
    assert drawn_paths(scene) == expected


def test_unsupported_types_warn(new_stage):
    stage, path = new_stage()
    quad_mesh(stage, "/M")
    UsdGeom.Points.Define(stage, "/Pts").CreatePointsAttr([(0, 0, 0)])
    UsdGeom.BasisCurves.Define(stage, "/Curves")
    UsdGeom.NurbsPatch.Define(stage, "/Patch")
    save(stage)
    scene = load_stage(path)
    w = scene.warnings.entries
    # Points are drawn (a sphere of the fallback width 1); curves without points have nothing to draw
    assert sorted(float(r) for r in scene.shapes.params[:, 0]) == [0.5]
    assert w["BasisCurves has nothing to draw (no points, or zero widths)"] == ["/Curves"]
    assert w["unsupported prim type NurbsPatch"] == ["/Patch"]


def test_nothing_renderable_raises(new_stage):
    stage, path = new_stage()
    UsdGeom.Xform.Define(stage, "/Empty")
    save(stage)
    with pytest.raises(StageError, match="no renderable geometry"):
        load_stage(path)


# ---------------------------------------------------------------------------
# materials per triangle
# ---------------------------------------------------------------------------


def _material(stage, path, rgb) -> UsdShade.Material:
    mat = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, path + "/PBR")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*rgb))
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return mat


def test_geom_subset_materials_override_mesh_binding(new_stage):
    stage, path = new_stage()
    red, blue = _material(stage, "/Looks/Red", (1, 0, 0)), _material(stage, "/Looks/Blue", (0, 0, 1))
    mesh = grid_mesh(stage, "/G", 3, 1)
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(red)
    subset = UsdShade.MaterialBindingAPI(mesh.GetPrim()).CreateMaterialBindSubset("mid", Vt.IntArray([1]))
    UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(blue)
    save(stage)
    scene = load_stage(path)
    (proto,) = scene.prototypes
    colours = [scene.materials[i].diffuse_color for i in proto.triangle_materials]
    centroids_x = proto.points[proto.triangles].mean(axis=1)[:, 0]
    for x, rgb in zip(centroids_x, colours):
        assert rgb == pytest.approx((0, 0, 1) if 1 < x < 2 else (1, 0, 0))


# ---------------------------------------------------------------------------
# implicit shapes
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("axis", ["X", "Y", "Z"])
def test_analytic_shape_axes_match_usd_extents(new_stage, axis):
    stage, path = new_stage()
    cyl = UsdGeom.Cylinder.Define(stage, "/Cyl")
    cyl.CreateAxisAttr(axis)
    cyl.CreateRadiusAttr(0.5)
    cyl.CreateHeightAttr(3.0)
    plane = UsdGeom.Plane.Define(stage, "/Plane")
    plane.CreateAxisAttr(axis)
    plane.CreateWidthAttr(2.0)
    plane.CreateLengthAttr(5.0)
    plane.AddTranslateOp().Set(Gf.Vec3d(10, 0, 0))
    UsdGeom.Sphere.Define(stage, "/Sph").CreateRadiusAttr(1.5)
    save(stage)
    scene = load_stage(path)
    shapes = scene.shapes
    assert sorted(shapes.path) == ["/Cyl", "/Plane", "/Sph"]
    axis_vec = np.eye(3)["XYZ".index(axis)]
    for i, prim_path in enumerate(shapes.path):
        m = shapes.object_to_world[i]
        assert np.linalg.det(m[:3, :3]) == pytest.approx(1.0 if prim_path != "/Plane" else 1.0)
        lo, hi = transform_bounds(*shape_local_bounds(int(shapes.kind[i]), shapes.params[i]), m)
        local = UsdGeom.Boundable.ComputeExtentFromPlugins(UsdGeom.Boundable(stage.GetPrimAtPath(prim_path)), DEFAULT)
        ref_lo, ref_hi = transform_bounds(np.array(local[0]), np.array(local[1]), world_of(stage, prim_path))
        np.testing.assert_allclose(lo, ref_lo, atol=1e-6)
        np.testing.assert_allclose(hi, ref_hi, atol=1e-6)
        if shapes.kind[i] != ShapeKind.SPHERE:
            np.testing.assert_allclose(m[:3, 2], axis_vec, atol=1e-12)  # canonical +Z onto +axis
    plane_i = shapes.path.index("/Plane")
    assert bool(shapes.double_sided[plane_i])  # Plane's schema fallback


@pytest.mark.parametrize("axis", ["X", "Y", "Z"])
def test_tessellated_shapes(new_stage, axis):
    stage, path = new_stage()
    UsdGeom.Cube.Define(stage, "/Cube").CreateSizeAttr(3.0)
    cone = UsdGeom.Cone.Define(stage, "/Cone")
    cone.CreateAxisAttr(axis)
    cone.CreateRadiusAttr(0.75)
    cone.CreateHeightAttr(4.0)
    cap = UsdGeom.Capsule.Define(stage, "/Capsule")
    cap.CreateAxisAttr(axis)
    cap.CreateRadiusAttr(0.5)
    cap.CreateHeightAttr(2.0)
    save(stage)
    scene = load_stage(path)
    assert set(scene.tessellated) == {"/Cube", "/Cone", "/Capsule"}
    assert len(scene.shapes) == 0
    k = "XYZ".index(axis)
    for proto in scene.prototypes:
        p = proto.points.astype(np.float64)
        local = UsdGeom.Boundable.ComputeExtentFromPlugins(UsdGeom.Boundable(stage.GetPrimAtPath(proto.path)), DEFAULT)
        np.testing.assert_allclose(p.min(0), np.array(local[0]), atol=1e-6)
        np.testing.assert_allclose(p.max(0), np.array(local[1]), atol=1e-6)
        # closed and outward: divergence theorem volume is positive and near the true volume
        t = proto.triangles
        volume = np.einsum("ij,ij->i", p[t[:, 0]], np.cross(p[t[:, 1]], p[t[:, 2]])).sum() / 6.0
        true_volume = {"/Cube": 27.0, "/Cone": math.pi * 0.75**2 * 4.0 / 3.0,
                       "/Capsule": math.pi * 0.25 * 2.0 + 4.0 / 3.0 * math.pi * 0.125}[proto.path]
        assert volume == pytest.approx(true_volume, rel=0.01)
        if proto.corner_normals is not None:
            gn = triangle_normals(proto)
            assert np.all(np.einsum("tc,tkc->tk", gn, proto.corner_normals) > 0)
    cube = next(p for p in scene.prototypes if p.path == "/Cube")
    assert cube.num_triangles == 12
    cone_proto = next(p for p in scene.prototypes if p.path == "/Cone")
    apex = cone_proto.points[np.argmax(cone_proto.points[:, k])]
    np.testing.assert_allclose(apex, np.eye(3)[k] * 2.0, atol=1e-6)  # apex at +height/2 along the axis


@pytest.mark.parametrize("prim_type, attr", [("Sphere", "radius"), ("Cylinder", "height"), ("Cone", "radius"),
                                             ("Cube", "size"), ("Capsule", "radius"), ("Plane", "width")])
def test_negative_size_raises_naming_prim(new_stage, prim_type, attr):
    stage, path = new_stage()
    prim = stage.DefinePrim("/World/Shape", prim_type)
    prim.GetAttribute(attr).Set(-1.0)
    save(stage)
    with pytest.raises(StageError, match=rf"/World/Shape: negative {attr}"):
        load_stage(path)


# ---------------------------------------------------------------------------
# instancing
# ---------------------------------------------------------------------------


def _point_instancer(stage, path, n, orient_type="h"):
    rng = np.random.default_rng(7)
    pi = UsdGeom.PointInstancer.Define(stage, path)
    pi.AddTranslateOp().Set(Gf.Vec3d(0, 0, 5))
    pi.AddRotateZOp().Set(30.0)
    pos = rng.uniform(-10, 10, (n, 3))
    quats = rng.normal(size=(n, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    pi.CreatePositionsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in pos]))
    if orient_type == "h":
        pi.CreateOrientationsAttr(Vt.QuathArray([Gf.Quath(float(q[0]), Gf.Vec3h(*map(float, q[1:]))) for q in quats]))
    else:
        pi.CreateOrientationsfAttr(Vt.QuatfArray([Gf.Quatf(float(q[0]), Gf.Vec3f(*map(float, q[1:]))) for q in quats]))
    pi.CreateScalesAttr(Vt.Vec3fArray([Gf.Vec3f(*s) for s in rng.uniform(0.5, 2, (n, 3))]))
    return pi


@pytest.mark.parametrize("orient_type", ["h", "f"])
def test_point_instancer_matches_compute_instance_transforms(new_stage, orient_type):
    stage, path = new_stage()
    n = 6
    pi = _point_instancer(stage, "/World/PI", n, orient_type)
    pi.CreateProtoIndicesAttr(Vt.IntArray([0, 1, 0, 1, 0, 0]))
    pi.CreateInvisibleIdsAttr(Vt.Int64Array([2]))
    # Prototype 0: a root Xform with its own transform and a child mesh with an offset.
    root = UsdGeom.Xform.Define(stage, "/World/PI/Protos/Rock")
    root.AddTranslateOp().Set(Gf.Vec3d(0, 3, 0))
    quad_mesh(stage, "/World/PI/Protos/Rock/Geo").AddTranslateOp().Set(Gf.Vec3d(1, 0, 0))
    # Prototype 1: the mesh itself is the prototype root.
    tree = quad_mesh(stage, "/World/PI/Protos/Tree")
    tree.AddScaleOp().Set(Gf.Vec3f(1, 2, 1))
    pi.CreatePrototypesRel().SetTargets(["/World/PI/Protos/Rock", "/World/PI/Protos/Tree"])
    save(stage)
    scene = load_stage(path)

    assert len(scene.prototypes) == 2  # one per prototype mesh, not per instance
    xforms = [np.array(m).T for m in pi.ComputeInstanceTransformsAtTime(DEFAULT, DEFAULT)]  # mask applied
    visible = [i for i in range(n) if i != 2]
    assert len(xforms) == len(visible)
    base = world_of(stage, "/World/PI")
    rel_rock = np.array(Gf.Matrix4d().SetTranslate(Gf.Vec3d(1, 0, 0))).T
    by_index = {idx: iid for iid, (p, idx) in scene.instance_paths.items()}
    assert sorted(by_index) == visible and all(p == "/World/PI" for p, _ in scene.instance_paths.values())
    assert sorted(by_index.values()) == list(range(1, len(visible) + 1))  # in instance-index order
    proto_of = {"/World/PI/Protos/Rock/Geo": rel_rock, "/World/PI/Protos/Tree": np.eye(4)}
    for k, i in enumerate(visible):
        (row,) = np.nonzero(scene.instances.instance_id == by_index[i])[0]
        proto = scene.prototypes[scene.instances.prototype[row]]
        expected = base @ xforms[k] @ proto_of[proto.path]
        np.testing.assert_allclose(scene.instances.object_to_world[row], expected, atol=1e-9)
    # Independent check of instance 0 (Rock): position + quaternion rotation of the scaled point.
    pos = np.array(pi.GetPositionsAttr().Get()[0], np.float64)
    q = (pi.GetOrientationsAttr() if orient_type == "h" else pi.GetOrientationsfAttr()).Get()[0]
    rot = np.array(Gf.Matrix3d(Gf.Rotation(Gf.Quatd(q.GetReal(), Gf.Vec3d(q.GetImaginary()))))).T
    scale = np.array(pi.GetScalesAttr().Get()[0], np.float64)
    local = np.array([1.0, 1.0, 0.0])  # quad corner (1, 1, 0)
    in_proto = local + [1, 0, 0] + [0, 3, 0]  # Geo offset, then Rock's own translate
    expected_point = base[:3, :3] @ (rot @ (scale * in_proto) + pos) + base[:3, 3]
    (row,) = np.nonzero(scene.instances.instance_id == by_index[0])[0]
    got = scene.instances.object_to_world[row] @ np.append(local, 1.0)
    # Gf.Rotation normalises the quaternion, the instancer does not: half-precision
    # quaternions are unit only to ~1e-3, floats to ~1e-7.
    np.testing.assert_allclose(got[:3], expected_point, rtol=2e-3 if orient_type == "h" else 1e-5)


def test_point_instancer_memory_shares_one_prototype(new_stage):
    stage, path = new_stage()
    n = 1000
    pi = _point_instancer(stage, "/PI", n)
    pi.CreateProtoIndicesAttr(Vt.IntArray([0] * n))
    grid_mesh(stage, "/PI/Proto", 35, 36)  # 2,520 triangles
    pi.CreatePrototypesRel().SetTargets(["/PI/Proto"])
    save(stage)
    scene = load_stage(path)
    assert len(scene.prototypes) == 1
    assert scene.num_triangles == 2520
    assert len(scene.instances) == n
    assert scene.num_instanced_triangles == 2520 * n
    assert len(set(scene.instances.instance_id.tolist())) == n
    assert scene.prototypes[0].points.nbytes < 20_000  # stored once: ~1,332 points


def test_point_instancer_prototypes_not_drawn_on_their_own(new_stage):
    stage, path = new_stage()
    pi = _point_instancer(stage, "/PI", 2)
    pi.CreateProtoIndicesAttr(Vt.IntArray([0, 0]))
    UsdGeom.Sphere.Define(stage, "/PI/Ball").CreateRadiusAttr(0.25)
    pi.CreatePrototypesRel().SetTargets(["/PI/Ball"])
    save(stage)
    scene = load_stage(path)
    assert len(scene.shapes) == 2 and set(scene.shapes.path) == {"/PI/Ball"}
    assert sorted(scene.instance_paths.values()) == [("/PI", 0), ("/PI", 1)]
    xforms = pi.ComputeInstanceTransformsAtTime(DEFAULT, DEFAULT)
    for i in range(2):
        np.testing.assert_allclose(scene.shapes.object_to_world[i], world_of(stage, "/PI") @ np.array(xforms[i]).T,
                                   atol=1e-9)


def test_nested_point_instancers(new_stage):
    stage, path = new_stage()
    outer = UsdGeom.PointInstancer.Define(stage, "/Outer")
    outer.CreatePositionsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 0, 0), Gf.Vec3f(100, 0, 0)]))
    outer.CreateProtoIndicesAttr(Vt.IntArray([0, 0]))
    inner = UsdGeom.PointInstancer.Define(stage, "/Outer/Protos/Inner")
    inner.AddTranslateOp().Set(Gf.Vec3d(0, 10, 0))
    inner.CreatePositionsAttr(Vt.Vec3fArray([Gf.Vec3f(1, 0, 0), Gf.Vec3f(2, 0, 0), Gf.Vec3f(3, 0, 0)]))
    inner.CreateProtoIndicesAttr(Vt.IntArray([0, 0, 0]))
    quad_mesh(stage, "/Outer/Protos/Inner/Leaf").AddTranslateOp().Set(Gf.Vec3d(0, 0, 7))
    inner.CreatePrototypesRel().SetTargets(["/Outer/Protos/Inner/Leaf"])
    outer.CreatePrototypesRel().SetTargets(["/Outer/Protos/Inner"])
    save(stage)
    scene = load_stage(path)
    assert len(scene.prototypes) == 1 and len(scene.instances) == 6
    # outer instance i owns the three leaves of its inner instancer
    assert sorted(scene.instance_paths.values()) == [("/Outer", 0), ("/Outer", 1)]
    got = sorted(map(tuple, np.round(scene.instances.object_to_world[:, :3, 3], 9)))
    assert got == sorted((100.0 * i + j, 10.0, 7.0) for i in range(2) for j in (1, 2, 3))


def _asset(tmp_path, name="asset.usda", with_nested=False) -> str:
    path = tmp_path / name
    stage = Usd.Stage.CreateNew(str(path))
    root = UsdGeom.Xform.Define(stage, "/Asset")
    stage.SetDefaultPrim(root.GetPrim())
    grid_mesh(stage, "/Asset/Body", 2, 2).AddTranslateOp().Set(Gf.Vec3d(0, 0, 1))
    if with_nested:
        wheel = stage.DefinePrim("/Asset/Wheel")
        wheel.GetReferences().AddReference("./wheel.usda")
        wheel.SetInstanceable(True)
        w = Usd.Stage.CreateNew(str(tmp_path / "wheel.usda"))
        wr = UsdGeom.Xform.Define(w, "/Wheel")
        w.SetDefaultPrim(wr.GetPrim())
        quad_mesh(w, "/Wheel/Tyre")
        save(w)
    save(stage)
    return f"./{name}"


def test_instanceable_references_share_prototypes(new_stage, tmp_path):
    asset = _asset(tmp_path, with_nested=True)
    stage, path = new_stage("scene.usda")
    red = _material(stage, "/Looks/Red", (1, 0, 0))
    for i in range(3):
        prim = stage.DefinePrim(f"/World/Car{i}")
        prim.GetReferences().AddReference(asset)
        prim.SetInstanceable(True)
        UsdGeom.Xformable(prim).AddTranslateOp().Set(Gf.Vec3d(5 * i, 0, 0))
    UsdShade.MaterialBindingAPI.Apply(stage.GetPrimAtPath("/World/Car2")).Bind(red)  # inherited by the proxies
    save(stage)
    scene = load_stage(path)
    # Body: one prototype for Car0/Car1 and one for the red Car2; Tyre: the same split.
    assert len(scene.prototypes) == 4
    assert len(scene.instances) == 6
    assert sorted(scene.instance_paths.values()) == [(f"/World/Car{i}", -1) for i in range(3)]
    for iid, (car, _) in scene.instance_paths.items():
        rows = np.nonzero(scene.instances.instance_id == iid)[0]
        assert len(rows) == 2  # Body and the nested Tyre share the car's instance id
        for row in rows:
            proto = scene.prototypes[scene.instances.prototype[row]]
            leaf = "Body" if proto.path.endswith("Body") else "Wheel/Tyre"
            np.testing.assert_allclose(scene.instances.object_to_world[row], world_of(stage, f"{car}/{leaf}"),
                                       atol=1e-12)
            colour = scene.materials[int(proto.triangle_materials[0])].diffuse_color
            assert colour == pytest.approx((1, 0, 0) if car.endswith("2") else scene.materials[0].diffuse_color)


# ---------------------------------------------------------------------------
# file errors
# ---------------------------------------------------------------------------


def _one_line_error(path: str, capfd) -> str:
    capfd.readouterr()
    with pytest.raises(StageError) as info:
        load_stage(path)
    message = str(info.value)
    assert "\n" not in message and path in message
    out, err = capfd.readouterr()
    assert out == "" and err == "", "pxr diagnostics leaked to the terminal"
    return message


def test_missing_file(tmp_path, capfd):
    assert "no such file" in _one_line_error(str(tmp_path / "nope.usda"), capfd)


def test_garbage_usda(tmp_path, capfd):
    path = tmp_path / "garbage.usda"
    path.write_text('#usda 1.0\ndef Xform "A" {\n    this is not usd\n')
    assert "cannot open USD stage" in _one_line_error(str(path), capfd)


def test_truncated_usdc(tmp_path, capfd):
    good = tmp_path / "good.usdc"
    stage = Usd.Stage.CreateNew(str(good))
    quad_mesh(stage, "/M")
    save(stage)
    data = good.read_bytes()
    bad = tmp_path / "truncated.usdc"
    bad.write_bytes(data[: len(data) // 2])
    assert load_stage(str(good)).num_triangles == 2
    assert "truncated" in _one_line_error(str(bad), capfd)


def test_unresolvable_reference(new_stage, capfd):
    stage, path = new_stage()
    quad_mesh(stage, "/M")
    stage.DefinePrim("/Ref").GetReferences().AddReference("./not_there.usda")
    save(stage)
    capfd.readouterr()
    scene = load_stage(path)  # a warning, the rest loads; strict=True makes it fatal
    assert any("not_there.usda" in r for r in scene.warnings.entries)
    out, err = capfd.readouterr()
    assert out == "" and err == "", "pxr diagnostics leaked to the terminal"
    with pytest.raises(StageError, match="not_there.usda"):
        load_stage(path, strict=True)
