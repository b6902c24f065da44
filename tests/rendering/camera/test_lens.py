"""Lens distortion: rendered tiny spheres land where cv2.projectPoints puts them; depth along distorted
rays; the camera.json sidecar round-trips through OpenCV."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom

from warp_rt import RenderSettings, load_stage, render
from warp_rt.core.lens import unproject
from warp_rt.core.errors import StageError

cv2 = pytest.importorskip("cv2")

W, H = 96, 64
LENS_AOVS = ("distance_to_camera", "distance_to_image_plane", "position")  # one kernel variant per model
PINHOLE = {"fx": 70.0, "fy": 72.0, "cx": 47.3, "cy": 30.8, "k1": -0.25, "k2": 0.06, "p1": 0.002, "p2": -0.003,
           "k3": -0.004, "k4": 0.01, "k5": 0.0, "k6": 0.0, "s1": 0.001, "s2": 0.0, "s3": -0.002, "s4": 0.0}
FISHEYE = {"fx": 30.0, "fy": 30.0, "cx": 47.5, "cy": 31.5, "k1": 0.05, "k2": -0.01, "k3": 0.002, "k4": -0.0005}
#: kannalaBrandtK3 (r = k0 theta + k1 theta^3 + ... [px]); fx = fy = k0 only for sphere_points' LensDistortion
KB3 = {"k0": 30.0, "k1": 1.6, "k2": -0.35, "k3": 0.05, "cx": 47.2, "cy": 31.9, "fx": 30.0, "fy": 30.0}
VALUES = {"opencvPinhole": PINHOLE, "opencvFisheye": FISHEYE, "kannalaBrandtK3": KB3}


def author_lens(cam_prim: Usd.Prim, model: str, values: dict, size=(W, H)) -> None:
    cam_prim.CreateAttribute("omni:lensdistortion:model", Sdf.ValueTypeNames.Token).Set(model)
    if model == "kannalaBrandtK3":  # OmniLensDistortionKannalaBrandtK3API: nominal size, optical centre, maxFov
        ns = "omni:lensdistortion:kannalaBrandtK3:"
        for name in ("k0", "k1", "k2", "k3"):
            cam_prim.CreateAttribute(ns + name, Sdf.ValueTypeNames.Float).Set(values[name])
        cam_prim.CreateAttribute(ns + "nominalWidth", Sdf.ValueTypeNames.Float).Set(size[0])
        cam_prim.CreateAttribute(ns + "nominalHeight", Sdf.ValueTypeNames.Float).Set(size[1])
        centre = Gf.Vec2f(values["cx"], values["cy"])
        cam_prim.CreateAttribute(ns + "opticalCenter", Sdf.ValueTypeNames.Float2).Set(centre)
        cam_prim.CreateAttribute(ns + "maxFov", Sdf.ValueTypeNames.Float).Set(200.0)
        return
    for name, value in values.items():
        cam_prim.CreateAttribute(f"omni:lensdistortion:{model}:{name}", Sdf.ValueTypeNames.Float).Set(value)
    cam_prim.CreateAttribute(f"omni:lensdistortion:{model}:imageSize", Sdf.ValueTypeNames.Int2).Set(Gf.Vec2i(*size))


def sphere_points(model: str) -> np.ndarray:
    """Camera-frame (OpenCV axes) sphere centres spread over the image, 4..7 units away."""
    rng = np.random.default_rng(11)
    gu, gv = np.meshgrid(np.linspace(12, W - 12, 4), np.linspace(13, H - 13, 2))  # apart: one sphere per window
    lens_dirs_u = gu.ravel() + rng.uniform(-4, 4, 8)
    lens_dirs_v = gv.ravel() + rng.uniform(-4, 4, 8)
    from warp_rt.core.lens import COEFF_NAMES, MODEL_TOKENS, LensDistortion

    vals = VALUES[model]
    m = MODEL_TOKENS[model]
    lens = LensDistortion(m, vals["fx"], vals["fy"], vals["cx"], vals["cy"], (W, H),
                          tuple(vals[n] for n in COEFF_NAMES[m]))
    d, ok = unproject(lens, lens_dirs_u, lens_dirs_v)
    assert ok.all()
    depth = rng.uniform(4.0, 7.0, 8)
    return d * (depth / d[:, 2])[:, None], lens


def lens_stage(path, model: str) -> tuple[np.ndarray, object, np.ndarray]:
    pts_cv, lens = sphere_points(model)
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    cam = UsdGeom.Camera.Define(stage, "/World/Cam")
    cam.AddTranslateOp().Set(Gf.Vec3d(0.5, -0.25, 1.0))
    cam.AddRotateXYZOp().Set(Gf.Vec3f(5.0, -10.0, 3.0))
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
    author_lens(cam.GetPrim(), model, VALUES[model])
    c2w = np.array(UsdGeom.Xformable(cam).ComputeLocalToWorldTransform(Usd.TimeCode.Default())).T
    usd_pts = pts_cv * np.array([1.0, -1.0, -1.0])
    world = (c2w[:3, :3] @ usd_pts.T).T + c2w[:3, 3]
    for i, p in enumerate(world):
        s = UsdGeom.Sphere.Define(stage, f"/World/S{i}")
        s.CreateRadiusAttr(0.03 * np.linalg.norm(pts_cv[i]))
        s.AddTranslateOp().Set(Gf.Vec3d(*p))
    stage.Save()
    return world, lens, c2w


def centroids(alpha: np.ndarray, guesses: np.ndarray, half: int = 5) -> np.ndarray:
    out = []
    for u, v in guesses:
        i0, j0 = int(round(v)), int(round(u))
        win = alpha[i0 - half:i0 + half + 1, j0 - half:j0 + half + 1].astype(np.float64)
        jj, ii = np.meshgrid(np.arange(j0 - half, j0 + half + 1), np.arange(i0 - half, i0 + half + 1))
        out.append([(win * jj).sum() / win.sum(), (win * ii).sum() / win.sum()])
    return np.array(out)


@pytest.fixture(scope="module", params=["opencvPinhole", "opencvFisheye", "kannalaBrandtK3"])
def lens_render(request, tmp_path_factory):
    model = request.param
    path = tmp_path_factory.mktemp("lens") / f"{model}.usda"
    world, lens, c2w = lens_stage(path, model)
    scene = load_stage(str(path))
    film = render(scene, RenderSettings(width=W, height=H, spp=64, aovs=LENS_AOVS))
    return model, world, lens, film, scene


def test_01_sphere_centroids_match_cv2(lens_render):
    model, world, lens, film, _ = lens_render
    calib = film.metadata["calibration"]
    K = np.array(calib["K"])
    dist = np.array(calib["dist_coeffs"])
    w2c = np.array(calib["world_to_camera"])
    rvec, _ = cv2.Rodrigues(w2c[:3, :3])
    tvec = w2c[:3, 3]
    if model == "opencvPinhole":
        uv, _ = cv2.projectPoints(world.reshape(-1, 1, 3), rvec, tvec, K, dist)
    else:
        uv, _ = cv2.fisheye.projectPoints(world.reshape(-1, 1, 3), rvec, tvec, K, dist)
    uv = uv.reshape(-1, 2)
    got = centroids(film.beauty[..., 3], uv)
    err = np.linalg.norm(got - uv, axis=1)
    print(f"{model}: centroid error max {err.max():.4f} px, mean {err.mean():.4f} px")
    assert err.max() < 0.1, (model, err)


def test_02_sidecar_round_trips_through_opencv(lens_render, tmp_path):
    """Rendered positions projected with the sidecar's K/dist/world_to_camera land on their own pixel
    centres, and cv2.undistortPoints of those pixels gives their normalised camera coordinates."""
    model, _, _, film, _ = lens_render
    calib = json.loads(json.dumps(film.metadata["calibration"]))
    assert calib["pixel_convention"].startswith("OpenCV")
    K, dist = np.array(calib["K"]), np.array(calib["dist_coeffs"])
    w2c = np.array(calib["world_to_camera"])
    np.testing.assert_allclose(np.linalg.inv(w2c), np.array(calib["T_world_camera"]), atol=1e-12)
    pos = film.aovs["position"]
    hit = np.isfinite(film.aovs["distance_to_camera"])
    ii, jj = np.nonzero(hit)
    p = pos[ii, jj].astype(np.float64)
    pc = (w2c[:3, :3] @ p.T).T + w2c[:3, 3]
    rvec, _ = cv2.Rodrigues(w2c[:3, :3])
    if model == "opencvPinhole":
        uv, _ = cv2.projectPoints(p.reshape(-1, 1, 3), rvec, w2c[:3, 3], K, dist)
        und = cv2.undistortPoints(np.stack([jj, ii], 1).reshape(-1, 1, 2).astype(np.float64), K, dist,
                                  criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12))
    else:
        uv, _ = cv2.fisheye.projectPoints(p.reshape(-1, 1, 3), rvec, w2c[:3, 3], K, dist)
        und = cv2.fisheye.undistortPoints(np.stack([jj, ii], 1).reshape(-1, 1, 2).astype(np.float64), K, dist)
    np.testing.assert_allclose(uv.reshape(-1, 2), np.stack([jj, ii], 1), atol=0.02)
    np.testing.assert_allclose(und.reshape(-1, 2), pc[:, :2] / pc[:, 2:3], atol=2e-4)


def test_03_depth_along_distorted_rays_on_a_plane(tmp_path):
    """A plane facing the camera at distance D: distance_to_camera = D |d| / d_z along the unprojected
    ray of each pixel centre (closed form; the directions from cv2.undistortPoints)."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "plane.usda"))
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
    author_lens(cam.GetPrim(), "opencvPinhole", PINHOLE)
    plane = UsdGeom.Mesh.Define(stage, "/Plane")
    D = 5.0
    plane.CreatePointsAttr([(-50, -50, -D), (50, -50, -D), (50, 50, -D), (-50, 50, -D)])
    plane.CreateFaceVertexCountsAttr([4])
    plane.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    stage.Save()
    film = render(load_stage(str(tmp_path / "plane.usda")),
                  RenderSettings(width=W, height=H, aovs=LENS_AOVS))
    K = np.array(film.metadata["calibration"]["K"])
    dist = np.array(film.metadata["calibration"]["dist_coeffs"])
    jj, ii = np.meshgrid(np.arange(W), np.arange(H))
    und = cv2.undistortPoints(np.stack([jj.ravel(), ii.ravel()], 1).reshape(-1, 1, 2).astype(np.float64), K, dist,
                              criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)).reshape(H, W, 2)
    expected = D * np.sqrt(1.0 + (und ** 2).sum(axis=2))
    np.testing.assert_allclose(film.aovs["distance_to_camera"], expected, rtol=2e-5)
    np.testing.assert_allclose(film.aovs["distance_to_image_plane"], D, rtol=2e-5)


