"""Camera reading and ray generation (checked against pxr's Gf.Camera / Gf.Frustum); render settings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import require_asset
from pxr import Gf, Usd, UsdGeom, UsdRender

from warp_rt.core.camera_model import (
    CONFORM_POLICIES,
    authored_window,
    camera_model,
    conform_window,
    generate_rays,
    ray_t_range,
)
from warp_rt.core.errors import SettingsError, StageError
from warp_rt.core.scene import Projection, WarningLog
from warp_rt.usd.camera import auto_camera, read_cameras
from warp_rt.usd.render_settings import read_conform_policy, read_render_resolution
from paths import ASSETS

ASSETS = ASSETS
TIME = Usd.TimeCode.Default()
TOL = 1e-9


def make_camera(
    projection="perspective", hap=20.0, vap=10.0, hoff=3.0, voff=1.0, focal=25.0, clip=(0.5, 200.0),
    translate=(1.0, 2.0, 3.0), rotate=(10.0, 35.0, -20.0), scale=None,
):
    stage = Usd.Stage.CreateInMemory()
    cam = UsdGeom.Camera.Define(stage, "/World/Cam")
    cam.CreateProjectionAttr(projection)
    cam.CreateHorizontalApertureAttr(hap)
    cam.CreateVerticalApertureAttr(vap)
    cam.CreateHorizontalApertureOffsetAttr(hoff)
    cam.CreateVerticalApertureOffsetAttr(voff)
    cam.CreateFocalLengthAttr(focal)
    cam.CreateClippingRangeAttr(Gf.Vec2f(*clip))
    cam.AddTranslateOp().Set(Gf.Vec3d(*translate))
    cam.AddRotateXYZOp().Set(Gf.Vec3f(*rotate))
    if scale is not None:
        cam.AddScaleOp().Set(Gf.Vec3f(*scale))
    return stage, cam


def read_one(stage):
    warnings = WarningLog()
    cams = read_cameras(stage, TIME, UsdGeom.XformCache(TIME), warnings)
    assert len(cams) == 1
    return cams[0], warnings


def corner_points(model, t_of):
    """World points where rays through the 4 image corners meet a clip plane."""
    px = np.array([0.0, model.width, 0.0, model.width])
    py = np.array([model.height, model.height, 0.0, 0.0])  # LB, RB, LT, RT (Gf corner order)
    o, d = generate_rays(model, px, py)
    t = t_of(ray_t_range(model, d))
    return o + t[:, None] * d


def frustum_corners(frustum):
    c = np.array([list(p) for p in frustum.ComputeCorners()])
    return c[:4], c[4:]


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_rays_match_gf_frustum_corners(projection):
    stage, cam = make_camera(projection)
    camera, _ = read_one(stage)
    # image aspect = aperture aspect (20:10), so no conforming happens
    model = camera_model(camera, 64, 32)
    frustum = cam.GetCamera(TIME).frustum
    near_ref, far_ref = frustum_corners(frustum)
    np.testing.assert_allclose(corner_points(model, lambda r: r[0]), near_ref, atol=1e-6)
    np.testing.assert_allclose(corner_points(model, lambda r: r[1]), far_ref, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(model.forward, list(frustum.ComputeViewDirection()), atol=TOL)
    np.testing.assert_allclose(model.position, list(frustum.position), atol=TOL)
    gf_window = frustum.window
    np.testing.assert_allclose(
        model.window, (gf_window.min[0], gf_window.max[0], gf_window.min[1], gf_window.max[1]), atol=TOL
    )


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_pixel_rays_project_to_their_ndc(projection):
    """Random pixel positions land at the matching NDC under Gf's view/projection matrices."""
    stage, cam = make_camera(projection)
    camera, _ = read_one(stage)
    w, h = 40, 20
    model = camera_model(camera, w, h)
    frustum = cam.GetCamera(TIME).frustum
    view_proj = frustum.ComputeViewMatrix() * frustum.ComputeProjectionMatrix()
    rng = np.random.default_rng(3)
    px, py = rng.uniform(0, w, 50), rng.uniform(0, h, 50)
    o, d = generate_rays(model, px, py)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    t_near, t_far = ray_t_range(model, d)
    for i in range(len(px)):
        for t in (t_near[i], 0.5 * (t_near[i] + t_far[i])):
            p = o[i] + t * d[i]
            ndc = view_proj.Transform(Gf.Vec3d(*p))  # row-vector transform with w-divide
            assert ndc[0] == pytest.approx(-1.0 + 2.0 * px[i] / w, abs=1e-6)
            assert ndc[1] == pytest.approx(1.0 - 2.0 * py[i] / h, abs=1e-6)
    if projection == "orthographic":  # origins lie on the camera's z = 0 plane
        np.testing.assert_allclose((o - model.position) @ model.forward, 0.0, atol=1e-9)
    else:
        np.testing.assert_allclose(o, np.broadcast_to(model.position, o.shape), atol=0)


