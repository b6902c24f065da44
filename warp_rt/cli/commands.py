"""The ``warp-rt`` command: ``render``, ``info``, ``rays``, ``lidar`` (and ``cost``).

User mistakes (bad file, bad option, bad content) print one line
``warp-rt: error: ...`` on stderr and exit with code 2; no traceback, no output file.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from enum import Enum
from typing import NoReturn

from ..core.errors import WarpRtError
from ..core.settings import AOV_NAMES, Integrator, RenderSettings, parse_aov_list
from ..core.stage_options import add_stage_arguments, options_from_args
from .options import add_device_options
from .options import positive_int as _positive_int
from .stage_warnings import print_stage_warnings

EXIT_USAGE = 2
#: Sample cap when a time budget or a target error decides when to stop.
DEFAULT_SPP_CAP = 65536


class _Parser(argparse.ArgumentParser):
    """argparse, but errors are one line (no usage dump) with exit code 2."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"warp-rt: error: {message}\n")


#: Option defaults come from the RenderSettings fields (never restated here).
_DEFAULTS = RenderSettings()


def _subdiv_level(text: str) -> int | None:
    """``--subdiv-level``: "auto" -> None (per mesh, warp_rt.usd.subdiv_lod), else an integer (range checked later)."""
    if text == "auto":
        return None
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer or 'auto', got {text!r}") from None


def setting_default(name: str):
    """RenderSettings' default of field ``name`` as the command line spells it (an enum by its value)."""
    value = getattr(_DEFAULTS, name)
    return value.value if isinstance(value, Enum) else value


def _setting_option(parser, flag: str, name: str, help: str, **kw) -> None:
    """``flag`` sets RenderSettings.<name>: its default, and the help's "(default X)", are the dataclass's."""
    default = setting_default(name)
    shown = f"{default:g}" if isinstance(default, float) else default
    parser.add_argument(flag, dest=name, default=default, help=f"{help} (default {shown})", **kw)


def _integrator_option(parser, help: str) -> None:
    _setting_option(parser, "--integrator", "integrator", help, choices=[i.value for i in Integrator])


def _add_subdiv_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--subdiv-level", type=_subdiv_level, default=None, metavar="N|auto",
        help="refine subdivision surfaces to level N (0: control cages; default auto: per mesh, refined edges "
             "~4 px in the render camera, levels 1..5; see docs/usd.md)",
    )


def _time_or_range(text: str) -> float | tuple[float, ...]:
    """``--time`` of render: a time code, or START:END[:STEP] -> the tuple of time codes of the sequence."""
    parts = text.split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a time code or START:END[:STEP], got {text!r}") from None
    if len(values) == 1:
        return values[0]
    start, end, step = (values + [1.0])[:3] if len(values) in (2, 3) else (0.0, -1.0, 0.0)
    if not (len(values) in (2, 3) and step > 0 and end >= start and all(map(math.isfinite, values))):
        raise argparse.ArgumentTypeError(f"expected START:END[:STEP] with END >= START and STEP > 0, got {text!r}")
    count = int(math.floor((end - start) / step + 1e-9)) + 1
    return tuple(start + k * step for k in range(count))


