"""KITTI outputs (warp_rt.io.kitti, the dataset job's ``kitti`` writer), read back with numpy and checked
against closed forms, pxr's transforms, the masks of the basic writer and the KITTI devkit's box formula."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from datasets_helpers import HEIGHT, WIDTH, stage_text

from warp_rt.cli import main
from warp_rt.io import kitti
from paths import REPO

ROOT = REPO
LIDAR_STAGE = ROOT / "stages" / "lidar_demo.usda"


def test_velodyne_bin_is_the_ply_cloud(tmp_path):
    """lidar -o scan.bin: float32 N x 4 = the PLY's x, y, z bit for bit and its reflectivity clipped to [0, 1]."""
    from warp_rt.sensors.lidar.output import read_ply

    args = ["lidar", str(LIDAR_STAGE), "--sensor", "/World/Car/Lidar", "--preset", "velodyne_vlp16", "--no-noise"]
    assert main([*args, "-o", str(tmp_path / "scan.bin")]) == 0
    assert main([*args, "-o", str(tmp_path / "scan.ply")]) == 0
    raw = np.fromfile(tmp_path / "scan.bin", dtype="<f4")
    ply = read_ply(tmp_path / "scan.ply")
    assert raw.size == 4 * len(ply) and len(ply) > 1000
    velo = raw.reshape(-1, 4)
    for i, name in enumerate("xyz"):
        np.testing.assert_array_equal(velo[:, i], ply[name])
    np.testing.assert_array_equal(velo[:, 3], np.clip(ply["reflectivity"], 0.0, 1.0))
    assert 0.0 <= velo[:, 3].min() and velo[:, 3].max() <= 1.0 and velo[:, 3].max() > 0.1


@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, -75.0, 160.0])
def test_oriented_box_is_the_devkit_box(yaw_deg):
    """oriented_box of a scaled box turned about the vertical, seen by a level camera, rebuilt with the
    devkit's computeBox3D corners, gives the box's own eight corners; rotation_y is minus the yaw about +Y up."""
    lo, hi = np.array([-0.5, -0.5, -0.5]), np.array([0.5, 0.5, 0.5])
    scale = np.diag([4.2, 1.6, 1.8])  # length along the object's x, height along y (up), width along z
    yaw = math.radians(yaw_deg)
    rot_up = np.array([[math.cos(yaw), 0, math.sin(yaw)], [0, 1, 0], [-math.sin(yaw), 0, math.cos(yaw)]])
    obj_to_usd_cam = np.eye(4)
    obj_to_usd_cam[:3, :3] = rot_up @ scale
    obj_to_usd_cam[:3, 3] = (2.0, -0.7, -15.0)  # USD camera: 15 m ahead, below the eye
    m = kitti.USD_TO_CAM @ obj_to_usd_cam
    h, w, l, loc, ry = kitti.oriented_box(lo, hi, m)
    assert (h, w, l) == pytest.approx((1.6, 1.8, 4.2))
    np.testing.assert_allclose(loc, (2.0, 0.7 + 0.8, 15.0), atol=1e-12)  # bottom centre, y down
    assert kitti.wrap_angle(ry) == pytest.approx(kitti.wrap_angle(-yaw), abs=1e-12)
    corners = kitti.box_corners(h, w, l, loc, ry)
    own = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    own = own @ m[:3, :3].T + m[:3, 3]
    assert np.abs(np.sort(corners, axis=0) - np.sort(own, axis=0)).max() < 1e-9
    for c in own:
        assert np.min(np.linalg.norm(corners - c, axis=1)) < 1e-9


def test_label_fields_closed_forms():
    assert kitti.truncation((-10.0, 0.0, 10.0, 10.0), 32, 24) == pytest.approx(0.5)
    assert kitti.truncation((2.0, 3.0, 20.0, 20.0), 32, 24) == 0.0
    assert kitti.truncation((40.0, 3.0, 50.0, 20.0), 32, 24) == 1.0
    assert [kitti.occlusion_level(f) for f in (0.0, 0.09, 0.1, 0.49, 0.5, 1.0)] == [0, 0, 1, 1, 2, 2]
    assert [kitti.kitti_type(s) for s in ("car", "class:pedestrian", "person", "traffic cone")] == \
        ["Car", "Pedestrian", "Pedestrian", "Traffic_cone"]
    line = kitti.label_line("Car", 0.0, 1, (1, 2, 3, 4), 1.5, 1.6, 3.9, np.array([1.0, 1.7, 10.0]), 0.2)
    (parsed,) = kitti.read_labels(line)
    assert parsed["alpha"] == pytest.approx(0.2 - math.atan2(1.0, 10.0), abs=0.005)
    assert parsed["location"] == [1.0, 1.7, 10.0] and parsed["dimensions"] == [1.5, 1.6, 3.9]


