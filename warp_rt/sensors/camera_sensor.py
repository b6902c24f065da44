"""A camera sensor after the Film: photons -> electrons -> digital numbers on a Bayer mosaic.

The model is the linear camera model of EMVA 1288 (Release 4.0, "Linear" module), pixel by pixel:

    mu_p   = beauty_c * photons_per_um2 * pixel_pitch_um**2 * vignetting        [photons]
    mu_e   = QE * channel_response_c * mu_p * (1 + PRNU map)                    [e-]
    q_e    = min(Poisson(mu_e) + Poisson(dark_current * t_exp), saturation_capacity)  (full well)
    n_e    = q_e + DSNU map + N(0, sigma_d)                                     (readout)
    y      = clip(round(K * n_e + black_level), 0, 2**bits - 1)                 [DN]

``beauty_c`` is the exposure-scaled linear beauty (``Film.beauty``) of the colour the CFA
site filters (R, G or B); ``K`` is the system gain [DN/e-]; ``sigma_d`` the temporal dark
noise [e-]; DSNU [e-] and PRNU [fraction] are fixed patterns drawn once per sensor from
``fpn_seed`` (the same sensor has the same pattern in every frame), the temporal noise from
the render ``seed``.  The temporal variance in DN therefore follows EMVA 1288's
``sigma_y**2 = K**2 sigma_d**2 + K (mu_y - mu_y_dark) + 1/12`` (quantisation).

Noise is drawn on the host with numpy's PCG64 from the seed alone, so the same seed gives
the same raw image whatever the number of render threads.

Presets are TOML files (``warp_rt/sensors/presets/*.toml``, or a user's file) with the
fields of :class:`SensorParams` and a ``[source]`` table naming where each number comes
from; an optional ``[isp]`` table holds :class:`warp_rt.sensors.isp.IspParams` fields.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import SettingsError

#: Bayer 2x2 patterns: name -> colour index (0 R, 1 G, 2 B) at (row, col) = (0,0), (0,1), (1,0), (1,1).
CFA_PATTERNS: dict[str, tuple[int, int, int, int]] = {
    "RGGB": (0, 1, 1, 2),
    "BGGR": (2, 1, 1, 0),
    "GRBG": (1, 0, 2, 1),
    "GBRG": (1, 2, 0, 1),
}

#: Directory of the bundled presets (``--sensor NAME`` looks here).
PRESET_DIR = Path(__file__).resolve().parent / "presets"

#: Largest ADC bit depth (the raw is stored as uint16).
MAX_ADC_BITS = 16

#: Stream ids mixed into the seeds so the temporal noise, fixed pattern and the rest never share draws.
_TEMPORAL_STREAM = 0x5E45
_FPN_STREAM = 0xF1


@dataclass(frozen=True)
class SensorParams:
    """A sensor in EMVA 1288 terms (units in the field names).

    Attributes:
        name: preset name.
        pixel_pitch_um: pixel size [um] (square pixels); area = pitch**2.
        quantum_efficiency: QE, photo-electrons per photon [0, 1].
        system_gain_dn_per_e: overall system gain K [DN/e-].
        temporal_dark_noise_e: sigma_d [e-] (read noise + dark shot noise at short exposure).
        saturation_capacity_e: full well [e-]; electrons clip here.
        dark_current_e_per_s: mean dark signal rate [e-/s] (its shot noise is added).
        dsnu_e: dark signal non-uniformity, std of the per-pixel dark offset [e-].
        prnu: photo-response non-uniformity, std of the per-pixel gain (0.01 = 1 %).
        adc_bits: ADC bit depth (1..16); DN in [0, 2**bits - 1].
        black_level_dn: offset added before quantisation [DN].
        cfa: Bayer order ("RGGB", "BGGR", "GRBG", "GBRG") or "mono".
        channel_response: relative transmission of the R, G, B filters (each multiplies QE).
        photons_per_um2: photons per um**2 of sensor for an exposure-scaled beauty value of 1
            (the radiometric calibration between scene units and photons).
        vignetting: apply natural cos**4 fall-off of the off-axis angle.
        fpn_seed: seed of the fixed-pattern noise (DSNU, PRNU) of this sensor unit.
        source: field name -> where the value comes from.
    """

    name: str = "custom"
    pixel_pitch_um: float = 3.45
    quantum_efficiency: float = 0.7
    system_gain_dn_per_e: float = 0.25
    temporal_dark_noise_e: float = 2.5
    saturation_capacity_e: float = 10000.0
    dark_current_e_per_s: float = 0.0
    dsnu_e: float = 0.0
    prnu: float = 0.0
    adc_bits: int = 12
    black_level_dn: float = 0.0
    cfa: str = "RGGB"
    channel_response: tuple[float, float, float] = (1.0, 1.0, 1.0)
    photons_per_um2: float = 1000.0
    vignetting: bool = False
    fpn_seed: int = 0
    source: dict = field(default_factory=dict, compare=False, hash=False)

    @property
    def max_dn(self) -> int:
        return (1 << self.adc_bits) - 1

    def validate(self, origin: str = "sensor") -> "SensorParams":
        """Raise SettingsError naming ``origin`` and the field for values no sensor can have."""
        positive = ("pixel_pitch_um", "system_gain_dn_per_e", "saturation_capacity_e", "photons_per_um2")
        for name in positive:
            v = getattr(self, name)
            if not _real(v) or not (0.0 < v < math.inf):
                raise SettingsError(f"{origin}: {name} must be a positive number, got {v!r}")
        for name in ("temporal_dark_noise_e", "dark_current_e_per_s", "dsnu_e", "prnu", "black_level_dn"):
            v = getattr(self, name)
            if not _real(v) or not (0.0 <= v < math.inf):
                raise SettingsError(f"{origin}: {name} must be a non-negative number, got {v!r}")
        if not _real(self.quantum_efficiency) or not 0.0 < self.quantum_efficiency <= 1.0:
            raise SettingsError(f"{origin}: quantum_efficiency must be in (0, 1], got {self.quantum_efficiency!r}")
        if not isinstance(self.adc_bits, int) or isinstance(self.adc_bits, bool) or not 1 <= self.adc_bits <= MAX_ADC_BITS:
            raise SettingsError(f"{origin}: adc_bits must be an integer in 1..{MAX_ADC_BITS}, got {self.adc_bits!r}")
        if self.black_level_dn >= self.max_dn:
            raise SettingsError(f"{origin}: black_level_dn {self.black_level_dn:g} leaves no range below "
                                f"2**adc_bits - 1 = {self.max_dn}")
        if self.cfa not in CFA_PATTERNS and self.cfa != "mono":
            raise SettingsError(f"{origin}: cfa must be one of {', '.join(CFA_PATTERNS)} or mono, got {self.cfa!r}")
        resp = self.channel_response
        if (not isinstance(resp, (tuple, list)) or len(resp) != 3
                or not all(_real(v) and 0.0 < v < math.inf for v in resp)):
            raise SettingsError(f"{origin}: channel_response must be three positive numbers, got {resp!r}")
        if not isinstance(self.fpn_seed, int) or isinstance(self.fpn_seed, bool) or self.fpn_seed < 0:
            raise SettingsError(f"{origin}: fpn_seed must be a non-negative integer, got {self.fpn_seed!r}")
        if not isinstance(self.vignetting, bool):
            raise SettingsError(f"{origin}: vignetting must be true or false, got {self.vignetting!r}")
        return dataclasses.replace(self, channel_response=tuple(float(v) for v in resp))


def _real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


# ---------------------------------------------------------------------------
# Presets
# ---------------------------------------------------------------------------


def preset_names() -> list[str]:
    """Names of the bundled presets (``--sensor NAME``)."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.toml"))