def _exposure(text: str) -> float | str:
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of stops or 'auto', got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="warp-rt", description="Render USD stages with Warp kernels.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)

    r = sub.add_parser("render", help="render a stage to EXR (beauty + ground-truth AOVs)")
    r.add_argument("stage", help="USD stage (.usd, .usda, .usdc, .usdz)")
    r.add_argument("-o", "--output", required=True,
                   help="output .exr, or .mcap (a ROS 2 recording: Image, CameraInfo, depth, TF; see docs/robotics.md)")
    r.add_argument("--camera", help="camera prim path (default: the first camera, else automatic)")
    r.add_argument("--width", type=_positive_int, help="image width [px] (default: RenderSettings, else 640)")
    r.add_argument("--height", type=_positive_int, help="image height [px] (default: RenderSettings, else 480)")
    r.add_argument(
        "--spp", type=_positive_int, default=None,
        help=f"samples per pixel (default {_DEFAULTS.spp}; with --time-budget/--target-error: the cap, "
             f"default {DEFAULT_SPP_CAP})",
    )
    _integrator_option(r, "light transport (reference: BSDF sampling only, the yardstick)")
    _setting_option(r, "--max-depth", "max_depth", "path segments from the camera, as Mitsuba", type=_positive_int)
    _setting_option(r, "--seed", "seed", "random seed", type=_positive_int)
    r.add_argument("--aov", default="all", help=f"comma list of AOVs, 'all' or 'none' ({', '.join(AOV_NAMES)})")
    r.add_argument("--time", type=_time_or_range, default=None, metavar="T|START:END[:STEP]",
                   help="USD time code (default: the stage's default time); a range renders a sequence "
                        "(time codes START, START+STEP, ... <= END; STEP default 1) into one -o NAME.mcap")
    _add_subdiv_option(r)
    r.add_argument("--png", help="also write an sRGB PNG preview here")
    r.add_argument("--exposure", type=_exposure, default=0.0,
                   help="PNG preview exposure [stops], or 'auto' (log-average luminance to middle grey 0.18)")
    r.add_argument("--float", action="store_true", help="write beauty as float32 instead of half")
    add_device_options(r)
    dof = r.add_mutually_exclusive_group()
    dof.add_argument("--dof", dest="dof", action="store_const", const=True, default=None,
                     help="depth of field from the camera's fStop/focusDistance (default: on when fStop > 0)")
    dof.add_argument("--no-dof", dest="dof", action="store_const", const=False, help="pinhole even when fStop > 0")
    _setting_option(r, "--aperture-blades", "aperture_blades",
                    "depth of field: aperture polygon with this many blades (0: circular)", type=_positive_int)
    r.add_argument("--sensor", default=None, metavar="PRESET|FILE.toml",
                   help="simulate a camera sensor + ISP: writes OUT.raw.png (16-bit raw mosaic, also raw.Y in the "
                        "EXR) and OUT.isp.png; presets: sony_imx174, sony_imx183, sony_icx625")
    r.add_argument("--no-noise", action="store_true", help="with --sensor: no shot, dark, read or fixed-pattern noise")
    r.add_argument("--verbose", action="store_true", help="print the features the scene calls for, and why")
    w = r.add_argument_group("whitted")
    _setting_option(w, "--shadow-samples", "shadow_samples", "shadow rays per area light", type=_positive_int)
    _setting_option(w, "--glossy-samples", "glossy_samples", "GGX rays at a glossy hit", type=_positive_int)
    _setting_option(w, "--min-weight", "min_weight", "skip secondary rays below this weight", type=float)
    _setting_option(w, "--fresnel", "fresnel", "dielectric Fresnel: exact or schlick")
    for effect in ("shadows", "reflection", "refraction", "glossy"):
        w.add_argument(f"--no-{effect}", action="store_true", help=f"switch {effect} off (faster, less accurate)")
    from ..core.shutter import add_motion_arguments

    add_motion_arguments(r)
    p = r.add_argument_group("path")
    _setting_option(p, "--sampler", "sampler", "sobol (Owen-scrambled) or independent")
    p.add_argument("--time-budget", type=float, default=None,
                   help="stop adding samples after SECONDS (every integrator: samples come in passes)")
    p.add_argument("--target-error", type=float, default=None,
                   help="stop at this estimated relative error (every integrator)")
    p.add_argument("--denoise", action="store_true",
                   help="also write an Open Image Denoise layer (denoised.R/G/B; biased; pip install '.[denoise]')")
    p.add_argument("--no-russian-roulette", action="store_true",
                   help="never end paths at random (more deep segments, slightly less noise, same mean)")
    p.add_argument("--keep-partial", action="store_true",
                   help="when interrupted (Ctrl-C, SIGTERM), write the samples finished so far (count in the header)")
    g = r.add_argument_group("large images")
    g.add_argument("--tile", type=_positive_int, default=None, metavar="N",
                   help="render N rows at a time and write a tiled EXR (images larger than memory)")
    g.add_argument("--log-progress", action="store_true",
                   help="print progress lines on stderr (for logs; a terminal gets a progress bar anyway)")

    i = sub.add_parser("info", help="print what a stage holds and what was skipped")
    i.add_argument("stage")
    i.add_argument("--time", type=float, default=None)
    _integrator_option(i, "print the features this integrator compiles for the stage")
    _add_subdiv_option(i)

    y = sub.add_parser("rays", help="record the rays of chosen pixels and show them with the scene in 3D")
    y.add_argument("stage", help="USD stage (.usd, .usda, .usdc, .usdz)")
    y.add_argument("--pixel", nargs=2, type=_positive_int, action="append", default=[], metavar=("X", "Y"),
                   help="a pixel to record (x right, y down from the top-left); repeat for more")
    y.add_argument("--random-pixels", type=_positive_int, default=None, metavar="N",
                   help="also record N pixels drawn at random (with --seed)")
    _integrator_option(y, "light transport, as render")
    _setting_option(y, "--spp", "spp", "samples per pixel", type=_positive_int)
    y.add_argument("--width", type=_positive_int, help="image width [px] (default: RenderSettings, else 640)")
    y.add_argument("--height", type=_positive_int, help="image height [px] (default: RenderSettings, else 480)")
    y.add_argument("--camera", help="camera prim path (default: the first camera, else automatic)")
    _setting_option(y, "--max-depth", "max_depth", "path segments from the camera", type=_positive_int)
    _setting_option(y, "--seed", "seed", "random seed", type=_positive_int)
    y.add_argument("--time", type=float, default=None, help="USD time code (default: the stage's default time)")
    _add_subdiv_option(y)
    add_device_options(y, threads=False)
    y.add_argument("--max-segments", type=_positive_int, default=None,
                   help="segments kept per pixel (default 512 per sample)")
    y.add_argument("--screenshot", help="render the 3D view off screen to this PNG")
    y.add_argument("--save", help="write rays, hits and scene as a VTK MultiBlock (.vtm) for ParaView")
    y.add_argument("--window", nargs=2, type=_positive_int, default=[1024, 768], metavar=("W", "H"),
                   help="size of the 3D view [px] (default 1024 768)")

    c = sub.add_parser("cost", help="measure what accuracy costs in time on a stage: table, plots, advice")
    c.add_argument("stage", help="USD stage (.usd, .usda, .usdc, .usdz)")
    c.add_argument("--camera", help="camera prim path (default: the first camera, else automatic)")
    c.add_argument("--width", type=_positive_int, help="image width [px] (default 64, the stage's aspect)")
    c.add_argument("--height", type=_positive_int, help="image height [px] (default: from the width)")
    c.add_argument("--out", default="cost", help="output folder (default ./cost)")
    c.add_argument("--reference", help="reference EXR (default: render one, path tracing at --reference-spp)")
    c.add_argument("--reference-spp", type=_positive_int, default=1024, help="samples of the rendered reference")
    c.add_argument("--budget", type=float, default=None, help="seconds for the sweep, compiles included (skip what overruns)")
    c.add_argument("--knob", action="append", default=None,
                   help="sweep only this knob (repeat; default all): spp, integrator, shadow_samples, "
                        "glossy_samples, min_weight, russian_roulette, fresnel, tessellation, denoise, effects, dof")
    c.add_argument("--repeats", type=_positive_int, default=3, help="timed renders per configuration (median)")
    c.add_argument("--target-error", type=float, default=None,
                   help="print the cheapest settings whose relative RMSE is at most this")
    c.add_argument("--time-budget", type=float, default=None,
                   help="print the most accurate settings that render in at most SECONDS")
    c.add_argument("--time", type=float, default=None, help="USD time code (default: the stage's default time)")
    _add_subdiv_option(c)
    add_device_options(c)
    for stage_parser in (r, i, y, c):  # --strict, --variant, --load, --purpose, --no-default-light
        add_stage_arguments(stage_parser)

    from .dataset import add_parser as add_dataset_parser

    add_dataset_parser(sub, _positive_int)

    from .lidar import add_lidar_parser

    add_lidar_parser(sub, _positive_int)

    from .radar import add_radar_parser

    add_radar_parser(sub, _positive_int)

    from .warmup import add_parser as add_warmup_parser

    add_warmup_parser(sub)
    return parser


