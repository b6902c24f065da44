"""The live scene's radar: a scan after set_transform is the batch radar scan of the stage with that transform
authored (bit for bit); Doppler from the motion between two scans equals the batch Doppler of the stage
animated the same way; env k sees only env k; bad input is one line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import warp_rt
from sensors.radar.radar_stages import mesh, new_stage, xform
from warp_rt.core.errors import SettingsError, StageError
from warp_rt.live import LiveScene
from warp_rt.sensors.radar import RadarSettings, load_preset, scan_frame

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

SMALL = str(Path(__file__).resolve().parents[1] / "sensors" / "radar" / "small_radar.toml")
SPEC = load_preset(SMALL).replace(azimuth_fov_deg=30.0)
FPS = 24.0
STEP_S = 1.0 / FPS  # one time code of the stage: the batch Doppler of two samples one time code apart


def _trihedral_points(a: float = 0.1) -> list:
    """A trihedral with its corner at the origin and its boresight turned to -X (toward a radar in front)."""
    from pxr import Gf

    r = Gf.Rotation(Gf.Vec3d(1, 1, 1).GetNormalized(), Gf.Vec3d(-1, 0, 0))
    edges = [(0, 0, 0), (a, 0, 0), (0, a, 0), (0, 0, a)]
    return [tuple(r.TransformDir(Gf.Vec3d(*e))) for e in edges]


def write_radar_stage(path, samples: dict) -> str:
    """A radar at the origin and a trihedral under /World/Target at ``samples`` {time code: (x, y, z)}
    (one entry: authored without time samples)."""
    st = new_stage(path, fps=FPS)
    xform(st, "/World/Radar")
    xform(st, "/World/Target", samples=samples if len(samples) > 1 else None,
          translate=next(iter(samples.values())))
    mesh(st, "/World/Target/Tri", _trihedral_points(), [(0, 1, 2), (0, 2, 3), (0, 3, 1)])
    st.Save()
    return str(path)


def at(x: float, y: float = 0.5, z: float = 0.0) -> np.ndarray:
    m = np.eye(4)
    m[3, :3] = (x, y, z)  # USD row convention
    return m


def _batch(path, time=None, frame: int = 0):
    scene = warp_rt.load_stage(path, time=time, default_light=False)
    return scan_frame(scene, "/World/Radar", RadarSettings(spec=SPEC, noise=True, seed=4, time=time), frame)


@pytest.fixture(scope="module")
def stage(tmp_path_factory):
    return write_radar_stage(tmp_path_factory.mktemp("live_radar") / "radar.usda", {0: (6.0, 0.5, 0.0)})


def test_live_radar_after_move_equals_batch_scan(stage, tmp_path):
    """First scan after set_transform: the batch scan of the stage with the target authored there (noise on,
    same seed: the same draw); the detections, the map and the ADC cube bit for bit."""
    live = LiveScene.open(stage, default_light=False)
    radar = live.radar("/World/Radar", RadarSettings(spec=SPEC, noise=True, seed=4), step_s=STEP_S)
    live.set_transform("/World/Target", at(5.5))
    res = radar.scan_result()
    ref = _batch(write_radar_stage(tmp_path / "moved.usda", {0: (5.5, 0.5, 0.0)}))
    assert len(ref.detections) >= 1
    best = ref.detections[np.argmax(ref.detections["snr_db"])]
    assert abs(best["range"] - math.hypot(5.5, 0.5)) < SPEC.range_resolution_m  # the move is visible
    assert res.detections.tobytes() == ref.detections.tobytes()
    assert res.cube.tobytes() == ref.cube.tobytes()
    assert res.range_doppler.tobytes() == ref.range_doppler.tobytes()


def test_live_doppler_from_the_step_equals_batch_animation(stage, tmp_path):
    """A second move of -0.25 m along X in one step of 1/24 s: the target approaches at 6 m/s.  The live scan
    equals the batch scan (at time code 0) of the stage animated from the new place by the same step per
    time code, and the radial velocity is -6 cos(los) within one velocity bin."""
    live = LiveScene.open(stage, default_light=False)
    radar = live.radar("/World/Radar", RadarSettings(spec=SPEC, noise=True, seed=4), step_s=STEP_S)
    live.set_transform("/World/Target", at(5.5))
    first = radar.scan()
    live.set_transform("/World/Target", at(5.25))
    second = radar.scan_result()
    anim = write_radar_stage(tmp_path / "anim.usda", {0: (5.25, 0.5, 0.0), 1: (5.0, 0.5, 0.0)})
    ref = _batch(anim, time=0.0, frame=1)  # the env's second scan: frame 1's noise draw
    best = second.detections[np.argmax(second.detections["snr_db"])]
    v_r = -6.0 * 5.25 / math.hypot(5.25, 0.5)
    assert abs(best["radial_velocity"] - v_r) < SPEC.velocity_resolution_mps
    assert abs(first[np.argmax(first["snr_db"])]["radial_velocity"]) < SPEC.velocity_resolution_mps  # static
    # the live field is (M_now - M_prev) M_now^-1 / step exactly, the batch's a forward difference of USD's
    # interpolation over 0.01 time code: equal in float32 here, so the merge grid and the detections match
    assert second.detections.tobytes() == ref.detections.tobytes()
    assert second.cube.tobytes() == ref.cube.tobytes()


def test_moving_radar_sees_a_static_target_approach(stage):
    """The radar prim moved +0.125 m along X between two scans (3 m/s): v_r = -3 cos(los) m/s."""
    live = LiveScene.open(stage, default_light=False)
    radar = live.radar("/World/Radar", RadarSettings(spec=SPEC, noise=False), step_s=STEP_S)
    radar.scan()
    m = np.eye(4)
    m[3, 0] = 0.125
    live.set_transform("/World/Radar", m)
    d = radar.scan()
    best = d[np.argmax(d["snr_db"])]
    los = math.hypot(6.0 - 0.125, 0.5)
    assert abs(best["range"] - los) < SPEC.range_resolution_m
    assert abs(best["radial_velocity"] + 3.0 * (6.0 - 0.125) / los) < SPEC.velocity_resolution_mps


def test_env_k_sees_only_env_k(stage, tmp_path):
    """Two envs, the target at 4 m in env 0 and 9 m in env 1: scan_all() gives each env the batch scan of its
    own pose, and neither sees the other's target."""
    live = LiveScene.open(stage, envs=2, env_spacing=(0.0, 3.0, 0.0), default_light=False)
    radar = live.radar("/World/Radar", RadarSettings(spec=SPEC, noise=False), step_s=STEP_S)
    live.set_transforms("/World/Target", np.stack([at(4.0), at(9.0)]))
    d0, d1 = radar.scan_all()
    for d, x in ((d0, 4.0), (d1, 9.0)):
        path = write_radar_stage(tmp_path / f"env_{x}.usda", {0: (x, 0.5, 0.0)})
        scene = warp_rt.load_stage(path, default_light=False)
        ref = scan_frame(scene, "/World/Radar", RadarSettings(spec=SPEC, noise=False)).detections
        assert d.tobytes() == ref.tobytes()
    assert np.any(np.abs(d0["range"] - math.hypot(4.0, 0.5)) < SPEC.range_resolution_m)
    assert not np.any(np.abs(d0["range"] - math.hypot(9.0, 0.5)) < 2 * SPEC.range_resolution_m)
    assert np.any(np.abs(d1["range"] - math.hypot(9.0, 0.5)) < SPEC.range_resolution_m)
    assert not np.any(np.abs(d1["range"] - math.hypot(4.0, 0.5)) < 2 * SPEC.range_resolution_m)


def test_live_radar_bad_input(stage):
    live = LiveScene.open(stage, default_light=False)
    with pytest.raises(StageError, match="/World/Nothing"):
        live.radar("/World/Nothing", RadarSettings(spec=SPEC))
    for bad in (0.0, -1.0, math.nan, "1"):
        with pytest.raises(SettingsError, match="step_s"):
            live.radar("/World/Radar", RadarSettings(spec=SPEC), step_s=bad)
    with pytest.raises(SettingsError, match="--seed"):
        live.radar("/World/Radar", RadarSettings(spec=SPEC, seed=-1))
