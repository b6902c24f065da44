"""The automatic subdivision level (``--subdiv-level auto``, the default): refined edges project to about
``AUTO_EDGE_PIXELS`` pixels in the render camera (``warp_rt.usd.subdiv_lod``), checked against the rule's
closed form; an explicit level wins; placements at different distances get their own levels."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import warp_rt
from warp_rt.cli import main
from warp_rt.usd.subdiv_lod import AUTO_EDGE_PIXELS, AUTO_MAX_LEVEL, AUTO_MIN_LEVEL

#: A Catmull-Clark cube of side 2 (cage edges all 2 long), no subdivisionScheme authored (the fallback).
CUBE = """
def Mesh "{name}"
{{
    int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
    int[] faceVertexIndices = [0, 2, 3, 1, 4, 5, 7, 6, 0, 1, 5, 4, 2, 6, 7, 3, 0, 4, 6, 2, 1, 3, 7, 5]
    point3f[] points = [(-1, -1, -1), (1, -1, -1), (-1, 1, -1), (1, 1, -1), (-1, -1, 1), (1, -1, 1), (-1, 1, 1), (1, 1, 1)]
    double3 xformOp:translate = (0, 0, {z})
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
"""
CAMERAS = """
def Camera "Cam"
{
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Camera "Wide"
{
    float focalLength = 12.5
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
"""
NEAR_Z, FAR_Z = 0.0, -150.0
RES = (64, 48)


def expected_level(z: float, focal_length: float = 50.0, width: int = RES[0]) -> int:
    """The rule in closed form: cage edge 2, camera at z = 10, nearest point of the bounding sphere
    (radius sqrt(3)) at 10 - z - sqrt(3); focal length in pixels = focalLength / 20.955 * width."""
    pixels = 2.0 * (focal_length / 20.955 * width) / (10.0 - z - math.sqrt(3.0))
    level = math.ceil(math.log2(pixels / AUTO_EDGE_PIXELS)) if pixels > AUTO_EDGE_PIXELS else 0
    return min(max(level, AUTO_MIN_LEVEL), AUTO_MAX_LEVEL)


@pytest.fixture(scope="module")
def stage(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("lod") / "lod.usda"
    body = CUBE.format(name="Near", z=NEAR_Z) + CUBE.format(name="Far", z=FAR_Z) + CAMERAS
    path.write_text(f'#usda 1.0\n(\n    upAxis = "Y"\n)\n{body}\n')
    return str(path)


def levels(scene) -> dict[str, int]:
    return {p.path: int(p.subdivision.split("level ")[1].split()[0]) for p in scene.prototypes}


def test_far_mesh_gets_a_lower_level_than_a_near_one(stage):
    scene = warp_rt.load_stage(stage, view_resolution=RES)
    got = levels(scene)
    assert got == {"/Near": expected_level(NEAR_Z), "/Far": expected_level(FAR_Z)}
    assert got["/Near"] == 4 and got["/Far"] == 1  # the closed form's values, stated: the test can fail
    # refined faces: 6 quads * 4^L, 2 triangles each
    tris = {p.path: p.num_triangles for p in scene.prototypes}
    assert tris == {"/Near": 6 * 4 ** 4 * 2, "/Far": 6 * 4 * 2}
    assert "auto: refined edges ~4 px from /Cam at 64x48" in scene.prototypes[0].subdivision


def test_level_follows_the_render_camera_and_resolution(stage):
    wide = levels(warp_rt.load_stage(stage, view_resolution=RES, view_camera="/Wide"))
    assert wide == {"/Near": expected_level(NEAR_Z, 12.5), "/Far": expected_level(FAR_Z, 12.5)}
    assert wide["/Near"] == 2  # a quarter of the focal length: two levels fewer
    big = levels(warp_rt.load_stage(stage, view_resolution=(1024, 768)))
    assert big["/Far"] == expected_level(FAR_Z, width=1024) == 3  # 16x the pixels: edges ~31 px, 3 halvings


def test_explicit_level_wins(stage):
    assert levels(warp_rt.load_stage(stage, subdiv_level=2, view_resolution=RES)) == {"/Near": 2, "/Far": 2}
    assert all(p.subdivision == "" for p in warp_rt.load_stage(stage, subdiv_level=0).prototypes)


def test_instances_at_two_distances_get_two_levels(tmp_path):
    """One mesh referenced twice (one source prim): each placement gets the level its distance asks for."""
    body = ('def Xform "A" ( prepend references = </Proto> )\n{\n    double3 xformOp:translate = (0, 0, 0)\n'
            '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n'
            'def Xform "B" ( prepend references = </Proto> )\n{\n    double3 xformOp:translate = (0, 0, -150)\n'
            '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n'
            'over "Proto" ( instanceable = true )\n{\n' + CUBE.format(name="Geo", z=0.0) + "}\n" + CAMERAS)
    path = tmp_path / "inst.usda"
    path.write_text(f'#usda 1.0\n(\n    upAxis = "Y"\n)\n{body}\n')
    scene = warp_rt.load_stage(str(path), view_resolution=RES)
    by_level = sorted(int(p.subdivision.split("level ")[1].split()[0]) for p in scene.prototypes)
    assert by_level == [expected_level(FAR_Z), expected_level(NEAR_Z)]
    assert len(scene.instances) == 2


def test_cli_accepts_auto_and_info_documents_the_rule(stage, capsys):
    assert main(["info", stage, "--subdiv-level", "auto"]) == 0
    out = capsys.readouterr().out
    assert "/Near  catmullClark level" in out and "auto: refined edges ~4 px from /Cam" in out
    assert main(["info", stage, "--subdiv-level", "1"]) == 0
    out = capsys.readouterr().out
    assert "/Near  catmullClark level 1 (limit surface)\n" in out
    assert main(["info", stage, "--subdiv-level", "fine"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--subdiv-level" in err and "'auto'" in err
    assert Path(stage).exists()