def render_settings(args) -> RenderSettings:
    """The RenderSettings of a parsed ``render`` command line (validated; unset options keep the dataclass's
    defaults)."""
    from ..core.shutter import motion_settings

    budgeted = args.time_budget is not None or args.target_error is not None
    return RenderSettings(
        **motion_settings(args),
        width=args.width,
        height=args.height,
        camera=args.camera,
        spp=args.spp if args.spp is not None else (DEFAULT_SPP_CAP if budgeted else _DEFAULTS.spp),
        integrator=args.integrator,
        max_depth=args.max_depth,
        seed=args.seed,
        aovs=parse_aov_list(args.aov),
        threads=args.threads,
        device=args.device,
        progress=sys.stderr.isatty(),
        shadow_samples=args.shadow_samples,
        glossy_samples=args.glossy_samples,
        min_weight=args.min_weight,
        fresnel=args.fresnel,
        shadows=not args.no_shadows,
        reflection=not args.no_reflection,
        refraction=not args.no_refraction,
        glossy=not args.no_glossy,
        sampler=args.sampler,
        time_budget=args.time_budget,
        target_error=args.target_error,
        russian_roulette=not args.no_russian_roulette,
        keep_partial=args.keep_partial,
        subdiv_level=args.subdiv_level,
        sensor=args.sensor,
        sensor_noise=not args.no_noise,
        dof=args.dof,
        aperture_blades=args.aperture_blades,
        denoise=args.denoise,
    ).validate()


