"""Render settings: one frozen dataclass, validated once, never re-parsed."""

from __future__ import annotations

import dataclasses
import difflib
import numbers
import os
from dataclasses import dataclass, field
from enum import Enum

from .errors import SettingsError


class Integrator(str, Enum):
    RAYCAST = "raycast"
    WHITTED = "whitted"
    PATH = "path"
    REFERENCE = "reference"  # brute-force path tracing, BSDF sampling only (the known-answer yardstick)


#: Ground-truth AOVs: name -> (EXR channel suffixes, numpy dtype of the Film array).
AOV_CHANNELS: dict[str, tuple[tuple[str, ...], str]] = {
    "distance_to_image_plane": (("Z",), "float32"),
    "distance_to_camera": (("Z",), "float32"),
    "normals": (("X", "Y", "Z"), "float32"),
    "albedo": (("R", "G", "B"), "float32"),
    "position": (("X", "Y", "Z"), "float32"),
    "instance_id": (("I",), "uint32"),
    "semantic_id": (("I",), "uint32"),
    "variance": (("Y",), "float32"),  # variance of the pixel's mean luminance (its squared std. error)
    "occlusion": (("Y",), "float32"),  # UsdPreviewSurface occlusion input at the hit (1 on a miss); opt-in
}
#: AOVs produced only when asked for by name (not part of ``--aov all``).
OPT_IN_AOVS = ("variance", "occlusion")
#: The ground-truth AOVs (``--aov all``); the path integrator adds ``variance`` on its own.
AOV_NAMES: tuple[str, ...] = tuple(name for name in AOV_CHANNELS if name not in OPT_IN_AOVS)

#: Integrators that are implemented; the others answer with a clear message.
IMPLEMENTED_INTEGRATORS = frozenset({Integrator.RAYCAST, Integrator.WHITTED, Integrator.PATH, Integrator.REFERENCE})


class Sampler(str, Enum):
    SOBOL = "sobol"  # Owen-scrambled Sobol (Burley 2020) for the camera and the first bounces
    INDEPENDENT = "independent"  # a hash per (pixel, sample, dimension)


class FresnelMode(str, Enum):
    EXACT = "exact"  # unpolarised dielectric Fresnel equations
    SCHLICK = "schlick"  # Schlick's approximation (cheaper, less accurate at grazing angles)


