"""Light linking and shadow linking (UsdLux collection:lightLink / collection:shadowLink).

Two spheres under one point light linked to sphere A only: with direct light only
(max_depth 2) every pixel of sphere B is exactly black, sphere A is lit, and the same stage
without the link lights both.  A blocker left out of the light's shadow link: the floor
behind it is lit exactly as if the blocker were not there (point light, same camera rays),
while with the default link the same pixels are in shadow.
"""

from __future__ import annotations

import numpy as np
import pytest

import warp_rt
from warp_rt.core.settings import RenderSettings

W, H = 48, 32


def _stage_with_floor(path):
    """A new Y-up stage in metres at ``path`` with a 16 m floor /World/Floor (normal +Y)."""
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.Xform.Define(stage, "/World")
    floor = UsdGeom.Mesh.Define(stage, "/World/Floor")
    floor.CreatePointsAttr([(-8, 0, -8), (8, 0, -8), (8, 0, 8), (-8, 0, 8)])
    floor.CreateFaceVertexCountsAttr([4])
    floor.CreateFaceVertexIndicesAttr([0, 3, 2, 1])  # normal +Y
    floor.CreateSubdivisionSchemeAttr("none")
    return stage


def _stage(tmp_path, name: str, spheres: dict, light_link=None, shadow_exclude=(), light_pos=(0.0, 5.0, 3.0),
           eye=(0.0, 2.0, 9.0), target=(0.0, 0.6, 0.0)):
    from pxr import Gf, Sdf, UsdGeom, UsdLux

    path = tmp_path / f"{name}.usda"
    stage = _stage_with_floor(path)
    for sphere_name, (centre, radius) in spheres.items():
        s = UsdGeom.Sphere.Define(stage, f"/World/{sphere_name}")
        s.CreateRadiusAttr(radius)
        UsdGeom.XformCommonAPI(s).SetTranslate(Gf.Vec3d(*centre))
    light = UsdLux.SphereLight.Define(stage, "/World/Light")
    light.CreateTreatAsPointAttr(True)
    light.CreateIntensityAttr(60.0)
    UsdGeom.XformCommonAPI(light).SetTranslate(Gf.Vec3d(*light_pos))
    api = UsdLux.LightAPI(light.GetPrim())
    if light_link is not None:
        link = api.GetLightLinkCollectionAPI()
        link.CreateIncludeRootAttr(False)
        for target_path in light_link:
            link.GetIncludesRel().AddTarget(Sdf.Path(target_path))
    if shadow_exclude:
        shadow = api.GetShadowLinkCollectionAPI()
        for target_path in shadow_exclude:
            shadow.GetExcludesRel().AddTarget(Sdf.Path(target_path))
    cam = UsdGeom.Camera.Define(stage, "/World/Camera")
    cam.CreateFocalLengthAttr(35.0)
    m = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*eye), Gf.Vec3d(*target), Gf.Vec3d(0, 1, 0)).GetInverse()
    cam.AddTransformOp().Set(m)
    stage.Save()
    return str(path)


def _render(path: str, integrator: str = "path"):
    scene = warp_rt.load_stage(path)
    settings = RenderSettings(width=W, height=H, spp=2, integrator=integrator, max_depth=2, seed=3,
                              aovs=("instance_id",)).validate()
    film = warp_rt.render(scene, settings)
    ids = {p: iid for iid, (p, _) in scene.instance_paths.items()}
    return film.beauty[..., :3], film.aovs["instance_id"], ids, scene


def _eroded(mask: np.ndarray) -> np.ndarray:
    """Pixels of mask whose 8 neighbours are in it too (the pixel footprint lies inside the object)."""
    m = np.pad(mask, 1)
    out = mask.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            out &= m[1 + dy:1 + dy + mask.shape[0], 1 + dx:1 + dx + mask.shape[1]]
    return out


SPHERES = {"A": ((-1.3, 0.8, 0.0), 0.8), "B": ((1.3, 0.8, 0.0), 0.8)}


@pytest.mark.parametrize("integrator", ["path", "raycast"])
def test_light_linked_to_one_sphere_leaves_the_other_black(warp_cpu, tmp_path, integrator):
    linked, iid, ids, scene = _render(_stage(tmp_path, "linked", SPHERES, light_link=["/World/A"]), integrator)
    light = next(l for l in scene.lights if l.path == "/World/Light")
    assert light.unlit_instances == {ids["/World/B"], ids["/World/Floor"]}
    a, b, floor = (iid == ids["/World/A"]), (iid == ids["/World/B"]), (iid == ids["/World/Floor"])
    assert a.sum() > 20 and b.sum() > 20 and floor.sum() > 20  # all three are in view
    assert np.all(linked[b] == 0.0) and np.all(linked[floor] == 0.0)
    assert linked[a].mean() > 0.05
    if integrator == "path":
        both, iid2, ids2, scene2 = _render(_stage(tmp_path, "both", SPHERES), integrator)
        assert not warp_rt.rendering.features.compute_features(scene2, RenderSettings(integrator="path")).light_linking
        assert both[iid2 == ids2["/World/B"]].mean() > 0.05  # unlinked, B is lit
        # A is lit alike with and without the link (pixels inside A: edge pixels average in the floor)
        inner = _eroded(a) & _eroded(iid2 == ids2["/World/A"])
        assert inner.sum() > 10
        np.testing.assert_allclose(linked[inner], both[inner], rtol=1e-5, atol=1e-7)


