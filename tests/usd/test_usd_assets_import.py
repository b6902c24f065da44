"""Every real asset in shared/usd_assets loads, with data checked against pxr's own answers.

For each root layer: the scene validates and is finite; every drawn mesh (found
here by an independent traversal using ComputeVisibility / ComputePurpose) has
exactly one placement with pxr's world matrix; triangle counts follow from the
face counts; the world bounds equal UsdGeom.BBoxCache's bounds of the drawn
gprims; and the warning summary names what was approximated (entries verified
by inspecting each asset).
"""

from __future__ import annotations


import numpy as np
import pytest

from conftest import require_asset
from pxr import Usd, UsdGeom

from warp_rt.core.scene import ShapeKind
from warp_rt.usd import load_stage
from paths import ASSETS

ASSETS = ASSETS

ROOTS = {
    "teapot": "teapot/Teapot.usd",
    "mcusd": "mcusd/McUsd.usda",
    "primitives": "primitives/all_primitives.usda",
    "subdiv_pyramids": "subdiv_pyramids/Creases_SpinningPyramids.usda",
    "texcoord": "texcoord/TextureCoordinateTest.usda",
    "native_metallic": "native_metallic/nativeMetallic.usda",
    "normals_usdz": "normals_usdz/NormalsTextureBiasAndScale.usdz",
    "embree_primitives": "embree_primitives/primitives.usda",
}

SUBDIV = "subdivisionScheme catmullClark not applied (rendered as control cage)"  # no longer emitted
LIMIT_NORMALS = "authored normals ignored on a subdivision surface (limit normals used)"
PYRAMIDS = ["/World/Pyramid_NoCreases", "/World/Pyramid_EdgeCreases", "/World/Pyramid_CornerCreases"]
NORMALS_MESHES = [
    f"/NormalsTextureBiasAndScale/Geom/{n}" for n in ("RNormals", "RNormalsReversedX0BiasZ", "RNormalsReversedY")
]


def asset(name: str) -> str:
    path = ASSETS / ROOTS[name]
    require_asset(path)
    return str(path)


def drawn_gprims(stage: Usd.Stage, time: Usd.TimeCode) -> list[Usd.Prim]:
    """Independent reference: visible default/render gprims, instance proxies included, not under a PointInstancer."""
    out = []
    it = iter(Usd.PrimRange(stage.GetPseudoRoot(), Usd.TraverseInstanceProxies()))
    for prim in it:
        if prim.IsA(UsdGeom.PointInstancer):
            it.PruneChildren()
            continue
        if prim.IsA(UsdGeom.Gprim):
            img = UsdGeom.Imageable(prim)
            visible = img.ComputeVisibility(time) != UsdGeom.Tokens.invisible
            if visible and img.ComputePurpose() in ("default", "render"):
                out.append(prim)
    return out


def expected_triangles(mesh: UsdGeom.Mesh, time: Usd.TimeCode) -> int:
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time), np.int64)
    holes = set(mesh.GetHoleIndicesAttr().Get(time) or [])
    return int(sum(c - 2 for f, c in enumerate(counts) if c >= 3 and f not in holes))


