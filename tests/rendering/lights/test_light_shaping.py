"""UsdLux ShapingAPI and IES profiles: the spot's pool of light on a floor against the schema's closed form.

The floor is lit by a point light at height H looking down (its primary axis, local -Z,
points at the floor).  Dividing the shaped render by the unshaped one leaves the
shaping factor at the angle theta = atan(r / H) of each pixel, which the tests compare
with the UsdLux formulas (usdLux/schema.usda, ShapingAPI) written out here in numpy,
and, for IES, with scipy's independent bilinear interpolation of the candela table.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

import warp_rt
from scene_builders import camera, make_scene, quad_prototype, translate
from warp_rt.core.ies import IesError, IesProfile, parse_ies, read_ies, write_ies
from warp_rt.core.scene import Light, LightKind, LightShaping, Material, Projection

H = 3.0  # light height above the floor
HALF = 6.0  # the image covers [-HALF, HALF]^2 of the floor
W = 40
RAYCAST = warp_rt.RenderSettings(width=W, height=W, max_depth=2)


def floor_scene(shaping: LightShaping | None, light_to_world=None) -> warp_rt.Scene:
    m = translate(0, 0, H) if light_to_world is None else light_to_world
    light = Light("/Spot", LightKind.POINT, m, (10.0, 10.0, 10.0), shaping=shaping)
    cam = camera(eye=(0, 0, 10), h_ap=20.0 * HALF, projection=Projection.ORTHOGRAPHIC)
    mat = Material(diffuse_color=(0.5, 0.5, 0.5), specular_color=(0.0, 0.0, 0.0), use_specular_workflow=1)
    return make_scene(prototypes=[quad_prototype(100.0)], placements=[(0, np.eye(4))], cameras=[cam],
                      lights=[light], materials=(mat,))


def pixel_angles():
    """(theta, phi) [rad] of each pixel centre seen from the light (phi from +X toward +Y)."""
    x = (np.arange(W) + 0.5) / W * 2 * HALF - HALF
    xx, yy = np.meshgrid(x, -x)  # image rows run from +Y down
    return np.arctan2(np.hypot(xx, yy), H), np.mod(np.arctan2(yy, xx), 2 * np.pi)


def schema_factor(theta, cone_deg, softness, focus=0.0, tint=0.0):
    """ShapingAPI falloff as usdLux/schema.usda writes it (scalar tint)."""
    f = np.ones_like(theta)
    if focus > 0:
        f = tint + (1 - tint) * np.abs(np.cos(theta)) ** focus
    cutoff = np.radians(cone_deg)
    start = cutoff * (1 - softness)
    if start < cutoff:
        t = np.clip((theta - start) / (cutoff - start), 0, 1)
        f = f * (1 - t * t * (3 - 2 * t))
    return np.where(theta > cutoff, 0.0, f)


@pytest.fixture(scope="module")
def unshaped():
    return {name: warp_rt.render(floor_scene(None), RAYCAST.replace(integrator=name, spp=s)).beauty[..., 0]
            for name, s in (("raycast", 1), ("path", 4))}


@pytest.mark.parametrize("cone,softness,focus,tint", [(40.0, 0.0, 0.0, 0.0), (55.0, 0.6, 0.0, 0.0),
                                                      (60.0, 1.0, 3.0, 0.25)])
def test_spot_pool_matches_schema_raycast(unshaped, cone, softness, focus, tint):
    shaping = LightShaping(cone_angle=cone, cone_softness=softness, focus=focus, focus_tint=(tint,) * 3)
    img = warp_rt.render(floor_scene(shaping), RAYCAST).beauty[..., 0]
    theta, _ = pixel_angles()
    expected = schema_factor(theta, cone, softness, focus, tint)
    ratio = img / unshaped["raycast"]
    edge = np.abs(theta - np.radians(cone)) < 1e-3  # a pixel centre exactly on a hard rim
    np.testing.assert_allclose(ratio[~edge], expected[~edge], atol=2e-5)
    assert (expected == 0).sum() > 20 and (expected > 0.5).sum() > 20  # both sides of the cone are seen


def test_spot_pool_matches_schema_path(unshaped):
    """Path (NEE + light-hit MIS): the same profile, within the pixel jitter of 4 samples."""
    shaping = LightShaping(cone_angle=60.0, cone_softness=1.0, focus=1.0, focus_tint=(0.5,) * 3)
    img = warp_rt.render(floor_scene(shaping), RAYCAST.replace(integrator="path", spp=4)).beauty[..., 0]
    theta, _ = pixel_angles()
    expected = schema_factor(theta, 60.0, 1.0, 1.0, 0.5)
    ratio = img / unshaped["path"]
    np.testing.assert_allclose(ratio, expected, atol=0.03)
    np.testing.assert_allclose(ratio.mean(), expected.mean(), rtol=0.01)


def asymmetric_profile() -> IesProfile:
    vertical = np.array([0.0, 10.0, 25.0, 40.0, 60.0, 75.0, 90.0])
    horizontal = np.array([0.0, 90.0, 180.0, 270.0, 360.0])
    rng = np.random.default_rng(3)
    candela = rng.uniform(100.0, 1000.0, (len(horizontal), len(vertical)))
    candela[-1] = candela[0]  # 360 = 0
    return IesProfile(vertical, horizontal, candela)


def test_ies_table_reproduced_on_the_floor(unshaped, tmp_path):
    """Irradiance x d^2 / cos (the intensity) at every floor pixel equals the bilinear candela table."""
    profile = asymmetric_profile()
    write_ies(profile, tmp_path / "a.ies")
    back = read_ies(tmp_path / "a.ies")
    np.testing.assert_allclose(back.candela, profile.candela, rtol=1e-8)
    peak = profile.candela.max()
    shaping = LightShaping(cone_angle=180.0, ies_candela=profile.candela / peak, ies_vertical=profile.vertical,
                           ies_horizontal=profile.horizontal)
    img = warp_rt.render(floor_scene(shaping), RAYCAST).beauty[..., 0]
    theta, phi = pixel_angles()
    interp = RegularGridInterpolator((profile.horizontal, profile.vertical), profile.candela / peak)
    expected = interp(np.stack([np.degrees(phi), np.degrees(theta)], -1))
    np.testing.assert_allclose(img / unshaped["raycast"], expected, rtol=1e-4, atol=1e-6)


def test_ies_angle_scale_and_symmetry(unshaped):
    """angleScale 0.5 halves the profile's angles; a rotationally symmetric profile (one horizontal angle)."""
    vertical = np.array([0.0, 20.0, 45.0, 90.0])
    candela = np.array([[1.0, 0.8, 0.3, 0.0]])
    shaping = LightShaping(cone_angle=180.0, ies_candela=candela, ies_vertical=vertical,
                           ies_horizontal=np.array([0.0]), ies_angle_scale=0.5)
    img = warp_rt.render(floor_scene(shaping), RAYCAST).beauty[..., 0]
    theta, _ = pixel_angles()
    expected = np.interp(np.degrees(theta) / 0.5, vertical, candela[0], right=0.0)
    np.testing.assert_allclose(img / unshaped["raycast"], expected, atol=1e-5)