# --- the dataset job's kitti writer ------------------------------------------------------------------

MPU = 0.5
BIN = '''def Cube "Bin"
    {
        double size = 1
        double3 xformOp:translate = (0, -1.2, 3)
        float xformOp:rotateY = 30
        float3 xformOp:scale = (2, 1, 1)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY", "xformOp:scale"]
        token[] semantics:labels:class = ["car"]
    }
    def Xform "Lidar"
    {
        double3 xformOp:translate = (0, 0, 10)
        float xformOp:rotateX = -90
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]
    }'''


@pytest.fixture(scope="module")
def kitti_item(tmp_path_factory):
    from warp_rt.datasets import job_from_dict, render_item

    tmp = tmp_path_factory.mktemp("kitti")
    stage = tmp / "s.usda"
    stage.write_text(stage_text(extra=BIN).replace("metersPerUnit = 1", f"metersPerUnit = {MPU}"))
    job = job_from_dict({
        "stages": [str(stage)], "cameras": ["/World/Camera"],
        "render": {"width": WIDTH, "height": HEIGHT, "integrator": "raycast"},
        "output": {"writers": ["basic", "kitti", "mcap"], "preview_items": 0},
        "lidar": {"sensor": "/World/Lidar", "preset": "velodyne_vlp16", "noise": False},
    }, source="test", base_dir=str(tmp))
    record = render_item(job, 0, str(tmp))
    return tmp, stage, record


def test_kitti_layout_and_calib(kitti_item):
    """The four folders; P2 = [K | 0] with K the pinhole's closed form; Tr_velo_to_cam = the camera's and
    lidar's pxr world transforms (metres), REP 103 lidar axes to KITTI camera axes."""
    from datasets_helpers import APERTURE, FOCAL
    from pxr import Usd, UsdGeom

    tmp, stage_path, record = kitti_item
    for rel in ("image_2/000000.png", "velodyne/000000.bin", "calib/000000.txt", "label_2/000000.txt",
                "ros2_0000.mcap"):
        assert rel in record["files"], rel
    calib = kitti.read_calib((tmp / "calib/000000.txt").read_text())
    assert sorted(calib) == ["P0", "P1", "P2", "P3", "R0_rect", "Tr_imu_to_velo", "Tr_velo_to_cam"]
    f = WIDTH * FOCAL / APERTURE  # USD authors these as float32: K to 1e-7
    K = np.array([[f, 0, WIDTH / 2 - 0.5], [0, f, HEIGHT / 2 - 0.5], [0, 0, 1]])
    np.testing.assert_allclose(calib["P2"], np.hstack([K, np.zeros((3, 1))]), rtol=1e-6)  # float focalLength
    np.testing.assert_array_equal(calib["R0_rect"], np.eye(3))
    stage = Usd.Stage.Open(str(stage_path))
    world = {p: np.array(UsdGeom.Xformable(stage.GetPrimAtPath(p)).ComputeLocalToWorldTransform(
        Usd.TimeCode.Default())).T for p in ("/World/Camera", "/World/Lidar")}
    for m in world.values():
        m[:3, 3] *= MPU
    expected = np.diag([1.0, -1.0, -1.0, 1.0]) @ np.linalg.inv(world["/World/Camera"]) @ world["/World/Lidar"]
    np.testing.assert_allclose(calib["Tr_velo_to_cam"], expected[:3], atol=1e-12)


def test_velodyne_points_project_onto_their_objects(kitti_item):
    """Velodyne points through Tr_velo_to_cam and P2 land in the 2D box of the instance they hit
    (instance ids from the lidar_ply cloud of the same scan, same order)."""
    from PIL import Image

    from warp_rt.sensors.lidar.output import read_ply

    tmp, _, _ = kitti_item
    velo = kitti.read_velodyne(tmp / "velodyne/000000.bin")
    ply = read_ply(tmp / "lidar_0000.ply")
    np.testing.assert_array_equal(velo[:, 0], ply["x"])
    calib = kitti.read_calib((tmp / "calib/000000.txt").read_text())
    cam = velo[:, :3].astype(np.float64) @ calib["Tr_velo_to_cam"][:, :3].T + calib["Tr_velo_to_cam"][:, 3]
    front = cam[:, 2] > 0
    uvw = cam @ calib["P2"][:, :3].T
    u, v = uvw[:, 0] / uvw[:, 2], uvw[:, 1] / uvw[:, 2]
    inst = np.asarray(Image.open(tmp / "instance_segmentation_0000.png"), np.int64)
    mapping = json.loads((tmp / "instance_segmentation_mapping_0000.json").read_text())
    checked = 0
    for id_text, prim in mapping.items():
        if prim not in ("/World/Box", "/World/Bin"):
            continue
        ys, xs = np.nonzero(inst == int(id_text))
        hit = front & (ply["instance_id"] == int(id_text)) & (u >= 0) & (u < WIDTH) & (v >= 0) & (v < HEIGHT)
        # a point on the object projects within a pixel of the object's own pixels' bounds
        assert hit.sum() > 5, prim
        assert u[hit].min() > xs.min() - 1.0 and u[hit].max() < xs.max() + 2.0, prim
        assert v[hit].min() > ys.min() - 1.0 and v[hit].max() < ys.max() + 2.0, prim
        checked += 1
    assert checked == 2


