"""FMCW lidar radial velocity (LidarSettings.radial_velocity): d(range)/dt per point, from the same
velocity fields as the radar's Doppler."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import warp_rt
from warp_rt.sensors.lidar import LidarSettings, generic_spec, scan
from warp_rt.sensors.lidar.output import read_ply

from .radar_stages import new_stage, xform

SPEC = generic_spec(8, (-10.0, 10.0), 2.0, 10.0)


def _wall_stage(tmp_path, wall_samples=None, sensor_samples=None):
    from lidar_stages import wall_x

    p = tmp_path / "wall.usda"
    st = new_stage(p)
    xform(st, "/World/Lidar", samples=sensor_samples)
    xform(st, "/World/Mover", samples=wall_samples)
    wall_x(st, 10.0, path="/World/Mover/Wall", half=30.0)
    st.Save()
    return p


@pytest.mark.parametrize("moving", ["wall", "sensor"])
def test_radial_velocity_of_an_approaching_wall(tmp_path, moving):
    """A wall X = 10 m closing at 3 m/s (the wall moving, or the lidar): v_r = -3 cos(angle to +X) per point."""
    v = 3.0
    if moving == "wall":
        p = _wall_stage(tmp_path, wall_samples={0: (0, 0, 0), 24: (-v, 0, 0)})
    else:
        p = _wall_stage(tmp_path, sensor_samples={0: (0, 0, 0), 24: (v, 0, 0)})
    scene = warp_rt.load_stage(str(p), time=0.0, default_light=False)
    pts = scan(scene, "/World/Lidar", LidarSettings(spec=SPEC, noise=False, time=0.0, radial_velocity=True))
    front = pts[np.abs(pts["azimuth"]) < np.radians(60)]
    assert len(front) > 50
    xyz = np.stack([front["x"], front["y"], front["z"]], axis=1).astype(np.float64)
    cos_x = xyz[:, 0] / np.linalg.norm(xyz, axis=1)
    np.testing.assert_allclose(front["radial_velocity"], -v * cos_x, atol=2e-3 * v)


def test_radial_velocity_off_by_default_and_in_the_ply(tmp_path):
    p = _wall_stage(tmp_path, wall_samples={0: (0, 0, 0), 24: (-1.0, 0, 0)})
    scene = warp_rt.load_stage(str(p), time=0.0, default_light=False)
    assert "radial_velocity" not in scan(scene, "/World/Lidar", LidarSettings(spec=SPEC, time=0.0)).dtype.names
    out = tmp_path / "c.ply"
    r = subprocess.run([sys.executable, "-m", "warp_rt.cli", "lidar", str(p), "--sensor", "/World/Lidar", "--preset",
                        "generic", "--channels", "4", "--hres", "5", "--time", "0", "--no-noise", "--radial-velocity",
                        "-o", str(out)], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    cloud = read_ply(out)
    assert "radial_velocity" in cloud.dtype.names
    ahead = cloud[np.abs(cloud["azimuth"]) < 0.05]
    cos_x = ahead["x"] / np.sqrt(ahead["x"] ** 2 + ahead["y"] ** 2 + ahead["z"] ** 2)
    assert len(ahead) and np.allclose(ahead["radial_velocity"], -cos_x, atol=0.01)
