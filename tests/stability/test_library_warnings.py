"""Issue 19, warnings: no raw numpy / Warp / pxr warning reaches the terminal.

The stability suite's extreme cameras and transforms (beyond the float32 range, singular, near the float32
limit) are rendered through the command line with stderr captured at the file-descriptor level: every line
must be warp_rt's own (``warp-rt: ...`` or an indented summary entry).  Through the API they must raise no
Python warning at all (prevented at the source).  A warning that does arise is turned into one summary entry
naming the stage it was raised for.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import warp_rt
from warp_rt.cli import info
from warp_rt.cli import main

from .test_bad_input import SPHERE_OK, stage_text
from .test_fuzz_regressions import MESH, SINGULAR

#: Cameras and placements at the float32 limits (each is a stage body).
EXTREME = {
    **{f"transform_{name}": MESH.format(counts="3", indices="0, 1, 2", points="(0, 0, 0), (1, 0, 0), (0, 1, 0)",
                                        extra=extra) + 'def Sphere "ball" {\n}\n'
       for name, extra in SINGULAR.items()},
    "camera_beyond_float32": SPHERE_OK + 'def Camera "cam" {\n    double3 xformOp:translate = (1e39, 0, 0)\n'
                                         '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n',
    "camera_near_float32_max": SPHERE_OK + 'def Camera "cam" {\n    double3 xformOp:translate = (3e38, 0, 5)\n'
                                           '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n',
    "huge_sphere_far_clip": ('def Sphere "ball" {\n    double radius = 1e37\n    double3 xformOp:translate = (1e38, 0, 0)\n'
                             '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n'
                             'def Camera "cam" {\n    double3 xformOp:translate = (0, 0, 5)\n'
                             '    float2 clippingRange = (0.1, 3e38)\n'
                             '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n'),
    # found by tools/fuzz_stages.py: no camera, points near -3e38: the automatic camera overflowed float32
    "auto_camera_for_huge_bounds": MESH.format(counts="3", indices="0, 1, 2", points="(-3e38, 0, 0), (1, 0, 0), (0, 1, 0)",
                                               extra=""),
    "tiny_camera_aperture": SPHERE_OK + 'def Camera "cam" {\n    float horizontalAperture = 1e-38\n'
                                        '    float verticalAperture = 1e-38\n    float focalLength = 1e38\n'
                                        '    double3 xformOp:translate = (0, 0, 5)\n'
                                        '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n',
}

OWN_LINE = re.compile(r"(warp-rt: .*|  .*|wrote .*)")


def _write(tmp_path, name: str) -> str:
    path = tmp_path / f"{name}.usda"
    path.write_text(stage_text(EXTREME[name]))
    return str(path)


@pytest.mark.parametrize("name", sorted(EXTREME))
def test_extreme_cameras_and_transforms_print_no_raw_warnings(tmp_path, capfd, name):
    stage = _write(tmp_path, name)
    code = main(["render", stage, "-o", str(tmp_path / "out.exr"), "--width", "8", "--height", "6",
                 "--aov", "distance_to_camera"])
    out, err = capfd.readouterr()
    assert code in (0, 2)
    for line in (out + err).splitlines():
        assert OWN_LINE.fullmatch(line), f"raw line on the terminal: {line!r}"
    assert "warnings.warn" not in err


@pytest.mark.parametrize("name", sorted(EXTREME))
def test_extreme_cameras_and_transforms_raise_no_python_warning(tmp_path, name):
    """Prevented at the source: not one Python warning while loading and rendering (when loadable)."""
    stage = _write(tmp_path, name)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            scene = warp_rt.load_stage(stage)
            warp_rt.render(scene, warp_rt.RenderSettings(width=8, height=6, aovs=("distance_to_camera",)))
        except warp_rt.WarpRtError:
            pass
    assert [str(w.message) for w in caught] == []


def test_a_library_warning_becomes_one_summary_entry(tmp_path, capfd, monkeypatch):
    stage = str(tmp_path / "ball.usda")
    (tmp_path / "ball.usda").write_text(stage_text(SPHERE_OK))
    describe = info.describe_scene

    def overflowing(scene, *args):
        np.array([1e39, 2e39]).astype(np.float32)  # numpy: RuntimeWarning: overflow encountered in cast
        np.array([1e39]).astype(np.float32)  # the same warning again: still one entry
        warnings.warn("a dependency's deprecation", DeprecationWarning)  # dropped, as Python does by default
        return describe(scene, *args)

    monkeypatch.setattr(info, "describe_scene", overflowing)
    assert main(["info", stage]) == 0
    err = capfd.readouterr().err.splitlines()
    entries = [line for line in err if "RuntimeWarning" in line]
    assert len(entries) == 1, err
    line = overflowing.__code__.co_firstlineno + 1  # the first cast
    assert entries[0] == (f"warp-rt: warning: RuntimeWarning: overflow encountered in cast (for {stage}; "
                          f"raised at test_library_warnings.py:{line}, 2 times)")
    for line in err:
        assert OWN_LINE.fullmatch(line), line
    assert not [line for line in err if "deprecation" in line]


def test_origin_names_the_package_file_and_not_a_checkout_called_warp_rt(tmp_path):
    """A warning raised in a test of a checkout cloned as ``warp_rt/`` is named by its file, not as
    ``warp_rt/tests/...`` (the fresh-clone run of the suite failed on that); package files keep their
    ``warp_rt/...`` name, a dependency its package path."""
    from warp_rt.core import library_warnings

    package = Path(library_warnings.__file__)
    assert library_warnings._origin(str(package)) == "warp_rt/core/library_warnings.py"
    clone_test = tmp_path / "warp_rt" / "tests" / "stability" / "test_x.py"
    assert library_warnings._origin(str(clone_test)) == "test_x.py"
    assert library_warnings._origin(str(tmp_path / "site-packages" / "numpy" / "core" / "a.py")) == "numpy/core/a.py"
