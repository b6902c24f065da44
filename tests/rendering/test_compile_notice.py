"""A cold kernel module is announced before it compiles ("first run only") and timed; a loaded one is silent."""

import logging
import uuid

import warp as wp

from warp_rt.rendering import compile_notice
from warp_rt.rendering.device import init_warp


def _fresh_kernel():
    """A tiny kernel whose module hash no cache holds (a constant unique to this run)."""
    salt = wp.constant(float(uuid.uuid4().int % 1_000_000) + 0.5)

    @wp.kernel(enable_backward=False, module="unique")
    def add_salt(a: wp.array(dtype=float)):
        a[wp.tid()] = a[wp.tid()] + salt

    return add_salt


class _Records(logging.Handler):
    """Collects the compile logger's records (the CLI may have turned its propagation off)."""

    def __init__(self):
        super().__init__(logging.INFO)
        self.records = []

    def emit(self, record):
        self.records.append(record)

    def clear(self):
        self.records = []


def test_cold_module_is_announced_then_silent():
    init_warp()
    kernel = _fresh_kernel()
    caplog = _Records()
    compile_notice.log.addHandler(caplog)
    compile_notice.log.setLevel(logging.INFO)
    before = len(compile_notice.LOAD_TIMES)
    spent = compile_notice.load_kernels([kernel, kernel], "cpu", "the test")
    lines = [r.getMessage() for r in caplog.records if r.name == "warp_rt.compile"]
    assert len(lines) == 2 and "compiling kernels for the test" in lines[0] and "first run only" in lines[0]
    assert lines[1].startswith("compiled kernels in ")
    assert spent > 0.0
    loads = compile_notice.LOAD_TIMES[before:]
    assert len(loads) == 1 and loads[0][2] is True  # one module, compiled
    # loaded now: no notice, nothing loaded again, and the launch works
    caplog.clear()
    assert compile_notice.load_kernels([kernel], "cpu") == 0.0
    assert not [r for r in caplog.records if r.name == "warp_rt.compile"]
    assert len(compile_notice.LOAD_TIMES) == before + 1
    a = wp.zeros(4, dtype=float, device="cpu")
    wp.launch(kernel, dim=4, inputs=[a], device="cpu")
    assert (a.numpy() > 0.4).all()
    compile_notice.log.removeHandler(caplog)


def test_cli_handler_prints_on_stderr(capsys):
    compile_notice.install_cli_handler()
    compile_notice.install_cli_handler()  # idempotent: one handler
    compile_notice.log.info("compiling kernels for x")
    err = capsys.readouterr().err
    assert err.count("warp-rt: compiling kernels for x") == 1


def _record_loads(kernels, calls):
    """Wrap each kernel's module.load to record (thread id, start, end) in ``calls``."""
    import threading
    import time

    for kernel in kernels:
        module, load = kernel.module, kernel.module.load

        def timed(*args, _load=load, **kwargs):
            t0 = time.perf_counter()
            try:
                return _load(*args, **kwargs)
            finally:
                calls.append((threading.get_ident(), t0, time.perf_counter()))

        module.load = timed


def test_cold_modules_compile_side_by_side_and_serially_with_one_worker(monkeypatch):
    import threading

    init_warp()
    monkeypatch.setenv("WARP_RT_COMPILE_WORKERS", "2")
    assert compile_notice.compile_workers() == 2
    kernels, calls = [_fresh_kernel(), _fresh_kernel()], []
    _record_loads(kernels, calls)
    before = len(compile_notice.LOAD_TIMES)
    assert compile_notice.load_kernels(kernels, "cpu", "two modules") > 0.0
    assert len(calls) == 2 and calls[0][0] != calls[1][0]  # two threads ...
    (_, s0, e0), (_, s1, e1) = calls
    assert s0 < e1 and s1 < e0  # ... loading at the same time
    assert [c for _, _, c in compile_notice.LOAD_TIMES[before:]] == [True, True]
    for kernel in kernels:  # both usable
        a = wp.zeros(3, dtype=float, device="cpu")
        wp.launch(kernel, dim=3, inputs=[a], device="cpu")
        assert (a.numpy() > 0.4).all()
    monkeypatch.setenv("WARP_RT_COMPILE_WORKERS", "1")
    kernels, calls = [_fresh_kernel(), _fresh_kernel()], []
    _record_loads(kernels, calls)
    compile_notice.load_kernels(kernels, "cpu", "two modules")
    assert [c[0] for c in calls] == [threading.get_ident()] * 2  # in the caller's thread, one after the other
    assert calls[0][2] <= calls[1][1]


def test_compile_workers_rejects_a_bad_value(monkeypatch):
    import pytest

    from warp_rt.core.errors import SettingsError

    monkeypatch.setenv("WARP_RT_COMPILE_WORKERS", "two")
    with pytest.raises(SettingsError, match="WARP_RT_COMPILE_WORKERS='two'"):
        compile_notice.compile_workers()
    monkeypatch.delenv("WARP_RT_COMPILE_WORKERS")
    import os

    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert compile_notice.compile_workers() == max(1, min(cpus // 2, 4))  # one at a time on 2 CPUs
