"""``warp-rt radar``: scan a stage with a radar prim and write detections (parser and handler).

Registered by warp_rt.cli with ``add_radar_parser(sub)``; the handler is :func:`cmd_radar`.
"""

from __future__ import annotations

import argparse
import os

from ..output.atomic import atomic_write
from ..core.errors import SettingsError
from .lidar import frame_path  # one frame-numbering rule for every sensor command
from .options import add_sensor_options


def add_radar_parser(sub, positive_int) -> argparse.ArgumentParser:
    """Add the ``radar`` subcommand to an argparse subparsers object."""
    from ..sensors.radar.settings import builtin_presets

    rd = sub.add_parser("radar", help="scan a stage with an FMCW radar: PLY detections, range-Doppler maps")
    rd.add_argument("stage", help="USD stage (.usd, .usda, .usdc, .usdz)")
    rd.add_argument("--sensor", required=True, metavar="PRIM", help="the radar prim (any Xform; REP 103 axes)")
    rd.add_argument("--preset", required=True, help=f"{', '.join(builtin_presets())} or a .toml file")
    rd.add_argument("-o", "--output", required=True, help="output .ply (with --frames N: NAME_0000.ply, ...) or "
                    ".mcap (a ROS 2 recording: one PointCloud2 per frame on /<radar>/detections, and TF)")
    rd.add_argument("--frames", type=positive_int, default=1, help="consecutive frames from --time (default 1)")
    rd.add_argument("--time", type=float, default=None, help="time code of the (first) scan (default: the default "
                    "time, everything static)")
    rd.add_argument("--no-noise", action="store_true", help="no thermal noise")
    rd.add_argument("--tube-spacing", type=float, default=None, metavar="DEG", help="override the ray-tube spacing")
    rd.add_argument("--bounces", type=int, default=None, help="override the preset's maximum bounces")
    rd.add_argument("--range-doppler", default=None, metavar="OUT.exr", help="also write the range-Doppler map")
    rd.add_argument("--adc-cube", default=None, metavar="OUT.npy", help="also write the raw ADC cube (complex64)")
    add_sensor_options(rd)  # --seed, --sensor-axes, --ascii, --threads, --device
    return rd


def write_range_doppler(path, result) -> None:
    """The range-Doppler map as a one-channel EXR ``power`` (units of the cell noise power; rows = Doppler
    bins from -v_max, columns = range bins), atomically."""
    import numpy as np
    import OpenEXR

    path = os.fspath(path)
    channels = {"power": np.ascontiguousarray(result.range_doppler[::-1], np.float32)}
    s = result.spec
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, "radar": str(s.name),
              "rangeBin_m": f"{s.range_resolution_m:.6g}", "velocityBin_mps": f"{s.velocity_resolution_mps:.6g}",
              "rows": "top row +v_max - 1 bin ... bottom row -v_max"}
    with atomic_write(path) as tmp:
        try:
            OpenEXR.File(header, channels).write(tmp)
        except OSError as err:
            raise SettingsError(f"cannot write {path}: {err.strerror or err}") from None


def write_cube(path, cube) -> None:
    """The ADC cube as .npy, atomically."""
    import numpy as np

    with atomic_write(path) as tmp, open(tmp, "wb") as f:  # a file object: np.save would append ".npy"
        np.save(f, cube)


def cmd_radar(args) -> int:
    """Scan --frames frames, then write every file (nothing is written when any frame fails)."""
    import time

    from ..usd import load_stage
    from .stage_warnings import print_stage_warnings
    from ..core.default_light import NO_LIGHT_WARNING
    from ..sensors.lidar.output import check_output_path
    from ..sensors.radar import RadarSettings, scan_frame, write_ply

    settings = RadarSettings(preset=args.preset, noise=not args.no_noise, seed=args.seed, time=args.time,
                             axes=args.sensor_axes, tube_spacing_deg=args.tube_spacing, max_bounces=args.bounces,
                             threads=args.threads, device=args.device).validate()
    spec = settings.resolve_spec()  # unknown preset / bad values: fail before loading the stage
    from ..io import output_format

    fmt = output_format("radar", args.output)
    if args.range_doppler:
        check_output_path(args.range_doppler, ".exr", "--range-doppler")
    if args.adc_cube:
        check_output_path(args.adc_cube, ".npy", "--adc-cube")
    start = time.perf_counter()
    results = []
    from dataclasses import replace

    scene = None
    for frame in range(args.frames):
        t = None if args.time is None else args.time + frame * 1.0 / spec.frame_rate_hz * _fps(args.stage)
        if scene is None or t is not None:  # moving objects: the stage at each frame's time
            scene = load_stage(args.stage, time=t, default_light=False)
            scene.warnings.entries.pop(NO_LIGHT_WARNING, None)
            if frame == 0:
                print_stage_warnings(scene)
        results.append(scan_frame(scene, args.sensor, replace(settings, time=t), frame))
    elapsed = time.perf_counter() - start
    if fmt == "mcap":
        record_detections(args.output, results, args.sensor, _fps(args.stage), float(scene.metrics.meters_per_unit))
    for frame, res in enumerate(results):
        comments = (f"warp_rt radar {res.spec.name}", f"stage {args.stage}", f"sensor {args.sensor}",
                    "frame sensor (metres, ROS REP 103 sensor axes)", f"time_code {res.time}")
        if fmt == "ply":
            write_ply(frame_path(args.output, frame, args.frames), res.detections, binary=not args.ascii,
                      comments=comments)
        if args.range_doppler:
            write_range_doppler(frame_path(args.range_doppler, frame, args.frames), res)
        if args.adc_cube:
            write_cube(frame_path(args.adc_cube, frame, args.frames), res.cube)
    total = sum(len(r.detections) for r in results)
    many = args.frames > 1 and fmt != "mcap"
    print(f"wrote {frame_path(args.output, 0, 1 if fmt == 'mcap' else args.frames)}{' ...' if many else ''} "
          f"({args.frames} frame(s), {total} detections, {results[0].spec.name}, {elapsed:.2f} s)")
    return 0


def stamp_seconds(result, frame: int, time_codes_per_second: float) -> float:
    """A frame's stamp on the stage's clock [s]: its time code / timeCodesPerSecond; at the default time
    frame k is stamped k / frame_rate_hz (as the lidar's frames)."""
    import math

    if math.isfinite(result.time):
        return result.time / time_codes_per_second
    return frame / result.spec.frame_rate_hz


def record_detections(path: str, results: list, sensor: str, time_codes_per_second: float,
                      meters_per_unit: float) -> None:
    """RadarResults as one ROS 2 recording: a PointCloud2 of the detections per frame on
    ``/<radar>/detections`` (sensor frame, fields as the PLY's), and the sensor's pose on TF."""
    from ..io import McapRecorder
    from ..io.ros2 import in_metres

    with McapRecorder(path) as rec:
        for frame, res in enumerate(results):
            rec.add_scan(res.detections, stamp_seconds(res, frame, time_codes_per_second), sensor,
                         in_metres(res.sensor_to_world, meters_per_unit), topic="detections")


def _fps(stage_path: str) -> float:
    from ..usd.radar_sensor import RadarStage

    return RadarStage(stage_path).time_codes_per_second