@dataclass(frozen=True)
class RenderSettings:
    """What to render and how.  ``validate()`` raises SettingsError naming the option."""

    width: int | None = None  # pixels; None: stage RenderSettings, else 640
    height: int | None = None  # pixels; None: stage RenderSettings, else 480
    camera: str | None = None  # camera prim path; None: first camera, else automatic
    spp: int = 1  # samples per pixel
    integrator: Integrator = Integrator.RAYCAST
    max_depth: int = 8  # path segments from the camera (Mitsuba's max_depth); 1 = direct view only
    seed: int = 0  # random seed; same seed, same image
    aovs: tuple[str, ...] = AOV_NAMES  # ground-truth AOVs to produce (beauty is always produced)
    threads: int | None = None  # CPU worker threads; None: one per core
    device: str = field(default_factory=lambda: default_device())  # Warp device: "cpu" or "cuda[:N]"
    shadow_samples: int = 4  # whitted: rays per area light (and per emitter set) per hit
    glossy_samples: int = 4  # whitted: GGX rays at a camera-ray hit on a glossy surface (1 deeper; at most 12 used)
    min_weight: float = 1.0e-3  # whitted: secondary rays weaker than this are not traced
    fresnel: FresnelMode = FresnelMode.EXACT  # dielectric Fresnel for reflection/refraction weights
    shadows: bool = True  # --no-shadows turns shadow rays off (lights never occluded)
    reflection: bool = True  # --no-reflection: no mirror or glossy reflection rays
    refraction: bool = True  # --no-refraction: transparent surfaces are treated as opaque
    glossy: bool = True  # --no-glossy: glossy surfaces get no GGX rays (highlights only)
    sampler: Sampler = Sampler.SOBOL  # path: random number sequence
    russian_roulette: bool = True  # path: end weak paths after RR_DEPTH segments (--no-russian-roulette)
    time_budget: float | None = None  # stop adding samples after this many seconds
    target_error: float | None = None  # stop when the estimated relative error falls below this
    progress: bool = False  # show a progress bar for renders longer than a second
    keep_partial: bool = False  # any integrator: when interrupted, keep the finished samples (Interrupted.partial)
    dof: bool | None = None  # depth of field: None as the camera authors (fStop > 0), False: pinhole (--no-dof)
    aperture_blades: int = 0  # depth of field: 0 = circular aperture, >= 3 = a regular polygon of that many blades
    sensor: str | None = None  # camera sensor preset name or TOML file (warp_rt.sensors.camera_sensor); None: none
    sensor_noise: bool = True  # with a sensor: photon shot, dark, read and fixed-pattern noise (--no-noise: off)
    subdiv_level: int | None = None  # load: subdivision level (None/"auto": per mesh from the projected size, 0: cages)
    denoise: bool = False  # add an Open Image Denoise layer (denoised.R/G/B; biased) to the noisy beauty
    motion_blur: bool | None = None  # None: as the stage authors (shutter:open/close); False: --no-motion-blur
    rolling_shutter: str | None = None  # scan order token (topToBottom, ...); None: as the camera authors
    line_time: float | None = None  # rolling shutter: seconds between scan line starts; None: as authored

    def __new__(cls, *args, **kwargs):
        """Refuse unknown option names (and too many positional ones) with a SettingsError naming them,
        instead of the TypeError of the generated __init__; the values are checked by validate()."""
        names = [f.name for f in dataclasses.fields(cls)]
        if len(args) > len(names):
            raise SettingsError(f"RenderSettings takes at most {len(names)} options, got {len(args)} positional ones")
        for key in kwargs:
            if key not in names:
                close = difflib.get_close_matches(key, names, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise SettingsError(f"unknown render option {key!r}{hint}")
        return super().__new__(cls)

    def replace(self, **changes) -> "RenderSettings":
        return dataclasses.replace(self, **changes)

    def validate(self) -> "RenderSettings":
        for name in ("width", "height"):
            value = getattr(self, name)
            if value is not None and (not _is_int(value) or value <= 0):
                raise SettingsError(f"--{name} must be a positive integer, got {value!r}")
        if self.camera is not None and not isinstance(self.camera, str):
            raise SettingsError(f"--camera must be a prim path (str), got {self.camera!r}")
        if not isinstance(self.device, str):
            raise SettingsError(f"--device must be a device name such as 'cpu' or 'cuda:0', got {self.device!r}")
        if isinstance(self.aovs, str):
            raise SettingsError(f"--aov: aovs must be a tuple of AOV names, got the string {self.aovs!r}")
        if not _is_int(self.spp) or self.spp <= 0:
            raise SettingsError(f"--spp must be a positive integer, got {self.spp!r}")
        if not _is_int(self.max_depth) or self.max_depth <= 0:
            raise SettingsError(f"--max-depth must be a positive integer, got {self.max_depth!r}")
        if self.threads is not None and (not _is_int(self.threads) or self.threads <= 0):
            raise SettingsError(f"--threads must be a positive integer, got {self.threads!r}")
        if not _is_int(self.seed) or self.seed < 0:
            raise SettingsError(f"--seed must be a non-negative integer, got {self.seed!r}")
        try:
            integrator = Integrator(self.integrator)
        except ValueError:
            choices = ", ".join(i.value for i in Integrator)
            raise SettingsError(f"--integrator must be one of {choices}, got {self.integrator!r}") from None
        if integrator not in IMPLEMENTED_INTEGRATORS:
            available = ", ".join(sorted(i.value for i in IMPLEMENTED_INTEGRATORS))
            raise SettingsError(f"--integrator {integrator.value} is not implemented yet (available: {available})")
        for name in ("shadow_samples", "glossy_samples"):
            value = getattr(self, name)
            if not _is_int(value) or value <= 0:
                raise SettingsError(f"--{name.replace('_', '-')} must be a positive integer, got {value!r}")
        if not (_is_number(self.min_weight) and 0.0 <= self.min_weight < 1.0):
            raise SettingsError(f"--min-weight must be in [0, 1), got {self.min_weight!r}")
        try:
            fresnel = FresnelMode(self.fresnel)
        except ValueError:
            raise SettingsError(f"--fresnel must be exact or schlick, got {self.fresnel!r}") from None
        try:
            sampler = Sampler(self.sampler)
        except ValueError:
            raise SettingsError(f"--sampler must be sobol or independent, got {self.sampler!r}") from None
        for name in ("time_budget", "target_error"):
            value = getattr(self, name)
            if value is not None and not (_is_number(value) and 0 < value < float("inf")):
                raise SettingsError(f"--{name.replace('_', '-')} must be a positive number, got {value!r}")
        if self.dof is not None and not isinstance(self.dof, bool):
            raise SettingsError(f"--dof/--no-dof: dof must be None, True or False, got {self.dof!r}")
        if not _is_int(self.aperture_blades) or not (self.aperture_blades == 0 or 3 <= self.aperture_blades <= 64):
            raise SettingsError(f"--aperture-blades must be 0 (circular) or 3..64, got {self.aperture_blades!r}")
        if self.sensor is not None and not isinstance(self.sensor, str):
            raise SettingsError(f"--sensor must be a preset name or a .toml path, got {self.sensor!r}")
        if not isinstance(self.sensor_noise, bool):
            raise SettingsError(f"--no-noise: sensor_noise must be True or False, got {self.sensor_noise!r}")
        check_subdiv_level(self.subdiv_level)
        if not isinstance(self.denoise, bool):
            raise SettingsError(f"--denoise must be True or False, got {self.denoise!r}")
        if self.motion_blur not in (None, True, False):
            raise SettingsError(f"--motion-blur must be True, False or None, got {self.motion_blur!r}")
        if self.rolling_shutter is not None:
            from .shutter import scan_order

            scan_order(self.rolling_shutter, "--rolling-shutter")
        if self.line_time is not None:
            from .shutter import check_line_time

            check_line_time(self.line_time, "--line-time")
        unknown = [a for a in self.aovs if a not in AOV_CHANNELS]
        if unknown:
            raise SettingsError(f"--aov: unknown AOV {unknown[0]!r} (known: {', '.join(AOV_NAMES)})")
        aovs = tuple(dict.fromkeys(self.aovs))
        if integrator == Integrator.PATH and "variance" not in aovs:
            aovs = aovs + ("variance",)  # the other integrators give it when asked (--aov variance)
        return self.replace(
            integrator=integrator, fresnel=fresnel, sampler=sampler, aovs=aovs
        )


#: Largest ``--subdiv-level`` (faces grow 4x per level).
MAX_SUBDIV_LEVEL = 8


def check_subdiv_level(level) -> int | None:
    """``--subdiv-level``: None or "auto" (-> None: per mesh from the projected size, warp_rt.usd.subdiv_lod)
    or an integer in 0..MAX_SUBDIV_LEVEL (SettingsError naming the option)."""
    if level is None or level == "auto":
        return None
    integral = isinstance(level, numbers.Integral) and not isinstance(level, bool)  # numpy ints too
    if not integral or not 0 <= int(level) <= MAX_SUBDIV_LEVEL:
        raise SettingsError(f"--subdiv-level must be an integer in 0..{MAX_SUBDIV_LEVEL} or 'auto', got {level!r}")
    return int(level)
def default_device() -> str:
    """The Warp device renders use unless told: ``$WARP_RT_DEVICE`` (e.g. ``cuda``), else ``cpu``."""
    return os.environ.get("WARP_RT_DEVICE", "").strip() or "cpu"


def _is_int(value) -> bool:
    """An integer option value (bool is not one, although Python counts it as an int)."""
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value) -> bool:
    """A real number option value (not a bool)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def parse_aov_list(text: str) -> tuple[str, ...]:
    """Parse a comma list of AOV names (``--aov``); 'all' and 'none' are accepted."""
    text = text.strip()
    if text == "all":
        return AOV_NAMES
    if text in ("", "none"):
        return ()
    return tuple(part.strip() for part in text.split(",") if part.strip())
