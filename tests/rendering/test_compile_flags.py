"""The path camera kernel's lowered LLVM inline threshold (warp_rt.rendering.compile_flags): the flags it
compiles with, the environment override, and the same image as with Warp's own flags."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import warp as wp

from warp_rt.core.errors import SettingsError
from warp_rt.rendering.compile_flags import (
    CAMERA_INLINE_THRESHOLD,
    INLINE_THRESHOLD_ENV,
    camera_module_options,
    cpu_flags_with_threshold,
    inline_threshold,
)

ROOT = Path(__file__).resolve().parents[2]
CORNELL = ROOT / "stages" / "cornell_box.usda"
#: Warp 1.20.1's default ``wp.config.cpu_compiler_flags`` on x86-64.
WARP_FLAGS = ("-march=native -mllvm=-inline-threshold=9000 -mllvm=-inline-cold-callsite-threshold=3000"
              " -mllvm=-slp-recursion-max-depth=4 -mllvm=-undef-reg-clearance=4294967295")


def test_threshold_replaces_only_the_inline_threshold():
    out = cpu_flags_with_threshold(WARP_FLAGS, 2000)
    assert out == WARP_FLAGS.replace("-inline-threshold=9000", "-inline-threshold=2000")
    # the cold-callsite threshold is another option and stays
    assert "-mllvm=-inline-cold-callsite-threshold=3000" in out.split()
    assert len(out.split()) == len(WARP_FLAGS.split())


def test_flags_without_warps_threshold_or_no_threshold_are_left_alone():
    assert cpu_flags_with_threshold("-march=native", 2000) is None  # a user's own flags
    assert cpu_flags_with_threshold(None, 2000) is None  # Warp's LLVM defaults
    assert cpu_flags_with_threshold(WARP_FLAGS, None) is None


def test_threshold_per_integrator_and_environment(monkeypatch):
    monkeypatch.delenv(INLINE_THRESHOLD_ENV, raising=False)
    assert inline_threshold("path") == CAMERA_INLINE_THRESHOLD["path"] == 2000
    assert inline_threshold("whitted") == CAMERA_INLINE_THRESHOLD["whitted"] == 2000
    assert inline_threshold("raycast") is None
    assert inline_threshold("reference") is None
    monkeypatch.setenv(INLINE_THRESHOLD_ENV, "1500")
    assert inline_threshold("raycast") == 1500
    assert inline_threshold("path") == 1500
    monkeypatch.setenv(INLINE_THRESHOLD_ENV, " Warp ")
    assert inline_threshold("path") is None
    for bad in ("abc", "0", "-5", "2.5"):
        monkeypatch.setenv(INLINE_THRESHOLD_ENV, bad)
        with pytest.raises(SettingsError, match=INLINE_THRESHOLD_ENV):
            inline_threshold("path")


def test_module_options_follow_wp_config(monkeypatch):
    monkeypatch.delenv(INLINE_THRESHOLD_ENV, raising=False)
    monkeypatch.setattr(wp.config, "cpu_compiler_flags", WARP_FLAGS)
    opts = camera_module_options("path")
    assert opts["cpu_compiler_flags"].split()[1] == "-mllvm=-inline-threshold=2000"
    assert camera_module_options("raycast") == {}
    monkeypatch.setattr(wp.config, "cpu_compiler_flags", "-march=native -O1")
    assert camera_module_options("path") == {}


def test_path_and_whitted_kernels_carry_the_flags(monkeypatch):
    """The kernel object the renderer launches has the module option (building it compiles nothing)."""
    from warp_rt import load_stage
    from warp_rt.core.settings import RenderSettings
    from warp_rt.rendering.features import compute_features
    from warp_rt.rendering.integrators.shell import _build_camera_kernel

    monkeypatch.delenv(INLINE_THRESHOLD_ENV, raising=False)
    scene = load_stage(str(CORNELL))
    expected = cpu_flags_with_threshold(wp.config.cpu_compiler_flags, 2000)
    path = _build_camera_kernel(compute_features(scene, RenderSettings(integrator="path", width=8, height=8)))
    whitted = _build_camera_kernel(compute_features(scene, RenderSettings(integrator="whitted", width=8, height=8)))
    raycast = _build_camera_kernel(compute_features(scene, RenderSettings(integrator="raycast", width=8, height=8)))
    if expected is not None:  # Warp's default flags (x86-64 and others carry the threshold option)
        assert path.module.options["cpu_compiler_flags"] == expected
        assert whitted.module.options["cpu_compiler_flags"] == expected
        # Warp's flags instead: another module and cache key (a kernel compiled one way is never loaded for the other)
        monkeypatch.setenv(INLINE_THRESHOLD_ENV, "warp")
        path_warp = _build_camera_kernel(compute_features(scene, RenderSettings(integrator="path", width=8, height=8)))
        assert path_warp.module.options.get("cpu_compiler_flags") in (None, wp.config.cpu_compiler_flags)
        assert path_warp.module.get_module_hash() != path.module.get_module_hash()
    assert raycast.module.options.get("cpu_compiler_flags") in (None, wp.config.cpu_compiler_flags)


RENDER = r"""
import sys
import numpy as np
import warp as wp
wp.config.quiet = True
import warp_rt
scene = warp_rt.load_stage(sys.argv[1])
film = warp_rt.render(scene, warp_rt.RenderSettings(width=24, height=16, integrator="path", spp=4, threads=1))
np.save(sys.argv[2], film.beauty)
"""


@pytest.mark.slow
def test_same_image_as_warps_flags(tmp_path):
    """The Cornell box rendered by the path kernel compiled at threshold 2000 and at Warp's 9000 (fresh processes:
    the kernel is cached per Features within one): bit for bit the same beauty."""
    images = {}
    for name, value in (("lowered", ""), ("warp", "warp")):
        env = dict(os.environ, **{INLINE_THRESHOLD_ENV: value})
        out = tmp_path / f"{name}.npy"
        subprocess.run([sys.executable, "-c", RENDER, str(CORNELL), str(out)], env=env, check=True, timeout=600)
        images[name] = np.load(out)
    assert images["lowered"].shape == (16, 24, 4)
    assert float(images["lowered"][..., :3].mean()) > 0.05  # a lit image, not an empty film
    assert np.array_equal(images["lowered"], images["warp"], equal_nan=True)


# --- the command's first module of a thread, compiled without a precompiled header ------------------------

def test_first_compile_of_each_thread_goes_without_a_header(monkeypatch):
    """The wrapper turns the header off for a thread's first compile only, leaves later compiles and other
    threads' later compiles as Warp asked, and installs once."""
    import threading

    import warp._src.build as build

    from warp_rt.rendering.compile_flags import first_compile_without_pch

    calls = []

    def fake_build_cpu(obj, cpp, *, use_precompiled_headers=False, pch_dir=None, **kwargs):
        calls.append((threading.current_thread().name, obj, use_precompiled_headers, pch_dir))

    monkeypatch.setattr(build, "build_cpu", fake_build_cpu)
    first_compile_without_pch()
    first_compile_without_pch()  # a second install changes nothing
    assert build.build_cpu.__wrapped__ is fake_build_cpu
    build.build_cpu("a.o", "a.cpp", use_precompiled_headers=True, pch_dir="/tmp/h", mode="release")
    build.build_cpu("b.o", "b.cpp", use_precompiled_headers=True, pch_dir="/tmp/h")
    build.build_cpu("c.o", "c.cpp", use_precompiled_headers=False, pch_dir=None)  # Warp's own choice kept
    worker = threading.Thread(target=lambda: [build.build_cpu(f"{n}.o", f"{n}.cpp", use_precompiled_headers=True,
                                                              pch_dir="/tmp/w") for n in "de"], name="other")
    worker.start()
    worker.join()
    main = threading.current_thread().name
    assert calls == [(main, "a.o", False, None), (main, "b.o", True, "/tmp/h"), (main, "c.o", False, None),
                     ("other", "d.o", False, None), ("other", "e.o", True, "/tmp/w")]


