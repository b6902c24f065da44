"""Depth cameras: sensor models on top of the pinhole ``distance_to_image_plane`` AOV.

The renderer gives ideal depth (and the normals, albedo and positions needed by the models); a model
turns it into what a structured-light/stereo or time-of-flight camera reports.  Invalid pixels are 0
(``invalid="zero"``, what Kinect / RealSense drivers write) or NaN (``invalid="nan"``); depth is metres
along the camera's optical axis (z-depth), whatever the stage's metersPerUnit.

Structured light / active stereo (:class:`StructuredLight`), after Nguyen, Izadi & Lovell, "Modeling
Kinect Sensor Noise for Improved 3D Reconstruction and Tracking", 3DIMPVT 2012 (Kinect v1):

* axial noise  sigma_z(z, theta) = 0.0012 + 0.0019 (z - 0.4)^2 + 0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2  [m]
  (their eq. 2; the depth-squared growth of triangulation, Khoshelham & Elberink, Sensors 2012),
* lateral noise  sigma_L(theta) = 0.8 + 0.035 theta / (pi/2 - theta)  [px]  (their eq. 1), applied by
  sampling the depth at a pixel displaced by N(0, sigma_L) (nearest pixel),
  theta the angle between the viewing ray and the surface normal;
* invalid where the projector (``baseline_m`` along the camera's +X) cannot see the point (a shadow
  ray from the projector through the whole stage), outside [min_depth_m, max_depth_m] (Kinect v1:
  0.4..4.0 m), at incidence above ``max_incidence_deg``, or where nothing is hit;
* flying pixels: at a depth discontinuity larger than ``flying_threshold_m`` between 4-neighbours, with
  probability ``flying_probability`` a pixel reports a mix a z_near + (1 - a) z_far, a ~ U(0, 1).

Time of flight (:class:`TimeOfFlight`), multipath-free, after the Azure Kinect DK hardware specification
(Microsoft, "Azure Kinect DK hardware specifications", depth camera: random error std <= 17 mm,
systematic error < 11 mm + 0.1 % of distance; NFOV unbinned operating range 0.5..3.86 m):

* range noise  sigma(z) = sigma_m + sigma_per_m * z (defaults: the spec's 17 mm bound, 0),
* invalid outside the operating range, where nothing is hit, and where the returned signal
  rho cos(theta) / z^2 (rho: albedo luminance) is below ``min_signal`` (dark or grazing surfaces at
  range: the "low signal" invalidation of ToF cameras).

Random draws come from one generator seeded by (seed,), in a fixed order: same seed, same image.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..core.errors import SettingsError

#: AOVs the models read.
DEPTH_AOVS = ("distance_to_image_plane", "distance_to_camera", "normals", "albedo", "position")
#: Rec. 709 luminance weights (albedo luminance as the surface's reflectance in the near infrared).
LUMA = np.array([0.2126, 0.7152, 0.0722])
#: Shadow rays from the projector count as blocked when they hit this much (relative) before the point.
SHADOW_TOLERANCE = 1.0e-3


@dataclass(frozen=True)
class StructuredLight:
    """Structured-light / active-stereo depth camera (defaults: Kinect v1, Nguyen et al. 2012)."""

    baseline_m: float = 0.075  # projector offset along the camera's +X [m] (Kinect v1: 7.5 cm, Khoshelham 2012)
    min_depth_m: float = 0.4
    max_depth_m: float = 4.0
    max_incidence_deg: float = 80.0  # beyond: no pattern is decoded (the model is fitted up to ~70-80 deg)
    axial: bool = True
    lateral: bool = True
    flying_threshold_m: float = 0.1
    flying_probability: float = 0.5

    def validate(self) -> "StructuredLight":
        if not (0 <= self.min_depth_m < self.max_depth_m) or not math.isfinite(self.max_depth_m):
            raise SettingsError(f"structured light: need 0 <= min_depth < max_depth, got {self.min_depth_m}, "
                                f"{self.max_depth_m}")
        if not 0.0 <= self.flying_probability <= 1.0:
            raise SettingsError(f"structured light: flying_probability must be in [0, 1], got {self.flying_probability}")
        return self


@dataclass(frozen=True)
class TimeOfFlight:
    """Time-of-flight depth camera, multipath-free (defaults: Azure Kinect DK NFOV unbinned spec)."""

    sigma_m: float = 0.017
    sigma_per_m: float = 0.0
    min_depth_m: float = 0.5
    max_depth_m: float = 3.86
    min_signal: float = 0.0  # rho cos(theta) / z^2 [1/m^2] below which a pixel is invalid (0: never)

    def validate(self) -> "TimeOfFlight":
        if not (0 <= self.min_depth_m < self.max_depth_m) or not math.isfinite(self.max_depth_m):
            raise SettingsError(f"time of flight: need 0 <= min_depth < max_depth, got {self.min_depth_m}, "
                                f"{self.max_depth_m}")
        if self.sigma_m < 0 or self.sigma_per_m < 0 or self.min_signal < 0:
            raise SettingsError("time of flight: sigmas and min_signal must be >= 0")
        return self


@dataclass(frozen=True, eq=False)
class DepthImage:
    """A depth camera frame.

    Attributes:
        depth: [H, W] float32 z-depth [m]; invalid pixels 0 or NaN (``invalid``).
        valid: [H, W] bool.
        ideal: [H, W] float32 the renderer's z-depth [m] (+inf on a miss).
        invalid: "zero" or "nan".
        position: [H, W, 3] float32 world position of each pixel's surface [scene units] (ideal).
        incidence: [H, W] float32 angle between the viewing ray and the surface normal [rad] (ideal).
    """

    depth: np.ndarray
    valid: np.ndarray
    ideal: np.ndarray
    invalid: str
    position: np.ndarray
    incidence: np.ndarray


def axial_sigma_m(z_m: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Nguyen et al. 2012, eq. 2: axial noise [m] at depth z [m] and incidence theta [rad]."""
    z = np.maximum(np.asarray(z_m, np.float64), 1e-6)
    th = np.minimum(np.asarray(theta, np.float64), math.pi / 2 - 1e-3)
    return 0.0012 + 0.0019 * (z - 0.4) ** 2 + 0.0001 / np.sqrt(z) * th ** 2 / (math.pi / 2 - th) ** 2


