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