def load_sensor(spec: str):
    """A preset name or a TOML file -> (SensorParams, IspParams).

    Raises:
        SettingsError: unknown preset, unreadable or malformed file, unknown or bad fields
            (the message names the file and the field).
    """
    from ..core.preset_files import read_preset_toml
    from .isp import IspParams

    if not isinstance(spec, (str, os.PathLike)):
        raise SettingsError(f"--sensor must be a preset name or a .toml file, got {spec!r}")
    path, data = read_preset_toml(spec, PRESET_DIR, "--sensor",
                                  f"no such preset (presets: {', '.join(preset_names())}; or give a .toml file)")
    return sensor_from_dict(data, str(path)), IspParams.from_dict(data.get("isp", {}), str(path))


def sensor_from_dict(data: dict, origin: str = "sensor") -> SensorParams:
    """SensorParams from a preset's top-level table (``isp`` and ``source`` sub-tables allowed)."""
    names = {f.name for f in dataclasses.fields(SensorParams)}
    values = {}
    for key, value in data.items():
        if key == "isp":
            continue
        if key not in names:
            raise SettingsError(f"{origin}: unknown sensor field {key!r} (known: {', '.join(sorted(names))})")
        if key == "channel_response" and isinstance(value, list):
            value = tuple(value)
        if key in ("pixel_pitch_um", "quantum_efficiency", "system_gain_dn_per_e", "temporal_dark_noise_e",
                    "saturation_capacity_e", "dark_current_e_per_s", "dsnu_e", "prnu", "black_level_dn",
                    "photons_per_um2") and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        values[key] = value
    if "source" in values and not isinstance(values["source"], dict):
        raise SettingsError(f"{origin}: [source] must be a table of field = \"where the number comes from\"")
    return SensorParams(**values).validate(origin)


