"""Options that several commands share, added by one helper each so their flags, defaults and help agree.

``add_device_options`` (--threads, --device) serves every command that launches kernels (render, rays,
cost, warmup, lidar, radar); ``add_sensor_options`` adds what the sensor commands share besides
(--seed, --sensor-axes, --ascii).
"""

from __future__ import annotations

import argparse

from ..core.settings import default_device


def positive_int(text: str) -> int:
    """An integer option value (argparse ``type``); its range is checked by the settings, which name the option."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def add_device_options(parser, threads: bool = True) -> None:
    """``--threads N`` (CPU worker threads; with ``threads``) and ``--device`` (RenderSettings' default:
    ``$WARP_RT_DEVICE``, else cpu; the help names the value in effect)."""
    if threads:
        parser.add_argument("--threads", type=positive_int, default=None,
                            help="CPU worker threads (default: one per core)")
    device = default_device()
    parser.add_argument("--device", dest="device", default=device,
                        help=f"Warp device: cpu or cuda ($WARP_RT_DEVICE, else cpu) (default {device})")


def add_sensor_options(parser) -> None:
    """What every sensor command (lidar, radar) takes besides its own options: ``--seed`` (default 0),
    ``--sensor-axes`` (the prim's local frame), ``--ascii`` (PLY) and the device options."""
    parser.add_argument("--seed", type=positive_int, default=0, help="random seed (default 0)")
    parser.add_argument("--sensor-axes", default="rep103", choices=("rep103", "camera"),
                        help="the prim's local frame: rep103 (+X forward, +Z up; default) or camera (-Z forward, +Y up)")
    parser.add_argument("--ascii", action="store_true", help="write ASCII PLY instead of binary")
    add_device_options(parser)