IES_TEXT = """IESNA:LM-63-1995
[MANUFAC] test
TILT=NONE
1 1000 2.0 3 1 1 2 0 0 0
1.0 1.0 50
0 45 90
0
100 50 0
"""


def test_parse_lm63_1995_multiplier_and_mean():
    p = parse_ies(IES_TEXT)
    np.testing.assert_allclose(p.candela, [[200.0, 100.0, 0.0]])
    # mean over the sphere of a lower-hemisphere profile, trapezoids in theta: closed form of the rule
    v = np.radians([0, 45, 90])
    g = np.array([200.0, 100.0, 0.0]) * np.sin(v)
    assert p.mean_intensity() == pytest.approx(0.5 * np.sum(0.5 * (g[1:] + g[:-1]) * np.diff(v)))


@pytest.mark.parametrize("text,match", [("no tilt here\n1 2 3", "no TILT"),
                                        ("TILT=NONE\n1 1 1 3 1 1 2 0 0 0 1 1 50\n0 45", "numbers for"),
                                        ("TILT=NONE\n1 1 1 x", "garbled"),
                                        ("TILT=NONE\n1 1 1 2 1 2 2 0 0 0 1 1 50 0 90 0 1 1", "type 2")])
def test_garbled_ies_raises_one_line(text, match):
    with pytest.raises(IesError, match=match):
        parse_ies(text, "bad.ies")