def cmd_render(args) -> int:
    from .. import load_stage, render
    from ..rendering.features import compute_features

    from ..io import output_format

    settings = render_settings(args)
    fmt = output_format("render", args.output)
    if fmt != "exr" and (args.tile is not None or args.keep_partial):
        raise WarpRtError(f"-o {args.output}: --tile and --keep-partial write EXR files only")
    times = args.time if isinstance(args.time, tuple) else (args.time,)
    if len(times) > 1 and fmt != "mcap":
        raise WarpRtError(f"--time {times[0]:g}:{times[-1]:g}: a sequence is written to one -o NAME.mcap")
    if args.tile is not None:
        from ..rendering.tiles import check_tiled_settings

        check_tiled_settings(settings, args.tile, args.png)
    scene = load_stage(args.stage, time=times[0], subdiv_level=settings.subdiv_level,
                       options=options_from_args(args))
    print_stage_warnings(scene)
    if args.verbose:
        for line in compute_features(scene, settings).describe():
            print(f"feature {line}", file=sys.stderr)
    from contextlib import nullcontext

    from ..rendering.interrupt import log_progress

    start = time.perf_counter()
    with log_progress() if args.log_progress else nullcontext():
        if args.tile is not None:
            from ..rendering.tiles import render_tiled

            tiled = render_tiled(scene, settings, args.output, args.tile, half=not args.float)
            if "calibration" in tiled.metadata:
                from ..output.camera_json import write_camera_json

                write_camera_json(tiled.metadata["calibration"], args.output)
            print(f"wrote {args.output} ({tiled.width}x{tiled.height}, {tiled.samples} spp, "
                  f"{time.perf_counter() - start:.2f} s, {tiled.bands} bands of {min(args.tile, tiled.height)} rows)")
            return 0
        film = render(scene, settings)
    elapsed = time.perf_counter() - start
    if fmt == "mcap":
        from ..io import McapRecorder
        from ..io.capture import film_seconds, record_film

        with McapRecorder(args.output) as rec, log_progress() if args.log_progress else nullcontext():
            record_film(rec, film, film_seconds(film, scene.metrics.time_codes_per_second), args.exposure)
            for code in times[1:]:  # a sequence: each time code's stage and render, in turn
                later = load_stage(args.stage, time=code, subdiv_level=settings.subdiv_level,
                                   options=options_from_args(args))
                later_film = render(later, settings)
                record_film(rec, later_film, film_seconds(later_film, later.metrics.time_codes_per_second),
                            args.exposure)
    else:
        from ..output.exr import write_exr

        write_exr(film, args.output, half=not args.float)
    if "calibration" in film.metadata and fmt == "exr":  # OpenCV K, dist_coeffs, world_to_camera (perspective cameras)
        from ..output.camera_json import write_camera_json

        write_camera_json(film.metadata["calibration"], args.output)
    if settings.sensor is not None:
        from ..sensors.camera_sensor import write_sensor_images

        write_sensor_images(film, args.output)
    if args.png:
        from ..output.png import write_png

        write_png(film, args.png, exposure=args.exposure)
    spp = int(film.metadata.get("samplesTaken", settings.spp))
    extra = f", est. error {film.metadata['relativeError']:.2%}" if "relativeError" in film.metadata else ""
    frames = f", {len(times)} frames" if len(times) > 1 else ""
    print(f"wrote {args.output} ({film.width}x{film.height}{frames}, {spp} spp, {elapsed:.2f} s{extra})")
    return 0


