"""Bad input to a live scene: SettingsError naming the prim or argument, and the scene stays as it was."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp
from live.stages import translation, write_stage

from warp_rt import RenderSettings, SettingsError
from warp_rt.live import LiveScene
from warp_rt.sensors.lidar import LidarSettings

LIDAR = LidarSettings(preset="velodyne_vlp16", noise=False, threads=2)


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    return LiveScene.open(write_stage(tmp_path_factory.mktemp("bad") / "s.usda"), envs=2)


def _nan():
    m = translation(1, 0, 0)
    m[3, 0] = np.nan
    return m


def _inf():
    m = translation(1, 0, 0)
    m[1, 1] = np.inf
    return m


def _singular():
    m = translation(1, 0, 0)
    m[2, :3] = 0.0
    return m


def _projective():
    m = translation(1, 0, 0)
    m[0, 3] = 0.5
    return m


@pytest.mark.parametrize("call, message", [
    (lambda l: l.set_transform("/World/Nope", np.eye(4)), "/World/Nope"),
    (lambda l: l.set_transform("World/Body", np.eye(4)), "absolute path"),
    (lambda l: l.set_transform("/World/Body", _nan()), "NaN or Inf"),
    (lambda l: l.set_transform("/World/Body", _inf()), "NaN or Inf"),
    (lambda l: l.set_transform("/World/Body", _singular()), "singular"),
    (lambda l: l.set_transform("/World/Body", _projective()), "not affine"),
    (lambda l: l.set_transform("/World/Body", np.eye(3)), "shape"),
    (lambda l: l.set_transform("/World/Body", "x"), "/World/Body"),
    (lambda l: l.set_transform("/World/Body", np.eye(4), env=2), "env 2 out of range"),
    (lambda l: l.set_transform("/World/Body", np.eye(4), env=-1), "env -1 out of range"),
    (lambda l: l.set_transform("/World/Body", translation(1, 0, 0, scale=1e39)), "float32"),
    (lambda l: l.set_transforms("/World/Body", np.stack([np.eye(4)] * 3)), "one matrix per env"),
    (lambda l: l.set_transforms("/World/Body", np.stack([translation(1, 0, 0), _nan()])), "NaN"),
    (lambda l: l.set_transforms("/World/Body", wp.zeros(2, dtype=wp.vec3)), "wp.transform or wp.mat44"),
    (lambda l: l.set_transforms("/World/Body", wp.zeros(2, dtype=wp.transform)), "zero quaternion"),
    (lambda l: l.set_transforms("/World/Body", wp.zeros(3, dtype=wp.transform)), "one transform per env"),
    (lambda l: l.set_transforms("/World/Body", wp.zeros((2, 2), dtype=wp.mat44)), "one transform per env"),
    (lambda l: l.set_transforms("/World/Body", wp.array(np.stack([translation(1, 0, 0), _nan()]), dtype=wp.mat44)),
     r"env 1\) contains NaN"),
    (lambda l: l.set_transforms("/World/Body", wp.array(np.stack([_singular(), np.eye(4)]), dtype=wp.mat44d)),
     r"env 0\) has a singular"),
    (lambda l: l.set_transforms("/World/Body", wp.array(np.stack([np.eye(4), _projective()]), dtype=wp.mat44)),
     "not affine"),
    (lambda l: l.set_transforms("/World/Body", wp.array(np.stack([np.eye(4), translation(1, 0, 0, scale=1e39)]),
                                                        dtype=wp.mat44d)), "beyond float32"),
    (lambda l: l.camera("/World/Camera", RenderSettings(width=32, height=24, aovs=()), beauty=False), "aovs is empty"),
    (lambda l: l.camera("/World/Camera", RenderSettings(width=32, height=24, aovs=("variance",)), beauty=False),
     "variance"),
    (lambda l: l.set_time(float("nan")), "finite"),
    (lambda l: l.lidar("/World/Lidar", LidarSettings(preset="velodyne_vlp16", object_slices=3)), "object_slices"),
    (lambda l: l.camera("/World/NoCamera"), "/World/NoCamera"),
])
def test_bad_input_names_it_and_changes_nothing(live, call, message):
    lidar = live.lidar("/World/Lidar", LIDAR)
    live.set_transforms("/World/Body", np.stack([translation(3, 0, 0.5), translation(2.5, 1, 0.5)]))
    before = [lidar.scan(k) for k in range(2)]
    rows = [t.o2w.copy() for t in live.tables]
    with pytest.raises(SettingsError, match=message):
        call(live)
    assert all(np.array_equal(r, t.o2w) for r, t in zip(rows, live.tables))
    assert all(np.array_equal(b, lidar.scan(k)) for k, b in enumerate(before))


@pytest.mark.parametrize("envs", [0, -1, 1.5, True])
def test_bad_env_counts(tmp_path, envs):
    with pytest.raises(SettingsError, match="envs"):
        LiveScene.open(write_stage(tmp_path / "s.usda"), envs=envs)


def test_array_on_another_device(live):
    if not wp.is_cuda_available():
        pytest.skip("needs a second Warp device")
    with pytest.raises(SettingsError, match="on cuda"):
        live.set_transforms("/World/Body", wp.zeros(2, dtype=wp.transform, device="cuda:0"))


@pytest.mark.parametrize("m", [translation(1e6, -1e6, 1e5), translation(2, 0, 0.5, scale=1e-6),
                               translation(2, 0, 0.5, scale=1e4), translation(0, 0, -50.0, yaw_deg=179.0)])
def test_huge_tiny_and_far_transforms_scan_and_match_the_host_scene(live, m):
    """Extreme but valid poses: the scan runs, finite points, and the object table holds the given pose."""
    live.set_transform("/World/Body", m, env=1)
    pts = live.lidar("/World/Lidar", LIDAR).scan(1)
    assert np.all(np.isfinite(pts["x"]))
    row = live.layout.obj_of_inst[live.index.rows("/World/Body").inst[0]]
    np.testing.assert_array_equal(live.tables[1].geom.obj_object_to_world.numpy()[row],
                                  live.tables[1].o2w[row].astype(np.float32))