# --- reading ShapingAPI from USD -------------------------------------------------------------


def _stage_with_spot(tmp_path, **inputs):
    from pxr import Usd, UsdLux

    stage = Usd.Stage.CreateNew(str(tmp_path / "spot.usda"))
    light = UsdLux.SphereLight.Define(stage, "/Spot")
    light.CreateTreatAsPointAttr(True)
    shaping = UsdLux.ShapingAPI.Apply(light.GetPrim())
    for name, value in inputs.items():
        getattr(shaping, f"CreateShaping{name}Attr")(value)
    stage.Save()
    return stage


def _read(stage):
    from pxr import Usd, UsdGeom

    from warp_rt.core.scene import WarningLog
    from warp_rt.usd.lights import read_lights

    warnings = WarningLog()
    t = Usd.TimeCode.Default()
    return read_lights(stage, t, UsdGeom.XformCache(t), warnings), warnings


def test_usd_shaping_values_and_schema_fallbacks(tmp_path):
    lights, warnings = _read(_stage_with_spot(tmp_path, ConeSoftness=1.7, Focus=-2.0))
    s = lights[0].shaping
    assert not warnings
    # cone angle falls back to the schema's 90 deg; softness clamped to 1; focus < 0 ignored
    assert (s.cone_angle, s.cone_softness, s.focus, s.ies_candela) == (90.0, 1.0, 0.0, None)
    lights, _ = _read(_stage_with_spot(tmp_path, ConeAngle=180.0))
    assert lights[0].shaping is None  # no effect: no shaping code compiled
    assert warp_rt.rendering.features.compute_features(floor_scene(None), RAYCAST).light_shaping is False
    assert warp_rt.rendering.features.compute_features(floor_scene(LightShaping(30.0)), RAYCAST).light_shaping is True


def test_usd_ies_file_relative_path_and_normalize(tmp_path):
    from pxr import Sdf

    (tmp_path / "p.ies").write_text(IES_TEXT)
    stage = _stage_with_spot(tmp_path, ConeAngle=180.0, IesFile=Sdf.AssetPath("./p.ies"))
    lights, warnings = _read(stage)
    s = lights[0].shaping
    assert not warnings
    np.testing.assert_allclose(s.ies_candela, [[1.0, 0.5, 0.0]])  # divided by the peak
    np.testing.assert_allclose(s.ies_vertical, [0.0, 45.0, 90.0])
    from pxr import UsdLux

    UsdLux.ShapingAPI(stage.GetPrimAtPath("/Spot")).CreateShapingIesNormalizeAttr(True)
    s = _read(stage)[0][0].shaping
    np.testing.assert_allclose(s.ies_candela * parse_ies(IES_TEXT).mean_intensity(), [[200.0, 100.0, 0.0]])


@pytest.mark.parametrize("content", [None, "garbage without tilt"])
def test_usd_missing_or_garbled_ies_warns_light_kept(tmp_path, content):
    from pxr import Sdf

    if content is not None:
        (tmp_path / "p.ies").write_text(content)
    lights, warnings = _read(_stage_with_spot(tmp_path, ConeAngle=45.0, IesFile=Sdf.AssetPath("./p.ies")))
    assert lights[0].shaping.ies_candela is None and lights[0].shaping.cone_angle == 45.0
    (reason, paths), = warnings.entries.items()
    assert reason.startswith("IES profile unreadable (light rendered without it)") and paths == ["/Spot"]


@pytest.mark.parametrize("name,value,match", [("ConeAngle", -5.0, "negative inputs:shaping:cone:angle"),
                                              ("Focus", float("nan"), "inputs:shaping:focus is NaN")])
def test_usd_bad_shaping_raises_naming_prim(tmp_path, name, value, match):
    from warp_rt.core.errors import StageError

    with pytest.raises(StageError, match=f"/Spot: {match}"):
        _read(_stage_with_spot(tmp_path, **{name: value}))
