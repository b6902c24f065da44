"""Shutter timing (host side): when each camera sample looks, global and rolling shutters.

Times are time-code offsets from the render time (``Scene.time``), as ``UsdGeomCamera``'s
``shutter:open`` / ``shutter:close`` are.  A camera sample with the uniform ``u`` (the shell's
``DIM_TIME``) at pixel (x, y) looks at

    ``time = open + line * line_time + u * exposure``

where ``line`` is the pixel's scan line in scan order (0 for a global shutter) and ``exposure``
is the per-line exposure (``close - open`` unless a rolling shutter authors ``lineExposure``).
With motion blur off (``--no-motion-blur``) and a rolling shutter, every line looks at the middle of
its exposure; with neither, nothing is timed and the scene is rendered at the render time.

Rolling shutter as Omniverse's ``OmniRtxRollingShutterAPI`` authors it on the camera:
``token omni:rtx:rollingShutter:scanOrder`` (``none``, ``topToBottom``, ``bottomToTop``,
``leftToRight``, ``rightToLeft``), ``double2 omni:rtx:rollingShutter:lineOffset`` and
``double2 omni:rtx:rollingShutter:lineExposure`` (rational seconds, (numerator, denominator)).
Seconds become time codes through the stage's ``timeCodesPerSecond``.  The device copy of
``sample_time`` is ``warp_rt.rendering.motion.device.shutter_time``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .errors import SettingsError


class ScanOrder(IntEnum):
    """Rolling-shutter scan order (0: a global shutter)."""

    NONE = 0
    TOP_TO_BOTTOM = 1
    BOTTOM_TO_TOP = 2
    LEFT_TO_RIGHT = 3
    RIGHT_TO_LEFT = 4


#: omni:rtx:rollingShutter:scanOrder tokens (also the CLI's --rolling-shutter values).
SCAN_TOKENS = {
    "none": ScanOrder.NONE,
    "topToBottom": ScanOrder.TOP_TO_BOTTOM,
    "bottomToTop": ScanOrder.BOTTOM_TO_TOP,
    "leftToRight": ScanOrder.LEFT_TO_RIGHT,
    "rightToLeft": ScanOrder.RIGHT_TO_LEFT,
}

#: The attributes of OmniRtxRollingShutterAPI.
ATTR_SCAN_ORDER = "omni:rtx:rollingShutter:scanOrder"
ATTR_LINE_OFFSET = "omni:rtx:rollingShutter:lineOffset"
ATTR_LINE_EXPOSURE = "omni:rtx:rollingShutter:lineExposure"


def scan_order(token: str, where: str) -> ScanOrder:
    """A scanOrder token -> ScanOrder (SettingsError naming ``where`` otherwise)."""
    if token not in SCAN_TOKENS:
        raise SettingsError(f"{where}: unknown rolling-shutter scan order {token!r} (known: {', '.join(SCAN_TOKENS)})")
    return SCAN_TOKENS[token]


@dataclass(frozen=True)
class CameraShutter:
    """A camera's authored shutter (``warp_rt.usd.motion``); line times in seconds."""

    open: float = 0.0  # shutter:open [time codes from the render time]
    close: float = 0.0  # shutter:close
    scan_order: ScanOrder = ScanOrder.NONE
    line_offset_s: float = 0.0  # seconds from one scan line's start to the next
    line_exposure_s: float | None = None  # seconds each line exposes (None: close - open)


@dataclass(frozen=True)
class Shutter:
    """The shutter of one render, all in time codes from the render time.

    Attributes:
        open, close: the (first line's) exposure interval.
        scan_order: ScanOrder.
        line_time: time from one scan line's start to the next (0: global shutter).
        exposure: how long each line exposes.
        blur: False: each line looks at the middle of its exposure only.
    """

    open: float = 0.0
    close: float = 0.0
    scan_order: ScanOrder = ScanOrder.NONE
    line_time: float = 0.0
    exposure: float = 0.0
    blur: bool = True

    @property
    def rolling(self) -> bool:
        return self.scan_order != ScanOrder.NONE and self.line_time != 0.0

    def lines(self, width: int, height: int) -> int:
        return width if self.scan_order in (ScanOrder.LEFT_TO_RIGHT, ScanOrder.RIGHT_TO_LEFT) else height

    def span(self, width: int, height: int) -> tuple[float, float]:
        """(earliest, latest) time any sample of a width x height image looks at."""
        last = self.open + (self.lines(width, height) - 1) * self.line_time if self.rolling else self.open
        return min(self.open, last), max(self.open, last) + self.exposure


def line_index(order: ScanOrder, x: np.ndarray, y: np.ndarray, width: int, height: int) -> np.ndarray:
    """The scan line (0 = read first) of integer pixels (x, y)."""
    x = np.asarray(x)
    y = np.asarray(y)
    if order == ScanOrder.TOP_TO_BOTTOM:
        return y
    if order == ScanOrder.BOTTOM_TO_TOP:
        return height - 1 - y
    if order == ScanOrder.LEFT_TO_RIGHT:
        return x
    if order == ScanOrder.RIGHT_TO_LEFT:
        return width - 1 - x
    return np.zeros_like(x)


def sample_time(shutter: Shutter, u: np.ndarray, x: np.ndarray, y: np.ndarray, width: int, height: int) -> np.ndarray:
    """Time [time codes from the render time] of samples with uniforms ``u`` at integer pixels (x, y)."""
    u = np.asarray(u, np.float64) if shutter.blur else np.full(np.shape(u), 0.5)
    line = line_index(shutter.scan_order, x, y, width, height) if shutter.rolling else 0
    return shutter.open + line * shutter.line_time + u * shutter.exposure