def check_scene_against_pxr(path: str, time: float | None = None):
    """Loaded at ``subdiv_level=0`` (control cages), so triangles and bounds are pxr's own."""
    tc = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)
    scene = load_stage(path, time=time, subdiv_level=0)
    stage = Usd.Stage.Open(path)
    # finite, in-range data
    for proto in scene.prototypes:
        assert np.all(np.isfinite(proto.points))
        assert proto.triangles.min() >= 0 and proto.triangles.max() < len(proto.points)
        if proto.corner_normals is not None:
            assert np.all(np.isfinite(proto.corner_normals))
        assert proto.triangle_materials.max() < len(scene.materials)
    assert np.all(np.isfinite(scene.instances.object_to_world))
    assert np.all(np.isfinite(scene.shapes.object_to_world)) and np.all(np.isfinite(scene.shapes.params))
    assert np.all(scene.instances.instance_id >= 1) and np.all(scene.shapes.instance_id >= 1)
    ids = np.concatenate([scene.instances.instance_id, scene.shapes.instance_id])
    assert set(ids.tolist()) == set(scene.instance_paths)
    # every drawn mesh: one row with pxr's world matrix and the right triangle count
    xf = UsdGeom.XformCache(tc)
    meshes = [p for p in drawn_gprims(stage, tc) if p.IsA(UsdGeom.Mesh)]
    unmatched = list(range(len(scene.instances)))
    for prim in meshes:
        world = np.array(xf.GetLocalToWorldTransform(prim)).T
        hits = [r for r in unmatched if np.allclose(scene.instances.object_to_world[r], world, atol=1e-9)
                and scene.prototypes[scene.instances.prototype[r]].num_triangles
                == expected_triangles(UsdGeom.Mesh(prim), tc)]
        assert hits, f"no placement for {prim.GetPath()}"
        unmatched.remove(hits[0])
    tessellated_rows = [
        r for r in unmatched if scene.prototypes[scene.instances.prototype[r]].path in scene.tessellated
    ]
    assert sorted(tessellated_rows) == unmatched  # the only other rows are tessellated shapes
    # world bounds of everything drawn == BBoxCache over the drawn gprims and instancers
    cache = UsdGeom.BBoxCache(tc, [UsdGeom.Tokens.default_, UsdGeom.Tokens.render], useExtentsHint=False)
    drawn = drawn_gprims(stage, tc) + [p for p in stage.Traverse() if p.IsA(UsdGeom.PointInstancer)]
    ranges = [cache.ComputeWorldBound(p).ComputeAlignedRange() for p in drawn]
    ref_lo = np.min([np.array(r.GetMin()) for r in ranges], axis=0)
    ref_hi = np.max([np.array(r.GetMax()) for r in ranges], axis=0)
    lo, hi = scene.bounds()
    scale = float(np.max(ref_hi - ref_lo))
    np.testing.assert_allclose(lo, ref_lo, atol=1e-6 * scale)
    np.testing.assert_allclose(hi, ref_hi, atol=1e-6 * scale)
    return scene, stage


def summary_line(scene, reason: str) -> str:
    lines = [line for line in scene.warnings.summary(max_paths=50) if line.startswith(reason + ":")]
    assert len(lines) == 1, f"no warning line for {reason!r} in {scene.warnings.summary()}"
    return lines[0]


@pytest.mark.parametrize("name", sorted(ROOTS))
def test_asset_loads_and_matches_pxr(name):
    check_scene_against_pxr(asset(name))


def test_teapot():
    scene, _ = check_scene_against_pxr(asset("teapot"))
    (proto,) = scene.prototypes
    assert proto.path == "/Teapot/Geometry" and proto.num_triangles == 2472  # README: 2,472 before subdivision
    assert proto.subdivision == "" and SUBDIV not in scene.warnings.entries  # --subdiv-level 0: the cage
    assert scene.metrics.up_axis == "Y"
    smooth = load_stage(asset("teapot"))  # default level (auto, 640x480 automatic camera): the limit surface
    (refined,) = smooth.prototypes
    assert refined.subdivision.startswith("catmullClark level 2 (limit surface) (auto: ")
    counts = np.asarray(UsdGeom.Mesh(_.GetPrimAtPath("/Teapot/Geometry")).GetFaceVertexCountsAttr().Get())
    assert refined.num_triangles == 2 * 4 * int(counts.sum())  # k quads per k-gon, then 4 per level, 2 triangles
    assert np.all(np.isfinite(refined.corner_normals))
    assert not any("subdivision" in k for k in smooth.warnings.entries)
    lo, hi = smooth.bounds()  # the limit surface lies inside the cage's convex hull
    cage_lo, cage_hi = scene.bounds()
    assert np.all(lo >= cage_lo - 1e-6) and np.all(hi <= cage_hi + 1e-6)