# ---------------------------------------------------------------------------
# The sensor
# ---------------------------------------------------------------------------


def cfa_colour_index(cfa: str, height: int, width: int) -> np.ndarray:
    """[H, W] int8: the colour (0 R, 1 G, 2 B) each site filters; pattern anchored at pixel (0, 0)."""
    if cfa == "mono":
        return np.full((height, width), 1, np.int8)
    p = CFA_PATTERNS[cfa]
    tile = np.array([[p[0], p[1]], [p[2], p[3]]], np.int8)
    return np.tile(tile, ((height + 1) // 2, (width + 1) // 2))[:height, :width]


def cos4_vignetting(window: tuple[float, float, float, float], width: int, height: int) -> np.ndarray:
    """[H, W] natural vignetting cos**4(theta) of a perspective camera's pixel centres.

    Args:
        window: (xmin, xmax, ymin, ymax) tangents on the z = -1 plane (``CameraModel.window``).
    """
    xmin, xmax, ymin, ymax = window
    x = xmin + (np.arange(width) + 0.5) / width * (xmax - xmin)
    y = ymax - (np.arange(height) + 0.5) / height * (ymax - ymin)
    r2 = x[None, :] ** 2 + y[:, None] ** 2
    return 1.0 / (1.0 + r2) ** 2


def fixed_patterns(sensor: SensorParams, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """(DSNU offsets [e-], PRNU gains - 1) per pixel, [H, W] float64, from ``sensor.fpn_seed``."""
    rng = np.random.Generator(np.random.PCG64([sensor.fpn_seed, _FPN_STREAM, height, width]))
    dsnu = rng.standard_normal((height, width)) * sensor.dsnu_e
    prnu = rng.standard_normal((height, width)) * sensor.prnu
    return dsnu, prnu


def expected_electrons(beauty: np.ndarray, sensor: SensorParams, vignetting: np.ndarray | None = None) -> np.ndarray:
    """[H, W] mean photo-electrons at each CFA site (before PRNU and noise)."""
    rgb = np.asarray(beauty, np.float64)[..., :3]
    h, w = rgb.shape[:2]
    idx = cfa_colour_index(sensor.cfa, h, w)
    if sensor.cfa == "mono":
        signal = rgb @ np.array([0.2126, 0.7152, 0.0722])
        response = 1.0
    else:
        signal = np.take_along_axis(rgb, idx[..., None].astype(np.intp), axis=2)[..., 0]
        response = np.asarray(sensor.channel_response)[idx]
    signal = np.nan_to_num(np.maximum(signal, 0.0), nan=0.0, posinf=np.finfo(np.float32).max)
    photons = signal * sensor.photons_per_um2 * sensor.pixel_pitch_um**2
    if vignetting is not None:
        photons = photons * vignetting
    return sensor.quantum_efficiency * response * photons


def raw_from_beauty(
    beauty: np.ndarray,
    sensor: SensorParams,
    seed: int = 0,
    exposure_time_s: float = 0.0,
    noise: bool = True,
    vignetting: np.ndarray | None = None,
) -> np.ndarray:
    """The raw Bayer mosaic [DN] of an exposure-scaled linear beauty image.

    Args:
        beauty: [H, W, 3 or 4] linear RGB(A) (Film.beauty).
        sensor: validated SensorParams.
        seed: temporal noise seed (same seed, same noise).
        exposure_time_s: integration time for the dark current [s].
        noise: False: the expected value (no shot, read, dark shot or fixed-pattern noise;
            the mean dark signal is kept), still clipped and quantised.
        vignetting: optional [H, W] factor on the photons (see :func:`cos4_vignetting`).

    Returns:
        [H, W] uint16 digital numbers.
    """
    mu_e = expected_electrons(beauty, sensor, vignetting)
    h, w = mu_e.shape
    dark_mean = sensor.dark_current_e_per_s * max(float(exposure_time_s), 0.0)
    if noise:
        dsnu, prnu = fixed_patterns(sensor, h, w)
        rng = np.random.Generator(np.random.PCG64([int(seed), _TEMPORAL_STREAM, h, w]))
        # Poisson in float64 is exact for any mean; clip huge means so numpy's int64 counts cannot overflow
        lam = np.minimum(mu_e * (1.0 + prnu), 4.0 * sensor.saturation_capacity_e + 1e6).clip(0.0)
        electrons = rng.poisson(lam).astype(np.float64)
        if dark_mean > 0.0:
            electrons += rng.poisson(dark_mean, (h, w))
        # the well clips the collected charge; the readout noise rides on top of it (and on the black level)
        electrons = np.minimum(electrons, sensor.saturation_capacity_e)
        electrons += dsnu + rng.standard_normal((h, w)) * sensor.temporal_dark_noise_e
    else:
        electrons = np.minimum(mu_e + dark_mean, sensor.saturation_capacity_e)
    dn = np.floor(sensor.system_gain_dn_per_e * electrons + sensor.black_level_dn + 0.5)
    return np.clip(dn, 0, sensor.max_dn).astype(np.uint16)


@dataclass(eq=False)
class SensorOutput:
    """What the sensor and ISP make of one Film.

    Attributes:
        raw: [H, W] uint16 raw mosaic [DN].
        isp: [H, W, 3] uint8 sRGB image after demosaic, white balance, CCM and tone curve.
        sensor: the parameters used.
    """

    raw: np.ndarray
    isp: np.ndarray
    sensor: SensorParams


def simulate(film, sensor: SensorParams, isp=None, seed: int = 0, noise: bool = True,
             exposure_time_s: float | None = None) -> SensorOutput:
    """Run the sensor and the ISP on any Film (its beauty is taken as exposure-scaled radiance).

    Args:
        film: a warp_rt Film.
        sensor: SensorParams (validated here).
        isp: IspParams (None: defaults).
        seed: temporal noise seed.
        noise: False turns every noise source off.
        exposure_time_s: dark-current integration time; None: the film's ``exposureTime``, else 0.

    Raises:
        SettingsError: vignetting asked for on a film without a perspective ``cameraWindow``.
    """
    from .isp import IspParams, process

    sensor = sensor.validate(sensor.name)
    isp = isp or IspParams()
    beauty = np.asarray(film.beauty)
    h, w = beauty.shape[:2]
    vig = None
    if sensor.vignetting:
        window = film.metadata.get("cameraWindow")
        if window is None or film.metadata.get("projection", "perspective") != "perspective":
            raise SettingsError(f"{sensor.name}: vignetting needs a perspective camera's window in the film metadata")
        vig = cos4_vignetting(tuple(float(v) for v in window), w, h)
    if exposure_time_s is None:
        exposure_time_s = float(film.metadata.get("exposureTime", 0.0))
    raw = raw_from_beauty(beauty, sensor, seed=seed, exposure_time_s=exposure_time_s, noise=noise, vignetting=vig)
    return SensorOutput(raw=raw, isp=process(raw, sensor, isp), sensor=sensor)


def attach(film, output: SensorOutput) -> None:
    """Put the raw mosaic in ``film.aovs['raw']`` (EXR channel ``raw.Y``, DN as float32) and the header."""
    film.aovs["raw"] = output.raw.astype(np.float32)
    film.metadata.update({
        "sensor": output.sensor.name,
        "sensorCfa": output.sensor.cfa,
        "sensorAdcBits": int(output.sensor.adc_bits),
        "sensorBlackLevel": float(output.sensor.black_level_dn),
        "sensorGainDnPerE": float(output.sensor.system_gain_dn_per_e),
    })
    film.isp = output.isp


def render_with_sensor(scene, settings, **kwargs):
    """``warp_rt.render``: the render (warp_rt.rendering.renderer.render), then, when
    ``settings.sensor`` names one, the camera sensor and its ISP after the Film (``film.aovs`` gains
    the raw mosaic and the ISP image, as :func:`attach` adds them).  The preset is read first, so a
    bad one fails before the render."""
    from ..rendering.renderer import render

    sensor = isp = None
    if getattr(settings, "sensor", None) is not None:
        sensor, isp = load_sensor(settings.sensor)
    film = render(scene, settings, **kwargs)
    if sensor is not None:
        attach(film, simulate(film, sensor, isp, seed=settings.seed, noise=settings.sensor_noise))
    return film


def sensor_image_paths(exr_path: str) -> tuple[str, str]:
    """(``OUT.raw.png``, ``OUT.isp.png``) beside ``OUT.exr``."""
    stem, _ = os.path.splitext(os.fspath(exr_path))
    return f"{stem}.raw.png", f"{stem}.isp.png"


def write_sensor_images(film, exr_path: str) -> tuple[str, str]:
    """Write a sensor film's raw mosaic (``film.aovs['raw']``) as a 16-bit greyscale PNG (DN as
    stored, not rescaled) and ``film.isp`` as an 8-bit sRGB PNG, atomically, beside ``exr_path``.

    Raises:
        SettingsError: the film has no sensor output.
    """
    from PIL import Image

    from ..output.atomic import atomic_write

    if "raw" not in film.aovs or film.isp is None:
        raise SettingsError("write_sensor_images: the film has no sensor output (render with a sensor)")
    raw_path, isp_path = sensor_image_paths(exr_path)
    raw = np.asarray(film.aovs["raw"])
    with atomic_write(raw_path) as tmp:
        Image.fromarray(np.ascontiguousarray(np.clip(raw, 0, 65535), dtype=np.uint16)).save(tmp, format="PNG")
    with atomic_write(isp_path) as tmp:
        Image.fromarray(np.ascontiguousarray(film.isp, dtype=np.uint8)).save(tmp, format="PNG")
    return raw_path, isp_path