def resolve_shutter(camera: CameraShutter | None, time_codes_per_second: float, motion_blur: bool | None,
                    rolling_shutter: str | None, line_time: float | None) -> Shutter:
    """The render's Shutter from the camera's authored one and the settings (which win).

    Args:
        camera: the camera's authored shutter (None: nothing authored).
        time_codes_per_second: the stage's.
        motion_blur: settings.motion_blur (None: as authored, i.e. on).
        rolling_shutter: settings.rolling_shutter scan order token (None: as authored).
        line_time: settings.line_time [s] (None: as authored).
    """
    camera = camera or CameraShutter()
    order = camera.scan_order if rolling_shutter is None else scan_order(rolling_shutter, "--rolling-shutter")
    offset_s = camera.line_offset_s if line_time is None else float(line_time)
    tcps = float(time_codes_per_second) if time_codes_per_second > 0 else 24.0
    exposure = camera.close - camera.open
    if order != ScanOrder.NONE and camera.line_exposure_s is not None and camera.line_exposure_s > 0.0:
        exposure = camera.line_exposure_s * tcps
    return Shutter(open=camera.open, close=camera.close, scan_order=order,
                   line_time=offset_s * tcps if order != ScanOrder.NONE else 0.0,
                   exposure=exposure, blur=motion_blur is not False)


def check_line_time(value, where: str) -> float:
    """A line time [s] must be finite and >= 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SettingsError(f"{where} must be a number of seconds, got {value!r}") from None
    if not (math.isfinite(v) and v >= 0.0):
        raise SettingsError(f"{where} must be a finite number of seconds >= 0, got {value!r}")
    return v


def render_shutter(scene, settings, camera_path: str | None) -> Shutter:
    """The Shutter of rendering ``scene`` through the camera ``camera_path`` under ``settings``."""
    motion = getattr(scene, "motion", None)
    authored = motion.shutters.get(camera_path) if motion is not None and camera_path else None
    tcps = motion.time_codes_per_second if motion is not None else 24.0
    return resolve_shutter(authored, tcps, settings.motion_blur, settings.rolling_shutter, settings.line_time)


def motion_features(scene, settings) -> tuple[dict[str, bool], dict[str, str]]:
    """Feature switches ``motion_blur`` / ``rolling_shutter`` (and ``moving_lights``) with their reasons.

    On only when something the camera sees moves over a shutter that is open for a while
    (``close > open``) or rolls: a static scene compiles and renders exactly as without them.
    """
    motion = getattr(scene, "motion", None)
    on: dict[str, bool] = {}
    reasons: dict[str, str] = {}
    if motion is None or settings.motion_blur is False and settings.rolling_shutter in (None, "none"):
        if motion is None or not any(s.scan_order != ScanOrder.NONE for s in motion.shutters.values()):
            return on, reasons
    path = settings.camera or (scene.cameras[0].path if scene.cameras else None)
    shutter = render_shutter(scene, settings, path)
    lights = getattr(motion, "lights", {})
    moving = bool(motion.instances or motion.shapes or motion.prototypes or (path in motion.cameras) or lights)
    if not moving:
        return on, reasons
    what = (f"{len(motion.instances) + len(motion.shapes)} moving object(s), "
            f"{len(motion.prototypes)} deforming mesh(es)"
            + (f", {len(lights)} moving light(s)" if lights else "")
            + (", moving camera" if path in motion.cameras else ""))
    if shutter.blur and shutter.exposure > 0.0:
        on["motion_blur"] = True
        reasons["motion_blur"] = f"{what}, shutter open for {shutter.exposure:g} time codes"
    if shutter.rolling:
        on["rolling_shutter"] = True
        reasons["rolling_shutter"] = (f"{what}, {shutter.scan_order.name.lower()} scan, "
                                      f"{shutter.line_time:g} time codes per line")
    glowing = _moving_emitters(scene, motion)
    if (lights or glowing) and (on.get("motion_blur") or on.get("rolling_shutter")):
        on["moving_lights"] = True
        reasons["moving_lights"] = ", ".join(
            ([f"{len(lights)} light(s) moving over the shutter: " + ", ".join(sorted(lights)[:3])] if lights else [])
            + ([f"{glowing} moving emissive mesh placement(s)"] if glowing else []))
    return on, reasons


def _moving_emitters(scene, motion) -> int:
    """How many moving mesh placements have emissive triangles (their emitter rows are posed per sample)."""
    protos = getattr(scene, "prototypes", ())
    materials = getattr(scene, "materials", ())
    return sum(1 for row in motion.instances if protos[int(scene.instances.prototype[row])].emits(materials))


def add_motion_arguments(parser) -> None:
    """The render command's motion options (registered by warp_rt.cli)."""
    g = parser.add_argument_group("motion")
    g.add_argument("--motion-blur", dest="motion_blur", action="store_true", default=None,
                   help="blur what moves over the camera's shutter:open..shutter:close (default: as authored)")
    g.add_argument("--no-motion-blur", dest="motion_blur", action="store_false",
                   help="no blur: the scene at the render time (with a rolling shutter: each scan line at "
                        "the middle of its exposure)")
    g.add_argument("--rolling-shutter", metavar="ORDER", default=None,
                   help=f"rolling-shutter scan order: {', '.join(SCAN_TOKENS)} (default: the camera's "
                        f"{ATTR_SCAN_ORDER})")
    g.add_argument("--line-time", type=float, default=None, metavar="S",
                   help="rolling shutter: seconds from one scan line's start to the next (default: lineOffset)")


def motion_settings(args) -> dict:
    """RenderSettings keywords from parsed motion options."""
    return {"motion_blur": args.motion_blur, "rolling_shutter": args.rolling_shutter, "line_time": args.line_time}
