"""Stability of the physical camera (issue 13): extreme thin lens and exposure, huge distortion
coefficients, fields of view beyond 180 degrees, bad sensor presets and options on the command line."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom

from warp_rt import RenderSettings, load_stage, render
from warp_rt.core.lens import LensDistortion, LensModel, project
from warp_rt.cli import main

W, H = 48, 32
LENS_AOVS = ("distance_to_camera", "distance_to_image_plane", "position")  # as tests/rendering/camera/test_lens.py


def ball_stage(path, camera_setup) -> str:
    stage = Usd.Stage.CreateNew(str(path))
    ball = UsdGeom.Sphere.Define(stage, "/Ball")
    ball.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, -5.0))
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.01, 1e4))
    camera_setup(cam)
    stage.Save()
    return str(path)


def assert_clean(film) -> None:
    assert np.all(np.isfinite(film.beauty)) and film.beauty.min() >= 0.0
    for name, aov in film.aovs.items():
        if np.issubdtype(aov.dtype, np.floating):
            assert not np.any(np.isnan(aov)), name


@pytest.mark.parametrize("f_stop,focus", [(1e-3, 5.0), (1e6, 5.0), (2.0, 1e-6), (2.0, 1e9)])
def test_01_extreme_thin_lens(tmp_path, f_stop, focus):
    def setup(cam):
        cam.CreateFStopAttr(f_stop)
        cam.CreateFocusDistanceAttr(focus)
        cam.CreateExposureAttr(40.0)  # 2^40: still finite in float32
    film = render(load_stage(ball_stage(tmp_path / "t.usda", setup)), RenderSettings(width=W, height=H, spp=4, aovs=()))
    assert_clean(film)


def _lens(cam, model: str, values: dict, size=(W, H)) -> None:
    prim = cam.GetPrim()
    prim.CreateAttribute("omni:lensdistortion:model", Sdf.ValueTypeNames.Token).Set(model)
    for name, value in values.items():
        prim.CreateAttribute(f"omni:lensdistortion:{model}:{name}", Sdf.ValueTypeNames.Float).Set(value)
    if model != "ftheta":
        prim.CreateAttribute(f"omni:lensdistortion:{model}:imageSize", Sdf.ValueTypeNames.Int2).Set(Gf.Vec2i(*size))


@pytest.mark.parametrize("model,values", [
    ("opencvPinhole", {"fx": 30.0, "fy": 30.0, "cx": 23.5, "cy": 15.5, "k1": 1e5, "k2": -1e5, "p1": 50.0}),
    ("opencvFisheye", {"fx": 20.0, "fy": 20.0, "cx": 23.5, "cy": 15.5, "k1": -1e3, "k4": 1e5}),
])
def test_02_huge_distortion_coefficients(tmp_path, model, values):
    """Inverses that do not converge give empty rays (nothing hit), never NaN."""
    scene = load_stage(ball_stage(tmp_path / "d.usda", lambda cam: _lens(cam, model, values)))
    film = render(scene, RenderSettings(width=W, height=H, aovs=LENS_AOVS))
    assert_clean(film)


def test_03_ftheta_sees_behind_the_camera(tmp_path):
    """ftheta with maxFov 220 degrees: a ball behind the camera, 95 degrees off the axis, is seen at the
    image point the host model projects it to (centroid within 0.25 px)."""
    k1 = 0.08  # rad per px: 95 degrees is 18.6 px from the centre; the rim of the 48 px wide image 1.9 rad
    values = {"nominalWidth": 48.0, "nominalHeight": 32.0, "maxFov": 220.0, "k0": 0.0, "k1": k1, "k2": 0.0005}

    def setup(cam):
        _lens(cam, "ftheta", values)
        cam.GetPrim().CreateAttribute("omni:lensdistortion:ftheta:opticalCenter",
                                      Sdf.ValueTypeNames.Float2).Set(Gf.Vec2f(23.5, 15.5))
    path = ball_stage(tmp_path / "f.usda", setup)
    stage = Usd.Stage.Open(path)
    angle = math.radians(95.0)  # beyond 90: behind the camera's image plane
    centre = np.array([6.0 * math.sin(angle), 0.0, -6.0 * math.cos(angle)])  # USD camera space (looks down -Z)
    ball = UsdGeom.Sphere.Get(stage, "/Ball")
    ball.GetRadiusAttr().Set(0.6)
    ball.GetPrim().GetAttribute("xformOp:translate").Set(Gf.Vec3d(*centre))
    stage.Save()
    film = render(load_stage(path), RenderSettings(width=W, height=H, spp=64, aovs=LENS_AOVS))
    assert_clean(film)
    lens = LensDistortion(LensModel.FTHETA, 0.0, 0.0, 23.5, 15.5, (W, H), (0.0, k1, 0.0005, 0.0, 0.0), 220.0)
    uv = project(lens, (centre * np.array([1.0, -1.0, -1.0]))[None, :])[0]
    alpha = film.beauty[..., 3].astype(np.float64)
    assert alpha.sum() > 1.0
    jj, ii = np.meshgrid(np.arange(W), np.arange(H))
    got = np.array([(alpha * jj).sum(), (alpha * ii).sum()]) / alpha.sum()
    assert np.linalg.norm(got - uv) < 0.25, (got, uv)


def _cli(args, tmp_path, capsys):
    out = tmp_path / "o.exr"
    code = main(["render", *[str(a) for a in args], "--width", "8", "--height", "6", "-o", str(out)])
    return code, capsys.readouterr().err, out


@pytest.mark.parametrize("extra,needle", [
    (["--sensor", "no_such_sensor"], "--sensor no_such_sensor: no such preset"),
    (["--sensor", "BAD_TOML"], "not valid TOML"),
    (["--exposure", "bright"], "--exposure"),
    (["--aperture-blades", "2"], "--aperture-blades"),
])
def test_04_bad_camera_options(tmp_path, capsys, extra, needle):
    stage = ball_stage(tmp_path / "b.usda", lambda cam: None)
    bad = tmp_path / "bad.toml"
    bad.write_text("adc_bits = [\n")
    extra = [str(bad) if e == "BAD_TOML" else e for e in extra]
    code, err, out = _cli([stage, *extra], tmp_path, capsys)
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.startswith("warp-rt: error:")]
    assert len(lines) == 1 and needle in lines[0], err
    assert "Traceback" not in err and not out.exists()


@pytest.mark.parametrize("k1,behind", [(-1e5, False), (0.5, True)])
def test_05_kannala_brandt_k3_extremes(tmp_path, k1, behind):
    """kannalaBrandtK3: a huge negative k1 (r(theta) folds back: the inverse fails) gives empty rays, never
    NaN; maxFov 200 degrees sees a ball 95 degrees off the axis, behind the camera, where the host model
    projects it (centroid within 0.25 px)."""
    ns = "omni:lensdistortion:kannalaBrandtK3:"
    k = (12.0, k1, 0.0, 0.0)

    def setup(cam):
        prim = cam.GetPrim()
        prim.CreateAttribute("omni:lensdistortion:model", Sdf.ValueTypeNames.Token).Set("kannalaBrandtK3")
        for i, v in enumerate(k):
            prim.CreateAttribute(f"{ns}k{i}", Sdf.ValueTypeNames.Float).Set(v)
        for name, v in (("nominalWidth", W), ("nominalHeight", H), ("maxFov", 200.0)):
            prim.CreateAttribute(ns + name, Sdf.ValueTypeNames.Float).Set(v)
        prim.CreateAttribute(ns + "opticalCenter", Sdf.ValueTypeNames.Float2).Set(Gf.Vec2f(23.5, 15.5))
    path = ball_stage(tmp_path / "kb.usda", setup)
    centre = np.array([0.0, 0.0, -5.0])
    if behind:
        angle = math.radians(95.0)
        centre = np.array([6.0 * math.sin(angle), 0.0, -6.0 * math.cos(angle)])
        stage = Usd.Stage.Open(path)
        ball = UsdGeom.Sphere.Get(stage, "/Ball")
        ball.GetRadiusAttr().Set(0.6)
        ball.GetPrim().GetAttribute("xformOp:translate").Set(Gf.Vec3d(*centre))
        stage.Save()
    film = render(load_stage(path), RenderSettings(width=W, height=H, spp=64 if behind else 4, aovs=LENS_AOVS))
    assert_clean(film)
    if behind:
        lens = LensDistortion(LensModel.KANNALA_BRANDT_K3, k[0], k[0], 23.5, 15.5, (W, H), k, 200.0)
        uv = project(lens, (centre * np.array([1.0, -1.0, -1.0]))[None, :])[0]
        alpha = film.beauty[..., 3].astype(np.float64)
        assert alpha.sum() > 1.0 and uv[0] > 23.5 + 12.0 * math.radians(90.0)  # beyond the 90-degree circle
        jj, ii = np.meshgrid(np.arange(W), np.arange(H))
        got = np.array([(alpha * jj).sum(), (alpha * ii).sum()]) / alpha.sum()
        assert np.linalg.norm(got - uv) < 0.25, (got, uv)