def test_labels_are_the_instances_boxes(kitti_item):
    """label_2: the rotated 'car' Bin (2 x 1 x 1 units at metersPerUnit 0.5, yaw +30 degrees about +Y up)
    has KITTI's known answer; every line's 2D box is its mask's bounds (basic writer) and its occlusion the
    level of basic's occlusionRatio."""
    from PIL import Image

    tmp, _, _ = kitti_item
    labels = kitti.read_labels((tmp / "label_2/000000.txt").read_text())
    by_type = {}
    for lab in labels:
        by_type.setdefault(lab["type"], []).append(lab)
    assert sorted(by_type) == ["Box", "Car", "Crate"]
    (car,) = by_type["Car"]
    assert car["dimensions"] == pytest.approx([0.5, 0.5, 1.0], abs=0.005)  # h w l
    assert car["location"] == pytest.approx([0.0, (1.2 + 0.5) * MPU, (10 - 3) * MPU], abs=0.005)
    assert car["rotation_y"] == pytest.approx(-math.radians(30), abs=0.005)
    assert car["alpha"] == pytest.approx(car["rotation_y"] - math.atan2(0.0, 3.5), abs=0.01)
    (box,) = by_type["Box"]
    assert box["dimensions"] == pytest.approx([1.0, 1.0, 1.0], abs=0.005)
    assert box["location"] == pytest.approx([-1.5 * MPU, 1.0 * MPU, 10 * MPU], abs=0.005)
    assert box["truncated"] == 0.0

    inst = np.asarray(Image.open(tmp / "instance_segmentation_0000.png"), np.int64)
    mapping = json.loads((tmp / "instance_segmentation_mapping_0000.json").read_text())
    tight = np.load(tmp / "bounding_box_2d_tight_0000.npy")
    paths = json.loads((tmp / "bounding_box_2d_tight_prim_paths_0000.json").read_text())
    names = {"/World/Box": "Box", "/World/Crate": "Crate", "/World/Bin": "Car"}
    for id_text, prim in mapping.items():
        if prim not in names:
            continue
        ys, xs = np.nonzero(inst == int(id_text))
        (lab,) = by_type[names[prim]]
        assert lab["bbox"] == [xs.min(), ys.min(), xs.max(), ys.max()]
        ratio = float(tight[paths.index(prim)]["occlusionRatio"])
        assert lab["occluded"] == kitti.occlusion_level(ratio)


def test_mcap_item_holds_the_camera_and_the_lidar(kitti_item):
    """The mcap writer's item: image = the kitti PNG, the cloud = the lidar_ply cloud, and TF of both."""
    from PIL import Image
    from tests.io.test_io_mcap import cloud_array, read_bag

    from warp_rt.sensors.lidar.output import read_ply

    tmp, _, _ = kitti_item
    msgs = {topic: m for topic, _, _, m in read_bag(tmp / "ros2_0000.mcap")}
    assert {"/Camera/image_raw", "/Camera/camera_info", "/Lidar/points", "/tf_static"} <= set(msgs)
    rgb = np.asarray(msgs["/Camera/image_raw"].data).reshape(HEIGHT, WIDTH, 3)
    np.testing.assert_array_equal(rgb, np.asarray(Image.open(tmp / "image_2/000000.png")))
    cloud = cloud_array(msgs["/Lidar/points"])
    ply = read_ply(tmp / "lidar_0000.ply")
    for name in ply.dtype.names:
        np.testing.assert_array_equal(cloud[name], ply[name])
    assert sorted(t.child_frame_id for t in msgs["/tf_static"].transforms) == ["Camera_optical", "Lidar"]