# Known answers for aperture 20 x 10 (aspect 2), offsets (3, 1), focal 25: the authored
# window is x in [-0.28, 0.52], y in [-0.16, 0.24] (centre (0.12, 0.04)).
CONFORM_CASES = {
    # image aspect 1 (narrower than the aperture)
    (1.0, "expandAperture"): (-0.28, 0.52, -0.36, 0.44),
    (1.0, "cropAperture"): (-0.08, 0.32, -0.16, 0.24),
    (1.0, "adjustApertureWidth"): (-0.08, 0.32, -0.16, 0.24),
    (1.0, "adjustApertureHeight"): (-0.28, 0.52, -0.36, 0.44),
    (1.0, "adjustPixelAspectRatio"): (-0.28, 0.52, -0.36, 0.44),
    # image aspect 4 (wider than the aperture)
    (4.0, "expandAperture"): (-0.68, 0.92, -0.16, 0.24),
    (4.0, "cropAperture"): (-0.28, 0.52, -0.06, 0.14),
    (4.0, "adjustApertureWidth"): (-0.68, 0.92, -0.16, 0.24),
    (4.0, "adjustApertureHeight"): (-0.28, 0.52, -0.06, 0.14),
    (4.0, "adjustPixelAspectRatio"): (-0.68, 0.92, -0.16, 0.24),
}


@pytest.mark.parametrize("aspect,policy", sorted(CONFORM_CASES))
def test_conform_policies_known_answers_and_gf_corners(aspect, policy):
    stage, cam = make_camera("perspective")
    camera, _ = read_one(stage)
    np.testing.assert_allclose(authored_window(camera), (-0.28, 0.52, -0.16, 0.24), atol=TOL)
    h = 16
    w = int(aspect * h)
    model = camera_model(camera, w, h, policy)
    expected = CONFORM_CASES[(aspect, policy)]
    np.testing.assert_allclose(model.window, expected, atol=1e-12)
    xmin, xmax, ymin, ymax = model.window
    assert (xmax - xmin) / (ymax - ymin) == pytest.approx(w / h)
    # pxr's frustum with the conformed window gives the same corner rays
    frustum = cam.GetCamera(TIME).frustum
    frustum.window = Gf.Range2d(Gf.Vec2d(expected[0], expected[2]), Gf.Vec2d(expected[1], expected[3]))
    near_ref, _ = frustum_corners(frustum)
    np.testing.assert_allclose(corner_points(model, lambda r: r[0]), near_ref, atol=1e-6)


@pytest.mark.parametrize("aspect", [0.3, 1.0, 1.7, 2.0, 5.0])
def test_expand_contains_and_crop_is_contained(aspect):
    window = (-0.28, 0.52, -0.16, 0.24)
    ex = conform_window(window, aspect, "expandAperture")
    cr = conform_window(window, aspect, "cropAperture")
    lo, hi = np.array(window)[[0, 2]], np.array(window)[[1, 3]]
    assert np.all(np.array(ex)[[0, 2]] <= lo + TOL) and np.all(np.array(ex)[[1, 3]] >= hi - TOL)
    assert np.all(np.array(cr)[[0, 2]] >= lo - TOL) and np.all(np.array(cr)[[1, 3]] <= hi + TOL)
    for win in (ex, cr):
        assert (win[1] - win[0]) / (win[3] - win[2]) == pytest.approx(aspect)
        assert 0.5 * (win[0] + win[1]) == pytest.approx(0.12) and 0.5 * (win[2] + win[3]) == pytest.approx(0.04)


