"""``warp-rt lidar``: scan a stage with a lidar prim and write point clouds (parser and handler).

Registered by warp_rt.cli with ``add_lidar_parser(sub)``; the handler is :func:`cmd_lidar`.
"""

from __future__ import annotations

import argparse
import os

from ..core.errors import SettingsError
from ..sensors.lidar.returns import RETURN_MODES
from .options import add_sensor_options

GENERIC = "generic"


def add_lidar_parser(sub, positive_int) -> argparse.ArgumentParser:
    """Add the ``lidar`` subcommand to an argparse subparsers object."""
    ld = sub.add_parser("lidar", help="scan a stage with a lidar: PLY point clouds, range images, a 3D view")
    ld.add_argument("stage", help="USD stage (.usd, .usda, .usdc, .usdz)")
    ld.add_argument("--sensor", required=True, metavar="PRIM",
                    help="the lidar prim (any Xform; omni:sensor:Core attributes are read without --preset)")
    ld.add_argument("--preset", default=None,
                    help="velodyne_vlp16, ouster_os1_32, ouster_os1_128, livox_rosette, isaac_grid, isaac_pinhole, "
                         "generic (with --channels/--vfov/--hres/--rate) or a .toml file")
    ld.add_argument("-o", "--output", required=True,
                    help="output .ply (with --frames N: NAME_0000.ply, ...), .bin (KITTI velodyne, as .ply) or "
                         ".mcap (a ROS 2 recording: one PointCloud2 per frame, and TF)")
    ld.add_argument("--frames", type=positive_int, default=1, help="consecutive scans from --time (default 1)")
    ld.add_argument("--time", type=float, default=None,
                    help="time code of the first scan's start (default: the default time, sensor static)")
    ld.add_argument("--returns", default="strongest", choices=RETURN_MODES, help="reported echoes (default strongest)")
    ld.add_argument("--no-noise", action="store_true", help="no range noise, angular jitter or random dropout")
    ld.add_argument("--radial-velocity", action="store_true",
                    help="FMCW lidar: add each point's radial velocity [m/s] (PLY property radial_velocity)")
    ld.add_argument("--no-intensity", action="store_true", help="skip the intensity model (intensity = 0)")
    ld.add_argument("--frame", default="sensor", choices=("sensor", "world"), help="point coordinates (default sensor)")
    ld.add_argument("--min-range", type=float, default=None, help="override the preset's minimum range [m]")
    ld.add_argument("--max-range", type=float, default=None, help="override the preset's maximum range [m]")
    ld.add_argument("--sub-rays", type=int, default=None, metavar="RINGS",
                    help="divergence sub-ray rings (0: one ray per beam; 1: 7 rays; 2: 19 rays)")
    g = ld.add_argument_group("generic rotating lidar (--preset generic)")
    g.add_argument("--channels", type=int, default=None, help="number of beams")
    g.add_argument("--vfov", nargs=2, type=float, default=None, metavar=("LOW", "HIGH"),
                   help="vertical field of view [deg] (default -15 15)")
    g.add_argument("--hres", type=float, default=None, help="horizontal resolution [deg] (default 0.2)")
    g.add_argument("--rate", type=float, default=None, help="rotation rate [Hz] (default 10)")
    ld.add_argument("--object-slices", type=positive_int, default=1, metavar="K",
                    help="moving objects: re-read the stage at K times per scan (default 1: at each scan's start)")
    ld.add_argument("--range-image", default=None, metavar="OUT.exr", help="also write the organized range image")
    ld.add_argument("--screenshot", default=None, metavar="OUT.png", help="render a 3D view of cloud + scene")
    ld.add_argument("--color", default="intensity", choices=("intensity", "ring", "label", "range"),
                    help="point colours of the view (default intensity)")
    add_sensor_options(ld)  # --seed, --sensor-axes, --ascii, --threads, --device
    return ld


def frame_path(path: str, frame: int, frames: int) -> str:
    """``cloud.ply`` for one frame; ``cloud_0003.ply`` for frame 3 of several."""
    if frames == 1:
        return path
    stem, ext = os.path.splitext(path)
    return f"{stem}_{frame:04d}{ext}"


def record_scans(path: str, results: list, sensor: str, frame: str, meters_per_unit: float) -> None:
    """Write ScanResults as one ROS 2 recording: a PointCloud2 per scan (stamped at its start), and TF."""
    from ..io import McapRecorder
    from ..io.ros2 import WORLD_FRAME, in_metres

    with McapRecorder(path) as rec:
        for result in results:
            rec.add_scan(result.points, result.stamp_seconds, sensor, in_metres(result.sensor_to_world, meters_per_unit),
                         frame_id=WORLD_FRAME if frame == "world" else None)


