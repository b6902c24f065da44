"""Camera sensor + ISP: EMVA 1288 photon transfer, saturation, CFA orders, demosaicing, presets, seeds."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from warp_rt.core.errors import SettingsError
from warp_rt.core.film import Film
from warp_rt.sensors.camera_sensor import (
    CFA_PATTERNS,
    SensorParams,
    cfa_colour_index,
    expected_electrons,
    load_sensor,
    preset_names,
    raw_from_beauty,
    simulate,
)
from warp_rt.sensors.isp import IspParams, process_linear

#: A test sensor whose dark-noise intercept is large enough to measure: K = 0.5 DN/e-, sigma_d = 20 e-,
#: so K^2 sigma_d^2 + 1/12 = 100.083 DN^2.  One photon per unit beauty (pitch 1 um, 1 photon/um^2, QE 1).
PTC_SENSOR = SensorParams(
    name="ptc", pixel_pitch_um=1.0, photons_per_um2=1.0, quantum_efficiency=1.0, system_gain_dn_per_e=0.5,
    temporal_dark_noise_e=20.0, saturation_capacity_e=30000.0, dark_current_e_per_s=0.0, dsnu_e=5.0, prnu=0.01,
    adc_bits=14, black_level_dn=200.0, cfa="RGGB",
)


def flat(value: float, h: int = 256, w: int = 256) -> np.ndarray:
    beauty = np.ones((h, w, 4), np.float32)
    beauty[..., :3] = value
    return beauty


def test_01_photon_transfer_follows_emva1288():
    """Temporal variance (difference of two frames, fixed pattern cancelled) vs mean above dark, in DN:
    slope K and intercept K^2 sigma_d^2 + 1/12, each within 5 %."""
    levels = [0.0, 500.0, 1000.0, 2000.0, 4000.0, 8000.0]  # mean photo-electrons
    means, variances = [], []
    for i, mu in enumerate(levels):
        a = raw_from_beauty(flat(mu), PTC_SENSOR, seed=2 * i).astype(np.float64)
        b = raw_from_beauty(flat(mu), PTC_SENSOR, seed=2 * i + 1).astype(np.float64)
        means.append(0.5 * (a.mean() + b.mean()))
        variances.append(0.5 * np.var(a - b))
    means = np.array(means)
    above_dark = means - means[0]
    slope, intercept = np.polyfit(above_dark, variances, 1)
    k = PTC_SENSOR.system_gain_dn_per_e
    assert slope == pytest.approx(k, rel=0.05)
    assert intercept == pytest.approx(k**2 * PTC_SENSOR.temporal_dark_noise_e**2 + 1.0 / 12.0, rel=0.05)
    np.testing.assert_allclose(above_dark, k * np.array(levels), rtol=0.01, atol=0.5)  # linearity
    assert means[0] == pytest.approx(PTC_SENSOR.black_level_dn, abs=0.5)


def test_02_saturation_clips():
    """The well clips the charge: above saturation the mean stops growing, no shot noise is left
    (only the readout's K^2 sigma_d^2), and noise off gives exactly K * full well + black level."""
    s = PTC_SENSOR
    full = s.system_gain_dn_per_e * s.saturation_capacity_e + s.black_level_dn
    raw_a = raw_from_beauty(flat(2 * s.saturation_capacity_e), s, seed=1).astype(float)
    raw_b = raw_from_beauty(flat(20 * s.saturation_capacity_e), s, seed=2).astype(float)
    assert raw_a.mean() == pytest.approx(full, abs=0.2) and raw_b.mean() == pytest.approx(full, abs=0.2)
    assert 0.5 * np.var(raw_a - raw_b) == pytest.approx(s.system_gain_dn_per_e**2 * s.temporal_dark_noise_e**2
                                                        + 1 / 12, rel=0.05)
    assert np.all(raw_from_beauty(flat(10 * s.saturation_capacity_e, 8, 8), s, noise=False) == round(full))
    small_adc = dataclasses.replace(s, adc_bits=12)  # K * full well + black = 15200 > 4095: the ADC clips
    assert np.all(raw_from_beauty(flat(1e9, 8, 8), small_adc, seed=1) == 4095)


@pytest.mark.parametrize("cfa", sorted(CFA_PATTERNS))
def test_03_red_patch_only_at_r_sites(cfa):
    sensor = dataclasses.replace(PTC_SENSOR, cfa=cfa, dark_current_e_per_s=50.0)
    beauty = np.zeros((24, 32, 4), np.float32)
    beauty[4:20, 6:26, 0] = 3000.0  # pure red patch
    dark = raw_from_beauty(np.zeros_like(beauty), sensor, exposure_time_s=0.1, noise=False).astype(int)
    raw = raw_from_beauty(beauty, sensor, exposure_time_s=0.1, noise=False).astype(int)
    signal = raw - dark
    red_sites = cfa_colour_index(cfa, 24, 32) == 0
    assert np.all(signal[~red_sites] == 0)
    patch = np.zeros((24, 32), bool)
    patch[4:20, 6:26] = True
    assert np.all(signal[red_sites & patch] == round(0.5 * 3000.0))
    assert np.all(signal[~patch] == 0)


@pytest.mark.parametrize("cfa", sorted(CFA_PATTERNS))
def test_04_cfa_layout_matches_colour_demosaicing(cfa):
    """The site colours agree with colour-demosaicing's own mosaicing_CFA_Bayer (an independent implementation)."""
    from colour_demosaicing import mosaicing_CFA_Bayer

    rng = np.random.default_rng(4)
    beauty = np.ones((6, 8, 4))
    beauty[..., :3] = rng.uniform(0.1, 1.0, (6, 8, 3))
    ours = expected_electrons(beauty, dataclasses.replace(PTC_SENSOR, cfa=cfa))
    np.testing.assert_allclose(ours, mosaicing_CFA_Bayer(beauty[..., :3], cfa), rtol=1e-12)


@pytest.mark.parametrize("method,tolerance", [("bilinear", 0.005), ("malvar2004", 0.01), ("menon2007", 0.03)])
def test_05_demosaic_recovers_a_smooth_image(method, tolerance):
    """A smooth image (period >= 40 px), 16-bit, noise off: demosaiced linear RGB within ``tolerance``
    (max absolute error, 0..1 full scale) of the input away from a 2-pixel border.  Measured: bilinear
    0.0026, Malvar 2004 0.0065, Menon 2007 0.022 -- the channels here vary independently, which the
    gradient-corrected methods (built for correlated channels) handle worse than bilinear."""
    h, w = 64, 96
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    rgb = np.stack([0.5 + 0.3 * np.sin(2 * np.pi * xx / 48.0),
                    0.5 + 0.3 * np.cos(2 * np.pi * yy / 40.0),
                    0.5 + 0.2 * np.sin(2 * np.pi * (xx + yy) / 64.0)], axis=2)
    beauty = np.concatenate([rgb, np.ones((h, w, 1))], axis=2)
    sensor = SensorParams(pixel_pitch_um=1.0, photons_per_um2=1.0, quantum_efficiency=1.0,
                          system_gain_dn_per_e=65535.0 / 100000.0, saturation_capacity_e=100000.0,
                          temporal_dark_noise_e=0.0, adc_bits=16, cfa="GRBG")
    raw = raw_from_beauty(beauty * 100000.0, sensor, noise=False)
    out = process_linear(raw, sensor, IspParams(demosaic=method))
    err = np.abs(out - rgb)[2:-2, 2:-2]
    assert err.max() < tolerance


def test_06_seeded_noise():
    beauty = flat(1000.0, 32, 32)
    a = raw_from_beauty(beauty, PTC_SENSOR, seed=7)
    np.testing.assert_array_equal(a, raw_from_beauty(beauty, PTC_SENSOR, seed=7))
    assert np.any(a != raw_from_beauty(beauty, PTC_SENSOR, seed=8))
    # the fixed pattern belongs to the sensor: the same in every frame, changed only by fpn_seed
    no_temporal = dataclasses.replace(PTC_SENSOR, temporal_dark_noise_e=0.0)
    d1 = raw_from_beauty(np.zeros_like(beauty), no_temporal, seed=1).astype(int)
    d2 = raw_from_beauty(np.zeros_like(beauty), no_temporal, seed=2).astype(int)
    np.testing.assert_array_equal(d1, d2)
    assert d1.std() > 1.0  # DSNU 5 e- * 0.5 DN/e-


def test_07_presets_load_with_sources():
    names = preset_names()
    assert {"sony_imx174", "sony_imx183", "sony_icx625"} <= set(names)
    for name in names:
        sensor, isp = load_sensor(name)
        assert sensor.name == name
        numbers = [f.name for f in dataclasses.fields(SensorParams)
                   if f.name in ("pixel_pitch_um", "quantum_efficiency", "system_gain_dn_per_e",
                                 "temporal_dark_noise_e", "saturation_capacity_e", "dark_current_e_per_s",
                                 "dsnu_e", "prnu", "adc_bits")]
        missing = [n for n in numbers if n not in sensor.source]
        assert not missing, f"{name}: no source for {missing}"


@pytest.mark.parametrize("text,match", [
    ("quantum_efficiency = 1.5\n", "quantum_efficiency"),
    ("adc_bits = 20\n", "adc_bits"),
    ("cfa = 'RGBG'\n", "cfa"),
    ("full_well = 3\n", "unknown sensor field 'full_well'"),
    ("system_gain_dn_per_e = -1.0\n", "system_gain_dn_per_e"),
    ("[isp]\ndemosaic = 'magic'\n", "demosaic"),
    ("[isp]\nccm = [[1, 0], [0, 1]]\n", "ccm"),
    ("name = \n", "not valid TOML"),
    ("black_level_dn = 5000.0\nadc_bits = 12\n", "black_level_dn"),
])
def test_08_bad_presets_are_settings_errors(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SettingsError, match=match) as err:
        load_sensor(str(path))
    assert "bad.toml" in str(err.value)


def test_09_unknown_preset_and_missing_file():
    with pytest.raises(SettingsError, match="no such preset.*sony_imx174"):
        load_sensor("sony_imx999")
    with pytest.raises(SettingsError, match="no such file"):
        load_sensor("/nonexistent/x.toml")


def test_10_user_preset_and_isp_output(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('name = "mine"\ncfa = "BGGR"\nchannel_response = [0.5, 1.0, 0.8]\n'
                    "saturation_capacity_e = 2000.0\nsystem_gain_dn_per_e = 2.0\n"
                    '[isp]\ndemosaic = "bilinear"\ngain = 1.0\n')
    sensor, isp = load_sensor(str(path))
    assert sensor.cfa == "BGGR" and isp.demosaic == "bilinear"
    # grey in, grey out: the default white balance undoes the channel response
    grey = 0.25 * sensor.saturation_capacity_e / (sensor.photons_per_um2 * sensor.pixel_pitch_um**2
                                                 * sensor.quantum_efficiency)
    out = simulate(Film(beauty=flat(grey, 16, 16)), sensor, isp, noise=False)
    assert out.raw.dtype == np.uint16 and out.isp.shape == (16, 16, 3) and out.isp.dtype == np.uint8
    centre = out.isp[4:12, 4:12].astype(int)
    assert np.ptp(centre) <= 1  # channels equal
    assert abs(int(centre.mean()) - 137) <= 1  # sRGB(0.25) = 0.537 -> 137


def test_11_vignetting_cos4():
    sensor = dataclasses.replace(PTC_SENSOR, vignetting=True)
    film = Film(beauty=flat(4000.0, 20, 40), metadata={"cameraWindow": [-1.0, 1.0, -0.5, 0.5]})
    out = simulate(film, sensor, noise=False)
    signal = out.raw.astype(float) - sensor.black_level_dn
    x = -1.0 + (np.arange(40) + 0.5) / 40 * 2.0
    y = 0.5 - (np.arange(20) + 0.5) / 20 * 1.0
    cos4 = 1.0 / (1.0 + x[None, :] ** 2 + y[:, None] ** 2) ** 2
    np.testing.assert_allclose(signal, np.floor(0.5 * 4000.0 * cos4 + 0.5), atol=0.0)
    with pytest.raises(SettingsError, match="vignetting"):
        simulate(Film(beauty=flat(1.0, 4, 4)), sensor)


def test_12_isp_auto_gain_maps_the_log_average_to_middle_grey():
    from warp_rt.core.exposure import log_average_luminance

    sensor = dataclasses.replace(PTC_SENSOR, temporal_dark_noise_e=0.0, dsnu_e=0.0, prnu=0.0, black_level_dn=0.0)
    rng = np.random.default_rng(5)
    beauty = flat(0.0, 32, 32)
    beauty[..., :3] = rng.uniform(50.0, 400.0, (32, 32, 1))  # dim grey: ~1 % of full well
    raw = raw_from_beauty(beauty, sensor, noise=False)
    out = process_linear(raw, sensor, IspParams(demosaic="bilinear", gain="auto"))
    assert log_average_luminance(out) == pytest.approx(0.18, rel=1e-3)
    with pytest.raises(SettingsError, match="gain"):
        IspParams(gain="bright").validate()
