"""Case 10: what tools/fuzz_stages.py found, each minimised by hand into a regression test.

Findings (runs of ``python tools/fuzz_stages.py --minutes 10``):

1. A Cone or Capsule of radius 0 has no triangles: the tessellator returned a (0,) normal array
   and ``load_stage`` crashed with a numpy ValueError (116 of the first run's findings).
2. A transform with a zero scale (or a 3x3 part of rank < 3, or entries beyond float32) crashed
   ``render`` with numpy's LinAlgError while inverting it (482 findings).
3. A NaN translate on a prim that draws nothing (a mesh without faces) was accepted (10).
4. The path tracer returned NaN for a tiny far sphere light: its solid-angle pdf (~1e23) squared
   overflowed float32 in the power heuristic, inf / inf = NaN (4).
5. NaN points of a mesh whose only placement has a degenerate transform were accepted once that
   placement was skipped (2, second run).
6. A normalized CylinderLight of length 1.4e-45 (a float32 denormal) got radiance 2e49: +inf in
   float32 on the device, NaN in every pixel of every integrator (1, sixth run).  The same for a
   huge exposure.  Such lights are now skipped with a warning; hand-built ones are a StageError.
7. A pinned bspline/catmullRom BasisCurves curve of a single vertex crashed ``load_stage`` with an
   IndexError building its phantom end points (1, merge of usdcontent with main).
8. A Points prim with a point at 3e38 scaled by 8.9: its sphere's placement (2.6e39) is beyond
   float32; the device build hit a raw numpy overflow casting it (9 findings, camera run).
   Such elements are now left out with one warning.
9. A mesh's displayColor of (-0.5, 2, 0.87) fed diffuseColor unclamped (authored constants were
   clamped, primvar-read values were not): negative radiance, -3e7 in the ray-cast beauty under a
   1e6 SphereLight (1, camera run, with a 1e20 motion key that did not matter).  Primvar values are
   now clamped to their input's range with one warning; texture values (texel * scale + bias) to a
   colour's [0, 1] on the device, like every other textured input.
10. Two meshes whose points (3e38) and transforms fit float32 but whose world coordinates (4.5e38) do not:
   the flattened world-space BVH of small static scenes cast them to float32 with a raw numpy overflow
   (1, seventh run).  Flattening now also requires world coordinates within 1e30.
11. A subdivision surface with a -inf point in a time sample: each key's limit surface was refined before
   the keys were checked for NaN/Inf (a raw numpy warning; 4 findings, eighth run).  Checked first now.
12. A negative ShapingAPI focusTint emitted negative light off the axis (1, eighth run): clamped to 0 with
   a warning, as a light's colour is.
13. A spinning object far out (a ribbon at 3e38) whose render-time pose fits float32 while a motion key
   does not: a raw numpy overflow uploading the motion table (1, eighth run).  Such an object is rendered
   at its render-time pose, with a warning.
14. A DomeLight scaled by (0, -1, 0.5) and moving over the shutter: inverting its singular render-time
   transform to key its motion raised numpy's LinAlgError out of ``load_stage`` (1, eleventh run, the first
   with moving lights in the fuzzer).  Any prim whose transform is singular at the render time is now left
   unblurred with one warning.
15. A Points sphere scaled by 1e6, seen from close by: its 64-segment outline (inscribed, within 0.12 % of
   a 1e6 radius) projected wholly below an 8x6 image while the renderer saw it in rows 4-5.  The extent,
   clipped to the image's bottom edge, gave a loose box ending at row 6, outside the image (1, a dataset
   case of the twelfth run).  Loose boxes are now clamped to the image before they take in the tight box.
16. A Capsule of radius 1e6 and height 1.2e-7 (its two caps coincide) placed by a matrix with 1e6 entries, so
   that its world coordinates reach 1e12: on 2.9% of the rays the per-object wide BVH's t differed from
   ``wp.mesh_query_ray``'s by an ulp or two (at most 1.4e-7 relative), on the other of two coincident triangles
   (3 findings, a run on the final main of issue 31; present before that work too).  Which of two triangles
   that coincide to float32 rounding is nearer is decided by rounding: the wide BVH's hit was the nearer on
   all 87 differing rays of the finding and on 25 of the test's 26, mesh_query_ray's on one.  Issue 31's rule
   is the same hits with t within 1e-6 relative; the fuzzer's check now applies it instead of bit equality.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp
from scene_builders import PLANE, camera, make_scene, translate

import warp_rt
from warp_rt import StageError
from warp_rt.rendering.device.sampling import power_heuristic
from warp_rt.core.scene import Light, LightKind, ShapeKind

from .helpers import WHITE, render

MESH = ('def Mesh "m" {{\n    int[] faceVertexCounts = [{counts}]\n    int[] faceVertexIndices = [{indices}]\n'
        '    point3f[] points = [{points}]\n    uniform token subdivisionScheme = "none"\n{extra}}}\n')


def write(tmp_path, body: str, name: str = "case.usda"):
    path = tmp_path / name
    path.write_text("#usda 1.0\n" + body)
    return str(path)


def build_without_raw_warnings(scene):
    """build_device_scene(scene) with any numpy RuntimeWarning (overflow, invalid value) raised as an error."""
    import warnings

    from warp_rt.rendering.device import init_warp
    from warp_rt.rendering.device_scene import build_device_scene

    init_warp()
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        return build_device_scene(scene)


def assert_one_warning(scene, text: str, prim: str) -> None:
    """Exactly one line of the scene's warning summary contains ``text``, and it names ``prim``."""
    lines = [line for line in scene.warnings.summary() if text in line]
    assert len(lines) == 1 and prim in lines[0], lines


