"""A live camera over many steps: what it keeps from step to step (the plan, the camera rows, the film: live.capture's
CaptureCache) changes no output.  Every step's capture equals the batch render of the stage with that step's
poses authored, bit for bit, whatever came before; a moved camera is planned afresh."""

from __future__ import annotations

import numpy as np
import pytest

import warp_rt
from warp_rt import RenderSettings
from warp_rt.live import LiveScene

from .stages import BALL_AT, BODY_AT, translation, write_stage

AOVS = ("distance_to_camera", "distance_to_image_plane", "normals", "position", "instance_id")
EYE = np.array([[0, -1, 0, 0], [0, 0, 1, 0], [-1, 0, 0, 0], [-2.0, 0.5, 1.5, 1]])


def _settings(integrator: str = "raycast") -> RenderSettings:
    return RenderSettings(width=40, height=28, spp=2, integrator=integrator, aovs=AOVS, threads=2, seed=5)


def _authored(tmp_path, name, body=BODY_AT, ball=BALL_AT, camera=None) -> str:
    path = write_stage(tmp_path / f"{name}.usda", body=body, ball=ball)
    if camera is not None:
        from pxr import Gf, Usd, UsdGeom

        st = Usd.Stage.Open(path)
        UsdGeom.Xformable(st.GetPrimAtPath("/World/Camera")).GetOrderedXformOps()[0].Set(
            Gf.Matrix4d(*np.asarray(camera, np.float64).reshape(-1).tolist()))
        st.GetRootLayer().Save()
    return path


def _same(film, ref, beauty: bool) -> None:
    if beauty:
        assert np.array_equal(film.beauty, ref.beauty)
    else:
        assert not np.any(film.beauty) and film.beauty.shape == ref.beauty.shape
    for name in AOVS:
        assert np.array_equal(film.aovs[name], ref.aovs[name], equal_nan=True), name
    assert film.metadata["cameraToWorld"].tobytes() == ref.metadata["cameraToWorld"].tobytes()


@pytest.mark.parametrize("beauty", [True, False])
@pytest.mark.parametrize("envs", [1, 2])
def test_every_step_equals_the_batch_render_of_its_poses(tmp_path, monkeypatch, beauty, envs):
    """Steps: a moved body and ball, then the load poses again, then a moved camera.  Each capture equals the batch
    render of the stage with that step's poses authored (so nothing of the previous step's film survives); the
    plan is made once while only objects move (one plan_render per env) and again when the camera moves; the film
    is allocated once."""
    import warp_rt.rendering.film.upload as film_upload
    import warp_rt.rendering.plan as plan_module

    s = _settings().replace(spp=1) if not beauty else _settings()
    start = _authored(tmp_path, "start")
    moved_pose = (translation(3.0, 1.0, 0.5, yaw_deg=30.0), translation(5.0, -1.0, 1.0, scale=1.5))
    refs = [warp_rt.render(warp_rt.load_stage(_authored(tmp_path, "moved", *moved_pose)), s),
            warp_rt.render(warp_rt.load_stage(start), s),
            warp_rt.render(warp_rt.load_stage(_authored(tmp_path, "eye", camera=EYE)), s)]
    assert not np.array_equal(refs[0].aovs["distance_to_camera"], refs[1].aovs["distance_to_camera"],
                              equal_nan=True)
    assert not np.array_equal(refs[1].aovs["distance_to_camera"], refs[2].aovs["distance_to_camera"],
                              equal_nan=True)
    plans, films = [], []
    real_plan, real_film = plan_module.plan_render, film_upload.allocate_film
    monkeypatch.setattr(plan_module, "plan_render", lambda *a, **k: plans.append(1) or real_plan(*a, **k))
    monkeypatch.setattr(film_upload, "allocate_film", lambda *a, **k: films.append(1) or real_film(*a, **k))
    live = LiveScene.open(start, envs=envs)
    cam = live.camera("/World/Camera", s, beauty=beauty)
    steps = [lambda: (live.set_transforms("/World/Body", np.stack([moved_pose[0]] * envs)),
                      live.set_transforms("/World/Ball", np.stack([moved_pose[1]] * envs))),
             lambda: (live.set_transforms("/World/Body", np.stack([BODY_AT] * envs)),
                      live.set_transforms("/World/Ball", np.stack([BALL_AT] * envs))),
             lambda: live.set_transforms("/World/Camera", np.stack([EYE] * envs))]
    for i, (step, ref) in enumerate(zip(steps, refs)):
        step()
        out = cam.capture_all()
        for film in out:
            _same(film, ref, beauty)
        assert len(plans) == envs * (1 if i < 2 else 2)  # objects moved: the plan kept; the camera moved: planned
    assert len(films) == 1  # one film for every step


def test_a_cached_plan_is_not_kept_across_set_time(tmp_path):
    """set_time re-reads every transform and the time code: the next capture plans for the new time (its
    metadata carries it), and equals the batch render at that time."""
    path = _authored(tmp_path, "timed")
    s = _settings()
    live = LiveScene.open(path)
    cam = live.camera("/World/Camera", s)
    first = cam.capture()
    live.set_time(3.0)
    later = cam.capture()
    ref = warp_rt.render(warp_rt.load_stage(path, time=3.0), s)
    assert later.metadata["timeCode"] == 3.0 == ref.metadata["timeCode"] != first.metadata["timeCode"]
    _same(later, ref, True)
