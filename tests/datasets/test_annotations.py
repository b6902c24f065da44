"""datasets.annotations.scene_with_only: the one-instance scene an annotation pass renders keeps its motion."""

from __future__ import annotations

import warp_rt
from warp_rt.datasets.annotations import scene_with_only
from warp_rt.rendering.features import compute_features

STAGE = """#usda 1.0
(
    upAxis = "Z"
    startTimeCode = 0
    endTimeCode = 2
)
def Camera "cam"
{
    float shutter:open = -0.5
    float shutter:close = 0.5
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Mesh "still"
{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-3, -1, 0), (-1, -1, 0), (-1, 1, 0), (-3, 1, 0)]
}
def Cube "box"
{
    double size = 1
    double3 xformOp:translate.timeSamples = { 0: (0, 0, 0), 2: (0, 2, 0) }
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Mesh "moving"
{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(1, -1, 0), (3, -1, 0), (3, 1, 0), (1, 1, 0)]
    double3 xformOp:translate.timeSamples = { 0: (0, 0, 0), 2: (0, 4, 0) }
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
"""


def test_one_instance_scene_renumbers_the_motion_of_its_rows(tmp_path):
    """Each object's scene keeps its own keys, at its new row, and none of the others' (an index past the end
    of the one-row table made the motion switches raise, as the fuzzer found)."""
    import numpy as np

    path = tmp_path / "moving.usda"
    path.write_text(STAGE)
    scene = warp_rt.load_stage(str(path), time=1.0)
    motion = scene.motion
    moving_ids = {int(scene.instances.instance_id[r]) for r in motion.instances}
    moving_ids |= {int(scene.shapes.instance_id[r]) for r in motion.shapes}
    paths = {int(i): p for i, (p, _) in scene.instance_paths.items()}
    assert {paths[i] for i in moving_ids} == {"/box", "/moving"}
    settings = warp_rt.RenderSettings(width=8, height=8, integrator="raycast", motion_blur=True).validate()
    for iid, prim in paths.items():
        sub = scene_with_only(scene, iid)
        rows = np.nonzero(scene.instances.instance_id == iid)[0]
        srows = np.nonzero(scene.shapes.instance_id == iid)[0]
        want = {new: id(motion.instances[int(old)]) for new, old in enumerate(rows) if int(old) in motion.instances}
        want_s = {new: id(motion.shapes[int(old)]) for new, old in enumerate(srows) if int(old) in motion.shapes}
        assert {r: id(k) for r, k in sub.motion.instances.items()} == want, prim
        assert {r: id(k) for r, k in sub.motion.shapes.items()} == want_s, prim
        assert all(r < len(sub.instances.instance_id) for r in sub.motion.instances)
        assert compute_features(sub, settings).motion_blur == (iid in moving_ids), prim  # raised before