def test_mcusd():
    scene, _ = check_scene_against_pxr(asset("mcusd"))
    assert len(scene.prototypes) == 23 and len(scene.instances) == 23
    assert all(p.corner_normals is not None for p in scene.prototypes)  # faceVarying primvars:normals
    assert SUBDIV not in scene.warnings.entries  # subdivisionScheme = none everywhere
    assert not any(k.startswith("unsupported prim type") for k in scene.warnings.entries)
    assert scene.metrics.meters_per_unit == pytest.approx(0.01)


def test_primitives():
    scene, stage = check_scene_against_pxr(asset("primitives"))
    assert scene.tessellated == ("/World/Capsule", "/World/Cone", "/World/Cube")
    assert sorted(scene.shapes.path) == ["/World/Cylinder", "/World/Sphere"]
    i = scene.shapes.path.index("/World/Cylinder")
    assert scene.shapes.kind[i] == ShapeKind.CYLINDER and tuple(scene.shapes.params[i][:2]) == (1.0, 2.0)
    assert sorted(p for p, _ in scene.instance_paths.values()) == sorted(
        str(p.GetPath()) for p in stage.Traverse() if p.IsA(UsdGeom.Gprim))


def test_subdiv_pyramids_instanced_and_animated():
    scene, _ = check_scene_against_pxr(asset("subdiv_pyramids"))
    assert sorted(scene.instance_paths.values()) == sorted((p, -1) for p in PYRAMIDS)
    assert SUBDIV not in scene.warnings.entries
    smooth = load_stage(asset("subdiv_pyramids"))
    # auto level from /World/Camera at 640x480: the few large cage faces need the cap, level 5
    assert [p.subdivision.split(" (auto")[0] for p in smooth.prototypes] == ["catmullClark level 5 (limit surface)"] * 3
    later, _ = check_scene_against_pxr(asset("subdiv_pyramids"), time=96.0)
    assert later.time == 96.0
    moved = np.abs(later.instances.object_to_world - scene.instances.object_to_world).max()
    assert moved > 1e-3  # the pyramids spin


def test_texcoord():
    scene, _ = check_scene_against_pxr(asset("texcoord"))
    assert len(scene.prototypes) == 5 and scene.num_triangles == 10
    assert all(p.corner_normals is not None for p in scene.prototypes)  # vertex-interpolated normals


def test_native_metallic():
    scene, _ = check_scene_against_pxr(asset("native_metallic"))
    assert len(scene.prototypes) == 0 and len(scene.shapes) == 5
    assert np.all(scene.shapes.kind == ShapeKind.SPHERE) and np.all(scene.shapes.params[:, 0] == 1.0)
    assert scene.metrics.up_axis == "Z"


def test_normals_usdz():
    scene, _ = check_scene_against_pxr(asset("normals_usdz"))
    # no authored subdivisionScheme: catmullClark by fallback; the authored normals yield to the limit's
    smooth = load_stage(asset("normals_usdz"))
    assert sorted(smooth.warnings.entries[LIMIT_NORMALS]) == sorted(NORMALS_MESHES)
    assert all(p.subdivision.startswith("catmullClark") for p in smooth.prototypes)
    assert SUBDIV not in scene.warnings.entries


def test_embree_primitives_point_instancer():
    scene, stage = check_scene_against_pxr(asset("embree_primitives"))
    assert scene.tessellated == ("/MyCapsule", "/MyCube", "/MyCone")
    assert sorted(scene.shapes.path) == ["/MyCylinder", "/MyPI/MyProto", "/MyPI/MyProto", "/MySphere"]
    pi = UsdGeom.PointInstancer(stage.GetPrimAtPath("/MyPI"))
    xforms = pi.ComputeInstanceTransformsAtTime(Usd.TimeCode.Default(), Usd.TimeCode.Default())
    base = np.array(UsdGeom.Xformable(pi).ComputeLocalToWorldTransform(Usd.TimeCode.Default())).T
    by_index = {idx: iid for iid, (p, idx) in scene.instance_paths.items() if p == "/MyPI"}
    assert sorted(by_index) == [0, 1]
    for i in range(2):
        (row,) = np.nonzero(scene.shapes.instance_id == by_index[i])[0]
        np.testing.assert_allclose(scene.shapes.object_to_world[row], base @ np.array(xforms[i]).T, atol=1e-12)