def test_orthographic_window_is_in_scene_units():
    stage, _ = make_camera("orthographic", hap=40.0, vap=20.0, hoff=0.0, voff=0.0)
    camera, _ = read_one(stage)
    model = camera_model(camera, 20, 10)
    np.testing.assert_allclose(model.window, (-2.0, 2.0, -1.0, 1.0), atol=TOL)  # tenths of a unit
    o, d = generate_rays(model, np.array([0.0, 20.0]), np.array([5.0, 5.0]))
    assert np.linalg.norm(o[1] - o[0]) == pytest.approx(4.0)
    np.testing.assert_allclose(d[0], d[1], atol=TOL)


def test_read_camera_attributes_and_transform():
    stage, cam = make_camera("perspective", clip=(0.25, 75.0))
    camera, warnings = read_one(stage)
    assert camera.path == "/World/Cam"
    assert camera.projection == Projection.PERSPECTIVE
    assert (camera.focal_length, camera.horizontal_aperture, camera.vertical_aperture) == (25.0, 20.0, 10.0)
    assert (camera.horizontal_aperture_offset, camera.vertical_aperture_offset) == (3.0, 1.0)
    assert camera.clipping_range == (0.25, 75.0)
    ref = np.array(cam.ComputeLocalToWorldTransform(TIME)).T
    np.testing.assert_allclose(camera.camera_to_world, ref, atol=TOL)
    assert not warnings


def test_scaled_camera_is_made_rigid_with_warning():
    stage, cam = make_camera("perspective", scale=(2.0, 2.0, 2.0))
    camera, warnings = read_one(stage)
    assert any("scale" in reason for reason in warnings.entries)
    model = camera_model(camera, 64, 32)
    rot = model.camera_to_world[:3, :3]
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    near_ref, _ = frustum_corners(cam.GetCamera(TIME).frustum)  # Gf also drops the scale
    np.testing.assert_allclose(corner_points(model, lambda r: r[0]), near_ref, atol=1e-6)


@pytest.mark.parametrize(
    "kwargs,attr",
    [({"focal": 0.0}, "focalLength"), ({"hap": -1.0}, "Aperture"), ({"clip": (5.0, 1.0)}, "clippingRange"),
     ({"focal": float("nan")}, "focalLength")],
)
def test_bad_camera_raises_stage_error(kwargs, attr):
    stage, _ = make_camera("perspective", **kwargs)
    with pytest.raises(StageError, match=attr) as err:
        read_one(stage)
    assert "/World/Cam" in str(err.value)


def test_unknown_policy_and_bad_size():
    stage, _ = make_camera()
    camera, _ = read_one(stage)
    with pytest.raises(SettingsError, match="aspectRatioConformPolicy"):
        camera_model(camera, 4, 4, "stretch")
    with pytest.raises(SettingsError):
        camera_model(camera, 0, 4)
    assert set(CONFORM_POLICIES) == {
        "expandAperture", "cropAperture", "adjustApertureWidth", "adjustApertureHeight", "adjustPixelAspectRatio"
    }


def test_read_cameras_traversal_order_and_inactive():
    stage = Usd.Stage.CreateInMemory()
    for name in ("B", "A", "C"):
        UsdGeom.Camera.Define(stage, f"/{name}")
    stage.GetPrimAtPath("/C").SetActive(False)
    UsdGeom.Imageable(stage.GetPrimAtPath("/A")).MakeInvisible()  # visibility does not hide cameras
    cams = read_cameras(stage, TIME, UsdGeom.XformCache(TIME), WarningLog())
    assert [c.path for c in cams] == ["/B", "/A"]


