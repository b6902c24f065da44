"""Device side: @wp.struct tables, @wp.func helpers, and the Scene -> device builder.

Nothing here imports pxr; kernels know nothing of USD.
"""

import os
import sys

import warp as _wp

_wp.config.log_level = _wp.LOG_WARNING  # no banner or per-module compile lines on the user's terminal


def init_warp() -> None:
    """Initialise Warp once, without its banner or the native 'no CUDA driver' line.

    On a machine without a GPU the native library prints a CUDA warning to the
    process's stderr while probing for the driver; it is noise for a CPU render,
    so the file descriptor is muted for the duration of the probe.  Asking for
    a CUDA device that is absent is reported by the renderer itself.
    """
    if _wp._src.context.runtime is not None:
        return
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            _wp.init()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