def lateral_sigma_px(theta: np.ndarray) -> np.ndarray:
    """Nguyen et al. 2012, eq. 1: lateral noise [px] at incidence theta [rad]."""
    th = np.minimum(np.asarray(theta, np.float64), math.pi / 2 - 1e-3)
    return 0.8 + 0.035 * th / (math.pi / 2 - th)


def flying_pixels(depth: np.ndarray, valid: np.ndarray, rng: np.random.Generator, threshold_m: float,
                  probability: float) -> np.ndarray:
    """Depth with mixed (flying) pixels at discontinuities above threshold_m (see the module docstring)."""
    z = np.where(valid, depth, np.nan)
    h, w = z.shape
    pad = np.pad(z, 1, constant_values=np.nan)
    neigh = np.stack([pad[:-2, 1:-1], pad[2:, 1:-1], pad[1:-1, :-2], pad[1:-1, 2:]])
    with np.errstate(invalid="ignore"):
        far = np.nanmax(np.where(np.isfinite(neigh), neigh, -np.inf), axis=0)
        edge = valid & np.isfinite(far) & (far - z > threshold_m)
    u = rng.random((h, w))
    a = rng.random((h, w))
    pick = edge & (u < probability)
    out = depth.copy()
    out[pick] = a[pick] * depth[pick] + (1 - a[pick]) * far[pick]
    return out


def _incidence(film, cam_to_world: np.ndarray) -> np.ndarray:
    """[H, W] angle [rad] between the viewing ray and the surface normal."""
    eye = cam_to_world[:3, 3]
    pos = film.aovs["position"].astype(np.float64)
    v = pos - eye
    v /= np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-30)
    n = film.aovs["normals"].astype(np.float64)
    cos = np.abs(np.sum(v * n, axis=-1))
    return np.arccos(np.clip(cos, 0.0, 1.0))


def _projector_visible(scene, film, cam_to_world: np.ndarray, baseline_scene: float, hit: np.ndarray, device: str,
                       threads: int | None) -> np.ndarray:
    """[H, W] bool: the projector at eye + baseline * camera X sees the pixel's surface point."""
    from ..rendering.raycast_api import cast_rays_prebuilt
    from ..rendering.device_scene import device_scene_for

    proj = cam_to_world[:3, 3] + baseline_scene * cam_to_world[:3, 0]
    pts = film.aovs["position"].astype(np.float64)[hit]
    d = pts - proj
    dist = np.linalg.norm(d, axis=-1)
    ok = dist > 0
    d[ok] /= dist[ok, None]
    res = cast_rays_prebuilt(device_scene_for(scene, device), np.broadcast_to(proj, d.shape).astype(np.float32),
                             d.astype(np.float32), threads)
    visible = res["t"] >= dist * (1.0 - SHADOW_TOLERANCE)
    out = np.zeros(hit.shape, bool)
    out[hit] = visible | ~ok
    return out