@pytest.mark.parametrize("shape", ["Cone", "Capsule"])
def test_1_zero_radius_cone_and_capsule_are_skipped(shape, tmp_path):
    path = write(tmp_path, f'def {shape} "thin" {{\n    double radius = 0\n    double height = 0\n}}\n'
                           'def Sphere "ball" {\n}\n')
    scene = warp_rt.load_stage(path)
    assert any(f"{shape} of zero size" in line and "/thin" in line for line in scene.warnings.summary())
    assert len(scene.prototypes) == 0 and len(scene.shapes) == 1
    for integrator in ("raycast", "whitted", "path"):
        render(scene, width=8, height=6, integrator=integrator, check_threads=False)


SINGULAR = {
    "zero_scale": "    float3 xformOp:scale = (1, 0, 1)\n    uniform token[] xformOpOrder = [\"xformOp:scale\"]\n",
    "rank_2_matrix": ("    matrix4d xformOp:transform = ( (1000000, -9.9, 0, 0), (0, 0, 0, 0), (2, 0, 0, 0), "
                      "(0, 0, 0, 1) )\n    uniform token[] xformOpOrder = [\"xformOp:transform\"]\n"),
    "beyond_float32": ("    double3 xformOp:translate = (-1e39, 1e7, 5)\n    float3 xformOp:scale = (9, 9, 9)\n"
                       "    uniform token[] xformOpOrder = [\"xformOp:translate\", \"xformOp:scale\"]\n"),
}


@pytest.mark.parametrize("case", sorted(SINGULAR))
def test_2_degenerate_transforms_are_not_drawn(case, tmp_path):
    body = MESH.format(counts="3", indices="0, 1, 2", points="(0, 0, 0), (1, 0, 0), (0, 1, 0)",
                       extra=SINGULAR[case]) + 'def Sphere "ball" {\n}\n'
    scene = warp_rt.load_stage(write(tmp_path, body))
    assert any("degenerate transform" in line and "/m" in line for line in scene.warnings.summary())
    assert len(scene.instances) == 0
    for integrator in ("raycast", "whitted", "path"):
        render(scene, width=8, height=6, integrator=integrator, check_threads=False)


