"""RectLight texture:file shapes the light's emission in whitted and path (light sampling and hits)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from pxr import Gf, Usd, UsdGeom, UsdLux, UsdShade, Sdf

import warp_rt


def make_stage(tmp_path, textured: bool):
    img = np.zeros((8, 16, 3), np.uint8)
    img[:, 8:] = 255  # the right half of the image (u > 0.5) is white, the left half black
    Image.fromarray(img).save(tmp_path / "half.png")
    path = tmp_path / ("tex.usda" if textured else "plain.usda")
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    floor = UsdGeom.Plane.Define(stage, "/Floor")
    floor.CreateWidthAttr(20.0)
    floor.CreateLengthAttr(20.0)
    mat = UsdShade.Material.Define(stage, "/Lambert")
    sh = UsdShade.Shader.Define(stage, "/Lambert/S")
    sh.CreateIdAttr("UsdPreviewSurface")
    sh.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0.8, 0.8, 0.8))
    sh.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
    sh.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0, 0, 0))
    mat.CreateSurfaceOutput().ConnectToSource(sh.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(floor.GetPrim()).Bind(mat)
    light = UsdLux.RectLight.Define(stage, "/Panel")
    light.CreateWidthAttr(4.0)
    light.CreateHeightAttr(1.0)
    light.CreateIntensityAttr(5.0)
    if textured:
        light.CreateTextureFileAttr().Set(Sdf.AssetPath("half.png"))
    light.AddTranslateOp().Set(Gf.Vec3d(0, 0, 1.0))  # emits toward -Z: down onto the floor
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.CreateProjectionAttr(UsdGeom.Tokens.orthographic)
    cam.CreateHorizontalApertureAttr(80.0)
    cam.CreateVerticalApertureAttr(20.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.01, 100.0))
    cam.AddTranslateOp().Set(Gf.Vec3d(0, 0, 0.5))  # between floor and light, looking down -Z
    stage.GetRootLayer().Save()
    return warp_rt.load_stage(str(path))


@pytest.mark.parametrize("integrator, spp", [("whitted", 4), ("path", 16)])
def test_rect_light_texture_lights_only_under_its_white_half(tmp_path, integrator, spp):
    textured = make_stage(tmp_path, True)
    plain = make_stage(tmp_path, False)
    kw = dict(width=32, height=8, spp=spp, integrator=integrator, aovs=("position",), max_depth=2,
              shadow_samples=16, seed=2)
    a = warp_rt.render(textured, warp_rt.RenderSettings(**kw))
    b = warp_rt.render(plain, warp_rt.RenderSettings(**kw))
    x = a.aovs["position"][..., 0]
    left, right = a.beauty[..., 0][x < -1.5].mean(), a.beauty[..., 0][x > 1.5].mean()
    # UsdLux: the image's first pixel sits at the light's (+X, +Y) corner, so its white right half
    # (u > 0.5) lies over local -X: the floor at x < 0 is lit far more than at x > 0
    assert left > 3.0 * right
    # the texture only removes light: nowhere brighter than the untextured panel
    assert np.all(a.beauty[..., 0] <= b.beauty[..., 0] * 1.3 + 1e-4)