def cmd_info(args) -> int:
    from .. import load_stage
    from .info import describe_scene

    scene = load_stage(args.stage, time=args.time, subdiv_level=args.subdiv_level,
                       options=options_from_args(args))
    print(describe_scene(scene, Integrator(getattr(args, "integrator", _DEFAULTS.integrator))))
    return 0


def rays_settings(args) -> RenderSettings:
    """The RenderSettings of a parsed ``rays`` command line (no AOVs; the rest as ``render``'s defaults)."""
    return RenderSettings(
        width=args.width, height=args.height, camera=args.camera, spp=args.spp, integrator=args.integrator,
        max_depth=args.max_depth, seed=args.seed, aovs=(), device=args.device, subdiv_level=args.subdiv_level,
    ).validate()


def cmd_rays(args) -> int:
    from pathlib import Path

    from .. import load_stage
    from ..debug import sample_pixels, save_vtm, show, summary_table, trace_pixels
    from ..debug.view import check_png_path, has_display
    from ..debug.vtk_io import check_vtm_path
    from ..rendering.plan import resolve_resolution

    settings = rays_settings(args)
    if args.screenshot is not None:
        check_png_path(args.screenshot)
    if args.save is not None:
        check_vtm_path(args.save)
    scene = load_stage(args.stage, time=args.time, subdiv_level=settings.subdiv_level,
                       options=options_from_args(args))
    print_stage_warnings(scene)
    pixels = [tuple(p) for p in args.pixel]
    if args.random_pixels is not None:
        width, height = resolve_resolution(scene, settings)
        pixels += sample_pixels(width, height, args.random_pixels, args.seed)
    records = trace_pixels(scene, pixels, settings, max_segments=args.max_segments)
    print(summary_table(records))
    if args.save:
        files = save_vtm(args.save, records, scene)
        print(f"wrote {args.save} ({len(files) - 1} VTK files beside it)")
    screenshot = args.screenshot
    if screenshot is None and not has_display():
        screenshot = f"{Path(args.stage).stem}_rays.png"
        print(f"warp-rt: no display: rendering the 3D view to {screenshot}", file=sys.stderr)
    show(records, scene, screenshot=screenshot, window_size=tuple(args.window))
    if screenshot is not None:
        print(f"wrote {screenshot}")
    return 0


def cmd_cost(args) -> int:
    from .. import load_stage
    from ..cost import advise, study, write_outputs
    from ..cost.equal_time import equal_time_renders
    from ..cost.metrics import require

    require("flip_evaluator")
    require("matplotlib")
    scene = load_stage(args.stage, time=args.time, subdiv_level=args.subdiv_level,
                       options=options_from_args(args))
    print_stage_warnings(scene)
    table = study(scene, camera=args.camera, width=args.width, height=args.height, reference=args.reference,
                  budget=args.budget, knobs=args.knob, repeats=args.repeats, progress=sys.stderr.isatty(),
                  ref_spp=args.reference_spp, threads=args.threads, device=args.device)
    advice = []
    for target, budget in ((args.target_error, None), (None, args.time_budget)):
        if target is None and budget is None:
            continue
        a = advise(table, target_error=target, time_budget=budget)
        asked = f"--target-error {target:g}" if target is not None else f"--time-budget {budget:g}"
        if a is None:
            print(f"{asked}: no configuration of the study meets it (raise the samples or the budget)")
            continue
        advice.append(a)
        print(f"{asked}: {a.reason}")
        print(f"  {a.command}")
    floor = table.reference.get("rel_error")
    if args.target_error is not None and floor is not None and args.target_error < floor:
        print(f"warp-rt: warning: --target-error {args.target_error:g} is below the reference's own noise "
              f"{floor:.3g}: raise --reference-spp", file=sys.stderr)
    written = write_outputs(table, args.out, equal_time=equal_time_renders(table, scene), advice=advice)
    print(f"wrote {', '.join(written.values())} ({len(table)} configurations, {table.width}x{table.height} px; "
          f"times at this size, errors per pixel)")
    return 0