def test_2_hand_built_singular_transform_is_a_stage_error():
    flat = np.diag([1.0, 0.0, 1.0, 1.0])
    scene = make_scene(shapes=[(PLANE, flat, (2.0, 2.0), 0)], materials=(WHITE,), cameras=[camera()])
    with pytest.raises(StageError, match="/Shape0.*singular"):
        warp_rt.render(scene, warp_rt.RenderSettings(width=8, height=6))


def test_3_nan_translate_on_a_prim_without_faces(tmp_path):
    body = MESH.format(counts="", indices="", points="(0, 0, 0), (1, 0, 0), (0, 1, 0)",
                       extra='    double3 xformOp:translate = (0, nan, 0)\n'
                             '    uniform token[] xformOpOrder = ["xformOp:translate"]\n') + 'def Sphere "ball" {\n}\n'
    with pytest.raises(StageError, match="/m: transform contains NaN or Inf"):
        warp_rt.load_stage(write(tmp_path, body))


@wp.kernel
def _mis_kernel(a: wp.array(dtype=float), b: wp.array(dtype=float), out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = power_heuristic(a[i], b[i])


def test_4_power_heuristic_is_finite_for_huge_and_infinite_pdfs():
    a = np.array([1e23, 1.0, np.inf, 0.0, 0.0, 3.0, 1e-30, 2.0, 1e38], np.float32)
    b = np.array([1.0, 1e23, 1.0, 0.0, 5.0, 0.0, 1e-30, 1.0, 1e38], np.float32)
    out = wp.zeros(len(a), dtype=float, device="cpu")
    wp.launch(_mis_kernel, dim=len(a), inputs=[wp.array(a, dtype=float), wp.array(b, dtype=float), out], device="cpu")
    got = out.numpy()
    assert np.all(np.isfinite(got))
    with np.errstate(over="ignore", invalid="ignore"):
        a64, b64 = a.astype(np.float64), b.astype(np.float64)
        expected = np.where(a64 <= 0, 0.0, np.where(np.isinf(a64), 1.0, a64**2 / (a64**2 + b64**2)))
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-30)


def test_4_tiny_far_sphere_light_lights_the_floor_like_its_point_equivalent():
    """A sphere light of radius 1e-8 at 1e4: finite, and the floor receives L * pi r^2 cos / d^2."""
    d, r, L = 1.0e4, 1.0e-8, 1.0e20
    light = Light("/Tiny", LightKind.SPHERE, translate(0.0, 0.0, d), (L, L, L), radius=r)
    scene = make_scene(shapes=[(PLANE, np.eye(4), (10.0, 10.0), 0)], materials=(WHITE,), lights=[light],
                       cameras=[camera(eye=(0, 0, 5), target=(0, 0, 0), focal=35.0)])
    expected = L * math.pi * r * r / (d * d) / math.pi  # white Lambert: E / pi
    for integrator in ("whitted", "path"):
        film = render(scene, integrator=integrator, spp=2, max_depth=2, check_threads=integrator == "path")
        np.testing.assert_allclose(film.beauty[..., 0], expected, rtol=1e-3)


def test_5_nan_points_are_refused_even_when_the_placement_is_degenerate(tmp_path):
    body = MESH.format(counts="3", indices="0, 1, 2", points="(nan, 0, 0), (1, 0, 0), (0, 1, 0)",
                       extra=SINGULAR["zero_scale"]) + 'def Sphere "ball" {\n}\n'
    with pytest.raises(StageError, match="/m: points contain NaN or Inf"):
        warp_rt.load_stage(write(tmp_path, body))


