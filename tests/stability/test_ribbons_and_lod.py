"""Hard cases of oriented ribbons (BasisCurves with normals) and of the automatic subdivision level.

Ribbons: zero normals, normals along the curve, repeated points, single-vertex and zero-width curves,
huge widths: they load with finite points and unit normals and render finite depths (or nothing).
Automatic level: a camera inside the mesh, an orthographic camera, a cage of equal points, a mesh
1e30 away: the level stays within its caps.
"""

from __future__ import annotations

import numpy as np
import pytest

import warp_rt
from warp_rt.usd.subdiv_lod import AUTO_MAX_LEVEL, AUTO_MIN_LEVEL

CAMERA = ('def Camera "Cam"\n{\n    double3 xformOp:translate = (0, 0, 10)\n'
          '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n')


def curve(points: str, normals: str, interp: str = "vertex", counts: str = "[2]", width: str = "0.5",
          ctype: str = "linear") -> str:
    return (f'def BasisCurves "C"\n{{\n    uniform token type = "{ctype}"\n    int[] curveVertexCounts = {counts}\n'
            f'    point3f[] points = {points}\n    float[] widths = [{width}]\n'
            f'    normal3f[] normals = {normals} (\n        interpolation = "{interp}"\n    )\n}}\n')


RIBBON_CASES = {
    "zero_normal": curve("[(-1, 0, 0), (1, 0, 0)]", "[(0, 0, 0), (0, 0, 0)]"),
    "normal_along_curve": curve("[(-1, 0, 0), (1, 0, 0)]", "[(1, 0, 0), (1, 0, 0)]"),
    "repeated_points": curve("[(0, 0, 0), (0, 0, 0), (1, 0, 0)]", "[(0, 0, 1)]", "constant", "[3]"),
    "all_points_equal": curve("[(0, 0, 0), (0, 0, 0)]", "[(0, 0, 1)]", "constant"),
    "single_vertex": curve("[(0, 0, 0)]", "[(0, 0, 1)]", "constant", "[1]"),
    "zero_width": curve("[(-1, 0, 0), (1, 0, 0)]", "[(0, 0, 1)]", "constant", width="0"),
    "huge_width": curve("[(-1, 0, 0), (1, 0, 0)]", "[(0, 0, 1)]", "constant", width="1e6"),
    "cubic_too_short": curve("[(-1, 0, 0), (0, 1, 0), (1, 0, 0)]", "[(0, 0, 1), (0, 0, 1), (0, 0, 1)]",
                             counts="[3]", ctype="cubic"),
    "periodic_varying": curve("[(-1, 0, 0), (0, 1, 0), (1, 0, 0), (0, -1, 0)]",
                              "[(0, 0, 1), (0, 0, 1), (0, 0, 1), (0, 0, 1)]", "varying", "[4]", ctype="cubic")
    .replace('type = "cubic"', 'type = "cubic"\n    uniform token basis = "bspline"\n    uniform token wrap = "periodic"'),
}


@pytest.mark.parametrize("name", sorted(RIBBON_CASES))
def test_hard_ribbons_load_finite_and_render(name, tmp_path):
    path = tmp_path / f"{name}.usda"
    path.write_text(f'#usda 1.0\n(\n    upAxis = "Y"\n)\ndef Sphere "S"\n{{\n    double radius = 0.1\n'
                    f'    double3 xformOp:translate = (0, 0, -5)\n    uniform token[] xformOpOrder = ["xformOp:translate"]\n}}\n'
                    f'{RIBBON_CASES[name]}{CAMERA}')
    scene = warp_rt.load_stage(str(path))
    drawn = name not in ("single_vertex", "zero_width")
    assert len(scene.prototypes) == int(drawn)
    if not drawn:  # nothing to draw: said once, not dropped silently
        assert scene.warnings.entries["BasisCurves has nothing to draw (no points, or zero widths)"] == ["/C"]
    for proto in scene.prototypes:
        assert np.all(np.isfinite(proto.points)) and np.all(np.isfinite(proto.corner_normals))
        np.testing.assert_allclose(np.linalg.norm(proto.corner_normals, axis=-1), 1.0, atol=1e-5)
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=16, height=12, aovs=("distance_to_camera",)))
    depth = film.aovs["distance_to_camera"]
    assert np.all(np.isfinite(depth) | np.isinf(depth)) and np.all(depth > 0)
    assert np.all(np.isfinite(film.beauty))


def _cube(z: float) -> str:
    return ('def Mesh "M"\n{\n    int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]\n'
            '    int[] faceVertexIndices = [0, 2, 3, 1, 4, 5, 7, 6, 0, 1, 5, 4, 2, 6, 7, 3, 0, 4, 6, 2, 1, 3, 7, 5]\n'
            '    point3f[] points = [(-1, -1, -1), (1, -1, -1), (-1, 1, -1), (1, 1, -1), (-1, -1, 1), (1, -1, 1),'
            ' (-1, 1, 1), (1, 1, 1)]\n'
            f'    double3 xformOp:translate = (0, 0, {z})\n    uniform token[] xformOpOrder = ["xformOp:translate"]\n}}\n')


