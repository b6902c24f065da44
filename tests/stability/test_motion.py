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


FLOOR = ('def Mesh "floor" {\n    point3f[] points = [(-20, -20, 0), (20, -20, 0), (20, 20, 0), (-20, 20, 0)]\n'
         '    int[] faceVertexCounts = [4]\n    int[] faceVertexIndices = [0, 1, 2, 3]\n'
         '    uniform token subdivisionScheme = "none"\n}\n')
MOVING_LIGHT = ('def {kind} "lamp" {{\n{attrs}    double3 xformOp:translate.timeSamples = {{0: (0, 0, 3), 1: {t1}}}\n'
                '    float xformOp:rotateX.timeSamples = {{0: 0, 1: {rot}}}\n'
                '    double3 xformOp:scale.timeSamples = {{0: (1, 1, 1), 1: {s1}}}\n'
                '    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX", "xformOp:scale"]\n}}\n')
LIGHT_ATTRS = {"RectLight": '    float inputs:width = 2\n    float inputs:height = 1\n    float inputs:intensity = 5\n',
               "SphereLight": '    float inputs:radius = 0.5\n    float inputs:intensity = 5\n',
               "DiskLight": '    float inputs:radius = 0.5\n    float inputs:intensity = 5\n'}


def write_moving_light(tmp_path, kind="RectLight", t1="(2, 0, 3)", rot=0.0, s1="(1, 1, 1)"):
    path = tmp_path / "l.usda"
    body = MOVING_LIGHT.format(kind=kind, attrs=LIGHT_ATTRS[kind], t1=t1, rot=rot, s1=s1)
    path.write_text(stage_text(CAMERA.format(open=0.0, close=1.0, extra="") + FLOOR + body))
    return str(path)


@pytest.mark.parametrize("case", [
    dict(rot=180.0),  # the two shortest arcs: slerp's degenerate case
    dict(rot=360.0),
    dict(t1="(1e20, 0, 3)"),  # flies off: a huge swept box in the lights' BVH
    dict(t1="(1e-30, 0, 3)"),
    dict(s1="(0, 0, 0)"),  # shrinks to nothing: a zero-area light at the shutter's close
    dict(s1="(1e-20, 1e20, 1)", kind="DiskLight"),
    dict(rot=90.0, kind="SphereLight", s1="(1, 1e-12, 1)"),
])
def test_hard_moving_light_cases_are_finite(case, tmp_path):
    """A light moving over the shutter (posed at each sample's time) with degenerate keys: finite,
    non-negative images from NEE and from BSDF rays meeting it (path), the same for one and two threads."""
    scene = load_stage(write_moving_light(tmp_path, **case), time=0.0)
    assert list(scene.motion.lights) == ["/lamp"], case
    for integrator in ("raycast", "path"):
        films = [render(scene, RenderSettings(width=12, height=8, spp=4, integrator=integrator, threads=n,
                                              aovs=("distance_to_camera", "instance_id"))) for n in (1, 2)]
        assert "on  moving_lights" in films[0].metadata["features"]
        assert np.all(np.isfinite(films[0].beauty)), (case, integrator)
        assert np.all(films[0].beauty >= 0.0), (case, integrator)
        np.testing.assert_array_equal(films[0].beauty, films[1].beauty)


def test_moving_light_beyond_float32_is_unblurred_with_a_warning(tmp_path):
    """A light whose key lies beyond float32 (its render-time pose inside): lit from that pose, warned once."""
    scene = load_stage(write_moving_light(tmp_path, t1="(1e39, 0, 3)"), time=0.0)
    assert not scene.motion.lights
    lines = [w for w in scene.warnings.summary() if "float32" in w]
    assert len(lines) == 1 and "/lamp" in lines[0], scene.warnings.summary()


def test_nan_in_a_moving_light_transform_is_refused(tmp_path, capsys):
    assert_cli_refuses([write_moving_light(tmp_path, t1="(nan, 0, 3)"), "--time", "0"], capsys, tmp_path, "/lamp")


GLOW = ('def Mesh "glow" (\n    prepend apiSchemas = ["MaterialBindingAPI"]\n) {{\n'
        '    point3f[] points = [(-0.5, -0.5, 0), (-0.5, 0.5, 0), (0.5, 0.5, 0), (0.5, -0.5, 0)]\n'
        '    int[] faceVertexCounts = [4]\n    int[] faceVertexIndices = [0, 1, 2, 3]\n'
        '    uniform token subdivisionScheme = "none"\n    rel material:binding = </glow_mat>\n'
        '    double3 xformOp:translate.timeSamples = {{0: (0, 0, 3), 1: {t1}}}\n'
        '    float xformOp:rotateX.timeSamples = {{0: 0, 1: {rot}}}\n'
        '    double3 xformOp:scale.timeSamples = {{0: (1, 1, 1), 1: {s1}}}\n'
        '    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX", "xformOp:scale"]\n}}\n'
        'def Material "glow_mat" {{\n    token outputs:surface.connect = </glow_mat/pbr.outputs:surface>\n'
        '    def Shader "pbr" {{\n        uniform token info:id = "UsdPreviewSurface"\n'
        '        color3f inputs:emissiveColor = (20, 20, 20)\n        color3f inputs:diffuseColor = (0, 0, 0)\n'
        '        token outputs:surface\n    }}\n}}\n')


@pytest.mark.parametrize("case", [
    dict(rot=180.0), dict(t1="(1e20, 0, 3)"), dict(s1="(0, 0, 0)"), dict(s1="(1e-20, 1e20, 1)"),
])
def test_hard_moving_emissive_mesh_cases_are_finite(case, tmp_path):
    """An emissive quad moving over the shutter (its emitter rows posed per sample, device.motion.emitter_at)
    with degenerate keys: finite, non-negative images from NEE and MIS, the same for one and two threads."""
    path = tmp_path / "g.usda"
    body = GLOW.format(t1=case.get("t1", "(2, 0, 3)"), rot=case.get("rot", 0.0), s1=case.get("s1", "(1, 1, 1)"))
    path.write_text(stage_text(CAMERA.format(open=0.0, close=1.0, extra="") + FLOOR + body))
    scene = load_stage(str(path), time=0.0)
    for integrator in ("raycast", "path"):
        films = [render(scene, RenderSettings(width=12, height=8, spp=4, integrator=integrator, threads=n,
                                              aovs=("distance_to_camera", "instance_id"))) for n in (1, 2)]
        assert "on  moving_lights" in films[0].metadata["features"], case
        assert np.all(np.isfinite(films[0].beauty)) and np.all(films[0].beauty >= 0.0), (case, integrator)
        np.testing.assert_array_equal(films[0].beauty, films[1].beauty)