@pytest.mark.parametrize("light", [
    'def CylinderLight "lamp" {\n    float inputs:radius = 4\n    float inputs:length = 1.4e-45\n'
    '    float inputs:intensity = 1000000\n    bool inputs:normalize = 1\n}\n',
    'def SphereLight "lamp" {\n    float inputs:radius = 0.5\n    float inputs:exposure = 200\n}\n',
    'def DistantLight "lamp" {\n    float inputs:exposure = 150\n}\n',
])
def test_6_light_radiance_beyond_float32_is_skipped(light, tmp_path):
    scene = warp_rt.load_stage(write(tmp_path, 'def Sphere "ball" {\n}\n' + light))
    assert not [l for l in scene.lights if l.path == "/lamp"]
    assert any("beyond the float32 range" in line and "/lamp" in line for line in scene.warnings.summary())
    for integrator in ("raycast", "whitted", "path"):
        render(scene, width=8, height=6, integrator=integrator, check_threads=False)


def test_6_hand_built_light_beyond_float32_is_a_stage_error():
    light = Light("/Hot", LightKind.RECT, np.eye(4), (1e39, 0.0, 0.0), width=1.0, height=1.0)
    scene = make_scene(shapes=[(PLANE, np.eye(4), (2.0, 2.0), 0)], materials=(WHITE,), lights=[light],
                       cameras=[camera()])
    with pytest.raises(StageError, match="/Hot.*float32"):
        warp_rt.render(scene, warp_rt.RenderSettings(width=8, height=6))


@pytest.mark.parametrize("basis", ["bspline", "catmullRom"])
def test_7_pinned_single_vertex_curve_is_a_sphere(basis, tmp_path):
    body = (f'def BasisCurves "c" {{\n    uniform token type = "cubic"\n    uniform token basis = "{basis}"\n'
            '    uniform token wrap = "pinned"\n    int[] curveVertexCounts = [1]\n    point3f[] points = [(1, 2, 3)]\n'
            '    float[] widths = [0.5] (interpolation = "constant")\n}\n')
    scene = warp_rt.load_stage(write(tmp_path, body))
    assert scene.shapes.kind.tolist() == [ShapeKind.SPHERE]  # the one vertex: a sphere of diameter its width
    assert scene.shapes.params[0, 0] == pytest.approx(0.25)
    np.testing.assert_allclose(scene.shapes.object_to_world[0, :3, 3], [1, 2, 3])


def test_8_points_placed_beyond_float32_are_left_out_with_a_warning(tmp_path):
    path = write(tmp_path, 'def Points "pts" {\n    point3f[] points = [(0, 0, 0), (3e38, 0, 0), (1, 0, 0)]\n'
                           '    float[] widths = [0.5, 1e-7, 0.5]\n    float3 xformOp:scale = (10, 10, 10)\n'
                           '    uniform token[] xformOpOrder = ["xformOp:scale"]\n}\n')
    scene = warp_rt.load_stage(path)
    assert len(scene.shapes) == 2  # the near points
    assert_one_warning(scene, "beyond the float32 range", "/pts")
    build_without_raw_warnings(scene)


def test_9_out_of_range_display_color_is_clamped_with_a_warning(tmp_path):
    body = MESH.format(counts="4", indices="0, 1, 2, 3", points="(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)",
                       extra='    color3f[] primvars:displayColor = [(-0.5, 2, 0.87)] (interpolation = "constant")\n')
    body += ('def SphereLight "sun" {\n    float inputs:intensity = 1000000\n    float inputs:radius = 0.1\n'
             '    double3 xformOp:translate = (0, 0, 3)\n    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n')
    scene = warp_rt.load_stage(write(tmp_path, body))
    assert_one_warning(scene, "primvars:displayColor outside the range of diffuseColor", "/m")
    for integrator in ("raycast", "whitted", "path"):
        film = render(scene, width=8, height=8, integrator=integrator, aovs=("albedo", "instance_id"),
                      check_threads=False)  # render() asserts radiance >= 0
        hit = film.aovs["instance_id"] > 0
        assert hit.sum() > 10
        np.testing.assert_allclose(film.aovs["albedo"][hit], np.broadcast_to([0.0, 1.0, 0.87], (hit.sum(), 3)),
                                   atol=1e-6)
        assert film.beauty[hit][:, 1].min() > 0.0  # the green channel, clamped to 1, is lit