def depth_camera(scene, settings, model: StructuredLight | TimeOfFlight, seed: int = 0, noise: bool = True,
                 invalid: str = "zero") -> DepthImage:
    """Render the ideal depth with ``settings`` (a RenderSettings; its AOVs are set here) and apply ``model``.

    ``noise=False`` keeps the deterministic effects (projector shadows, range limits, incidence and signal
    limits) and switches off every random one (axial, lateral, flying pixels, ToF range noise).
    """
    from ..rendering.renderer import render

    check_invalid(invalid)
    model = model.validate()
    film = render(scene, ideal_settings(settings))
    return depth_from_film(scene, film, settings, model, seed, noise, invalid)


def check_invalid(invalid: str) -> None:
    """SettingsError unless ``invalid`` is 'zero' or 'nan'."""
    if invalid not in ("zero", "nan"):
        raise SettingsError(f"depth camera: invalid must be 'zero' or 'nan', got {invalid!r}")


def ideal_settings(settings):
    """The RenderSettings of the ideal depth render: ``settings`` with the depth AOVs, raycast, 1 spp."""
    return settings.replace(aovs=DEPTH_AOVS, integrator="raycast", spp=1)


def depth_from_film(scene, film, settings, model: StructuredLight | TimeOfFlight, seed: int = 0, noise: bool = True,
                    invalid: str = "zero") -> DepthImage:
    """``model`` (validated) applied to ``film``, the render of ``scene`` with ``ideal_settings(settings)``
    (warp_rt.live renders every env's film in one launch and applies the model to each)."""
    mpu = float(scene.metrics.meters_per_unit) or 1.0
    ideal = film.aovs["distance_to_image_plane"].astype(np.float64) * mpu
    cam_to_world = np.asarray(film.metadata["cameraToWorld"], np.float64).T
    hit = np.isfinite(ideal)
    theta = _incidence(film, cam_to_world)
    theta_ideal = theta.astype(np.float32)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed)]))
    z = np.where(hit, ideal, 0.0)
    valid = hit & (z >= model.min_depth_m) & (z <= model.max_depth_m)
    if isinstance(model, StructuredLight):
        valid &= theta <= math.radians(model.max_incidence_deg)
        valid &= _projector_visible(scene, film, cam_to_world, model.baseline_m / mpu, hit, settings.device,
                                    settings.threads)
        if noise and model.lateral:
            h, w = z.shape
            sig = lateral_sigma_px(theta)
            yy, xx = np.mgrid[0:h, 0:w]
            sy = np.clip(np.rint(yy + rng.standard_normal((h, w)) * sig), 0, h - 1).astype(int)
            sx = np.clip(np.rint(xx + rng.standard_normal((h, w)) * sig), 0, w - 1).astype(int)
            z, valid, theta = z[sy, sx], valid[sy, sx], theta[sy, sx]
        if noise and model.axial:
            z = z + rng.standard_normal(z.shape) * axial_sigma_m(z, theta)
        if noise and model.flying_probability > 0:
            z = flying_pixels(z, valid, rng, model.flying_threshold_m, model.flying_probability)
    else:
        if model.min_signal > 0:
            rho = np.clip(film.aovs["albedo"].astype(np.float64) @ LUMA, 0.0, 1.0)
            signal = rho * np.cos(theta) / np.maximum(z, 1e-6) ** 2
            valid &= signal >= model.min_signal
        if noise:
            z = z + rng.standard_normal(z.shape) * (model.sigma_m + model.sigma_per_m * z)
    depth = np.where(valid, z, 0.0 if invalid == "zero" else np.nan).astype(np.float32)
    return DepthImage(depth, valid, np.where(hit, ideal, np.inf).astype(np.float32), invalid,
                      film.aovs["position"].astype(np.float32), theta_ideal)


def write_depth_exr(path, image: DepthImage) -> None:
    """Write a depth frame as a one-channel FLOAT EXR ``Z`` [m] (invalid = 0 or NaN, in the header), atomically."""
    import OpenEXR

    from ..output.atomic import atomic_write

    path = os.fspath(path)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "depthUnits": "m, z-depth along the optical axis", "invalidDepth": image.invalid}
    with atomic_write(path) as tmp:
        try:
            OpenEXR.File(header, {"Z": np.ascontiguousarray(image.depth, np.float32)}).write(tmp)
        except OSError as err:
            raise SettingsError(f"cannot write {path}: {err.strerror or err}") from None