def _settings(args):
    from ..sensors.lidar import LidarSettings
    from ..sensors.lidar.presets import generic_spec

    generic_opts = [args.channels, args.vfov, args.hres, args.rate]
    spec = None
    preset = args.preset
    if preset == GENERIC:
        if args.channels is None:
            raise SettingsError("--preset generic needs --channels N (and optionally --vfov, --hres, --rate)")
        spec = generic_spec(args.channels, tuple(args.vfov or (-15.0, 15.0)), args.hres or 0.2, args.rate or 10.0)
        preset = None
    elif any(v is not None for v in generic_opts):
        raise SettingsError("--channels/--vfov/--hres/--rate only apply to --preset generic")
    if args.sub_rays is not None and args.sub_rays < 0:
        raise SettingsError(f"--sub-rays must be >= 0, got {args.sub_rays}")
    return LidarSettings(
        preset=preset, spec=spec, returns=args.returns, noise=not args.no_noise, intensity=not args.no_intensity,
        seed=args.seed, frame=args.frame, axes=args.sensor_axes, time=args.time, min_range_m=args.min_range,
        max_range_m=args.max_range, sub_ray_rings=args.sub_rays, object_slices=args.object_slices, threads=args.threads, device=args.device,
        radial_velocity=args.radial_velocity,
    ).validate()


def cmd_lidar(args) -> int:
    """Scan --frames revolutions, then write every file (nothing is written when any frame fails)."""
    import time

    from ..usd import load_stage
    from ..sensors.lidar import resolve_spec, scan_frame, write_ply, write_range_image
    from ..sensors.lidar.output import check_output_path

    settings = _settings(args)
    if settings.spec is not None or settings.preset is not None:
        resolve_spec(settings)  # unknown preset / bad values: fail before loading the stage
    from ..io import output_format

    fmt = output_format("lidar", args.output)
    if args.range_image:
        check_output_path(args.range_image, ".exr", "--range-image")
    if args.screenshot:
        check_output_path(args.screenshot, ".png", "--screenshot")
    from ..sensors.lidar import frame_start_time
    from .stage_warnings import print_stage_warnings

    results = []
    start = time.perf_counter()
    from ..core.default_light import NO_LIGHT_WARNING

    first_scene = scene = load_stage(args.stage, time=args.time, default_light=False)  # a lidar needs no light
    scene.warnings.entries.pop(NO_LIGHT_WARNING, None)  # (nor a warning that the stage has none)
    print_stage_warnings(scene)
    for frame in range(args.frames):
        if frame > 0 and args.time is not None:  # moving objects: the stage at each frame's start time
            scene = load_stage(args.stage, time=frame_start_time(first_scene, args.sensor, settings, frame),
                               default_light=False)
        results.append(scan_frame(scene, args.sensor, settings, frame))
    elapsed = time.perf_counter() - start
    if fmt == "mcap":
        record_scans(args.output, results, args.sensor, settings.frame, float(scene.metrics.meters_per_unit))
    for frame, result in enumerate(results):
        comments = (f"warp_rt lidar {result.spec.name}", f"stage {args.stage}", f"sensor {args.sensor}",
                    f"frame {settings.frame} (metres, ROS REP 103 sensor axes)", f"start_time_code {result.start_time}")
        if fmt == "ply":
            write_ply(frame_path(args.output, frame, args.frames), result.points, binary=not args.ascii,
                      comments=comments)
        elif fmt == "kitti":
            from ..io.kitti import write_velodyne

            write_velodyne(frame_path(args.output, frame, args.frames), result.points)
        if args.range_image:
            write_range_image(frame_path(args.range_image, frame, args.frames), result)
    total = sum(len(r.points) for r in results)
    many = args.frames > 1 and fmt != "mcap"
    print(f"wrote {frame_path(args.output, 0, 1 if fmt == 'mcap' else args.frames)}{' ...' if many else ''} "
          f"({args.frames} frame(s), {total} points, {results[0].spec.name}, {elapsed:.2f} s)")
    if args.screenshot:
        from ..sensors.lidar.view import show_cloud

        show_cloud(scene, results[-1], screenshot=args.screenshot, color_by=args.color)
        print(f"wrote {args.screenshot}")
    return 0