def test_shadow_link_excluding_the_blocker_lights_the_floor_behind_it(warp_cpu, tmp_path):
    blocker = {"Blocker": ((0.0, 2.0, 0.0), 0.9)}
    kw = dict(light_pos=(0.0, 6.0, 0.0), eye=(0.0, 7.0, 7.0), target=(0.0, 0.0, 0.0))
    excluded, iid_x, ids_x, _ = _render(_stage(tmp_path, "excluded", blocker, shadow_exclude=["/World/Blocker"], **kw))
    shadowed, iid_s, ids_s, _ = _render(_stage(tmp_path, "shadowed", blocker, **kw))
    absent, iid_a, ids_a, _ = _render(_stage(tmp_path, "absent", {}, **kw))
    floor = _eroded(iid_x == ids_x["/World/Floor"]) & _eroded(iid_a == ids_a["/World/Floor"])  # floor in both
    assert floor.sum() > 100
    np.testing.assert_allclose(excluded[floor], absent[floor], rtol=1e-5, atol=1e-7)
    # with the default shadow link the blocker's shadow falls on floor pixels the exclusion lights
    in_shadow = floor & (iid_s == ids_s["/World/Floor"]) & (shadowed[..., 0] == 0.0)
    assert in_shadow.sum() > 10
    assert np.all(excluded[in_shadow][:, 0] > 0.0)
    # the blocker itself is still lit by the light (it is in the light link)
    assert excluded[iid_x == ids_x["/World/Blocker"]].mean() > 0.0


def _mirror_stage(tmp_path, name: str, link_floor_only: bool) -> str:
    """A floor, a mirror quad facing the camera and a RectLight behind the camera facing the mirror: the mirror
    shows the light's face.  ``link_floor_only``: the light's lightLink holds the floor only (not the mirror)."""
    from pxr import Gf, Sdf, UsdGeom, UsdLux, UsdShade

    path = tmp_path / f"{name}.usda"
    stage = _stage_with_floor(path)
    mirror = UsdGeom.Mesh.Define(stage, "/World/Mirror")
    mirror.CreatePointsAttr([(-2, 0.2, -1), (2, 0.2, -1), (2, 3.2, -1), (-2, 3.2, -1)])  # normal +Z
    mirror.CreateFaceVertexCountsAttr([4])
    mirror.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    mirror.CreateSubdivisionSchemeAttr("none")
    material = UsdShade.Material.Define(stage, "/World/Looks/Mirror")
    shader = UsdShade.Shader.Define(stage, "/World/Looks/Mirror/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.9, 0.9, 0.9))  # metallic: F0
    shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(1.0)
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.0)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(mirror.GetPrim()).Bind(material)
    light = UsdLux.RectLight.Define(stage, "/World/Light")  # faces -Z (toward the mirror), behind the camera
    light.CreateWidthAttr(1.5)
    light.CreateHeightAttr(1.0)
    light.CreateIntensityAttr(20.0)
    UsdGeom.XformCommonAPI(light).SetTranslate(Gf.Vec3d(0.0, 1.7, 9.0))
    if link_floor_only:
        link = UsdLux.LightAPI(light.GetPrim()).GetLightLinkCollectionAPI()
        link.CreateIncludeRootAttr(False)
        link.GetIncludesRel().AddTarget(Sdf.Path("/World/Floor"))
    cam = UsdGeom.Camera.Define(stage, "/World/Camera")
    cam.CreateFocalLengthAttr(35.0)
    m = Gf.Matrix4d().SetLookAt(Gf.Vec3d(0, 1.7, 7.0), Gf.Vec3d(0, 1.7, -1), Gf.Vec3d(0, 1, 0)).GetInverse()
    cam.AddTransformOp().Set(m)
    stage.Save()
    return str(path)


@pytest.mark.parametrize("integrator", ["whitted", "path"])
def test_light_left_out_of_the_link_is_not_seen_in_a_mirror(warp_cpu, tmp_path, integrator):
    """A mirror outside the light's lightLink reflects no light from it, whether the light is sampled or its
    surface is met by the reflection ray (whitted's mirror rays used to see it); the default link shows it."""
    seen, iid, ids, _ = _render(_mirror_stage(tmp_path, "seen", False), integrator)
    hidden, iid_h, ids_h, _ = _render(_mirror_stage(tmp_path, "hidden", True), integrator)
    mirror = _eroded(iid == ids["/World/Mirror"]) & _eroded(iid_h == ids_h["/World/Mirror"])
    assert mirror.sum() > 50
    # the light's reflection: the mirror pixels that are far brighter than anything the floor sends
    reflection = mirror & (seen.max(axis=-1) > 1.0)
    assert reflection.sum() > 10
    assert np.all(hidden[reflection] == 0.0)  # nothing lies behind the light: the reflection ray finds no light
    # the floor is linked in both stages, so it is lit alike where the camera sees it directly
    floor = _eroded(iid == ids["/World/Floor"]) & _eroded(iid_h == ids_h["/World/Floor"])
    assert floor.sum() > 20 and seen[floor].mean() > 0.0