LOD_CASES = {
    "camera_inside_the_mesh": (_cube(10.0) + CAMERA, AUTO_MAX_LEVEL),
    "mesh_1e30_away": (_cube(-1e30) + CAMERA, AUTO_MIN_LEVEL),
    "orthographic": (_cube(0.0) + CAMERA.replace('def Camera "Cam"\n{\n',
                                                 'def Camera "Cam"\n{\n    token projection = "orthographic"\n'), None),
    "all_points_equal": (_cube(0.0).replace("(-1", "(0").replace("(1", "(0").replace(", -1", ", 0")
                         .replace(", 1)", ", 0)").replace(", 1,", ", 0,") + CAMERA, AUTO_MIN_LEVEL),
}


@pytest.mark.parametrize("name", sorted(LOD_CASES))
def test_auto_level_hard_cases_stay_within_the_caps(name, tmp_path):
    body, want = LOD_CASES[name]
    path = tmp_path / f"{name}.usda"
    path.write_text(f'#usda 1.0\n(\n    upAxis = "Y"\n)\n{body}')
    scene = warp_rt.load_stage(str(path), view_resolution=(64, 48))
    for proto in scene.prototypes:
        level = int(proto.subdivision.split("level ")[1].split()[0])
        assert AUTO_MIN_LEVEL <= level <= AUTO_MAX_LEVEL
        if want is not None:
            assert level == want, proto.subdivision
        assert np.all(np.isfinite(proto.points))


@pytest.mark.parametrize("scheme", ["catmullClark", "loop", "bilinear"])
def test_subdivision_mesh_without_a_polygon_is_warned_not_refined(scheme, tmp_path):
    """Found by the fuzzer: a subdivision mesh whose faces all have fewer than 3 vertices (with a crease)
    crashed the refiner (an int64 bincount of no edges); it is the cage path's 'no faces' warning."""
    path = tmp_path / f"{scheme}.usda"
    path.write_text(
        f'#usda 1.0\n(\n    upAxis = "Y"\n)\ndef Mesh "M"\n{{\n    uniform token subdivisionScheme = "{scheme}"\n'
        '    int[] faceVertexCounts = [1, 2]\n    int[] faceVertexIndices = [0, 1, 2]\n'
        '    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n    int[] creaseIndices = [0, 1]\n'
        '    int[] creaseLengths = [2]\n    float[] creaseSharpnesses = [inf]\n}\n'
        'def Sphere "S"\n{\n}\n' + CAMERA)
    scene = warp_rt.load_stage(str(path))
    assert scene.warnings.entries["mesh has no faces"] == ["/M"]
    assert not scene.prototypes


def test_curve_segment_beyond_float32_is_skipped_with_one_warning(tmp_path):
    """Found by fuzzing: a tube segment between points near -3e38 and +3e38 is longer than float32 holds
    (a raw numpy overflow warning before); it is skipped and said once, the rest of the curve is drawn."""
    import warnings

    path = tmp_path / "far.usda"
    path.write_text('#usda 1.0\n(\n    upAxis = "Y"\n)\ndef BasisCurves "C"\n{\n    uniform token type = "linear"\n'
                    '    int[] curveVertexCounts = [3]\n    point3f[] points = [(-3e38, 0, 0), (3e38, 0, 0), (3e38, 1, 0)]\n'
                    '    float[] widths = [0.5]\n}\n' + CAMERA)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no raw RuntimeWarning
        scene = warp_rt.load_stage(str(path))
    assert scene.warnings.entries["BasisCurves segments or widths beyond float32 range skipped"] == ["/C"]
    assert np.all(np.isfinite(scene.shapes.params)) and len(scene.shapes.kind) == 4  # 3 joints + the short segment


def test_ribbon_pushed_beyond_float32_by_its_width_is_skipped(tmp_path):
    import warnings

    path = tmp_path / "wide.usda"
    path.write_text('#usda 1.0\n(\n    upAxis = "Y"\n)\ndef BasisCurves "C"\n{\n    uniform token type = "linear"\n'
                    '    int[] curveVertexCounts = [2, 2]\n    point3f[] points = [(0, 3e38, 0), (1, 3e38, 0), (0, 0, 0), (1, 0, 0)]\n'
                    '    float[] widths = [3e38, 3e38, 0.5, 0.5] (\n        interpolation = "vertex"\n    )\n'
                    '    normal3f[] normals = [(0, 0, 1)] (\n        interpolation = "constant"\n    )\n}\n' + CAMERA)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = warp_rt.load_stage(str(path))
    assert scene.warnings.entries["BasisCurves segments or widths beyond float32 range skipped"] == ["/C"]
    (proto,) = scene.prototypes
    assert proto.num_triangles == 2 and len(proto.points) == 4 and np.abs(proto.points).max() < 2  # the second strip
