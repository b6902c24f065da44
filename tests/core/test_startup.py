"""The command's start-up pauses CPython's cyclic collector and resumes it once the kernels are loaded
(warp_rt.core.startup): only for the command itself, never for a program that calls ``cli.main(argv)``."""

from __future__ import annotations

import gc
import subprocess
import sys

import pytest

from warp_rt.cli import commands as cli
from warp_rt.core import startup
from paths import REPO

CORNELL = str(REPO / "stages" / "cornell_box.usda")


@pytest.fixture
def collector_restored():
    enabled = gc.isenabled()
    yield
    startup.end_startup()
    gc.enable() if enabled else gc.disable()


def test_pause_then_end_resumes_and_freezes(collector_restored):
    startup.pause_collection()
    assert not gc.isenabled()
    frozen = gc.get_freeze_count()
    marker = [object()]  # alive across the end of start-up: moved to the permanent generation
    startup.end_startup()
    assert gc.isenabled()
    assert gc.get_freeze_count() > frozen
    del marker
    gc.unfreeze()  # the test process keeps its usual generations
    startup.end_startup()  # a second end is a no-op
    assert gc.isenabled()


def test_pause_leaves_a_disabled_collector_alone(collector_restored):
    gc.disable()
    startup.pause_collection()
    startup.end_startup()
    assert not gc.isenabled()  # the program had turned it off: it stays off


def test_main_called_from_python_does_not_touch_the_collector(collector_restored, tmp_path):
    frozen = gc.get_freeze_count()
    assert cli.main(["info", CORNELL]) == 0
    assert gc.isenabled()
    assert gc.get_freeze_count() == frozen


@pytest.mark.subprocess
def test_the_command_ends_with_the_collector_running():
    code = ("import gc, sys; from warp_rt import cli; sys.argv = ['warp-rt', 'info', sys.argv[1]]; "
            "rc = cli.main(); print('GC', gc.isenabled(), gc.get_freeze_count() > 0, rc)")
    out = subprocess.run([sys.executable, "-c", code, CORNELL], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "GC True True 0"


def test_loading_kernels_ends_the_start_up(collector_restored, warp_cpu):
    import warp as wp

    from warp_rt.rendering.compile_notice import load_kernels

    @wp.kernel
    def _startup_probe(a: wp.array(dtype=float)):
        a[wp.tid()] = 1.0

    startup.pause_collection()
    load_kernels([_startup_probe], "cpu", "the start-up test")
    assert gc.isenabled()
    gc.unfreeze()


def test_the_first_launch_ends_the_start_up(collector_restored, warp_cpu):
    """A command whose kernels load on their first launch (the lidar's) resumes collection there."""
    import numpy as np
    import warp as wp

    from warp_rt.rendering.parallel import launch_ranges

    @wp.kernel
    def _startup_fill(start: int, a: wp.array(dtype=float)):
        a[start + wp.tid()] = 2.0

    out = wp.zeros(10, dtype=float, device="cpu")
    startup.pause_collection()
    launch_ranges(_startup_fill, 10, lambda start: [start, out], "cpu", threads=2, min_size=4)
    assert gc.isenabled()
    gc.unfreeze()
    assert np.all(out.numpy() == 2.0)