def test_10_world_coordinates_beyond_float32_are_not_flattened(tmp_path):
    """Two huge meshes whose object points and transforms fit float32 while the world coordinates of one do
    not (3e38 scaled by 1.5): the flattened world-space BVH (upload.geometry.flat_world_mesh) cast them with a raw
    numpy overflow.  Such a scene keeps the two-level traversal, where each mesh stays in its own frame."""
    big = MESH.format(counts="3", indices="0, 1, 2", points="(-3e38, 0, 0), (3e38, 0, 0), (0, 3e38, 0)",
                      extra='    float3 xformOp:scale = (1.5, 1, 1)\n    uniform token[] xformOpOrder = ["xformOp:scale"]\n')
    other = MESH.format(counts="3", indices="0, 1, 2", points="(-3e38, 0, 1), (3e38, 0, 1), (0, 3e38, 1)", extra="")
    scene = warp_rt.load_stage(write(tmp_path, big + other.replace('Mesh "m"', 'Mesh "n"')))
    assert len(scene.instances) == 2
    dev = build_without_raw_warnings(scene)
    assert int(dev.data.geom.flat_mesh) == 0  # two objects, yet not flattened


def test_11_non_finite_point_keys_of_a_subdivision_surface_are_refused(tmp_path):
    """A catmullClark mesh whose second points time sample holds -inf: the limit surface of each key was
    refined before the keys were checked, a raw numpy 'invalid value' warning; now the one-line StageError
    that unrefined meshes already gave."""
    import warnings

    body = ('def Mesh "m" {\n    int[] faceVertexCounts = [4]\n    int[] faceVertexIndices = [0, 1, 2, 3]\n'
            '    point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]\n'
            '    point3f[] points.timeSamples = {\n        0: [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)],\n'
            '        1: [(-1, -1, -inf), (1, -1, 0), (1, 1, 0), (-1, 1, 0)],\n    }\n'
            '    uniform token subdivisionScheme = "catmullClark"\n}\n')
    path = write(tmp_path, body)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(StageError, match="/m: time-sampled points contain NaN or Inf"):
            warp_rt.load_stage(path, time=0.0)


def test_12_negative_focus_tint_is_clamped_with_a_warning(tmp_path):
    """A ShapingAPI focusTint of (-0.5, 0, 0.8) made the light emit negative radiance away from its axis
    (-4e-23 in the whitted and path beauty, seventh run).  Like a light's colour it is clamped to 0 with one
    warning; the lit quad then gets no negative value with any integrator."""
    quad = MESH.format(counts="4", indices="0, 1, 2, 3", points="(-6, -6, 0), (6, -6, 0), (6, 6, 0), (-6, 6, 0)",
                       extra="")
    light = ('def SphereLight "lamp" (\n    prepend apiSchemas = ["ShapingAPI"]\n) {\n'
             '    float inputs:radius = 0.2\n    float inputs:intensity = 200\n'
             '    float inputs:shaping:focus = 15\n    color3f inputs:shaping:focusTint = (-0.5, 0, 0.8)\n'
             '    double3 xformOp:translate = (0, 0, 3)\n    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n')
    cam = ('def Camera "cam" {\n    float focalLength = 18\n    double3 xformOp:translate = (0, 0, 8)\n'
           '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n')
    scene = warp_rt.load_stage(write(tmp_path, quad + light + cam))
    lamp = next(l for l in scene.lights if l.path == "/lamp")
    assert lamp.shaping is not None
    np.testing.assert_allclose(lamp.shaping.focus_tint, (0.0, 0.0, 0.8), rtol=1e-6)
    assert_one_warning(scene, "focusTint clamped", "/lamp")
    for integrator in ("raycast", "whitted", "path"):
        film = render(scene, width=16, height=16, integrator=integrator, check_threads=False)  # asserts >= 0
        assert film.beauty[..., 2].max() > 0.0  # lit (the blue channel of the tint)


