"""warp_rt.live's captures in 2x2 packet tiles through the top level (accel.device.query.packet_closest, admitted by
accel.wide_bvh.packet_host): the one-ray-per-thread captures and the batch render, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import warp_rt
from warp_rt import RenderSettings
from warp_rt.live import LiveScene

from .stages import translation, write_stage

AOVS = ("distance_to_camera", "distance_to_image_plane", "normals", "position", "instance_id")
MOVE_BODY = translation(3.0, 1.0, 0.5, yaw_deg=30.0)
MOVE_BALL = translation(5.0, -1.0, 1.0, scale=1.5)


def _same(a, b, what) -> None:
    assert a.beauty.tobytes() == b.beauty.tobytes(), what
    for name in AOVS:
        assert a.aovs[name].tobytes() == b.aovs[name].tobytes(), (what, name)


def test_live_packet_tiles_equal_one_ray_per_thread_and_the_batch_render(tmp_path, monkeypatch):
    """Every prototype traced through a wide BVH of its own (WIDE_OBJECT_MIN_TRIANGLES 1, as the bench's 200k-triangle
    wall is): the live scene's top level runs the 2x2-tile twins of the AOV-only kernel (the depth camera's) and of
    the raycast camera kernel; in each of 3 envs (moved differently) every AOV and the beauty equal the
    one-ray-per-thread capture's (shell.PACKET_TILES off) and capture(env=k)'s, and env 1's the batch render of the
    stage with its poses authored, bit for bit."""
    import warp_rt.rendering.accel.wide_bvh as wb
    from warp_rt.rendering import parallel
    from warp_rt.rendering.integrators import shell

    if not wb.WIDE_BVH:
        pytest.skip("WARP_RT_WIDE_BVH=0")
    monkeypatch.setattr(wb, "WIDE_OBJECT_MIN_TRIANGLES", 1)
    launched = []
    real = parallel.launch_rows
    monkeypatch.setattr(parallel, "launch_rows", lambda kernel, *a, **k: launched.append(kernel.key) or real(
        kernel, *a, **k))
    stage = write_stage(tmp_path / "live.usda")
    moved = write_stage(tmp_path / "moved.usda", body=MOVE_BODY, ball=MOVE_BALL)
    live = LiveScene.open(stage, envs=3)
    assert wb.packet_host(live.base.data)
    assert live.base.data.geom.proto_wide_on.numpy().all()
    live.set_transform("/World/Body", MOVE_BODY, env=1)
    live.set_transform("/World/Ball", MOVE_BALL, env=1)
    live.set_transform("/World/Body", translation(2.0, -1.0, 0.5, yaw_deg=70.0), env=2)
    s = RenderSettings(width=48, height=36, spp=1, integrator="raycast", aovs=AOVS, threads=2, seed=3)
    depth = live.camera("/World/Camera", s, beauty=False)
    full = live.camera("/World/Camera", s)
    tiles = depth.capture_all()
    tiles_full = full.capture_all()
    assert any("aov_tile_kernel" in k for k in launched) and any("camera_tile_kernel" in k for k in launched)
    monkeypatch.setattr(shell, "PACKET_TILES", False)
    launched.clear()
    single = depth.capture_all()
    single_full = full.capture_all()
    assert not any("tile_kernel" in k for k in launched)
    for k in range(3):
        assert not np.any(tiles[k].beauty)
        _same(tiles[k], single[k], ("AOV-only", k))
        _same(tiles_full[k], single_full[k], ("camera kernel", k))
        for name in AOVS:  # the AOV-only kernel's AOVs: the camera kernel's
            assert tiles[k].aovs[name].tobytes() == tiles_full[k].aovs[name].tobytes(), (k, name)
    monkeypatch.setattr(shell, "PACKET_TILES", True)
    _same(depth.capture(env=2), tiles[2], "capture(env=2)")
    ref = warp_rt.render(warp_rt.load_stage(moved), s)
    _same(tiles_full[1], ref, "batch render")
    depth_1 = tiles[1].aovs["distance_to_camera"]
    assert 0.3 < np.isfinite(depth_1).mean() < 1.0 and len(np.unique(tiles[1].aovs["instance_id"])) >= 4
    assert not np.array_equal(depth_1, tiles[2].aovs["distance_to_camera"], equal_nan=True)


def test_live_lidar_sub_ray_packets_equal_one_at_a_time_and_the_batch_scan(tmp_path, monkeypatch):
    """A VLP-16's beams are 7 divergence sub-rays each, traced four at a time as packets through the top level
    (sensors.lidar.kernels.PACKETS); every env's points and range images equal one sub-ray at a time's, and env 1's
    the batch scan of the stage with its poses authored, bit for bit."""
    import warp_rt.rendering.accel.wide_bvh as wb
    import warp_rt.sensors.lidar.kernels as lk
    from warp_rt.sensors.lidar import LidarSettings, scan_frame

    if not wb.WIDE_BVH:
        pytest.skip("WARP_RT_WIDE_BVH=0")
    monkeypatch.setattr(wb, "WIDE_OBJECT_MIN_TRIANGLES", 1)
    stage = write_stage(tmp_path / "live.usda")
    moved = write_stage(tmp_path / "moved.usda", body=MOVE_BODY, ball=MOVE_BALL)
    live = LiveScene.open(stage, envs=2)
    live.set_transform("/World/Body", MOVE_BODY, env=1)
    live.set_transform("/World/Ball", MOVE_BALL, env=1)
    settings = LidarSettings(preset="velodyne_vlp16", noise=False, threads=2)
    lidar = live.lidar("/World/Lidar", settings)
    flags = []  # the packets switch of each scan's kernel (LidarFeatures.packets)
    real = lk.make_lidar_kernel
    monkeypatch.setattr(lk, "make_lidar_kernel", lambda features: flags.append(features.packets) or real(features))
    packets = lidar.scan_all_results()
    assert flags == [True]
    monkeypatch.setattr(lk, "PACKETS", False)
    single = lidar.scan_all_results()
    assert flags == [True, False]
    ref = scan_frame(warp_rt.load_stage(moved), "/World/Lidar", settings)
    monkeypatch.setattr(lk, "PACKETS", True)
    for k in range(2):
        assert packets[k].points.tobytes() == single[k].points.tobytes(), k
        for name in ("range_image", "intensity_image", "instance_image"):
            assert getattr(packets[k], name).tobytes() == getattr(single[k], name).tobytes(), (k, name)
    assert packets[1].points.tobytes() == ref.points.tobytes()
    assert len(packets[1].points) > 5000 and len(np.unique(packets[1].points["instance_id"])) >= 3
