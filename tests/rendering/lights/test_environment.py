"""DomeLight textures: orientation, constant furnace, importance sampling (pdf, histogram, variance)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import OpenEXR
import pytest

from conftest import require_asset
import warp as wp
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

from warp_rt.rendering.device import init_warp
from warp_rt.rendering.lights.dome import environment_pdf, environment_radiance, environment_sample, latlong_dir
from warp_rt.rendering.lights.rect import rect_light_texture
from warp_rt.rendering.device_scene import build_device_scene
from warp_rt.rendering.materials.texture_atlas import env_distribution
from warp_rt.rendering.device.types import SceneData
from warp_rt.rendering.renderer import render
from warp_rt.core.scene import Camera, Projection
from warp_rt.core.settings import RenderSettings
from warp_rt.usd import load_stage
from paths import ASSETS

ASSETS = ASSETS
NATIVE_METALLIC = ASSETS / "native_metallic" / "nativeMetallic.usda"


@wp.kernel(enable_backward=False)
def _radiance_kernel(scene: SceneData, dirs: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    out[i] = environment_radiance(scene, dirs[i])


@wp.kernel(enable_backward=False)
def _pdf_kernel(scene: SceneData, dirs: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = environment_pdf(scene, dirs[i])


@wp.kernel(enable_backward=False)
def _sample_kernel(
    scene: SceneData,
    u: wp.array(dtype=wp.vec2),
    d: wp.array(dtype=wp.vec3),
    radiance: wp.array(dtype=wp.vec3),
    pdf: wp.array(dtype=float),
    pdf_again: wp.array(dtype=float),
):
    i = wp.tid()
    s = environment_sample(scene, u[i][0], u[i][1])
    d[i] = s.d
    radiance[i] = s.radiance
    pdf[i] = s.pdf
    pdf_again[i] = environment_pdf(scene, s.d)


@wp.kernel(enable_backward=False)
def _latlong_dir_kernel(uv: wp.array(dtype=wp.vec2), out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    out[i] = latlong_dir(uv[i][0], uv[i][1])


def _launch(kernel, scene_data, inputs, n, dtype):
    out = wp.zeros(n, dtype=dtype)
    wp.launch(kernel, dim=n, inputs=[scene_data, *inputs, out])
    return out.numpy()


def radiance(dev, dirs: np.ndarray) -> np.ndarray:
    return _launch(_radiance_kernel, dev.data, [wp.array(dirs.astype(np.float32), dtype=wp.vec3)], len(dirs), wp.vec3)


def pdf(dev, dirs: np.ndarray) -> np.ndarray:
    return _launch(_pdf_kernel, dev.data, [wp.array(dirs.astype(np.float32), dtype=wp.vec3)], len(dirs), float)


def sample(dev, u: np.ndarray):
    n = len(u)
    outs = [wp.zeros(n, dtype=wp.vec3), wp.zeros(n, dtype=wp.vec3), wp.zeros(n, dtype=float), wp.zeros(n, dtype=float)]
    wp.launch(_sample_kernel, dim=n, inputs=[dev.data, wp.array(u.astype(np.float32), dtype=wp.vec2), *outs])
    return [o.numpy() for o in outs]


def write_exr(path: Path, rgb: np.ndarray) -> None:
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"RGB": np.ascontiguousarray(rgb, np.float32)}) as f:
        f.write(str(path))


def dome_stage(tmp_path: Path, pixels: np.ndarray, intensity: float = 1.0, rotate_x: float | None = None,
               up_axis: str = "Y") -> Path:
    """A stage with a unit sphere at the origin and a DomeLight whose texture is ``pixels`` (EXR)."""
    write_exr(tmp_path / "sky.exr", pixels)
    stage = Usd.Stage.CreateNew(str(tmp_path / "dome.usda"))
    UsdGeom.SetStageUpAxis(stage, up_axis)
    UsdGeom.Sphere.Define(stage, "/Ball").CreateRadiusAttr(1.0)
    dome = UsdLux.DomeLight.Define(stage, "/Dome")
    dome.CreateTextureFileAttr(Sdf.AssetPath("sky.exr"))
    dome.CreateIntensityAttr(intensity)
    if rotate_x is not None:
        UsdGeom.Xformable(dome.GetPrim()).AddRotateXOp().Set(rotate_x)
    stage.GetRootLayer().Save()
    return tmp_path / "dome.usda"


@pytest.fixture(scope="module", autouse=True)
def _warp():
    """Device scenes here are built on the CPU: launch and allocate there too (also on GPU machines)."""
    init_warp()
    with wp.ScopedDevice("cpu"):
        yield


def test_constant_textured_dome_equals_constant_in_background_and_ambient(tmp_path):
    value, intensity = 0.35, 2.0
    path = dome_stage(tmp_path, np.full((16, 32, 3), value), intensity=intensity)
    scene = load_stage(str(path))
    assert scene.lights[0].texture == 0 and not scene.warnings.entries
    cam = Camera("/Cam", np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 6.0], [0, 0, 0, 1]], float),
                 Projection.PERSPECTIVE, focal_length=20.0, horizontal_aperture=20.0, vertical_aperture=20.0)
    film = render(scene.replace(cameras=(cam,)), RenderSettings(width=24, height=24, aovs=("instance_id",)))
    miss = film.aovs["instance_id"] == 0
    hit = ~miss
    assert miss.sum() > 100 and hit.sum() > 50
    np.testing.assert_allclose(film.beauty[miss][:, :3], value * intensity, rtol=1e-5)
    # raycast ambient term: diffuse albedo (0.18 default) times the dome's mean radiance
    np.testing.assert_allclose(film.beauty[hit][:, :3], 0.18 * value * intensity, rtol=1e-4)


def axis_map(h: int = 64) -> np.ndarray:
    """A latlong map whose colour encodes the direction of each texel (in the dome frame)."""
    w = 2 * h
    u = (np.arange(w) + 0.5) / w
    v = (np.arange(h) + 0.5) / h
    uu, vv = np.meshgrid(u, v)
    theta, phi = np.pi * vv, 2.0 * np.pi * (0.5 - uu)
    d = np.stack([np.sin(theta) * np.sin(phi), np.cos(theta), np.sin(theta) * np.cos(phi)], -1)
    return 0.5 * (d + 1.0)  # colour = direction mapped to [0, 1]


@pytest.mark.parametrize("rotate_x", [None, 90.0])
def test_latlong_orientation_follows_openexr_convention_and_the_dome_transform(tmp_path, rotate_x):
    """UsdLux / OpenEXR latlong: +Y pole at the top row, +Z at the image centre, +X at u = 1/4."""
    scene = load_stage(str(dome_stage(tmp_path, axis_map(), rotate_x=rotate_x)))
    dev = build_device_scene(scene)
    rng = np.random.default_rng(1)
    d_local = rng.normal(size=(200, 3))
    d_local /= np.linalg.norm(d_local, axis=1, keepdims=True)
    rot = np.asarray(Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(1, 0, 0), rotate_x or 0.0)), float).T[:3, :3]
    d_world = d_local @ rot.T
    got = radiance(dev, d_world)
    # the map's colour is the dome-frame direction: smooth, so bilinear lookup recovers it closely
    np.testing.assert_allclose(2.0 * got - 1.0, d_local, atol=0.03)
    # the named axes of the convention, one by one
    axes = np.eye(3)
    got_axes = 2.0 * radiance(dev, axes @ rot.T) - 1.0
    np.testing.assert_allclose(got_axes, axes, atol=0.03)


def test_latlong_mapping_image_positions():
    uv = np.array([[0.5, 0.5], [0.25, 0.5], [0.75, 0.5], [0.0, 0.5], [0.3, 0.0], [0.6, 1.0]], np.float32)
    out = wp.zeros(len(uv), dtype=wp.vec3)
    wp.launch(_latlong_dir_kernel, dim=len(uv), inputs=[wp.array(uv, dtype=wp.vec2), out])
    expected = [[0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 0, -1], [0, 1, 0], [0, -1, 0]]
    np.testing.assert_allclose(out.numpy(), expected, atol=1e-6)


@pytest.fixture(scope="module")
def native_metallic():
    require_asset(NATIVE_METALLIC)
    init_warp()
    scene = load_stage(str(NATIVE_METALLIC))
    dome = next(l for l in scene.lights if l.texture >= 0)
    return scene, dome, build_device_scene(scene)


def test_sample_pdf_matches_environment_pdf_and_radiance(native_metallic):
    scene, dome, dev = native_metallic
    u = np.random.default_rng(2).random((20000, 2))
    d, rad, p, p_again = sample(dev, u)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-5)
    ok = p > 0
    assert ok.mean() > 0.999
    # identical except where float32 round-off moves a sample across a texel edge (~1e-4 of them)
    same = np.isclose(p_again[ok], p[ok], rtol=1e-3)
    assert same.mean() > 0.999
    np.testing.assert_allclose(rad, radiance(dev, d), rtol=1e-5, atol=1e-6)
    # samples follow the light: their mean luminance is far above the map's average
    lum = rad @ [0.2126, 0.7152, 0.0722]
    avg = radiance(dev, uniform_sphere(np.random.default_rng(3), 20000)) @ [0.2126, 0.7152, 0.0722]
    assert lum.mean() > 3.0 * avg.mean()


def uniform_sphere(rng, n: int) -> np.ndarray:
    z = rng.uniform(-1, 1, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)


def test_pdf_integrates_to_one(native_metallic):
    _, _, dev = native_metallic
    # deterministic quadrature over the sphere in (theta, phi) of the world frame
    n_t, n_p = 512, 1024
    theta = (np.arange(n_t) + 0.5) * np.pi / n_t
    phi = (np.arange(n_p) + 0.5) * 2 * np.pi / n_p
    tt, pp = np.meshgrid(theta, phi, indexing="ij")
    d = np.stack([np.sin(tt) * np.cos(pp), np.sin(tt) * np.sin(pp), np.cos(tt)], -1).reshape(-1, 3)
    dw = (np.sin(tt) * (np.pi / n_t) * (2 * np.pi / n_p)).reshape(-1)
    total = float((pdf(dev, d) * dw).sum())
    assert total == pytest.approx(1.0, abs=0.01)


def test_histogram_of_samples_matches_the_luminance_distribution(tmp_path):
    """Chi-square test of sample counts per texel against the texel masses of the CDFs."""
    rng = np.random.default_rng(4)
    pixels = rng.gamma(0.5, 1.0, size=(8, 16, 3)) * np.linspace(0.2, 3.0, 16)[None, :, None]
    scene = load_stage(str(dome_stage(tmp_path, pixels)))
    dev = build_device_scene(scene)
    marg, cond = env_distribution(scene.textures[0].pixels)
    mass = np.diff(marg)[:, None] * np.diff(cond, axis=1)  # [H, W] probability per texel
    n = 200_000
    d, _, _, _ = sample(dev, rng.random((n, 2)))
    # world == dome frame here (no transform): invert the latlong mapping
    v = np.arccos(np.clip(d[:, 1], -1, 1)) / np.pi
    u = np.mod(0.5 - np.arctan2(d[:, 0], d[:, 2]) / (2 * np.pi), 1.0)
    h, w = mass.shape
    counts = np.zeros((h, w))
    np.add.at(counts, (np.clip((v * h).astype(int), 0, h - 1), np.clip((u * w).astype(int), 0, w - 1)), 1)
    expected = mass * n
    keep = expected > 5
    chi2 = float((((counts - expected) ** 2) / expected)[keep].sum())
    dof = int(keep.sum()) - 1
    # mean dof, sd sqrt(2 dof): 5 sd above the mean is a failure
    assert chi2 < dof + 5 * math.sqrt(2 * dof), (chi2, dof)
    assert counts[~keep].sum() <= max(20, 0.001 * n)
    # the texel masses are luminance (3 x 3 neighbourhood maximum, for bilinear lookup) times sin(theta)
    lum = scene.textures[0].pixels[:, :, :3].astype(np.float64) @ [0.2126, 0.7152, 0.0722]
    want = np.zeros_like(lum)
    for y in range(h):
        for x in range(w):
            rows = [min(max(y + dy, 0), h - 1) for dy in (-1, 0, 1)]
            cols = [(x + dx) % w for dx in (-1, 0, 1)]
            want[y, x] = lum[np.ix_(rows, cols)].max() * math.sin(math.pi * (y + 0.5) / h)
    np.testing.assert_allclose(mass, want / want.sum(), rtol=1e-4, atol=1e-7)


def test_importance_sampling_halves_irradiance_error_on_native_metallic(native_metallic):
    """Irradiance from the HDR dome on the upward normal: IS vs uniform sphere at equal sample count."""
    _, _, dev = native_metallic
    normal = np.array([0.0, 0.0, 1.0])  # the stage is Z up
    # reference: deterministic quadrature over the upper hemisphere, fine enough for the 1024 x 512 map
    n_t, n_p = 1024, 2048
    theta = (np.arange(n_t) + 0.5) * (0.5 * np.pi) / n_t
    phi = (np.arange(n_p) + 0.5) * 2 * np.pi / n_p
    tt, pp = np.meshgrid(theta, phi, indexing="ij")
    d = np.stack([np.sin(tt) * np.cos(pp), np.sin(tt) * np.sin(pp), np.cos(tt)], -1).reshape(-1, 3)
    w = (np.cos(tt) * np.sin(tt) * (0.5 * np.pi / n_t) * (2 * np.pi / n_p)).reshape(-1)
    lum = np.array([0.2126, 0.7152, 0.0722])
    reference = float((radiance(dev, d) @ lum * w).sum())
    assert reference > 0

    rng = np.random.default_rng(5)
    spp, trials = 64, 200
    n = spp * trials
    ds, rad, p, _ = sample(dev, rng.random((n, 2)))
    f_is = np.where(p > 0, (rad @ lum) * np.maximum(ds @ normal, 0.0) / np.maximum(p, 1e-30), 0.0)
    du = uniform_sphere(rng, n)
    f_uni = (radiance(dev, du) @ lum) * np.maximum(du @ normal, 0.0) * 4 * np.pi
    err_is = np.sqrt(np.mean((f_is.reshape(trials, spp).mean(1) - reference) ** 2))
    err_uni = np.sqrt(np.mean((f_uni.reshape(trials, spp).mean(1) - reference) ** 2))
    # importance sampling is unbiased: its mean over all samples agrees with the quadrature (uniform
    # sampling is too, but the sun is so small that its mean converges too slowly to check here)
    assert f_is.mean() == pytest.approx(reference, rel=0.05)
    assert err_uni >= 2.0 * err_is, (err_uni, err_is)


@wp.kernel(enable_backward=False)
def _rect_kernel(scene: SceneData, uv: wp.array(dtype=wp.vec2), out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    out[i] = rect_light_texture(scene, 0, uv[i][0], uv[i][1])


def test_rect_light_texture_first_pixel_at_plus_x_plus_y(tmp_path):
    """UsdLux RectLight: the image's min corner (top-left pixel) lies at (+X, +Y), its max at (-X, -Y)."""
    from PIL import Image

    png = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 255]]], np.uint8)
    Image.fromarray(png).save(tmp_path / "card.png")
    stage = Usd.Stage.CreateNew(str(tmp_path / "rect.usda"))
    UsdGeom.Sphere.Define(stage, "/Ball")
    rect = UsdLux.RectLight.Define(stage, "/Rect")
    rect.CreateTextureFileAttr(Sdf.AssetPath("card.png"))
    stage.GetRootLayer().Save()
    scene = load_stage(str(tmp_path / "rect.usda"))
    assert scene.lights[0].texture == 0 and scene.textures[0].color_space == "sRGB"
    dev = build_device_scene(scene)
    uv = np.array([[0.99, 0.99], [0.01, 0.99], [0.99, 0.01], [0.01, 0.01]], np.float32)  # (+X+Y), (-X+Y), ...
    got = _launch(_rect_kernel, dev.data, [wp.array(uv, dtype=wp.vec2)], 4, wp.vec3)
    np.testing.assert_allclose(got, [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], atol=1e-5)