@pytest.mark.parametrize("up_axis", ["Y", "Z"])
@pytest.mark.parametrize("size", [(32, 24), (24, 32)])
def test_auto_camera_sees_whole_bounding_sphere(up_axis, size):
    lo, hi = np.array([-3.0, 1.0, 2.0]), np.array([5.0, 2.0, 4.0])
    w, h = size
    camera = auto_camera(lo, hi, up_axis, w, h)
    model = camera_model(camera, w, h)
    np.testing.assert_allclose(model.window[1] / model.window[3], w / h)  # no conforming needed
    center, radius = 0.5 * (lo + hi), 0.5 * np.linalg.norm(hi - lo)
    world_to_cam = np.linalg.inv(model.camera_to_world)
    # points on the bounding sphere all project inside the image and the clip range
    rng = np.random.default_rng(0)
    dirs = rng.normal(size=(500, 3))
    pts = center + radius * dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    pc = (np.c_[pts, np.ones(len(pts))] @ world_to_cam.T)[:, :3]
    depth = -pc[:, 2]
    assert np.all(depth > model.near) and np.all(depth < model.far)
    x, y = pc[:, 0] / depth, pc[:, 1] / depth
    xmin, xmax, ymin, ymax = model.window
    assert np.all((x > xmin) & (x < xmax) & (y > ymin) & (y < ymax))
    # the sphere touches the narrower side of the frame (tight framing)
    half = min(xmax, ymax)
    assert math.asin(radius / np.linalg.norm(model.position - center)) == pytest.approx(math.atan(half))
    # documented view direction and world-up
    expected = {"Y": np.array([1.0, 1.0, 1.0]), "Z": np.array([1.0, -1.0, 1.0])}[up_axis] / math.sqrt(3)
    np.testing.assert_allclose(-model.forward, expected, atol=1e-12)
    cam_up = model.camera_to_world[:3, 1]
    world_up = {"Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}[up_axis]
    assert cam_up @ world_up > 0.5 and abs(model.camera_to_world[:3, 0] @ world_up) < 1e-12


def test_auto_camera_degenerate_and_bad_bounds():
    camera = auto_camera(np.zeros(3), np.zeros(3), "Y", 8, 8)
    assert camera.clipping_range[0] > 0 and np.all(np.isfinite(camera.camera_to_world))
    with pytest.raises(StageError):
        auto_camera(np.array([0, 0, np.nan]), np.ones(3), "Y", 8, 8)


@pytest.mark.parametrize(
    "asset", ["subdiv_pyramids/Creases_SpinningPyramids.usda", "native_metallic/nativeMetallic.usda",
              "mcusd/McUsd.usda"]
)
def test_real_asset_cameras_match_gf(asset):
    path = ASSETS / asset
    require_asset(path)
    stage = Usd.Stage.Open(str(path))
    time = Usd.TimeCode(stage.GetStartTimeCode()) if stage.HasAuthoredTimeCodeRange() else TIME
    cams = read_cameras(stage, time, UsdGeom.XformCache(time), WarningLog())
    assert cams
    for camera in cams:
        gf_cam = UsdGeom.Camera(stage.GetPrimAtPath(camera.path)).GetCamera(time)
        frustum = gf_cam.frustum
        window = frustum.window
        aspect = (window.max[0] - window.min[0]) / (window.max[1] - window.min[1])
        h = 10
        model = camera_model(camera, max(1, round(aspect * h)), h, "adjustApertureWidth")
        xmin, xmax, ymin, ymax = model.window
        frustum.window = Gf.Range2d(Gf.Vec2d(xmin, ymin), Gf.Vec2d(xmax, ymax))
        near_ref, far_ref = frustum_corners(frustum)
        got_near = corner_points(model, lambda r: r[0])
        np.testing.assert_allclose(got_near, near_ref, rtol=1e-6, atol=1e-6 * np.abs(near_ref).max())


# ---------------------------------------------------------------------------
# Render settings
# ---------------------------------------------------------------------------


def test_render_resolution_none_first_and_metadata():
    stage = Usd.Stage.CreateInMemory()
    assert read_render_resolution(stage) is None
    assert read_conform_policy(stage) == "expandAperture"
    first = UsdRender.Settings.Define(stage, "/Render/First")
    first.CreateResolutionAttr(Gf.Vec2i(320, 240))
    second = UsdRender.Settings.Define(stage, "/Render/Second")
    second.CreateResolutionAttr(Gf.Vec2i(64, 48))
    second.CreateAspectRatioConformPolicyAttr("cropAperture")
    assert read_render_resolution(stage) == (320, 240)  # first in traversal order
    stage.SetMetadata("renderSettingsPrimPath", "/Render/Second")
    assert read_render_resolution(stage) == (64, 48)
    assert read_conform_policy(stage) == "cropAperture"


def test_render_resolution_fallback_and_errors():
    stage = Usd.Stage.CreateInMemory()
    settings = UsdRender.Settings.Define(stage, "/Render/S")
    assert read_render_resolution(stage) == (2048, 1080)  # schema fallback when unauthored
    settings.CreateResolutionAttr(Gf.Vec2i(0, 10))
    with pytest.raises(StageError, match="/Render/S: resolution"):
        read_render_resolution(stage)
    stage.SetMetadata("renderSettingsPrimPath", "/Nowhere")
    with pytest.raises(StageError, match="renderSettingsPrimPath"):
        read_render_resolution(stage)
