"""First-use compilation made visible: a cold kernel module is announced, loaded, timed.

Warp compiles a module the first time one of its kernels launches on a device, and
keeps the binary in its kernel cache (``wp.config.kernel_cache_dir``) under the
module's hash.  Without a word that first launch looks like a hang (4-20 s per
variant on a small CPU).  ``load_kernels`` is called before a render's first
launch: for each module not yet loaded in this process it checks the cache for the
module's binary; when one is missing it logs "compiling kernels for this scene, first
run only" on the ``warp_rt.compile`` logger, loads (compiles) the module, and logs
the time taken.  The CLI prints that logger on stderr (``install_cli_handler``);
library users see it through ``logging`` at INFO level.

The timings of every load are kept in ``LOAD_TIMES`` (module name, seconds, compiled?)
for ``tools/bench_compile.py``.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Iterable

log = logging.getLogger("warp_rt.compile")

#: (module name, seconds, compiled) of every module loaded through load_kernels in this process.
LOAD_TIMES: list[tuple[str, float, bool]] = []


def _block_dim(module, device) -> int:
    """The block_dim a plain ``wp.launch`` on ``device`` loads the module with (1 on CPU by default)."""
    try:
        from warp._src.context import _resolve_launch_block_dim  # private; the launch's own rule

        return int(_resolve_launch_block_dim(device, None))
    except Exception:  # noqa: BLE001 - older/newer Warp: the module's own default
        return int(module.options.get("block_dim", 256)) if not device.is_cpu else 1


def _is_loaded(module, device, block_dim: int) -> bool:
    exec_ = module.execs.get((device.context, block_dim))
    return exec_ is not None and exec_.module_hash == module.get_module_hash(block_dim)


def _in_cache(module, device, block_dim: int) -> bool:
    """Whether Warp's kernel cache holds this module's binary for ``device``."""
    import warp as wp

    try:
        folder = os.path.join(wp.config.kernel_cache_dir, module.get_module_identifier(block_dim))
        name = module._get_compile_output_name(device, block_dim=block_dim)  # noqa: SLF001 - Warp's file name
        return os.path.exists(os.path.join(folder, name))
    except Exception:  # noqa: BLE001 - cannot tell: treat as cold (a notice too many, never a silent pause)
        return False


def kernels_ready(kernels: Iterable, device: str) -> bool:
    """Whether every module of ``kernels`` is loaded in this process or in Warp's kernel cache (no compile)."""
    import warp as wp

    dev = wp.get_device(device)
    for kernel in kernels:
        module = kernel.module
        bd = _block_dim(module, dev)
        if not (_is_loaded(module, dev, bd) or _in_cache(module, dev, bd)):
            return False
    return True


def compile_workers() -> int:
    """Modules ``load_kernels`` compiles at once: ``$WARP_RT_COMPILE_WORKERS``, else half the CPUs this process
    may use (at most 4, Warp's own ``force_load`` bound); 1 compiles one after the other.

    Half, because on the project's 2-vCPU machine two compiles side by side took as long as one after
    the other (the README's two modules: 16.2 s against 16.2 s) and 21% more CPU (a precompiled header
    per thread); docs/performance-levers.md, section 4."""
    value = os.environ.get("WARP_RT_COMPILE_WORKERS", "").strip()
    if value:
        try:
            return max(1, int(value))
        except ValueError:
            from ..core.errors import SettingsError

            raise SettingsError(f"WARP_RT_COMPILE_WORKERS={value!r}: expected a whole number of threads") from None
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cpus // 2, 4))


def load_kernels(kernels: Iterable, device: str, what: str = "this scene") -> float:
    """Load the modules of ``kernels`` on ``device``, announcing and timing any compilation.

    Modules that must compile are compiled side by side, ``compile_workers()`` at a time (Warp's native
    compile releases the GIL; code generation stays serial under Warp's own lock; one at a time on 2 CPUs).  Returns the
    seconds spent compiling (0.0 when every module was loaded or cached).
    """
    import warp as wp

    dev = wp.get_device(device)
    modules = []
    for kernel in kernels:
        module = kernel.module
        if all(module is not m for m in modules):
            modules.append(module)
    todo = []
    for module in modules:
        bd = _block_dim(module, dev)
        if not _is_loaded(module, dev, bd):
            todo.append((module, bd, not _in_cache(module, dev, bd)))
    cold = [m for m, _, c in todo if c]
    from ..core.startup import end_startup, is_command

    if cold and is_command() and dev.is_cpu:
        from .compile_flags import first_compile_without_pch

        first_compile_without_pch()  # the command compiles one module, or few: the first needs no header
    if cold:
        log.info("compiling kernels for %s on %s (first run only, cached afterwards: %d module%s)...",
                 what, dev, len(cold), "s" if len(cold) > 1 else "")
    start = time.perf_counter()

    def load(job) -> None:
        module, bd, compiling = job
        t0 = time.perf_counter()
        module.load(dev, bd)
        LOAD_TIMES.append((module.name, time.perf_counter() - t0, compiling))

    workers = min(len(cold), compile_workers())
    if workers > 1:  # Warp's native compile releases the GIL: independent modules compile side by side
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="warp_rt-compile") as pool:
            for future in [pool.submit(load, job) for job in todo]:
                future.result()
    else:
        for job in todo:
            load(job)
    spent = time.perf_counter() - start
    if cold:
        log.info("compiled kernels in %.1f s", spent)
    end_startup()  # the kernels are loaded: the command's start-up is over
    return spent if cold else 0.0


class _StderrHandler(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is at the time of the record (tests and tools swap it)."""

    @property
    def stream(self):  # type: ignore[override]
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


def install_cli_handler() -> None:
    """Print the compile notices on stderr as ``warp-rt: ...`` lines (the CLI calls this once)."""
    if getattr(log, "_warp_rt_cli", False):
        return
    handler = _StderrHandler()
    handler.setFormatter(logging.Formatter("warp-rt: %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False
    log._warp_rt_cli = True  # type: ignore[attr-defined]
