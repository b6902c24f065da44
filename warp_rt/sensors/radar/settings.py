"""Radar descriptions (:class:`RadarSpec`, from TOML presets) and scan options (:class:`RadarSettings`).

A preset file (``presets/*.toml``; every number carries its source in a comment)::

    name = "my_radar"
    [chirp]      start_frequency_ghz, slope_mhz_per_us, adc_samples, sample_rate_ksps, idle_time_us,
                 adc_start_time_us, ramp_end_time_us, loops_per_frame, frame_rate_hz
    [array]      tx, rx (time-division MIMO: one TX per chirp, in chirp order), and optionally
                 tx_positions_halfwl / rx_positions_halfwl: [[y, z], ...] per antenna in whole half
                 wavelengths (+Y left, +Z up of the sensor frame).  Default: uniform linear arrays along +Y,
                 RX at r, TX at t * rx (an azimuth-only array: elevation 0).  A virtual array with more
                 than one row in z also measures elevation.
    [antenna]    tx_power_dbm, gain_dbi, azimuth_beamwidth_deg, elevation_beamwidth_deg (3 dB, two-way
                 pattern = product of TX and RX Gaussian beams), system_loss_db
    [receiver]   noise_figure_db
    [detection]  false_alarm_rate, cfar_mode (ca | so), cfar_guard_cells, cfar_training_cells, min_range_m, max_range_m
    [rays]       tube_spacing_deg, max_bounces, azimuth_fov_deg, elevation_fov_deg (the field of view: detections
                 outside its azimuths are dropped), illumination_db (the ray grid covers the beams down to
                 this two-way gain, at least the field of view)

Derived figures (:attr:`RadarSpec.range_resolution_m` ...) follow the TI mmWave conventions
(TI SWRA553 "The fundamentals of millimeter wave radar sensors"): complex (IQ) sampling,
bandwidth sampled B = slope * samples / rate, range resolution c / 2B, velocity resolution
lambda / (2 N T_loop) with T_loop = tx * (idle + ramp end).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from ...core.errors import SettingsError
from ...core.preset_files import read_preset_toml

PRESET_DIR = Path(__file__).with_name("presets")
C = 299_792_458.0  # speed of light [m/s]
CFAR_MODES = ("ca", "so")
#: The sections and keys a preset may hold (anything else is reported as a typo).
_KEYS = {
    "chirp": ("start_frequency_ghz", "slope_mhz_per_us", "adc_samples", "sample_rate_ksps", "idle_time_us",
              "adc_start_time_us", "ramp_end_time_us", "loops_per_frame", "frame_rate_hz"),
    "array": ("tx", "rx", "tx_positions_halfwl", "rx_positions_halfwl"),
    "antenna": ("tx_power_dbm", "gain_dbi", "azimuth_beamwidth_deg", "elevation_beamwidth_deg", "system_loss_db"),
    "receiver": ("noise_figure_db",),
    "detection": ("false_alarm_rate", "cfar_mode", "cfar_guard_cells", "cfar_training_cells", "min_range_m", "max_range_m"),
    "rays": ("tube_spacing_deg", "max_bounces", "azimuth_fov_deg", "elevation_fov_deg", "illumination_db"),
}


@dataclass(frozen=True)
class RadarSpec:
    """What an FMCW radar is.  Units as named; see the module docstring for the preset sections."""

    name: str = "radar"
    start_frequency_ghz: float = 77.0
    slope_mhz_per_us: float = 30.0
    adc_samples: int = 256
    sample_rate_ksps: float = 10000.0
    idle_time_us: float = 10.0
    adc_start_time_us: float = 0.0
    ramp_end_time_us: float = 30.0
    loops_per_frame: int = 64
    frame_rate_hz: float = 10.0
    tx: int = 1
    rx: int = 4
    tx_power_dbm: float = 12.0
    gain_dbi: float = 10.0
    azimuth_beamwidth_deg: float = 60.0
    elevation_beamwidth_deg: float = 30.0
    system_loss_db: float = 0.0
    noise_figure_db: float = 14.0
    false_alarm_rate: float = 1.0e-6
    cfar_mode: str = "so"  # "ca": cell averaging; "so": smallest of the range and Doppler means
    cfar_guard_cells: int = 2
    cfar_training_cells: int = 8
    min_range_m: float = 0.0
    max_range_m: float = 100.0
    tube_spacing_deg: float = 0.1
    max_bounces: int = 3
    azimuth_fov_deg: float = 120.0
    elevation_fov_deg: float = 30.0
    illumination_db: float = 0.0  # > 0: rays cover the beams down to this two-way gain below the peak [dB]
    tx_positions_halfwl: tuple = ()  # ((y, z), ...) per TX in chirp order [lambda / 2]; (): (t * rx, 0)
    rx_positions_halfwl: tuple = ()  # ((y, z), ...) per RX [lambda / 2]; (): (r, 0)

    def ray_extent_deg(self) -> tuple[float, float]:
        """Half extents [deg] (azimuth, elevation) of the launched ray grid: the field of view, or farther,
        to where the two-way Gaussian gain is ``illumination_db`` below its peak (a grid cut where the
        beam still shines would radiate from its edge like a physical edge)."""
        x = math.sqrt(max(self.illumination_db, 0.0) * math.log(10.0) / 10.0 / (8.0 * math.log(2.0)))
        return (max(0.5 * self.azimuth_fov_deg, x * self.azimuth_beamwidth_deg),
                max(0.5 * self.elevation_fov_deg, x * self.elevation_beamwidth_deg))

    # ---- derived --------------------------------------------------------------------------------------
    @property
    def wavelength_m(self) -> float:
        """Wavelength at the centre of the sampled sweep [m]."""
        return C / (self.start_frequency_ghz * 1e9 + 0.5 * self.bandwidth_hz
                    + self.slope_hz_per_s * self.adc_start_time_us * 1e-6)

    @property
    def slope_hz_per_s(self) -> float:
        return self.slope_mhz_per_us * 1e12

    @property
    def sample_rate_hz(self) -> float:
        return self.sample_rate_ksps * 1e3

    @property
    def bandwidth_hz(self) -> float:
        """Bandwidth swept while the ADC samples [Hz]."""
        return self.slope_hz_per_s * self.adc_samples / self.sample_rate_hz

    @property
    def range_resolution_m(self) -> float:
        """One range-FFT bin [m]."""
        return C / (2.0 * self.bandwidth_hz)

    @property
    def chirp_period_s(self) -> float:
        return (self.idle_time_us + self.ramp_end_time_us) * 1e-6

    @property
    def loop_period_s(self) -> float:
        """Time between two chirps of the same TX [s] (TDM-MIMO)."""
        return self.tx * self.chirp_period_s

    @property
    def velocity_resolution_mps(self) -> float:
        """One Doppler-FFT bin [m/s]."""
        return self.wavelength_m / (2.0 * self.loops_per_frame * self.loop_period_s)

    @property
    def max_velocity_mps(self) -> float:
        """Unambiguous radial velocity: +-lambda / (4 T_loop) [m/s]."""
        return self.wavelength_m / (4.0 * self.loop_period_s)

    @property
    def max_beat_range_m(self) -> float:
        """The range whose beat frequency is the (complex) sample rate [m]."""
        return C * self.sample_rate_hz / (2.0 * self.slope_hz_per_s)

    @property
    def virtual_antennas(self) -> int:
        return self.tx * self.rx

    def tx_positions(self) -> tuple[tuple[int, int], ...]:
        """(y, z) [lambda / 2] of each TX in chirp order (the preset's, else a line along +Y at rx spacing)."""
        return tuple(self.tx_positions_halfwl) or tuple((t * self.rx, 0) for t in range(self.tx))

    def rx_positions(self) -> tuple[tuple[int, int], ...]:
        """(y, z) [lambda / 2] of each RX (the preset's, else a line along +Y at lambda / 2)."""
        return tuple(self.rx_positions_halfwl) or tuple((r, 0) for r in range(self.rx))

    def virtual_grid(self) -> tuple[list[int], list[int]]:
        """(iy [M], iz [M]): virtual element m = t * rx + r at (iy, iz) half wavelengths from the array's
        lowest, rightmost corner (the sum of its TX's and RX's positions)."""
        ty, ry = self.tx_positions(), self.rx_positions()
        y = [ty[t][0] + ry[r][0] for t in range(self.tx) for r in range(self.rx)]
        z = [ty[t][1] + ry[r][1] for t in range(self.tx) for r in range(self.rx)]
        return [v - min(y) for v in y], [v - min(z) for v in z]

    @property
    def has_elevation(self) -> bool:
        """True when the virtual array has more than one row in z (it measures elevation)."""
        return len(set(self.virtual_grid()[1])) > 1

    @property
    def azimuth_resolution_deg(self) -> float:
        """Rayleigh resolution at boresight of the virtual array's extent along +Y: 2 / N_y rad [deg]."""
        return math.degrees(2.0 / (max(self.virtual_grid()[0]) + 1))

    @property
    def elevation_resolution_deg(self) -> float:
        """As azimuth, along +Z (2 / N_z rad); inf for an azimuth-only array (elevation reported as 0)."""
        return math.degrees(2.0 / (max(self.virtual_grid()[1]) + 1)) if self.has_elevation else math.inf

    def replace(self, **changes) -> RadarSpec:
        return dataclasses.replace(self, **changes)

    def validate(self, where: str = "") -> RadarSpec:
        """SettingsError naming the preset and the field of any impossible value."""
        tag = f"radar preset {where or self.name}"
        positive = ("start_frequency_ghz", "slope_mhz_per_us", "sample_rate_ksps", "ramp_end_time_us", "frame_rate_hz",
                    "azimuth_beamwidth_deg", "elevation_beamwidth_deg", "tube_spacing_deg", "max_range_m",
                    "azimuth_fov_deg", "elevation_fov_deg")
        for name in positive:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise SettingsError(f"{tag}: {name} must be a finite number > 0, got {v!r}")
        for name in ("idle_time_us", "adc_start_time_us", "system_loss_db", "noise_figure_db", "min_range_m",
                     "tx_power_dbm", "gain_dbi", "illumination_db"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise SettingsError(f"{tag}: {name} must be a finite number, got {v!r}")
        for name, low in (("adc_samples", 8), ("loops_per_frame", 2), ("tx", 1), ("rx", 1), ("cfar_guard_cells", 0),
                          ("cfar_training_cells", 1), ("max_bounces", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise SettingsError(f"{tag}: {name} must be an integer >= {low}, got {v!r}")
        if self.cfar_mode not in CFAR_MODES:
            raise SettingsError(f"{tag}: cfar_mode must be one of {', '.join(CFAR_MODES)}, got {self.cfar_mode!r}")
        if not 0.0 < self.false_alarm_rate < 1.0:
            raise SettingsError(f"{tag}: false_alarm_rate must be in (0, 1), got {self.false_alarm_rate!r}")
        if self.adc_start_time_us + self.adc_samples / self.sample_rate_ksps * 1e3 > self.ramp_end_time_us * (1 + 1e-9):
            raise SettingsError(f"{tag}: the ADC samples past the ramp end (adc_start_time_us + adc_samples / "
                                f"sample_rate > ramp_end_time_us)")
        if self.min_range_m >= self.max_range_m:
            raise SettingsError(f"{tag}: min_range_m must be < max_range_m")
        for name, count in (("tx_positions_halfwl", self.tx), ("rx_positions_halfwl", self.rx)):
            v = getattr(self, name)
            ok = isinstance(v, (tuple, list)) and (len(v) == 0 or len(v) == count) and all(
                isinstance(p, (tuple, list)) and len(p) == 2 and all(
                    isinstance(c, int) and not isinstance(c, bool) and abs(c) <= 4096 for c in p) for p in v)
            if not ok:
                raise SettingsError(f"{tag}: {name} must be {count} pairs [y, z] of whole half wavelengths "
                                    f"(integers), got {v!r}")
        return self


def builtin_presets() -> list[str]:
    """Names of the radar presets shipped with warp_rt."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.toml"))


def load_preset(spec: str) -> RadarSpec:
    """A built-in preset name or a .toml path -> RadarSpec.  SettingsError (one line) for anything wrong."""
    path, table = read_preset_toml(spec, PRESET_DIR, "--preset",
                                   f"unknown radar preset (built-in: {', '.join(builtin_presets())})")
    values: dict = {"name": str(table.get("name", path.stem))}
    for key in table:
        if key != "name" and key not in _KEYS:
            raise SettingsError(f"--preset {path}: unknown section [{key}] (known: {', '.join(_KEYS)})")
    for section, keys in _KEYS.items():
        sub = table.get(section, {})
        if not isinstance(sub, dict):
            raise SettingsError(f"--preset {path}: [{section}] must be a table")
        for key, value in sub.items():
            if key not in keys:
                raise SettingsError(f"--preset {path}: unknown key {key} in [{section}] (known: {', '.join(keys)})")
            values[key] = value
    for key in ("tx_positions_halfwl", "rx_positions_halfwl"):  # TOML arrays -> hashable tuples
        if isinstance(values.get(key), list):
            values[key] = tuple(tuple(p) if isinstance(p, list) else p for p in values[key])
    ints = {f.name for f in dataclasses.fields(RadarSpec) if f.type in ("int", int)}
    for key in list(values):
        if key in ints and isinstance(values[key], float) and values[key].is_integer():
            values[key] = int(values[key])
        elif key not in ints and key != "name" and isinstance(values[key], int) and not isinstance(values[key], bool):
            values[key] = float(values[key])
    return RadarSpec(**values).validate(str(path))


#: Omniverse radar attributes read from the sensor prim (OmniSensorGenericRadarWpmDmatAPI; names as the
#: schema's CreateOmniSensorWpmDmat...Attr methods and the ovrtx radar docs spell them): the wavelength
#: [mm] and the trace tree depth (bounces).  Other WpmDmat scan settings have no counterpart here.
OMNI_WAVELENGTH_MM = "omni:sensor:WpmDmat:waveLengthMm"
OMNI_TRACE_DEPTH = "omni:sensor:WpmDmat:traceTreeDepth"


def apply_omni_attributes(spec: RadarSpec, attrs: dict, prim: str) -> RadarSpec:
    """The spec with the prim's Omniverse radar attributes (where authored) applied."""
    changes = {}
    if OMNI_WAVELENGTH_MM in attrs:
        mm = attrs[OMNI_WAVELENGTH_MM]
        if not isinstance(mm, (int, float)) or not math.isfinite(mm) or mm <= 0:
            raise SettingsError(f"--sensor {prim}: {OMNI_WAVELENGTH_MM} must be > 0, got {mm!r}")
        # keep the sweep: move the start so that the centre wavelength is the authored one
        centre = C / (mm * 1e-3)
        changes["start_frequency_ghz"] = (centre - 0.5 * spec.bandwidth_hz
                                          - spec.slope_hz_per_s * spec.adc_start_time_us * 1e-6) / 1e9
    if OMNI_TRACE_DEPTH in attrs:
        depth = attrs[OMNI_TRACE_DEPTH]
        if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
            raise SettingsError(f"--sensor {prim}: {OMNI_TRACE_DEPTH} must be an integer >= 1, got {depth!r}")
        changes["max_bounces"] = int(depth)
    return spec.replace(**changes).validate(prim) if changes else spec


AXES = ("rep103", "camera")


@dataclass(frozen=True)
class RadarSettings:
    """How to scan.  ``validate()`` raises SettingsError naming the option."""

    preset: str | None = "ti_awr1843"  # built-in name or .toml path
    spec: RadarSpec | None = None  # an explicit radar (wins over preset)
    noise: bool = True  # False: no thermal noise (--no-noise); the CFAR threshold uses the expected noise level
    seed: int = 0
    time: float | None = None  # time code of the scan; None: the scene's time
    axes: str = "rep103"  # the prim's local frame: rep103 (+X forward) or camera (-Z forward, +Y up)
    tube_spacing_deg: float | None = None  # overrides of the preset's ray grid
    max_bounces: int | None = None
    threads: int | None = None
    device: str = "cpu"

    def validate(self) -> RadarSettings:
        if self.axes not in AXES:
            raise SettingsError(f"--sensor-axes {self.axes}: expected rep103 or camera")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise SettingsError(f"--seed must be an integer >= 0, got {self.seed!r}")
        if self.time is not None and not math.isfinite(self.time):
            raise SettingsError(f"--time must be finite, got {self.time!r}")
        if self.tube_spacing_deg is not None and not (math.isfinite(self.tube_spacing_deg)
                                                      and self.tube_spacing_deg > 0):
            raise SettingsError(f"--tube-spacing must be > 0 degrees, got {self.tube_spacing_deg!r}")
        if self.max_bounces is not None and (isinstance(self.max_bounces, bool) or self.max_bounces < 1):
            raise SettingsError(f"--bounces must be an integer >= 1, got {self.max_bounces!r}")
        if self.preset is None and self.spec is None:
            raise SettingsError("radar: give a --preset (or a RadarSpec)")
        return self

    def resolve_spec(self, omni_attrs: dict | None = None, prim: str = "") -> RadarSpec:
        """The radar: ``spec``, else the preset; the prim's Omniverse attributes, then the overrides."""
        spec = self.spec.validate() if self.spec is not None else load_preset(self.preset)
        if omni_attrs:
            spec = apply_omni_attributes(spec, omni_attrs, prim)
        changes = {}
        if self.tube_spacing_deg is not None:
            changes["tube_spacing_deg"] = float(self.tube_spacing_deg)
        if self.max_bounces is not None:
            changes["max_bounces"] = int(self.max_bounces)
        return spec.replace(**changes).validate() if changes else spec
