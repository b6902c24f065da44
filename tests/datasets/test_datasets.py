"""warp_rt.datasets: annotations against closed forms and pycocotools, byte-identical execution
(local vs Ray, resumed, a worker killed), an item re-rendered alone from its manifest line."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from datasets_helpers import (
    APERTURE, FOCAL, HEIGHT, WIDTH, cube, manifest_without_timing, output_files, stage_text, write_job,
)
from PIL import Image

from warp_rt.datasets import job_from_dict, load_job, render_item, run_job
from warp_rt.datasets.item import KILL_ONCE_ENV
from warp_rt.datasets.manifest import read_manifest

pytest.importorskip("pycocotools")


def project_box(lo, hi, cam_z: float = 10.0):
    """Closed-form pinhole projection of an axis-aligned box seen by a camera at (0, 0, cam_z)
    looking down -Z (focal FOCAL, aperture APERTURE, image WIDTH x HEIGHT): (u0, v0, u1, v1) [px]."""
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    depth = cam_z - corners[:, 2]
    px_per_tan = WIDTH * FOCAL / APERTURE
    u = WIDTH / 2 + px_per_tan * corners[:, 0] / depth
    v = HEIGHT / 2 - px_per_tan * corners[:, 1] / depth
    return u.min(), v.min(), u.max(), v.max()


def single_item_job(tmp_path, text: str, writers=("basic", "coco")):
    stage = tmp_path / "s.usda"
    stage.write_text(text)
    return job_from_dict({
        "stages": [str(stage)], "cameras": ["/World/Camera"],
        "render": {"width": WIDTH, "height": HEIGHT, "integrator": "raycast"},
        "output": {"writers": list(writers), "preview_items": 0},
    }, source="test", base_dir=str(tmp_path))


# --- annotations on known scenes -------------------------------------------------------------


@pytest.fixture(scope="module")
def known_item(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("known")
    job = single_item_job(tmp, stage_text())
    record = render_item(job, 0, str(tmp))
    return tmp, job, record


def test_tight_boxes_are_mask_bounds_and_loose_boxes_the_projection(known_item):
    out, _, record = known_item
    boxes = np.load(out / "bounding_box_2d_tight_0000.npy")
    loose = np.load(out / "bounding_box_2d_loose_0000.npy")
    paths = json.loads((out / "bounding_box_2d_tight_prim_paths_0000.json").read_text())
    mapping = json.loads((out / "instance_segmentation_mapping_0000.json").read_text())
    ids = np.array(Image.open(out / "instance_segmentation_0000.png"))
    assert paths == ["/World/Box", "/World/Crate"]
    for box, path in zip(boxes, paths):
        iid = int(next(k for k, v in mapping.items() if v == path))
        ys, xs = np.nonzero(ids == iid)
        assert (box["x_min"], box["y_min"], box["x_max"], box["y_max"]) == (xs.min(), ys.min(), xs.max(), ys.max())
    # /World/Box: size 2 at (-1.5, 0, 0); fully in view, so its loose box is the projection itself
    u0, v0, u1, v1 = project_box((-2.5, -1.0, -1.0), (-0.5, 1.0, 1.0))
    expect = (int(np.floor(u0)), int(np.floor(v0)), int(np.ceil(u1)) - 1, int(np.ceil(v1)) - 1)
    got = loose[0]
    assert (got["x_min"], got["y_min"], got["x_max"], got["y_max"]) == expect
    labels = json.loads((out / "bounding_box_2d_tight_labels_0000.json").read_text())
    assert labels[str(boxes[0]["semanticId"])] == {"class": "box"}
    assert labels[str(boxes[1]["semanticId"])] == {"class": "crate"}
    box3d = np.load(out / "bounding_box_3d_0000.npy")
    np.testing.assert_allclose([box3d[0][k] for k in ("x_min", "y_min", "z_min", "x_max", "y_max", "z_max")],
                               [-1, -1, -1, 1, 1, 1])
    np.testing.assert_allclose(box3d[0]["transform"][3, :3], [-1.5, 0, 0])  # row-vector layout: translation last row
    cam3d = np.load(out / "bounding_box_3d_camera_0000.npy")
    np.testing.assert_allclose(cam3d[0]["transform"][3, :3], [-1.5, 0, -10], atol=1e-5)
    params = json.loads((out / "camera_params_0000.json").read_text())
    k = np.array(params["intrinsics"])
    assert k[0, 0] == pytest.approx(WIDTH * FOCAL / APERTURE) and k[0, 2] == pytest.approx(WIDTH / 2)
    view = np.array(params["cameraViewTransform"]).reshape(4, 4)
    np.testing.assert_allclose(view[3, :3], [0, 0, -10])


def test_occlusion_ratio_of_a_half_hidden_box(tmp_path):
    wall = '''
    def Cube "Wall"
    {
        double size = 1
        double3 xformOp:translate = (0, -1, 3)
        double3 xformOp:scale = (8, 2, 0.2)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
        token[] semantics:labels:class = ["wall"]
    }'''
    centred = cube("Box", 2.0, 0.0, 0.0, 0.0, "box")
    text = stage_text(extra=wall).replace(cube("Box", 2.0, -1.5, 0.0, 0.0, "box"), centred)
    text = text.replace(cube("Crate", 1.5, 1.5, 0.3, -1.0, "crate"), "")
    job = single_item_job(tmp_path, text, writers=("basic",))
    render_item(job, 0, str(tmp_path))
    boxes = np.load(tmp_path / "bounding_box_2d_tight_0000.npy")
    paths = json.loads((tmp_path / "bounding_box_2d_tight_prim_paths_0000.json").read_text())
    box = boxes[paths.index("/World/Box")]
    ids = np.array(Image.open(tmp_path / "instance_segmentation_0000.png"))
    visible = int(np.count_nonzero(ids == ids[int(box["y_min"]), int(box["x_min"])]))
    row = int(box["x_max"] - box["x_min"] + 1)  # pixels in one row of the box
    alone = visible / (1.0 - box["occlusionRatio"])
    assert abs(box["occlusionRatio"] - 0.5) * alone <= row, (box, visible, alone)
    assert 0.4 < box["occlusionRatio"] < 0.6
    assert boxes[paths.index("/World/Wall")]["occlusionRatio"] == pytest.approx(0.0)


# --- a job on both backends ------------------------------------------------------------------


@pytest.fixture(scope="module")
def job_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("job")
    return load_job(write_job(str(folder))), folder


@pytest.fixture(scope="module")
def local_run(job_dir):
    """The job on the local backend, the worker of item 3 killed (SIGKILL) once during it: the
    Ray run, the resumed run and a re-rendered item must all match these files."""
    job, folder = job_dir
    out = folder / "local"
    os.environ[KILL_ONCE_ENV] = f"3:{folder / 'killed'}"
    try:
        result = run_job(job, str(out), backend="local", workers=2)
    finally:
        del os.environ[KILL_ONCE_ENV]
    assert result.failed == () and result.rendered == len(job) == 8
    return out


@pytest.mark.subprocess
def test_coco_masks_decode_to_the_instance_masks(local_run):
    from pycocotools.coco import COCO

    coco = COCO(str(local_run / "coco" / "instances.json"))
    assert sorted(c["name"] for c in coco.loadCats(coco.getCatIds())) == ["box", "crate"]
    assert len(coco.getImgIds()) == 8
    checked = 0
    for img in coco.loadImgs(coco.getImgIds()):
        frame = f"{img['id']:04d}"
        ids = np.array(Image.open(local_run / f"instance_segmentation_{frame}.png"))
        mapping = json.loads((local_run / f"instance_segmentation_mapping_{frame}.json").read_text())
        by_path = {v: int(k) for k, v in mapping.items()}
        for ann in coco.loadAnns(coco.getAnnIds(imgIds=img["id"])):
            mask = coco.annToMask(ann)
            np.testing.assert_array_equal(mask, (ids == by_path[ann["prim_path"]]).astype(np.uint8))
            assert ann["area"] == int(mask.sum())
            checked += 1
    assert checked >= 8
    assert (local_run / "preview.png").is_file()


@pytest.mark.subprocess
def test_item_rerendered_alone_from_its_manifest_line(local_run, job_dir, tmp_path):
    job, _ = job_dir
    record = read_manifest(str(local_run))[5]
    assert record["randomized"]["edits"][1]["kind"] == "pose"
    fresh = render_item(job, 5, str(tmp_path), values=record["randomized"])
    assert fresh["files"] == record["files"]
    for rel in record["files"]:
        assert (tmp_path / rel).read_bytes() == (local_run / rel).read_bytes()


@pytest.fixture(scope="session")
def ray_session():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.mark.subprocess
def test_local_and_ray_give_identical_files(local_run, job_dir, ray_session):
    job, folder = job_dir
    out = folder / "ray"
    result = run_job(job, str(out), backend="ray", workers=2)
    assert result.failed == ()
    assert output_files(out) == output_files(local_run)
    assert manifest_without_timing(out) == manifest_without_timing(local_run)


@pytest.mark.subprocess
def test_killed_worker_is_retried_and_the_manifest_stays_consistent(local_run, job_dir):
    _, folder = job_dir
    assert (folder / "killed").exists()  # the worker of item 3 did die
    records = read_manifest(str(local_run))
    lines = (local_run / "manifest.jsonl").read_text().splitlines()
    assert [json.loads(line)["index"] for line in lines] == list(range(8))  # each item once, in order
    assert all(r["status"] == "done" for r in records.values())
    assert records[3]["timing"]["attempts"] >= 2
    for r in records.values():  # the files are those the manifest lists, with their checksums
        for rel, digest in r["files"].items():
            assert hashlib.sha256((local_run / rel).read_bytes()).hexdigest() == digest
    listed = {rel for r in records.values() for rel in r["files"]}
    job_level = {"preview.png", "coco/instances.json"}
    assert set(output_files(local_run)) == listed | job_level  # no stray temporary of the killed worker


@pytest.mark.subprocess
def test_killed_job_resumes_and_renders_only_the_missing_items(local_run, job_dir, tmp_path):
    job, folder = job_dir
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen(
        [sys.executable, "-m", "warp_rt.cli", "dataset", job.source, "--out", str(out), "--workers", "1"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(read_manifest(str(out))) < 3:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = read_manifest(str(out))
    assert 3 <= len(kept) < 8, "the job finished before it could be killed"
    stamps = {rel: os.stat(out / rel).st_mtime_ns for r in kept.values() for rel in r["files"]}
    result = run_job(job, str(out), backend="local", workers=2, resume=True)
    assert result.skipped == len(kept) and result.rendered == 8 - len(kept)
    assert {rel: os.stat(out / rel).st_mtime_ns for rel in stamps} == stamps  # kept items untouched
    lines = (out / "manifest.jsonl").read_text().splitlines()
    assert [json.loads(line)["index"] for line in lines] == list(range(8))
    assert sorted(output_files(out)) == sorted(output_files(local_run))
    assert output_files(out) == output_files(local_run)
    assert manifest_without_timing(out) == manifest_without_timing(local_run)


def test_orbit_camera_and_randomizers_apply_their_stored_values(tmp_path):
    material = '''
    def Scope "Looks"
    {
        def Material "Paint"
        {
            token outputs:surface.connect = </World/Looks/Paint/Surface.outputs:surface>
            def Shader "Surface"
            {
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor = (0.5, 0.5, 0.5)
                float inputs:roughness = 0.5
                token outputs:surface
            }
        }
    }'''
    (tmp_path / "s.usda").write_text(stage_text(extra=material))
    job = job_from_dict({
        "stages": ["s.usda"], "cameras": [], "draws": 3,
        "render": {"width": WIDTH, "height": HEIGHT, "integrator": "raycast"},
        "output": {"writers": ["basic"], "preview_items": 0},
        "camera": {"orbit": {"target": [0, 0, 0], "radius": [8, 9], "elevation": [10, 30], "azimuth": [0, 90]}},
        "randomize": [
            {"kind": "visibility", "prims": ["/World/Crate"], "probability": 0.5},
            {"kind": "material", "prims": ["/World/Looks/Paint"], "color_jitter": 0.2, "roughness_jitter": 0.1},
        ],
    }, source="test", base_dir=str(tmp_path))
    visible = []
    for index in range(3):
        rec = render_item(job, index, str(tmp_path))
        cam = rec["randomized"]["camera"]
        eye = np.array(cam["eye"])
        assert 8 <= np.linalg.norm(eye) <= 9
        elevation = np.degrees(np.arcsin(eye[1] / np.linalg.norm(eye)))  # Y up
        assert 10 <= elevation <= 30
        c2w = np.array(json.loads((tmp_path / f"camera_params_{index:04d}.json").read_text())["cameraToWorld"])
        np.testing.assert_allclose(c2w[:3, 3], eye, atol=1e-6)  # the rendered camera is the drawn one
        np.testing.assert_allclose(-c2w[:3, 2], -eye / np.linalg.norm(eye), atol=1e-6)  # looking at the target
        vis, mat = rec["randomized"]["edits"]
        assert abs(np.array(mat["diffuseColor"]) - 0.5).max() <= 0.2 and abs(mat["roughness"] - 0.5) <= 0.1
        paths = json.loads((tmp_path / f"bounding_box_2d_tight_prim_paths_{index:04d}.json").read_text())
        assert ("/World/Crate" in paths) == vis["visible"] or not vis["visible"]
        if not vis["visible"]:
            assert "/World/Crate" not in paths
        visible.append(vis["visible"])
    assert (tmp_path / "s.usda").read_text() == stage_text(extra=material)  # the user's file is untouched


def sphere_tangent_extent(c: float, depth: float, r: float) -> tuple[float, float]:
    """Extreme tangents x/depth of the lines through the eye tangent to a circle (centre c at depth, radius r)."""
    root = r * np.sqrt(c * c + depth * depth - r * r)
    return (c * depth - root) / (depth * depth - r * r), (c * depth + root) / (depth * depth - r * r)


def test_loose_box_of_a_sphere_is_its_silhouette_extent(tmp_path):
    ball = '''
    def Sphere "Ball"
    {
        double radius = 1.3
        double3 xformOp:translate = (0.9, -0.35, -1)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        token[] semantics:labels:class = ["ball"]
    }'''
    text = stage_text(extra=ball).replace(cube("Box", 2.0, -1.5, 0.0, 0.0, "box"), "")
    text = text.replace(cube("Crate", 1.5, 1.5, 0.3, -1.0, "crate"), "")
    job = single_item_job(tmp_path, text, writers=("basic",))
    render_item(job, 0, str(tmp_path))
    loose = np.load(tmp_path / "bounding_box_2d_loose_0000.npy")[0]
    px_per_tan = WIDTH * FOCAL / APERTURE
    tx = sphere_tangent_extent(0.9, 11.0, 1.3)
    ty = sphere_tangent_extent(-0.35, 11.0, 1.3)
    u0, u1 = WIDTH / 2 + px_per_tan * tx[0], WIDTH / 2 + px_per_tan * tx[1]
    v0, v1 = HEIGHT / 2 - px_per_tan * ty[1], HEIGHT / 2 - px_per_tan * ty[0]
    for edge in (u0, u1, v0, v1):  # the 64-gon is within 0.01 px of the silhouette here: no edge that close
        assert abs(edge - round(edge)) > 0.02
    expect = (int(np.floor(u0)), int(np.floor(v0)), int(np.ceil(u1)) - 1, int(np.ceil(v1)) - 1)
    assert (loose["x_min"], loose["y_min"], loose["x_max"], loose["y_max"]) == expect


def test_dome_texture_rotation_box_camera_and_temperature_reach_the_scene(tmp_path):
    from warp_rt.datasets.item import build_scene
    from warp_rt.core.scene import LightKind

    for name, colour in (("red.png", (255, 0, 0)), ("blue.png", (0, 0, 255))):
        Image.new("RGB", (8, 4), colour).save(tmp_path / name)
    dome = '''
    def DomeLight "Sky"
    {
        float inputs:intensity = 1
        asset inputs:texture:file = @red.png@
    }'''
    (tmp_path / "s.usda").write_text(stage_text(extra=dome))
    job = job_from_dict({
        "stages": ["s.usda"], "cameras": ["/World/Camera"], "draws": 4,
        "render": {"width": WIDTH, "height": HEIGHT},
        "camera": {"box": {"min": [-1, 0, 8], "max": [1, 1, 9], "target": [0, 0, 0]}},
        "randomize": [
            {"kind": "dome", "prims": ["/World/Sky"], "rotation": [-90, 90], "textures": ["red.png", "blue.png"]},
            {"kind": "light", "prims": ["/World/Light"], "temperature": [3000, 4000]},
        ],
    }, source="test", base_dir=str(tmp_path))
    chosen = set()
    for index in range(4):
        scene, values = build_scene(job, job.item(index))
        cam = values["camera"]
        assert np.all(np.array(cam["eye"]) >= [-1, 0, 8]) and np.all(np.array(cam["eye"]) <= [1, 1, 9])
        c2w = next(c for c in scene.cameras if c.path == "/World/Camera").camera_to_world
        np.testing.assert_allclose(c2w[:3, 3], cam["eye"], atol=1e-9)
        dome_edit, light_edit = values["edits"]
        sky = next(light for light in scene.lights if light.kind == LightKind.DOME)
        angle = np.radians(dome_edit["rotation"])
        np.testing.assert_allclose(sky.object_to_world[:3, :3],
                                   [[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]],
                                   atol=1e-9)
        texture = scene.textures[sky.texture]
        red = dome_edit["texture"].endswith("red.png")
        assert (texture.pixels[..., 0].mean() > texture.pixels[..., 2].mean()) == red
        chosen.add(dome_edit["texture"])
        sphere = next(light for light in scene.lights if light.path == "/World/Light")
        r, g, b = sphere.radiance
        assert r > b and 3000 <= light_edit["temperature"] <= 4000  # a warm colour temperature
        # drawing again from the same item gives the same values
        assert build_scene(job, job.item(index))[1] == values
    assert len(chosen) == 2


# --- lidar clouds in a job -------------------------------------------------------------------


def test_lidar_table_writes_each_items_cloud_as_ply(tmp_path):
    """A job with [lidar] gets the lidar_ply writer: lidar_NNNN.ply equals a scan of the item's scene
    (same sensor, preset, seed), it is in the manifest record with its checksum, and the ranges are the
    cube faces' (the sensor sits on the camera's axis, 10 units in front of the scene, its +Z along the
    stage's +Y up axis)."""
    from warp_rt.datasets.item import build_scene
    from warp_rt.sensors.lidar import LidarSettings, scan
    from warp_rt.sensors.lidar.output import read_ply

    extra = '''def Xform "Lidar"
    {
        double3 xformOp:translate = (0, 0, 10)
        float xformOp:rotateX = -90
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]
    }'''
    stage = tmp_path / "s.usda"
    stage.write_text(stage_text(extra=extra))
    job = job_from_dict({
        "stages": [str(stage)], "cameras": ["/World/Camera"],
        "render": {"width": WIDTH, "height": HEIGHT, "integrator": "raycast"},
        "output": {"writers": ["basic"], "preview_items": 0},
        "lidar": {"sensor": "/World/Lidar", "preset": "velodyne_vlp16", "noise": False},
    }, source="test", base_dir=str(tmp_path))
    assert "lidar_ply" in job.output.writers
    record = render_item(job, 0, str(tmp_path))
    assert "lidar_0000.ply" in record["files"]
    cloud = read_ply(tmp_path / "lidar_0000.ply")
    scene, _ = build_scene(job, job.item(0))
    expected = scan(scene, "/World/Lidar", LidarSettings(preset="velodyne_vlp16", noise=False,
                                                          seed=job.item(0).item_seed))
    assert len(cloud) == len(expected) > 0
    for name in ("x", "y", "z", "intensity", "ring", "instance_id"):
        np.testing.assert_array_equal(np.asarray(cloud[name]), expected[name])
    r = np.sqrt(expected["x"].astype(np.float64) ** 2 + expected["y"] ** 2 + expected["z"] ** 2)
    # the nearest geometry is the Box's front face (z = 1) and the Crate; nothing is closer than 10 - 1.75
    assert r.min() > 10.0 - 1.75 - 1e-3
