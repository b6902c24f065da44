#!/usr/bin/env python
"""Render a USD stage in Mitsuba 3 (the independent reference) and write an EXR.

The stage is loaded by warp_rt's importer (``warp_rt.load_stage``) and handed to
Mitsuba through ``tests/mitsuba_bridge.py``, so the reference sees exactly the
geometry, materials, lights and camera warp_rt renders.  Resolution and camera
are chosen as ``warp-rt`` chooses them (--width/--height, else the stage's
RenderSettings, else 640x480; --camera, else the stage's first camera, else an
automatic one).  The EXR holds the beauty as RGBA (A = pixel coverage) written by
``warp_rt.output.exr.write_exr`` with the camera matrices and settings in the header;
the render rate (camera samples per second, scene loading excluded) is printed.

Usage::

    python tools/mitsuba_reference.py stages/cornell_box.usda -o cornell_ref.exr \\
        --width 256 --height 256 --spp 256 --max-depth 8
    python tools/mitsuba_reference.py stages/primitives.usda -o prim.exr --variant llvm_ad_rgb

Exit code 2 with a one-line message for a bad stage or option.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

import harness
import numpy as np

#: Exit code for user mistakes, as in ``warp-rt``.
EXIT_USAGE = 2


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("stage", help="USD stage (.usd/.usda/.usdc/.usdz)")
    parser.add_argument("-o", "--output", required=True, help="output .exr file")
    parser.add_argument("--width", type=int, default=None, help="image width [pixels]")
    parser.add_argument("--height", type=int, default=None, help="image height [pixels]")
    parser.add_argument("--spp", type=int, default=64, help="samples per pixel (default 64)")
    parser.add_argument("--max-depth", type=int, default=8, help="path segments, 1 = direct view only (default 8)")
    parser.add_argument("--camera", default=None, help="camera prim path (default: the stage's first camera)")
    parser.add_argument("--seed", type=int, default=0, help="Mitsuba sampler seed")
    parser.add_argument("--variant", default=None, help="Mitsuba variant: scalar_rgb (default) or llvm_ad_rgb")
    parser.add_argument("--full-float", action="store_true", help="write the beauty as 32-bit float, not half")
    return parser.parse_args(argv)


def run(args: argparse.Namespace) -> None:
    import warp_rt
    from warp_rt.core.errors import SettingsError, StageError
    from warp_rt.core.film import Film
    from warp_rt.rendering.plan import resolve_resolution, select_camera

    if not args.output.lower().endswith(".exr"):
        raise SettingsError(f"-o {args.output}: the output must be an .exr file")
    if args.variant is not None:
        bridge = harness.tests_module("mitsuba_bridge")  # lives with the tests that validate it
        SUPPORTED_VARIANTS, VARIANT_ENV = bridge.SUPPORTED_VARIANTS, bridge.VARIANT_ENV

        if args.variant not in SUPPORTED_VARIANTS:
            raise SettingsError(f"--variant {args.variant}: supported variants are {', '.join(SUPPORTED_VARIANTS)}")
        os.environ[VARIANT_ENV] = args.variant
    settings = warp_rt.RenderSettings(
        width=args.width, height=args.height, camera=args.camera, spp=args.spp, max_depth=args.max_depth,
        seed=args.seed,
    ).validate()
    scene = warp_rt.load_stage(args.stage)
    width, height = resolve_resolution(scene, settings)
    camera = select_camera(scene, settings, width, height)

    bridge = harness.tests_module("mitsuba_bridge")
    mitsuba_scene_dict, mitsuba_variant = bridge.mitsuba_scene_dict, bridge.mitsuba_variant

    mi = mitsuba_variant()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            scene_dict = mitsuba_scene_dict(scene, camera, width, height, settings.spp, settings.max_depth,
                                            scene.conform_policy)
        except ValueError as err:  # content Mitsuba cannot represent (e.g. an ellipsoid)
            raise StageError(f"{scene.source}: {err}") from None
    for w in caught:
        print(f"mitsuba_reference: warning: {w.message}", file=sys.stderr)
    mscene = mi.load_dict(scene_dict)
    seconds, image = harness.once(lambda: np.array(mi.render(mscene, seed=settings.seed), dtype=np.float32))
    beauty = image[..., :4] if image.shape[-1] >= 4 else np.concatenate([image, np.ones_like(image[..., :1])], -1)

    from warp_rt.core.camera_model import camera_model

    model = camera_model(camera, width, height, scene.conform_policy)
    cam_to_world = np.asarray(model.camera_to_world, np.float64)
    film = Film(
        beauty=np.ascontiguousarray(beauty),
        metadata={
            "worldToCamera": np.linalg.inv(cam_to_world).T.astype(np.float32),
            "cameraToWorld": cam_to_world.T.astype(np.float32),
            "stage": scene.source,
            "camera": camera.path,
            "renderer": f"mitsuba {mi.__version__} {mi.variant()}",
            "integrator": "mitsuba path",
            "spp": float(settings.spp),
            "seed": float(settings.seed),
            "maxDepth": float(settings.max_depth),
        },
    )
    from warp_rt.output.exr import write_exr

    write_exr(film, args.output, half=not args.full_float)
    samples = width * height * settings.spp
    print(f"{args.output}: {width}x{height}, {settings.spp} spp, max depth {settings.max_depth}, "
          f"Mitsuba {mi.variant()}: {seconds:.3f} s, {samples / seconds:.4g} samples/s, "
          f"mean RGB {', '.join(f'{v:.5g}' for v in beauty[..., :3].mean((0, 1)))}")


def main(argv: list[str] | None = None) -> int:
    from warp_rt.core.errors import WarpRtError

    args = parse_args(argv)
    try:
        run(args)
    except WarpRtError as err:
        print(f"mitsuba_reference: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except ImportError as err:
        print(f"mitsuba_reference: error: {err} (pip install mitsuba)", file=sys.stderr)
        return EXIT_USAGE
    return 0


if __name__ == "__main__":
    sys.exit(main())