#: A unit sphere and a camera whose shutter is open over [0, 1] (the motion findings 13 and 14).
BALL_UNDER_SHUTTER_CAMERA = ('def Sphere "ball" {\n}\n'
                             'def Camera "cam" {\n    double shutter:open = 0\n    double shutter:close = 1\n'
                             '    double3 xformOp:translate = (0, 0, 10)\n'
                             '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n')


def test_13_motion_keys_beyond_float32_are_not_blurred(tmp_path):
    """A sphere placed at (3e38, 3e38, 0), its pose at the render time within float32, spun about Z over the
    camera's shutter: the key at 45 degrees puts it at 4.2e38, and uploading the motion table cast that to
    float32 with a raw numpy overflow (a spinning BasisCurves ribbon in the eighth run).  Such an object is
    now rendered at its render-time pose, with one warning."""
    body = ('def Points "pts" {\n    point3f[] points = [(3e38, 3e38, 0)]\n    float[] widths = [1]\n'
            '    float xformOp:rotateZ.timeSamples = {\n        0: 0,\n        0.5: 45,\n        1: 90,\n    }\n'
            '    uniform token[] xformOpOrder = ["xformOp:rotateZ"]\n}\n'
            + BALL_UNDER_SHUTTER_CAMERA)
    scene = warp_rt.load_stage(write(tmp_path, body), time=0.0)
    assert_one_warning(scene, "beyond the float32 range: not motion blurred", "/pts")
    build_without_raw_warnings(scene)


@pytest.mark.parametrize("prim", ["DomeLight", "DistantLight"])
def test_14_singular_moving_light_is_not_blurred(tmp_path, prim):
    """A light scaled to zero along an axis at the render time and moving over the shutter: its motion
    cannot be keyed relative to a singular matrix (LinAlgError out of load_stage before).  It loads with one
    warning, keeps no keys, and the scene renders."""
    body = (f'def {prim} "lamp" {{\n    float inputs:intensity = 5\n'
            '    double3 xformOp:translate.timeSamples = {\n        0: (0, 0, 3),\n        1: (1, 0, 3),\n    }\n'
            '    double3 xformOp:scale = (0, -1, 0.5)\n'
            '    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]\n}\n'
            + BALL_UNDER_SHUTTER_CAMERA)
    scene = warp_rt.load_stage(write(tmp_path, body), time=0.0)
    assert_one_warning(scene, "transform singular at the render time: not motion blurred", "/lamp")
    assert scene.motion is None or not scene.motion.lights
    render(scene, width=12, height=8, integrator="path", check_threads=False)  # finite, >= 0


@pytest.mark.parametrize("extent, tight, box", [
    ((0.0, 6.0, 8.0, 6.0), (0, 4, 7, 4), (0, 4, 7, 5)),  # the finding: the extent on the bottom edge
    ((8.0, 0.0, 8.0, 6.0), (5, 1, 6, 2), (5, 0, 7, 5)),  # on the right edge
    ((1.5, 2.25, 3.0, 4.0), (2, 3, 2, 3), (1, 2, 2, 3)),  # inside: the pixels it touches
    ((0.0, 0.0, 0.0, 0.0), (0, 0, 0, 0), (0, 0, 0, 0)),  # a point on the top-left corner
])
def test_15_loose_box_stays_in_the_image_and_holds_the_tight_box(extent, tight, box):
    from warp_rt.datasets.annotations import loose_pixels

    assert loose_pixels(extent, tight, 8, 6) == box