@pytest.mark.parametrize("attr,value,match", [
    ("fx", float("nan"), "NaN"),
    ("fx", -3.0, "fx and fy must be positive"),
    ("k1", 1e9, "coefficient"),
])
def test_04_bad_lens_is_a_stage_error(tmp_path, attr, value, match):
    stage = Usd.Stage.CreateNew(str(tmp_path / "bad.usda"))
    UsdGeom.Sphere.Define(stage, "/Ball")
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    author_lens(cam.GetPrim(), "opencvPinhole", {**PINHOLE, attr: value})
    stage.Save()
    with pytest.raises(StageError, match=f"/Cam: .*{match}"):
        load_stage(str(tmp_path / "bad.usda"))


def test_05_unknown_model_warns(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "rt.usda"))
    UsdGeom.Sphere.Define(stage, "/Ball")
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.GetPrim().CreateAttribute("omni:lensdistortion:model", Sdf.ValueTypeNames.Token).Set("radTanThinPrism")
    stage.Save()
    scene = load_stage(str(tmp_path / "rt.usda"))
    assert scene.cameras[0].lens is None
    assert any("radTanThinPrism" in line for line in scene.warnings.summary())
    # kannalaBrandtK3 is supported: without its focal length k0 it is a one-line error naming the attribute
    cam.GetPrim().GetAttribute("omni:lensdistortion:model").Set("kannalaBrandtK3")
    stage.Save()
    with pytest.raises(StageError, match="kannalaBrandtK3:k0"):
        load_stage(str(tmp_path / "rt.usda"))


