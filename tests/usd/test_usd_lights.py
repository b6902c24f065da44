"""UsdLux light conversion: emission, normalize rules, colour temperature, kinds, warnings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import require_asset
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

from warp_rt.core.errors import StageError
from warp_rt.core.scene import LightKind, WarningLog
from warp_rt.usd.lights import PORTAL_UNUSED_WARNING, distant_size_factor, read_lights
from paths import ASSETS

ASSETS = ASSETS
TIME = Usd.TimeCode.Default()
REC709_LUMA = np.array([0.2126, 0.7152, 0.0722])


def convert(stage):
    warnings = WarningLog()
    lights = read_lights(stage, TIME, UsdGeom.XformCache(TIME), warnings)
    return lights, warnings


def one(stage):
    lights, warnings = convert(stage)
    assert len(lights) == 1
    return lights[0], warnings


def new_light(cls, path="/L", scale=None, **inputs):
    stage = Usd.Stage.CreateInMemory()
    light = cls.Define(stage, path)
    api = UsdLux.LightAPI(light.GetPrim())
    for name, value in inputs.items():
        api.GetPrim().GetAttribute(f"inputs:{name}").Set(value)
    if scale is not None:
        UsdGeom.Xformable(light.GetPrim()).AddScaleOp().Set(Gf.Vec3f(*scale))
    return stage, light


def test_intensity_exposure_color_multiply():
    stage, _ = new_light(UsdLux.RectLight, intensity=3.0, exposure=2.0, color=Gf.Vec3f(1.0, 0.5, 0.25))
    light, warnings = one(stage)
    assert light.kind == LightKind.RECT
    np.testing.assert_allclose(light.radiance, [12.0, 6.0, 3.0], rtol=1e-6)
    assert (light.width, light.height) == (1.0, 1.0)  # schema fallbacks
    assert not warnings


def test_distant_light_fallback_intensity_is_50000():
    stage, _ = new_light(UsdLux.DistantLight)
    light, _ = one(stage)
    assert light.kind == LightKind.DISTANT
    # the fallback: a sun-sized disc of radiance 50000, i.e. irradiance 50000 * pi sin^2(0.265 deg) ~ 3.4
    np.testing.assert_allclose(light.radiance, [50000.0 * distant_size_factor(0.53)] * 3, rtol=1e-6)
    assert light.angle == pytest.approx(0.53)


def test_normalize_rect_divides_by_world_area():
    stage, _ = new_light(UsdLux.RectLight, scale=(2.0, 1.0, 5.0), intensity=24.0, width=2.0, height=3.0, normalize=True)
    light, _ = one(stage)
    # world area: (2 * 2) * (3 * 1) = 12 (z scale does not change a planar light's area)
    np.testing.assert_allclose(light.radiance, [2.0] * 3, rtol=1e-9)
    assert (light.width, light.height) == (2.0, 3.0)  # local sizes; the scale is in object_to_world
    np.testing.assert_allclose(np.diag(light.object_to_world)[:3], [2.0, 1.0, 5.0])


def test_normalize_disk_sphere_cylinder_uniform_scale():
    s = 2.0
    cases = [
        (UsdLux.DiskLight, {"radius": 0.5}, math.pi * (0.5 * s) ** 2),
        (UsdLux.SphereLight, {"radius": 0.5}, 4.0 * math.pi * (0.5 * s) ** 2),
        (UsdLux.CylinderLight, {"radius": 0.5, "length": 3.0}, 2.0 * math.pi * (0.5 * s) * (3.0 * s)),
    ]
    for cls, sizes, area in cases:
        stage, _ = new_light(cls, scale=(s, s, s), intensity=10.0, normalize=True, **sizes)
        light, _ = one(stage)
        np.testing.assert_allclose(light.radiance, [10.0 / area] * 3, rtol=1e-9, err_msg=cls.__name__)
        stage, _ = new_light(cls, scale=(s, s, s), intensity=10.0, normalize=False, **sizes)
        light, _ = one(stage)
        np.testing.assert_allclose(light.radiance, [10.0] * 3, err_msg=cls.__name__)


def test_normalize_sphere_non_uniform_scale_matches_spheroid_area():
    a, b = 10.0, 1.0  # prolate spheroid: semi-axes (a, b, b)
    e = math.sqrt(1.0 - (b / a) ** 2)
    area = 2.0 * math.pi * b * b * (1.0 + a / (b * e) * math.asin(e))
    stage, _ = new_light(UsdLux.SphereLight, scale=(a, b, b), radius=1.0, intensity=1.0, normalize=True)
    light, _ = one(stage)
    assert light.kind == LightKind.SPHERE
    assert light.radiance[0] == pytest.approx(1.0 / area, rel=1e-6)


def test_normalize_cylinder_non_uniform_scale_matches_elliptic_side():
    # radius 1 scaled to semi-axes (3, 1) in YZ, length 2 scaled by 4 along X
    stage, _ = new_light(UsdLux.CylinderLight, scale=(4.0, 3.0, 1.0), radius=1.0, length=2.0, normalize=True)
    light, _ = one(stage)
    # perimeter of an ellipse with semi-axes 3, 1: a fine uniform rule (spectrally exact for a periodic integrand)
    t = np.linspace(0.0, 2.0 * math.pi, 100000, endpoint=False)
    perim = 2.0 * math.pi * float(np.hypot(3.0 * np.sin(t), np.cos(t)).mean())
    ramanujan = math.pi * (3 * (3 + 1) - math.sqrt((3 * 3 + 1) * (3 + 3 * 1)))
    assert perim == pytest.approx(ramanujan, rel=1e-4)  # sanity of the reference itself
    assert light.radiance[0] == pytest.approx(1.0 / (perim * 8.0), rel=1e-6)


@pytest.mark.parametrize(
    "angle,factor",
    [(0.0, 1.0), (0.53, math.pi * math.sin(math.radians(0.265)) ** 2), (180.0, math.pi),
     (200.0, (2.0 - math.sin(math.radians(100.0)) ** 2) * math.pi)],
)
def test_distant_normalize_size_factor(angle, factor):
    assert distant_size_factor(angle) == pytest.approx(factor, rel=1e-12)
    stage, _ = new_light(UsdLux.DistantLight, intensity=2.0, angle=angle, normalize=True)
    light, _ = one(stage)
    # normalized intensity is the illuminance E on a facing surface, which Light.radiance holds for DISTANT
    assert light.radiance[0] == pytest.approx(2.0, rel=1e-6)
    # unnormalized intensity is the disc's radiance L: E = L * sizeFactor
    stage, _ = new_light(UsdLux.DistantLight, intensity=2.0, angle=angle, normalize=False)
    light, _ = one(stage)
    assert light.radiance[0] == pytest.approx(2.0 * factor, rel=1e-6)


def test_color_temperature_matches_usdlux_and_is_luminance_normalised():
    for kelvin in (1000.0, 2000.0, 3200.0, 6500.0, 10000.0):
        stage, _ = new_light(UsdLux.SphereLight, intensity=5.0, enableColorTemperature=True, colorTemperature=kelvin,
                             color=Gf.Vec3f(0.5, 1.0, 1.0))
        light, _ = one(stage)
        ref = np.array(UsdLux.BlackbodyTemperatureAsRgb(kelvin))
        np.testing.assert_allclose(light.radiance, 5.0 * np.array([0.5, 1.0, 1.0]) * ref, rtol=1e-6)
        assert float(ref @ REC709_LUMA) == pytest.approx(1.0, abs=1e-5)
    stage, _ = new_light(UsdLux.SphereLight, enableColorTemperature=True, colorTemperature=6500.0)
    white = np.array(one(stage)[0].radiance)
    assert np.all(np.abs(white - 1.0) < 0.05)  # D65-ish: within 5 % of white per channel (OpenUSD table)
    stage, _ = new_light(UsdLux.SphereLight, enableColorTemperature=True, colorTemperature=2000.0)
    warm = one(stage)[0].radiance
    assert warm[0] > warm[1] > warm[2]
    stage, _ = new_light(UsdLux.SphereLight, enableColorTemperature=False, colorTemperature=2000.0)
    np.testing.assert_allclose(one(stage)[0].radiance, [1.0] * 3)  # disabled: ignored


def test_sphere_point_rules():
    r = 0.5
    stage, _ = new_light(UsdLux.SphereLight, radius=r, intensity=8.0)
    UsdLux.SphereLight(stage.GetPrimAtPath("/L")).CreateTreatAsPointAttr(True)
    light, _ = one(stage)
    assert light.kind == LightKind.POINT and light.radius == 0.0
    # radiant intensity of the sphere it replaces: L * pi r^2
    assert light.radiance[0] == pytest.approx(8.0 * math.pi * r * r, rel=1e-9)
    stage.GetPrimAtPath("/L").GetAttribute("inputs:normalize").Set(True)
    light, _ = one(stage)
    assert light.radiance[0] == pytest.approx(8.0 / 4.0, rel=1e-9)  # power preserved: L0 / 4
    stage, _ = new_light(UsdLux.SphereLight, radius=0.0, intensity=8.0)
    light, _ = one(stage)
    assert light.kind == LightKind.POINT and light.radiance[0] == pytest.approx(8.0)
    # a sphere and its point stand-in radiate the same power (pi * L * A = 4 pi I)
    stage, _ = new_light(UsdLux.SphereLight, radius=r, intensity=8.0)
    sphere, _ = one(stage)
    assert sphere.kind == LightKind.SPHERE and sphere.radius == r
    assert math.pi * sphere.radiance[0] * 4 * math.pi * r * r == pytest.approx(4 * math.pi * 8.0 * math.pi * r * r)


def test_dome_light_texture_warns_and_kinds():
    stage, dome = new_light(UsdLux.DomeLight, intensity=0.5)
    dome.CreateTextureFileAttr(Sdf.AssetPath("sky.exr"))
    UsdLux.DiskLight.Define(stage, "/Disk")
    UsdLux.CylinderLight.Define(stage, "/Cyl")
    lights, warnings = convert(stage)
    assert [(l.path, l.kind) for l in lights] == [("/L", LightKind.DOME), ("/Disk", LightKind.DISK),
                                                   ("/Cyl", LightKind.CYLINDER)]
    np.testing.assert_allclose(lights[0].radiance, [0.5] * 3)
    assert warnings.entries["DomeLight texture not supported yet (constant colour used)"] == ["/L"]
    assert (lights[2].radius, lights[2].length) == (0.5, 1.0)


def test_transform_from_xform_cache():
    stage, light = new_light(UsdLux.RectLight)
    xf = UsdGeom.Xformable(light.GetPrim())
    xf.AddTranslateOp().Set(Gf.Vec3d(1, 2, 3))
    xf.AddRotateXOp().Set(90.0)
    lights, _ = convert(stage)
    ref = np.array(UsdGeom.Xformable(light.GetPrim()).ComputeLocalToWorldTransform(TIME)).T
    np.testing.assert_allclose(lights[0].object_to_world, ref)
    np.testing.assert_allclose(lights[0].object_to_world[:3, 3], [1, 2, 3])


def test_invisible_and_inactive_lights_skipped():
    stage, light = new_light(UsdLux.SphereLight)
    UsdGeom.Imageable(light.GetPrim()).MakeInvisible()
    UsdLux.RectLight.Define(stage, "/R").GetPrim().SetActive(False)
    UsdGeom.Xform.Define(stage, "/Parent").MakeInvisible()  # inherited invisibility
    UsdLux.DiskLight.Define(stage, "/Parent/D")
    lights, _ = convert(stage)
    assert lights == ()


def test_unsupported_features_warn():
    stage, light = new_light(UsdLux.SphereLight)
    prim = light.GetPrim()
    shaping = UsdLux.ShapingAPI.Apply(prim)
    shaping.CreateShapingConeAngleAttr(30.0)
    UsdLux.ShadowAPI.Apply(prim)
    filt = UsdLux.LightFilter.Define(stage, "/F")
    UsdLux.LightAPI(prim).GetFiltersRel().AddTarget(filt.GetPath())
    UsdLux.LightAPI(prim).GetLightLinkCollectionAPI().GetExcludesRel().AddTarget("/Geo")
    UsdLux.PortalLight.Define(stage, "/Portal")
    mesh = UsdGeom.Mesh.Define(stage, "/Emitter")
    UsdLux.MeshLightAPI.Apply(mesh.GetPrim())
    cyl = UsdLux.CylinderLight.Define(stage, "/Line")
    cyl.CreateTreatAsLineAttr(True)
    lights, warnings = convert(stage)
    assert [l.path for l in lights] == ["/L", "/Line"]
    reasons = warnings.entries
    assert "light ShapingAPI not supported yet (ignored)" not in reasons  # read: warp_rt.rendering.lights.shaping
    assert lights[0].shaping.cone_angle == 30.0
    assert reasons["light ShadowAPI not supported yet (ignored)"] == ["/L"]
    assert reasons["light filters not supported yet (ignored)"] == ["/L", "/F"]
    assert not any("link" in r for r in reasons)  # light linking is resolved (tests/rendering/lights/test_lights_linking.py)
    assert reasons[PORTAL_UNUSED_WARNING] == ["/Portal"]  # no DomeLight names it (tests/rendering/lights/test_lights_portal.py)
    assert not any("MeshLightAPI" in r for r in reasons)  # an emissive mesh (tests/rendering/lights/test_mesh_light.py)
    assert not any("treatAsLine" in r for r in reasons)  # a line light (tests/rendering/lights/test_lights_line.py)
    assert lights[1].kind == LightKind.LINE
    # radius 0.5, length 1, intensity 1: I_l = 2 r L = 1 per unit length (the cylinder's broadside intensity)
    np.testing.assert_allclose(lights[1].radiance, (1.0, 1.0, 1.0), rtol=1e-6)


def test_shaping_without_effect_does_not_warn():
    stage, light = new_light(UsdLux.SphereLight)
    UsdLux.ShapingAPI.Apply(light.GetPrim()).CreateShapingConeAngleAttr(180.0)
    _, warnings = convert(stage)
    assert not warnings


@pytest.mark.parametrize(
    "cls,name,value,match",
    [(UsdLux.SphereLight, "radius", -1.0, "inputs:radius"), (UsdLux.RectLight, "width", -2.0, "inputs:width"),
     (UsdLux.DistantLight, "angle", -1.0, "inputs:angle"), (UsdLux.DiskLight, "intensity", float("nan"),
                                                              "inputs:intensity"),
     (UsdLux.CylinderLight, "length", float("inf"), "inputs:length")],
)
def test_garbage_raises_stage_error_naming_prim(cls, name, value, match):
    stage, _ = new_light(cls, **{name: value})
    with pytest.raises(StageError, match=match) as err:
        convert(stage)
    assert str(err.value).startswith("/L:")


def test_negative_intensity_clamped_with_warning():
    stage, _ = new_light(UsdLux.RectLight, intensity=-3.0)
    light, warnings = one(stage)
    assert light.radiance == (0.0, 0.0, 0.0)
    assert "negative light intensity clamped to 0" in warnings.entries


def test_zero_area_normalized_light_skipped():
    stage, _ = new_light(UsdLux.RectLight, width=0.0, normalize=True)
    lights, warnings = convert(stage)
    assert lights == () and "light with zero emitting area (skipped)" in warnings.entries


def test_real_asset_native_metallic():
    path = ASSETS / "native_metallic" / "nativeMetallic.usda"
    require_asset(path)
    stage = Usd.Stage.Open(str(path))
    lights, warnings = convert(stage)
    kinds = sorted(l.kind.name for l in lights)
    assert kinds == ["DOME", "SPHERE"]
    assert "DomeLight texture not supported yet (constant colour used)" in warnings.entries
    for light in lights:
        prim = stage.GetPrimAtPath(light.path)
        api = UsdLux.LightAPI(prim)
        base = api.GetIntensityAttr().Get() * 2.0 ** api.GetExposureAttr().Get() * np.array(api.GetColorAttr().Get())
        if not api.GetNormalizeAttr().Get():
            np.testing.assert_allclose(light.radiance, base, rtol=1e-6)
