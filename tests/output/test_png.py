"""PNG writer: exact sRGB OETF, 8-bit quantization, exposure, atomic output."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from PIL import Image

from warp_rt.output import png
from warp_rt.core.errors import SettingsError
from warp_rt.core.film import Film

#: Linear values at which the encoding is checked: black, the segment joint, mid grey, white, over-white.
PROBES = (0.0, 0.0031308, 0.5, 1.0, 2.0)
#: OpenColorIO's sRGB transform (used by OpenImageIO) is a float32 approximation of the formula.
OCIO_TOL = 2e-5


def reference_srgb(x: float) -> float:
    """IEC 61966-2-1 sRGB encoding, written out scalar by scalar."""
    return 12.92 * x if x <= 0.0031308 else 1.055 * x ** (1 / 2.4) - 0.055


def reference_code(x: float) -> int:
    """8-bit code of linear x: clamp the encoded value to [0, 1], scale by 255, round half up."""
    return int(math.floor(min(max(reference_srgb(x), 0.0), 1.0) * 255 + 0.5))


def film_of(rgb: np.ndarray, alpha: float = 1.0) -> Film:
    """Film with beauty RGB = ``rgb`` ([H, W, 3]) and constant alpha."""
    a = np.full(rgb.shape[:2] + (1,), alpha, np.float32)
    return Film(beauty=np.concatenate([rgb.astype(np.float32), a], axis=-1))


def read_png(path) -> np.ndarray:
    with Image.open(path) as im:
        assert im.format == "PNG" and im.mode == "RGB"
        return np.asarray(im)


def test_srgb_encode_probes():
    got = png.srgb_encode(np.array(PROBES))
    want = [reference_srgb(x) for x in PROBES]
    np.testing.assert_allclose(got, want, rtol=1e-15, atol=0)
    assert got[0] == 0.0
    assert got[1] == pytest.approx(0.040449936, abs=1e-9)
    assert got[2] == pytest.approx(0.7353569830524495, abs=1e-15)
    assert got[3] == pytest.approx(1.0, abs=1e-15)
    assert got[4] > 1.0  # no clamping in srgb_encode


def test_srgb_encode_continuous_at_joint():
    joint = 0.0031308
    linear_side = 12.92 * joint
    power_side = 1.055 * joint ** (1 / 2.4) - 0.055
    assert abs(linear_side - power_side) < 1e-7  # the standard's constants meet here
    below, above = png.srgb_encode(np.array([np.nextafter(joint, 0.0), np.nextafter(joint, 1.0)]))
    assert above - below < 1e-7


def test_srgb_encode_matches_ocio():
    oiio = pytest.importorskip("OpenImageIO")
    values = np.linspace(0.0, 1.0, 257, dtype=np.float32)
    rgb = np.repeat(values[None, :, None], 3, axis=2)
    buf = oiio.ImageBuf(oiio.ImageSpec(values.size, 1, 3, "float"))
    buf.set_pixels(oiio.ROI(0, values.size, 0, 1, 0, 1, 0, 3), rgb)
    out = oiio.ImageBufAlgo.colorconvert(buf, "linear", "sRGB")
    if out.has_error:
        pytest.skip(f"OpenImageIO colour config lacks sRGB: {out.geterror()}")
    theirs = out.get_pixels(oiio.FLOAT)[0, :, 0]
    np.testing.assert_allclose(png.srgb_encode(values), theirs, atol=OCIO_TOL)


def test_png_codes_at_probes(tmp_path):
    rgb = np.array([[[x, x, x] for x in PROBES], [[-0.5, np.nan, np.inf]] * len(PROBES)], np.float32)
    path = tmp_path / "out.png"
    png.write_png(film_of(rgb), str(path))
    pixels = read_png(path)
    assert pixels.shape == (2, len(PROBES), 3) and pixels.dtype == np.uint8
    assert [int(v) for v in pixels[0, :, 0]] == [reference_code(x) for x in PROBES]
    assert [int(v) for v in pixels[0, :, 0]] == [0, 10, 188, 255, 255]
    assert pixels[1, 0].tolist() == [0, 0, 255]  # negative -> 0, NaN -> 0, +inf -> 255


def test_png_size_and_gradient(tmp_path):
    h, w = 24, 32
    ramp = np.linspace(0.0, 1.0, w, dtype=np.float32)
    rgb = np.stack([np.tile(ramp, (h, 1)), np.zeros((h, w), np.float32), np.full((h, w), 0.5, np.float32)], -1)
    path = tmp_path / "grad.png"
    png.write_png(film_of(rgb), str(path))
    with Image.open(path) as im:
        assert im.size == (w, h)
    pixels = read_png(path)
    assert [int(v) for v in pixels[5, :, 0]] == [reference_code(float(x)) for x in ramp]
    assert np.all(np.diff(pixels[5, :, 0].astype(int)) >= 0)
    assert np.all(pixels[..., 1] == 0) and np.all(pixels[..., 2] == 188)


def test_exposure_scales_linear(tmp_path):
    base = np.array([[[0.25, 0.05, 0.001]]], np.float32)
    pairs = [(base, 1.0, base * 2), (base, -1.0, base / 2), (base, 2.5, base * 2**2.5)]
    for rgb, stops, equivalent in pairs:
        png.write_png(film_of(rgb), str(tmp_path / "a.png"), exposure=stops)
        png.write_png(film_of(equivalent), str(tmp_path / "b.png"))
        np.testing.assert_array_equal(read_png(tmp_path / "a.png"), read_png(tmp_path / "b.png"))
    png.write_png(film_of(base), str(tmp_path / "c.png"), exposure=1.0)
    assert read_png(tmp_path / "c.png")[0, 0, 0] == reference_code(0.5)


def test_alpha_is_ignored(tmp_path):
    rgb = np.full((2, 3, 3), 0.5, np.float32)
    png.write_png(film_of(rgb, alpha=0.0), str(tmp_path / "a0.png"))
    png.write_png(film_of(rgb, alpha=1.0), str(tmp_path / "a1.png"))
    a0 = read_png(tmp_path / "a0.png")
    np.testing.assert_array_equal(a0, read_png(tmp_path / "a1.png"))
    assert np.all(a0 == reference_code(0.5))


@pytest.mark.parametrize("bad", [math.inf, math.nan, "1", None])
def test_bad_exposure(tmp_path, bad):
    with pytest.raises(SettingsError, match="exposure"):
        png.write_png(film_of(np.zeros((2, 2, 3))), str(tmp_path / "x.png"), exposure=bad)
    assert os.listdir(tmp_path) == []


def test_missing_directory(tmp_path):
    path = tmp_path / "missing" / "x.png"
    with pytest.raises(SettingsError, match="missing/x.png"):
        png.write_png(film_of(np.zeros((2, 2, 3))), str(path))
    assert os.listdir(tmp_path) == []


def test_failure_mid_save_leaves_old_file(tmp_path, monkeypatch):
    path = tmp_path / "x.png"
    png.write_png(film_of(np.full((2, 2, 3), 0.5)), str(path))
    before = path.read_bytes()

    def failing_save(self, fp, format=None, **params):
        with open(fp, "wb") as f:
            f.write(b"\x89PNG partial")
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(Image.Image, "save", failing_save)
    with pytest.raises(OSError, match="simulated"):
        png.write_png(film_of(np.zeros((2, 2, 3))), str(path))
    assert os.listdir(tmp_path) == ["x.png"]
    assert path.read_bytes() == before