def cmd_lidar(args) -> int:
    from .lidar import cmd_lidar as _cmd

    return _cmd(args)


def cmd_radar(args) -> int:
    from .radar import cmd_radar as _cmd

    return _cmd(args)


def run() -> NoReturn:
    """The ``warp-rt`` console script and ``python -m warp_rt.cli``: :func:`main` on ``sys.argv``, then the
    process ends with its status without the interpreter's teardown (``core.startup.exit_command``)."""
    from ..core import startup

    startup.exit_command(main())


def main(argv: list[str] | None = None) -> int:
    from ..core import startup

    if argv is None:  # the command itself: no garbage collection while it starts (warp_rt.core.startup)
        startup.begin_command()
    try:
        return _main(argv)
    finally:
        startup.end_startup()


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2, already printed)
        return int(exc.code or 0)
    if args.version:
        from ..core import __version__

        print(f"warp-rt {__version__}")
        return 0
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    logging.basicConfig(format="warp-rt: warning: %(message)s", level=logging.WARNING, stream=sys.stderr)
    from ..rendering.interrupt import signals_as_interrupts
    from ..core.library_warnings import captured_library_warnings, warning_context

    if args.command == "dataset":
        from .dataset import cmd_dataset

        handler = cmd_dataset
    else:
        from .warmup import cmd_warmup

        handler = {"render": cmd_render, "info": cmd_info, "rays": cmd_rays, "cost": cmd_cost,
                   "lidar": cmd_lidar, "radar": cmd_radar, "warmup": cmd_warmup}[args.command]
    from ..rendering.compile_notice import install_cli_handler

    install_cli_handler()
    with signals_as_interrupts(), captured_library_warnings(verbose=getattr(args, "verbose", False)) as raw:
        try:
            with warning_context(getattr(args, "stage", None) or args.command):
                return handler(args)
        except WarpRtError as err:
            print(f"warp-rt: error: {err}", file=sys.stderr)
            return EXIT_USAGE
        except (KeyboardInterrupt, Exception) as exc:  # SIGINT or SIGTERM (warp_rt.rendering.interrupt)
            from ..rendering.interrupt import interruption_behind

            stop = interruption_behind(exc)  # the signal's exception, or one a library made of it
            if stop is None:
                raise
            code = _interrupted(args, stop)
            if argv is None:  # the command itself, not a call from Python: end now (see below)
                _exit_now(code, raw)
            return code
        finally:
            for line in raw.summary():
                print(f"warp-rt: warning: {line}", file=sys.stderr)


def _exit_now(code: int, raw) -> None:
    """End an interrupted ``warp-rt`` process without the interpreter's teardown.

    With pxr and Warp loaded, the teardown takes seconds on a busy machine, and an
    interrupted command should be gone within about a second.  Nothing is left to
    clean: the atomic writes have unwound (their temporaries are removed) and the
    warnings are printed here.
    """
    import os

    for line in raw.summary():
        print(f"warp-rt: warning: {line}", file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _interrupted(args, exc: KeyboardInterrupt) -> int:
    """One line for an interrupted command (writing the partial image with --keep-partial); 130 or 143."""
    from ..rendering.interrupt import Interrupted, acknowledge, message

    acknowledge()
    exc = Interrupted.from_exception(exc)
    wrote = None
    if exc.partial is not None and getattr(args, "keep_partial", False):
        try:
            from ..output.exr import write_exr
            from ..output.png import write_png

            write_exr(exc.partial, args.output, half=not args.float)
            if args.png:
                write_png(exc.partial, args.png, exposure=args.exposure)
            wrote = f"wrote {args.output} ({int(exc.partial.metadata['samplesTaken'])} spp)"
        except WarpRtError as err:
            print(f"warp-rt: error: {err}", file=sys.stderr)
    if sys.stderr.isatty():
        print("\r\033[K", end="", file=sys.stderr)  # clear a progress bar left mid-line
    print(message(exc, wrote), file=sys.stderr)
    return exc.exit_code


if __name__ == "__main__":
    sys.exit(main())
