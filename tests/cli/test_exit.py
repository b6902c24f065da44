"""The ``warp-rt`` process ends without Python's teardown (warp_rt.core.startup.exit_command): the exit status,
the atexit callbacks and the flushed output are kept; a running non-daemon thread or ``$WARP_RT_FULL_EXIT``
gets the full exit."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from paths import REPO

CORNELL = str(REPO / "stages" / "cornell_box.usda")

#: A child that registers an atexit callback and a callback of the interpreter's own shutdown,
#: optionally starts a non-daemon thread that finishes after run() is called, then runs the command.
CHILD = r"""
import atexit, sys, threading, time
atexit.register(lambda: print("atexit ran", flush=True))
# run by the interpreter's own shutdown (threading._shutdown, where concurrent.futures joins its workers), never
# by atexit: it tells the full exit from the short one
threading._register_atexit(lambda: print("teardown ran", flush=True))
if sys.argv[1] == "thread":
    threading.Thread(target=lambda: (time.sleep(1.0), print("thread finished", flush=True))).start()
sys.argv = ["warp-rt"] + sys.argv[2:]
print("partial line without newline", end="")
from warp_rt.cli import run
run()
"""


def _child(mode: str, *argv: str, full: bool = False) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("WARP_RT_FULL_EXIT", None)
    if full:
        env["WARP_RT_FULL_EXIT"] = "1"
    return subprocess.run([sys.executable, "-c", CHILD, mode, *argv], capture_output=True, text=True, env=env,
                          timeout=300)


pytestmark = pytest.mark.subprocess


def test_the_command_skips_the_teardown_and_keeps_status_atexit_and_output():
    done = _child("plain", "info", CORNELL)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("partial line without newline")  # unflushed output is flushed
    assert "atexit ran" in done.stdout
    assert "teardown ran" not in done.stdout  # os._exit: no module teardown
    assert "cornell_box" in done.stdout  # the command's own report


def test_a_user_mistake_keeps_its_exit_status():
    done = _child("plain", "render", str(REPO / "no_such_stage.usda"), "-o", "x.exr")
    assert done.returncode == 2
    assert "no_such_stage.usda" in done.stderr
    assert "atexit ran" in done.stdout


def test_a_running_thread_gets_the_full_exit():
    done = _child("thread", "--version")  # returns at once: the thread is still sleeping
    assert done.returncode == 0, done.stderr
    assert "thread finished" in done.stdout  # joined, not killed
    assert "warp-rt " in done.stdout and "teardown ran" in done.stdout


def test_full_exit_variable():
    done = _child("plain", "--version", full=True)
    assert done.returncode == 0, done.stderr
    assert "atexit ran" in done.stdout and "teardown ran" in done.stdout