def test_15_an_outline_projected_off_the_image_still_gives_a_loose_box_inside_it(tmp_path, monkeypatch):
    """The renderer sees the ball while its outline projects below the image (as the fuzzer's 1e6-scaled
    sphere did): every box stays in the image and the loose one holds the tight one."""
    from datasets_helpers import stage_text

    import warp_rt.datasets.annotations as annotations
    from warp_rt.core.camera_model import camera_model
    from warp_rt.rendering.plan import select_camera

    scene = warp_rt.load_stage(write(tmp_path, stage_text().split("\n", 1)[1]))
    settings = warp_rt.RenderSettings(width=8, height=6, integrator="raycast", aovs=("instance_id",), threads=1)
    film = warp_rt.render(scene, settings)
    ids = film.aovs["instance_id"]
    assert ids.max() > 0
    model = camera_model(select_camera(scene, settings, 8, 6), 8, 6, scene.conform_policy)
    monkeypatch.setattr(annotations, "projected_extent", lambda model, world: (-3.0, 9.0, 11.0, 20.0))
    found = annotations.annotate(scene, film, model, settings)
    assert {a.instance_id for a in found} == {int(i) for i in np.unique(ids) if i}
    for a in found:
        x0, y0, x1, y1 = a.loose
        t0, s0, t1, s1 = a.tight
        assert 0 <= x0 <= t0 <= t1 <= x1 <= 7 and 0 <= y0 <= s0 <= s1 <= y1 <= 5
        assert (x0, x1, y1) == (0, 7, 5)  # the whole width, down to the last row


CAPSULE_1E12 = """def Capsule "C" {
    uniform token axis = "Y"
    double height = 1.192092896e-7
    double radius = 1000000
    matrix4d xformOp:transform = ( (-0.32317429780960083, 0, 1000000, 0), (0.000001, -0, -5.128403186798096, 0), (0, 1000000, 6.676308631896973, 0), (-1.856064796447754, -5.7668232917785645, 0, 1) )
    uniform token[] xformOpOrder = ["xformOp:transform"]
}
"""


def test_16_coincident_caps_at_1e12_hit_as_mesh_query_ray_within_1e_6(tmp_path):
    """The fuzzer's capsule (finding 16) through its per-object wide BVH against wp.mesh_query_ray, rays from far
    around it aimed at its vertices: the same rays hit, with t within 1e-6 relative (issue 31's rule)."""
    from warp_rt.rendering.device_scene import build_device_scene
    from warp_rt.rendering.raycast_api import cast_rays_prebuilt

    scene = warp_rt.load_stage(write(tmp_path, CAPSULE_1E12 + CAPSULE_1E12.replace('"C"', '"D"')))
    dev = build_device_scene(scene, "cpu", flat=False)
    g = dev.data.geom
    wide_on = g.proto_wide_on
    assert wide_on.numpy().any()
    proto = scene.prototypes[int(scene.instances.prototype[0])]
    m = scene.instances.object_to_world[0]
    world = (np.c_[proto.points, np.ones(len(proto.points))] @ m.T)[:, :3]
    rng = np.random.default_rng(16)
    aim = world[rng.choice(len(world), 1500)]
    centre, size = world.mean(0), np.ptp(world, 0).max()
    eye = centre + rng.normal(size=(1500, 3)) * 3.0 * size
    d = aim - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o32, d32 = eye.astype(np.float32), d.astype(np.float32)
    wide = cast_rays_prebuilt(dev, o32, d32, threads=1)["t"].astype(np.float64)
    g.proto_wide_on = wp.zeros_like(wide_on)
    try:
        ref = cast_rays_prebuilt(dev, o32, d32, threads=1)["t"].astype(np.float64)
    finally:
        g.proto_wide_on = wide_on
    hit = np.isfinite(ref)
    assert hit.mean() > 0.25 and np.array_equal(np.isfinite(wide), hit)  # a near-flat disk: many rays graze past
    assert np.all(np.abs(wide[hit] - ref[hit]) <= 1e-6 * ref[hit])
