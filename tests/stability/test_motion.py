"""Stability of motion blur and rolling shutter: hard cases give finite images, bad values one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pxr")

from tests.stability.test_bad_input import assert_cli_refuses, stage_text  # noqa: E402
from warp_rt import RenderSettings, load_stage, render  # noqa: E402

CAMERA = ('def Camera "cam" {{\n    token projection = "orthographic"\n    float horizontalAperture = 240\n'
          '    float verticalAperture = 160\n    float2 clippingRange = (0.1, 100)\n'
          '    double shutter:open = {open}\n    double shutter:close = {close}\n{extra}'
          '    double3 xformOp:translate = (0, 0, 10)\n    uniform token[] xformOpOrder = ["xformOp:translate"]\n}}\n')
MOVER = ('def Sphere "ball" {{\n    double radius = 2\n    double3 xformOp:translate.timeSamples = {{0: (0, 0, 0), '
         '1: ({dx}, 0, 0)}}\n    float xformOp:rotateZ.timeSamples = {{0: 0, 1: {rot}}}\n'
         '    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateZ"]\n}}\n')


def write(tmp_path, name, open_=0.0, close=1.0, dx=2.0, rot=0.0, extra=""):
    path = tmp_path / name
    path.write_text(stage_text(CAMERA.format(open=open_, close=close, extra=extra) + MOVER.format(dx=dx, rot=rot)))
    return str(path)


@pytest.mark.parametrize("case", [
    dict(rot=180.0), dict(rot=360.0), dict(dx=1e20), dict(dx=1e-30), dict(open_=0.5, close=0.5),
    dict(open_=-1e6, close=1e6),
    dict(extra='    token omni:rtx:rollingShutter:scanOrder = "rightToLeft"\n'
               '    double2 omni:rtx:rollingShutter:lineOffset = (1, 10)\n'),
])
def test_hard_motion_cases_are_finite(case, tmp_path):
    scene = load_stage(write(tmp_path, "m.usda", **case), time=0.0)
    # the path integrator (secondary rays from moving hits) on the degenerate rotation only: one more kernel
    for integrator in ("raycast", "path") if case.get("rot") == 180.0 else ("raycast",):
        film = render(scene, RenderSettings(width=12, height=8, spp=2, integrator=integrator, threads=1,
                                            aovs=("distance_to_camera", "instance_id")))
        assert np.all(np.isfinite(film.beauty)), (case, integrator)
        assert np.all(film.beauty >= 0.0)


@pytest.mark.parametrize("extra,args,needle", [
    ("", ["--rolling-shutter", "diagonal"], "--rolling-shutter"),
    ("", ["--line-time", "-1"], "--line-time"),
    ("", ["--line-time", "nan"], "--line-time"),
    ('    token omni:rtx:rollingShutter:scanOrder = "sideways"\n', [], "scanOrder"),
    ('    double2 omni:rtx:rollingShutter:lineOffset = (1, 0)\n', [], "lineOffset"),
    ('    double2 omni:rtx:rollingShutter:lineExposure = (-1, 100)\n', [], "lineExposure"),
])
def test_bad_motion_values_are_refused(extra, args, needle, tmp_path, capsys):
    path = write(tmp_path, "b.usda", extra=extra)
    assert_cli_refuses([path, "--time", "0", *args], capsys, tmp_path, needle)


def test_shutter_closing_before_it_opens_is_refused(tmp_path, capsys):
    assert_cli_refuses([write(tmp_path, "c.usda", open_=1.0, close=0.0), "--time", "0"], capsys, tmp_path,
                       "shutter:close")


INSTANCER = ('def PointInstancer "inst" {{\n    rel prototypes = </inst/protos/ball>\n'
             '    int[] protoIndices = {idx}\n'
             '    point3f[] positions.timeSamples = {{0: {p0}, 1: {p1}}}\n{extra}'
             '    def Scope "protos" {{\n        def Sphere "ball" {{\n            double radius = 1\n        }}\n    }}\n}}\n')


@pytest.mark.parametrize("case", [
    dict(p1="[(1e20, 0, 0)]"),  # a huge displacement
    dict(p1="[(2, 0, 0), (4, 0, 0)]"),  # the count changes: USD holds the render time's sample (no blur)
    dict(p1="[(2, 0, 0)]", extra="    vector3f[] angularVelocities = [(0, 0, 1e9)]\n"),  # deg/s: many turns
    dict(p1="[(2, 0, 0)]", extra="    vector3f[] velocities = [(1e30, 0, 0)]\n"),
])
def test_hard_point_instancer_motion_is_finite(case, tmp_path):
    """PointInstancer motion blur (time-sampled positions, velocities, angular velocities) with extreme
    values gives finite images; positions whose count changes cannot be interpolated (the schema keeps
    the sample at the render time, UsdGeomPointInstancer::ComputeInstanceTransformsAtTime): no motion."""
    body = INSTANCER.format(idx="[0]", p0="[(0, 0, 0)]", p1=case["p1"], extra=case.get("extra", ""))
    path = tmp_path / "i.usda"
    path.write_text(stage_text(CAMERA.format(open=0.0, close=1.0, extra="") + body))
    scene = load_stage(str(path), time=0.0)
    if case["p1"].count("(") == 2:
        assert scene.motion is None or not scene.motion.shapes
    else:  # the instanced sphere (an analytic shape row) moves
        assert 0 in scene.motion.shapes
    film = render(scene, RenderSettings(width=12, height=8, spp=2, integrator="raycast", threads=1,
                                        aovs=("distance_to_camera", "instance_id")))
    assert np.all(np.isfinite(film.beauty)) and np.all(film.beauty >= 0.0), case


def test_nan_in_time_sampled_instancer_positions_is_refused(tmp_path, capsys):
    body = INSTANCER.format(idx="[0]", p0="[(0, 0, 0)]", p1="[(nan, 0, 0)]", extra="")
    path = tmp_path / "n.usda"
    path.write_text(stage_text(CAMERA.format(open=0.0, close=1.0, extra="") + body))
    assert_cli_refuses([str(path), "--time", "0"], capsys, tmp_path, "/inst")
