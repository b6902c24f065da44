"""UsdLux MeshLightAPI: a mesh that emits as a light lights a floor exactly like the same mesh with an
emissive UsdPreviewSurface of the light's radiance (intensity x 2^exposure x color, / world area
with normalize)."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

import warp_rt

SETTINGS = warp_rt.RenderSettings(width=32, height=24, max_depth=2)


def quad(stage, path, size, z, flip=False):
    mesh = UsdGeom.Mesh.Define(stage, path)
    h = 0.5 * size
    pts = [(-h, -h, z), (h, -h, z), (h, h, z), (-h, h, z)]
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in pts])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 3, 2, 1] if flip else [0, 1, 2, 3])
    mesh.CreateSubdivisionSchemeAttr("none")
    return mesh


def stage_file(tmp_path, name, emitter) -> str:
    stage = Usd.Stage.CreateNew(str(tmp_path / name))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    quad(stage, "/Floor", 10.0, 0.0)
    lamp = quad(stage, "/Lamp", 1.0, 2.0, flip=True)  # faces down onto the floor
    UsdGeom.Xformable(lamp).AddScaleOp().Set(Gf.Vec3f(2.0, 1.5, 1.0))
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    UsdGeom.Xformable(cam).AddTranslateOp().Set(Gf.Vec3d(0, 0, 8))
    emitter(stage, lamp.GetPrim())
    stage.Save()
    return str(tmp_path / name)


def mesh_light(normalize):
    def apply(stage, prim):
        UsdLux.MeshLightAPI.Apply(prim)
        light = UsdLux.LightAPI(prim)
        light.CreateIntensityAttr(3.0)
        light.CreateExposureAttr(1.0)
        light.CreateColorAttr(Gf.Vec3f(1.0, 0.5, 0.25))
        light.CreateNormalizeAttr(normalize)
    return apply


def emissive_material(rgb):
    def apply(stage, prim):
        mat = UsdShade.Material.Define(stage, "/Mat")
        shader = UsdShade.Shader.Define(stage, "/Mat/PS")
        shader.CreateIdAttr("UsdPreviewSurface")
        shader.CreateInput("emissiveColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*rgb))
        mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
        UsdShade.MaterialBindingAPI.Apply(prim).Bind(mat)
    return apply


@pytest.mark.parametrize("normalize", [False, True])
def test_mesh_light_equals_emissive_material(tmp_path, normalize):
    area = 2.0 * 1.5  # world area of the scaled unit quad
    rgb = np.array([1.0, 0.5, 0.25]) * 3.0 * 2.0 / (area if normalize else 1.0)
    a = warp_rt.load_stage(stage_file(tmp_path, "light.usda", mesh_light(normalize)))
    b = warp_rt.load_stage(stage_file(tmp_path, "mat.usda", emissive_material(rgb)))
    assert not a.lights and not any("MeshLightAPI" in r for r in a.warnings.entries)
    img_a = warp_rt.render(a, SETTINGS).beauty
    img_b = warp_rt.render(b, SETTINGS).beauty
    assert img_a[..., :3].max() > 0.02  # the floor is lit
    np.testing.assert_allclose(img_a, img_b, rtol=1e-5, atol=1e-7)