#: Loads two small modules through ``load_kernels`` in a fresh process and an empty cache, as the command
#: (``core.startup.begin_command``) or as a program, recording the header flag of each native compile, and
#: checks that both modules compute what they should.
TWO_MODULES = r"""
import json, sys
import numpy as np
import warp as wp
import warp._src.build as build
seen = []
real = build.build_cpu
def recording(*args, use_precompiled_headers=False, pch_dir=None, **kwargs):
    seen.append(bool(use_precompiled_headers))
    return real(*args, use_precompiled_headers=use_precompiled_headers, pch_dir=pch_dir, **kwargs)
build.build_cpu = recording
from warp_rt.core import startup
from warp_rt.rendering.compile_notice import load_kernels
if sys.argv[1] == "command":
    startup.begin_command()
@wp.kernel(module="unique")
def twice(a: wp.array(dtype=float)):
    i = wp.tid()
    a[i] = 2.0 * float(i)
@wp.kernel(module="unique")
def square(a: wp.array(dtype=float)):
    i = wp.tid()
    a[i] = float(i) * float(i)
out = []
for k in (twice, square):
    load_kernels([k], "cpu")
    a = wp.zeros(4, dtype=float, device="cpu")
    wp.launch(k, dim=4, inputs=[a], device="cpu")
    out.append(a.numpy().tolist())
print(json.dumps({"headers": seen, "out": out}))
"""


@pytest.mark.subprocess
@pytest.mark.parametrize("mode, headers", [("command", [False, True]), ("program", [True, True])])
def test_the_command_compiles_its_first_module_without_a_header(tmp_path, mode, headers):
    import json

    env = dict(os.environ, WARP_CACHE_PATH=str(tmp_path / "cache"))
    script = tmp_path / "two_modules.py"  # Warp reads a kernel's source from its file
    script.write_text(TWO_MODULES)
    proc = subprocess.run([sys.executable, str(script), mode], capture_output=True, text=True, env=env, check=True)
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got["headers"] == headers  # a program keeps Warp's header; the command skips it for one module
    assert got["out"] == [[0.0, 2.0, 4.0, 6.0], [0.0, 1.0, 4.0, 9.0]]
