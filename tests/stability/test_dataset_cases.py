"""Hard cases of dataset annotations: geometry crossing the near plane, an empty view,
an instance cut by the image border."""

from __future__ import annotations

import json

import numpy as np
from datasets_helpers import HEIGHT, WIDTH, stage_text
from PIL import Image

from warp_rt.datasets import job_from_dict, render_item

FLOOR = '''
    def Mesh "Floor"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-50, -1.5, -50), (50, -1.5, -50), (50, -1.5, 50), (-50, -1.5, 50)]
        uniform bool doubleSided = 1
        token[] semantics:labels:class = ["floor"]
    }'''


def run(tmp_path, text: str, camera: str = "/World/Camera"):
    (tmp_path / "s.usda").write_text(text)
    job = job_from_dict({
        "stages": ["s.usda"], "cameras": [camera],
        "render": {"width": WIDTH, "height": HEIGHT, "integrator": "raycast"},
        "output": {"writers": ["basic", "coco"], "preview_items": 1},
    }, source="test", base_dir=str(tmp_path))
    return render_item(job, 0, str(tmp_path))


def boxes(tmp_path, kind: str):
    arr = np.load(tmp_path / f"bounding_box_2d_{kind}_0000.npy")
    paths = json.loads((tmp_path / f"bounding_box_2d_{kind}_prim_paths_0000.json").read_text())
    return dict(zip(paths, arr))


def test_floor_behind_the_camera_gets_a_loose_box_inside_the_image(tmp_path):
    run(tmp_path, stage_text(extra=FLOOR))
    tight, loose = boxes(tmp_path, "tight")["/World/Floor"], boxes(tmp_path, "loose")["/World/Floor"]
    assert loose["x_min"] == 0 and loose["x_max"] == WIDTH - 1 and loose["y_max"] == HEIGHT - 1
    assert loose["y_min"] <= tight["y_min"] and tight["y_min"] > HEIGHT // 2  # the horizon is at mid-height
    ids = np.array(Image.open(tmp_path / "instance_segmentation_0000.png"))
    assert np.all(ids[-1] != 0)


def test_a_view_of_nothing_writes_empty_annotations(tmp_path):
    text = stage_text().replace("double3 xformOp:translate = (0, 0, 10)", "double3 xformOp:translate = (0, 0, -10)")
    record = run(tmp_path, text)  # looking down -Z, away from everything
    assert record["instances"] == 0
    assert boxes(tmp_path, "tight") == {}
    frag = json.loads((tmp_path / "coco" / "item_0000.json").read_text())
    assert frag["annotations"] == []
    assert np.all(np.isinf(np.load(tmp_path / "distance_to_camera_0000.npy")))


def test_instance_cut_by_the_image_border(tmp_path):
    text = stage_text().replace("double3 xformOp:translate = (0, 0, 10)", "double3 xformOp:translate = (0.5, 0, 10)")
    run(tmp_path, text)
    tight, loose = boxes(tmp_path, "tight")["/World/Box"], boxes(tmp_path, "loose")["/World/Box"]
    assert tight["x_min"] == 0 and loose["x_min"] == 0
    # unoccluded: the projection touches at most the pixels next to those whose centres it covers
    assert loose["y_min"] <= tight["y_min"] and loose["x_max"] >= tight["x_max"] and loose["y_max"] >= tight["y_max"]
    assert max(tight["y_min"] - loose["y_min"], loose["x_max"] - tight["x_max"], loose["y_max"] - tight["y_max"]) <= 1
    assert tight["occlusionRatio"] == 0.0  # cut by the border is not occluded


class _FakePool:
    """A ProcessPoolExecutor stand-in for the local backend: item 1's worker dies in the first pool, and the
    pool notices it between two submissions (submit raises; the dead item's future fails at the next wait)."""

    pools: list = []

    def __init__(self, max_workers, mp_context):
        self.first = not _FakePool.pools
        self.submitted: list[int] = []
        self.dying = None
        _FakePool.pools.append(self)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def submit(self, fn, job_dict, index, out_dir, threads):
        from concurrent.futures import Future
        from concurrent.futures.process import BrokenProcessPool

        if self.dying is not None:  # the worker of item 1 is gone: the pool refuses work, its future fails
            self.dying.set_exception(BrokenProcessPool("a child process terminated abruptly"))
            raise BrokenProcessPool("a child process terminated abruptly")
        self.submitted.append(index)
        future = Future()
        if self.first and index == 1:
            self.dying = future  # still running when the next submission comes
        else:
            future.set_result({"index": index, "status": "done"})
        return future

    def shutdown(self, wait=True, cancel_futures=False):
        pass


def test_a_worker_dying_between_two_submissions_retries_its_item(monkeypatch):
    """Found by the suite under load: the local pool broke after a wait, so the next ``submit`` raised
    BrokenProcessPool out of the job.  Now the item not yet submitted waits for the new pool (uncharged)
    and the dead worker's item is retried there (charged one attempt)."""
    from warp_rt.datasets.executors import local

    _FakePool.pools = []
    monkeypatch.setattr(local, "ProcessPoolExecutor", _FakePool)
    records: list[dict] = []
    local.run({}, [0, 1, 2, 3], "unused", 2, None, 1, records.append)
    first, second = _FakePool.pools
    assert first.submitted == [0, 1] and second.submitted == [1, 2, 3]
    assert sorted(r["index"] for r in records) == [0, 1, 2, 3]
    attempts = {r["index"]: r["timing"]["attempts"] for r in records}
    assert attempts == {0: 1, 1: 2, 2: 1, 3: 1}