def test_06_resolution_defaults_to_the_calibrated_image_size(tmp_path):
    from warp_rt.rendering.plan import resolve_resolution

    stage = Usd.Stage.CreateNew(str(tmp_path / "size.usda"))
    UsdGeom.Sphere.Define(stage, "/Ball")
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    author_lens(cam.GetPrim(), "opencvPinhole", PINHOLE, size=(120, 80))
    stage.Save()
    scene = load_stage(str(tmp_path / "size.usda"))
    assert resolve_resolution(scene, RenderSettings()) == (120, 80)
    assert resolve_resolution(scene, RenderSettings(width=60)) == (60, 40)
    lens = scene.cameras[0].lens.scaled(60, 40)
    assert (lens.fx, lens.cx) == pytest.approx((PINHOLE["fx"] / 2, (PINHOLE["cx"] + 0.5) / 2 - 0.5))


def test_07_kannala_brandt_k3_sidecar_info_and_features(lens_render):
    """kannalaBrandtK3 end to end: the sidecar names the model and its authored coefficients, and gives
    OpenCV's fisheye form (fx = fy = k0, D = k1..k3 / k0); `warp-rt info` and the Features name it."""
    from warp_rt.core.lens import LensModel
    from warp_rt.cli.info import describe_scene

    model, _, _, film, scene = lens_render
    if model != "kannalaBrandtK3":
        pytest.skip("kannalaBrandtK3 only")
    calib = film.metadata["calibration"]
    assert calib["model"] == "kannalaBrandtK3" and calib["opencv_model"] == "fisheye"
    assert calib["lens_coeffs"] == pytest.approx({n: KB3[n] for n in ("k0", "k1", "k2", "k3")}, rel=1e-6)
    K = np.array(calib["K"])
    assert K[0, 0] == pytest.approx(KB3["k0"], rel=1e-6) and K[1, 1] == pytest.approx(KB3["k0"], rel=1e-6)
    assert calib["dist_coeffs"] == pytest.approx([KB3["k1"] / KB3["k0"], KB3["k2"] / KB3["k0"],
                                                  KB3["k3"] / KB3["k0"], 0.0], rel=1e-6)
    assert (K[0, 2], K[1, 2]) == pytest.approx((KB3["cx"], KB3["cy"]), abs=1e-5)
    assert scene.cameras[0].lens.model == LensModel.KANNALA_BRANDT_K3
    assert "lens kannalaBrandtK3" in describe_scene(scene)
    assert "omni:lensdistortion:model = kannalaBrandtK3" in film.metadata["features"]
