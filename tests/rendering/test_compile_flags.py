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
