"""Exposure: the beauty is radiance x UsdGeom.Camera.ComputeLinearExposureScale(); PNG auto exposure."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdLux

from warp_rt import RenderSettings, load_stage, render
from warp_rt.core.exposure import AUTO_EXPOSURE_KEY, auto_exposure_stops, log_average_luminance
from warp_rt.core.errors import StageError
from warp_rt.output.exr import write_exr
from warp_rt.output.png import write_png
from warp_rt.output.exr import read_exr_header
from warp_rt.output.png import to_srgb8

EXPOSURES = {  # camera name -> (exposure, iso, time, fStop, responsivity); None = not authored
    "Plain": None,
    "Bright": (1.5, 400.0, 0.5, 2.0, 1.0),
    "Dim": (-0.75, 50.0, 1.0 / 60.0, 5.6, 2.0),
}


def exposure_stage(path) -> dict[str, float]:
    """A lit sphere seen by three cameras; returns camera path -> ComputeLinearExposureScale()."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Sphere.Define(stage, "/World/Ball").CreateRadiusAttr(1.0)
    UsdLux.DistantLight.Define(stage, "/World/Sun").CreateIntensityAttr(2.0)
    scales = {}
    for name, values in EXPOSURES.items():
        cam = UsdGeom.Camera.Define(stage, f"/World/{name}")
        cam.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, 6.0))
        if values is not None:
            e, iso, t, f, r = values
            cam.CreateExposureAttr(e)
            cam.GetExposureIsoAttr().Set(iso)
            cam.GetExposureTimeAttr().Set(t)
            cam.GetExposureFStopAttr().Set(f)
            cam.GetExposureResponsivityAttr().Set(r)
        scales[f"/World/{name}"] = cam.ComputeLinearExposureScale()
    stage.Save()
    return scales


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    path = tmp_path_factory.mktemp("exposure") / "exposure.usda"
    scales = exposure_stage(path)
    scene = load_stage(str(path))
    films = {cam: render(scene, RenderSettings(width=32, height=24, camera=cam, aovs=("distance_to_camera",)))
             for cam in scales}
    return scales, films


def test_01_scale_one_when_nothing_authored(renders):
    scales, films = renders
    assert scales["/World/Plain"] == 1.0
    assert films["/World/Plain"].metadata["exposureScale"] == 1.0


def test_02_beauty_ratio_is_the_usd_scale_ratio(renders):
    scales, films = renders
    base = films["/World/Plain"].beauty[..., :3].astype(np.float64)
    lit = base > 0.05 * base.max()
    assert lit.sum() > 50
    for cam in ("/World/Bright", "/World/Dim"):
        ratio = films[cam].beauty[..., :3].astype(np.float64)[lit] / base[lit]
        expected = scales[cam] / scales["/World/Plain"]
        np.testing.assert_allclose(ratio, expected, rtol=1e-5)
        assert films[cam].metadata["exposureScale"] == pytest.approx(scales[cam], rel=1e-12)
        np.testing.assert_array_equal(films[cam].beauty[..., 3], films["/World/Plain"].beauty[..., 3])
        np.testing.assert_array_equal(films[cam].aovs["distance_to_camera"],
                                      films["/World/Plain"].aovs["distance_to_camera"])


def test_03_scale_in_exr_header(renders, tmp_path):
    scales, films = renders
    write_exr(films["/World/Dim"], str(tmp_path / "dim.exr"))
    header = read_exr_header(str(tmp_path / "dim.exr"))
    assert header["exposureScale"] == pytest.approx(scales["/World/Dim"], rel=1e-6)


def test_04_negative_scale_is_a_stage_error(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "neg.usda"))
    UsdGeom.Sphere.Define(stage, "/Ball")
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.GetExposureResponsivityAttr().Set(-1.0)
    stage.Save()
    with pytest.raises(StageError, match="/Cam: exposure"):
        load_stage(str(tmp_path / "neg.usda"))


def test_05_auto_exposure_maps_log_average_to_middle_grey():
    rng = np.random.default_rng(3)
    beauty = np.ones((8, 9, 4), np.float32)
    beauty[..., :3] = rng.uniform(0.01, 4.0, (8, 9, 1))  # grey pixels: luminance = value
    stops = auto_exposure_stops(beauty)
    lum = beauty[..., 0].astype(np.float64)
    expected_avg = math.exp(np.mean(np.log(1e-6 + lum)))
    assert log_average_luminance(beauty) == pytest.approx(expected_avg, rel=1e-9)
    assert log_average_luminance(beauty * np.float32(2.0**stops)) == pytest.approx(AUTO_EXPOSURE_KEY, rel=1e-4)
    assert auto_exposure_stops(np.zeros((4, 4, 4), np.float32)) == 0.0


def test_06_png_auto(tmp_path):
    from PIL import Image

    from warp_rt.core.film import Film

    beauty = np.full((4, 5, 4), 0.02, np.float32)
    film = Film(beauty=beauty)
    write_png(film, str(tmp_path / "a.png"), exposure="auto")
    got = np.asarray(Image.open(tmp_path / "a.png"))
    np.testing.assert_array_equal(got, to_srgb8(beauty, math.log2(0.18 / (0.02 + 1e-6))))
