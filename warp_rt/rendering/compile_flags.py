"""CPU compiler flags of the camera kernels: Warp's own, with LLVM's inline threshold lowered for path and whitted.

Warp (1.20.1) compiles every CPU module with ``-mllvm=-inline-threshold=9000`` (``wp.config.cpu_compiler_flags``):
LLVM then inlines nearly every call.  In the path camera kernel that is most of its native compile, and
the render does not need it all: at a threshold of 2000, with the hot callees forced inline at any
threshold (the wide BVH's native query, ``traverse.resolve_surface``, the path's ``sample_dims``), the README
render's kernel compiles in 0.63x the CPU time and renders in 0.99x the time, the same image bit for bit
(docs/performance-levers.md, section 4c; with the scene query no longer forced inline, 0.56-0.63x of
main's).  A threshold of 1000 compiles in 0.56-0.62x and renders 1.11x slower; 3000 compiles in 0.71x.

The whitted kernel compiles in 0.68x at 2000 and renders in 1.00x the time (mirror_glass); the reference
kernel gained only 0.96x, and raycast's 2x2-tile twin is a module of its own: those two keep Warp's flags
(:data:`CAMERA_INLINE_THRESHOLD` names the integrators that take a lowered threshold).  ``$WARP_RT_INLINE_THRESHOLD``
sets the threshold of every camera kernel (a whole number), or keeps Warp's flags everywhere (``warp``).
Flags set in ``wp.config.cpu_compiler_flags`` without Warp's inline-threshold option are left alone.
"""

from __future__ import annotations

import os
import re

#: LLVM inline threshold of the camera kernel per integrator (an integrator not named: Warp's flags).
CAMERA_INLINE_THRESHOLD = {"path": 2000, "whitted": 2000}
#: Environment variable: a whole number (every camera kernel's threshold) or ``warp`` (Warp's flags as they are).
INLINE_THRESHOLD_ENV = "WARP_RT_INLINE_THRESHOLD"

_THRESHOLD_FLAG = re.compile(r"-mllvm=-inline-threshold=\d+")


def inline_threshold(integrator: str) -> int | None:
    """The inline threshold of ``integrator``'s camera kernel: ``$WARP_RT_INLINE_THRESHOLD``, else
    :data:`CAMERA_INLINE_THRESHOLD`; None keeps Warp's flags.

    Raises:
        SettingsError: the environment variable is neither a positive whole number nor ``warp``.
    """
    value = os.environ.get(INLINE_THRESHOLD_ENV, "").strip()
    if not value:
        return CAMERA_INLINE_THRESHOLD.get(integrator)
    if value.lower() == "warp":
        return None
    try:
        threshold = int(value)
    except ValueError:
        threshold = 0
    if threshold <= 0:
        from ..core.errors import SettingsError

        raise SettingsError(f"{INLINE_THRESHOLD_ENV}={value!r}: expected a positive whole number or 'warp'")
    return threshold


def cpu_flags_with_threshold(flags: str | None, threshold: int | None) -> str | None:
    """``flags`` with Warp's ``-mllvm=-inline-threshold=N`` set to ``threshold``; None (keep the flags
    as they are) when ``threshold`` is None or ``flags`` has no such option."""
    if threshold is None or flags is None or not _THRESHOLD_FLAG.search(flags):
        return None
    return _THRESHOLD_FLAG.sub(f"-mllvm=-inline-threshold={int(threshold)}", flags)


def camera_module_options(integrator: str) -> dict:
    """The ``module_options`` of ``integrator``'s camera kernel (``@wp.kernel(module="unique")``): the CPU
    compiler flags of :func:`inline_threshold`, or none (Warp's)."""
    import warp as wp

    flags = cpu_flags_with_threshold(wp.config.cpu_compiler_flags, inline_threshold(integrator))
    return {} if flags is None else {"cpu_compiler_flags": flags}


def first_compile_without_pch() -> None:
    """From now on, compile the first CPU module of each thread without a precompiled header (the command's
    policy: ``cli.main`` installs it for ``warp-rt`` itself; a program importing warp_rt keeps Warp's).

    Warp (1.20.1) builds a precompiled header of its native headers per thread before the thread's first
    CPU module, so that later modules skip parsing them; it makes none across processes.  For the first
    module it costs more than it saves: building the header took 1.6-2.9 s here against a parse of ~0.9 s,
    and the README render compiles one module (its compile took 4.7-5.5 s without the header against
    6.1-6.9 s with it).  The thread's second module builds the header and later ones use it, as before.
    The machine code differs only in layout (the headers' declarations come in another order): the 198
    images and AOVs of docs/performance-levers.md's same-images check are bit-identical either way.  Leaves
    Warp as it is where ``warp._src.build.build_cpu`` is not there (another Warp layout).
    """
    import threading

    try:
        import warp._src.build as build
    except ImportError:  # another Warp layout
        return
    original = getattr(build, "build_cpu", None)
    if original is None or getattr(original, "_warp_rt_first_without_pch", False):
        return
    seen = threading.local()

    def build_cpu(*args, use_precompiled_headers: bool = False, pch_dir=None, **kwargs):
        if not getattr(seen, "compiled", False):  # this thread's first module: no header to build
            seen.compiled = True
            use_precompiled_headers, pch_dir = False, None
        return original(*args, use_precompiled_headers=use_precompiled_headers, pch_dir=pch_dir, **kwargs)

    build_cpu._warp_rt_first_without_pch = True  # type: ignore[attr-defined]
    build_cpu.__wrapped__ = original  # type: ignore[attr-defined]
    build.build_cpu = build_cpu
