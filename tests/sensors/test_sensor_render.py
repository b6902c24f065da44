"""The sensor through render() and the CLI: raw.Y in the EXR, OUT.raw.png (16-bit), OUT.isp.png; seeds."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from tests.rendering.camera.test_exposure import exposure_stage
from warp_rt import RenderSettings, load_stage, render
from warp_rt.cli import main
from warp_rt.core.errors import SettingsError
from warp_rt.output.exr import read_exr, read_exr_header


@pytest.fixture(scope="module")
def stage_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("sensor") / "ball.usda"
    exposure_stage(path)
    return str(path)


def test_01_same_seed_same_raw_whatever_the_threads(stage_path):
    scene = load_stage(stage_path)
    base = RenderSettings(width=32, height=24, camera="/World/Bright", sensor="sony_imx174", aovs=("distance_to_camera",))
    a = render(scene, base.replace(threads=1))
    b = render(scene, base.replace(threads=2))
    np.testing.assert_array_equal(a.aovs["raw"], b.aovs["raw"])
    np.testing.assert_array_equal(a.isp, b.isp)
    c = render(scene, base.replace(seed=5))
    assert np.any(c.aovs["raw"] != a.aovs["raw"])
    np.testing.assert_array_equal(c.beauty, a.beauty)  # the beauty stays noise free
    quiet = render(scene, base.replace(sensor_noise=False))
    assert np.all(quiet.aovs["raw"][quiet.beauty[..., 3] == 0] == 16.0)  # black level where nothing is hit


def test_02_cli_writes_raw_and_isp(stage_path, tmp_path):
    out = tmp_path / "ball.exr"
    rc = main(["render", stage_path, "-o", str(out), "--width", "32", "--height", "24", "--camera",
               "/World/Bright", "--sensor", "sony_imx183", "--aov", "distance_to_camera"])
    assert rc == 0
    channels = read_exr(str(out))
    assert {"R", "G", "B", "A", "raw.Y"} <= set(channels)
    raw_png = Image.open(tmp_path / "ball.raw.png")
    raw = np.asarray(raw_png)
    assert raw.dtype in (np.uint16, np.int32) and raw.shape == (24, 32)
    np.testing.assert_array_equal(raw.astype(np.float32), channels["raw.Y"])
    isp = np.asarray(Image.open(tmp_path / "ball.isp.png"))
    assert isp.shape == (24, 32, 3) and isp.dtype == np.uint8
    header = read_exr_header(str(out))
    assert header["sensor"] == "sony_imx183"
    calib = json.loads((tmp_path / "ball.camera.json").read_text())
    assert calib == json.loads(header["calibration"])
    assert calib["model"] == "pinhole" and calib["width"] == 32 and calib["height"] == 24
    fx = 32 / (20.955 / 50.0)  # the fallback camera: window = aperture / focal length (expanded to 32:24)
    assert calib["K"][0][0] == pytest.approx(fx, rel=1e-6) and calib["K"][0][2] == pytest.approx(15.5, abs=1e-9)


def test_03_bad_sensor_no_output(stage_path, tmp_path, capsys):
    out = tmp_path / "x.exr"
    rc = main(["render", stage_path, "-o", str(out), "--width", "8", "--height", "6", "--sensor", "nope"])
    assert rc == 2 and not out.exists()
    assert "warp-rt: error: --sensor nope: no such preset" in capsys.readouterr().err
    with pytest.raises(SettingsError, match="--sensor"):
        render(load_stage(stage_path), RenderSettings(width=8, height=6, sensor=3))
