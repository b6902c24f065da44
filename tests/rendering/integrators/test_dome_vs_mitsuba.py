"""A diffuse sphere under native_metallic's StinsonBeach HDR dome: warp_rt's path tracer vs Mitsuba 3's ``envmap``.

The dome (texture and transform: a Z-up stage whose DomeLight is turned by
``rotateX 90``) comes from ``warp_rt.load_stage``; the rest of the scene (one Lambert
sphere, a camera seeing both the sphere and the sun) is built by hand.  Mitsuba gets
the same host data through tests/mitsuba_bridge.py (``dome_emitter``).

Checks:
    * per-channel means within 1 % over the sphere's pixels and over the background
      pixels separately (pixels cut by the silhouette are left out; the few pixels
      around the sun are left out of the background mean: a sub-pixel sun of ~3e4
      makes the pixel holding it a binomial estimate with ~25 % noise at this spp,
      more than the rest of the background together);
    * orientation: the brightest pixel (the sun) lands on the same pixel in both
      renderers and where the brightest texel's direction projects through the
      camera (so both agree with the map, not only with each other);
    * the sphere's lit side: the luminance-weighted centroid of the sphere pixels is
      offset from the sphere's centre in the same direction in both renderers, toward
      the sun's side of the image.
"""

from __future__ import annotations


import numpy as np
import pytest

from conftest import require_asset

pytest.importorskip("mitsuba")

from mitsuba_bridge import mitsuba_scene_dict, nearest_rotation, render_mitsuba
from scene_builders import SPHERE, look_at, make_scene, translate

import warp_rt
from warp_rt.core.scene import Camera, Material
from paths import ASSETS

pytestmark = pytest.mark.mitsuba  # every test here compares with (or runs) Mitsuba 3

STAGE = ASSETS / "native_metallic" / "nativeMetallic.usda"

#: The issue's bound on per-channel means.
MEAN_RTOL = 0.01
#: Image size [pixels] and samples per pixel (both renderers).
WIDTH, HEIGHT, SPP = 64, 40, 128
#: Camera ray + one bounce to the dome: direct dome lighting of the sphere.
MAX_DEPTH = 2
#: Focal length [tenths of a scene unit, as USD]: a ~105 x 73 degree view.
FOCAL = 8.0
H_APERTURE = 20.955
#: Sphere radius and distance from the camera [scene units].
RADIUS, DISTANCE = 1.2, 5.0
#: Angle [deg] between the sun and the sphere's centre seen from the camera: near 90,
#: so about half of the visible disk is sunlit (the lit side is well inside the mask).
SUN_TO_SPHERE_DEG = 75.0
#: Pixels within this many pixel widths of the silhouette are mixed: left out of both masks.
EDGE_MARGIN_PX = 1.5
#: Half-size [pixels] of the block around the sun left out of the background mean.
SUN_HALF_BLOCK = 1
#: Brightest pixels may differ by this much [pixels] (the issue: within 1-2 px).
SUN_PIXEL_TOL = 1
#: Cosine between the two renderers' lit-side offsets (about 18 degrees).
LIT_SIDE_MIN_COS = 0.95
#: Smallest lit-side offset [pixels] (measured ~0.4 px on a ~6 px radius disk) for the
#: direction comparison to mean something.
MIN_LIT_OFFSET_PX = 0.25
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
LAMBERT = Material(path="/lambert", diffuse_color=(0.5, 0.5, 0.5), use_specular_workflow=True,
                   specular_color=(0.0, 0.0, 0.0), roughness=1.0)


def _sun_direction(scene) -> np.ndarray:
    """World direction of the brightest texel of the (only) textured dome, via the UsdLux latlong mapping."""
    dome = next(light for light in scene.lights if light.texture >= 0)
    lum = scene.textures[dome.texture].pixels[..., :3] @ LUMINANCE
    j, i = np.unravel_index(np.argmax(lum), lum.shape)
    u, v = (i + 0.5) / lum.shape[1], (j + 0.5) / lum.shape[0]
    theta, phi = np.pi * v, 2.0 * np.pi * (0.5 - u)
    local = np.array([np.sin(theta) * np.sin(phi), np.cos(theta), np.sin(theta) * np.cos(phi)])
    return nearest_rotation(dome.object_to_world)[:3, :3] @ local


def _project(cam: Camera, d_world: np.ndarray) -> np.ndarray:
    """(x, y) image position [pixels, y down] of world direction d_world seen from the camera."""
    d = np.linalg.inv(cam.camera_to_world)[:3, :3] @ d_world
    tan_half = 0.5 * H_APERTURE / FOCAL
    x = d[0] / -d[2] / tan_half
    y = d[1] / -d[2] / tan_half * WIDTH / HEIGHT
    return np.array([(x + 1.0) * 0.5 * WIDTH, (1.0 - y) * 0.5 * HEIGHT])


def _pixel_angles(cam: Camera, centre: np.ndarray) -> np.ndarray:
    """[H, W] angle [rad] between each pixel centre's ray and the direction to ``centre``."""
    tan_half = 0.5 * H_APERTURE / FOCAL
    jj, ii = np.mgrid[0:HEIGHT, 0:WIDTH]
    x = (2.0 * (ii + 0.5) / WIDTH - 1.0) * tan_half
    y = (1.0 - 2.0 * (jj + 0.5) / HEIGHT) * tan_half * HEIGHT / WIDTH
    rays = np.stack([x, y, -np.ones_like(x)], -1)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    c = np.linalg.inv(cam.camera_to_world) @ np.append(centre, 1.0)
    c = c[:3] / np.linalg.norm(c[:3])
    return np.arccos(np.clip(rays @ c, -1.0, 1.0))


@pytest.fixture(scope="module")
def renders():
    require_asset(STAGE)
    stage = warp_rt.load_stage(str(STAGE))
    dome = next(light for light in stage.lights if light.texture >= 0)
    sun = _sun_direction(stage)
    # t: unit direction perpendicular to the sun, toward the world's -Z (the stage is Z-up);
    # the sphere lies SUN_TO_SPHERE_DEG from the sun toward t, the view halfway, and the
    # image x axis along the sun-sphere arc (camera up = sun x t).
    t = np.array([0.0, 0.0, -1.0]) + sun[2] * sun
    t /= np.linalg.norm(t)
    a = np.radians(SUN_TO_SPHERE_DEG)
    centre = DISTANCE * (np.cos(a) * sun + np.sin(a) * t)
    view = np.cos(0.5 * a) * sun + np.sin(0.5 * a) * t
    cam = Camera("/Camera", look_at((0.0, 0.0, 0.0), view, up=np.cross(sun, t)),
                 focal_length=FOCAL, horizontal_aperture=H_APERTURE, vertical_aperture=H_APERTURE * HEIGHT / WIDTH,
                 clipping_range=(0.01, 1000.0))
    scene = make_scene(shapes=[(SPHERE, translate(*centre), (RADIUS,), 1)], materials=(Material(), LAMBERT),
                       lights=(dome,), cameras=(cam,)).replace(textures=stage.textures)
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=WIDTH, height=HEIGHT, camera=cam.path, spp=SPP,
                                                        integrator="path", max_depth=MAX_DEPTH, seed=1))
    warp = film.beauty[..., :3].astype(np.float64)
    mitsuba = render_mitsuba(mitsuba_scene_dict(scene, cam, WIDTH, HEIGHT, SPP, MAX_DEPTH), seed=1).astype(np.float64)
    angle = _pixel_angles(cam, centre)
    half_angle = np.arcsin(RADIUS / DISTANCE)
    margin = EDGE_MARGIN_PX * 2.0 * (0.5 * H_APERTURE / FOCAL) / WIDTH  # pixel width [rad] at the centre
    return dict(warp=warp, mitsuba=mitsuba, sphere=angle < half_angle - margin,
                background=angle > half_angle + margin, sun_px=_project(cam, sun),
                centre_px=_project(cam, centre / np.linalg.norm(centre)))


def _rel_diff(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> np.ndarray:
    ma, mb = a[mask].mean(0), b[mask].mean(0)
    print(f"warp_rt {ma}  Mitsuba {mb}  pixels {mask.sum()}")
    return (ma - mb) / mb


def _brightest(image: np.ndarray) -> np.ndarray:
    j, i = np.unravel_index(np.argmax(image @ LUMINANCE), image.shape[:2])
    return np.array([i, j])


def test_sphere_means_match(renders):
    assert renders["sphere"].sum() > 50
    d = _rel_diff(renders["warp"], renders["mitsuba"], renders["sphere"])
    np.testing.assert_array_less(np.abs(d), MEAN_RTOL)


def test_background_means_match(renders):
    mask = renders["background"].copy()
    i, j = _brightest(renders["mitsuba"])
    mask[max(j - SUN_HALF_BLOCK, 0):j + SUN_HALF_BLOCK + 1, max(i - SUN_HALF_BLOCK, 0):i + SUN_HALF_BLOCK + 1] = False
    assert mask.sum() > 500
    d = _rel_diff(renders["warp"], renders["mitsuba"], mask)
    np.testing.assert_array_less(np.abs(d), MEAN_RTOL)


def test_sun_lands_on_the_same_pixel(renders):
    pw, pm = _brightest(renders["warp"]), _brightest(renders["mitsuba"])
    expected = np.floor(renders["sun_px"]).astype(int)
    print("brightest pixel warp_rt", pw, "Mitsuba", pm, "sun texel projects to", renders["sun_px"])
    assert renders["background"][pm[1], pm[0]], "the sun must be in the background for this test"
    assert np.abs(pw - pm).max() <= SUN_PIXEL_TOL
    assert np.abs(pm - expected).max() <= SUN_PIXEL_TOL


def test_sphere_lit_side_agrees(renders):
    jj, ii = np.nonzero(renders["sphere"])
    xy = np.stack([ii + 0.5, jj + 0.5], -1)
    offsets = []
    for image in (renders["warp"], renders["mitsuba"]):
        w = image[jj, ii] @ LUMINANCE
        # relative to the unweighted mask centroid: a wide-angle view stretches an
        # off-axis sphere's image outward, so its projected centre is not the disk's
        offsets.append((w[:, None] * xy).sum(0) / w.sum() - xy.mean(0))
    ow, om = offsets
    cos = ow @ om / (np.linalg.norm(ow) * np.linalg.norm(om))
    to_sun = renders["sun_px"] - renders["centre_px"]
    print("lit-side offsets [px] warp_rt", ow, "Mitsuba", om, "cos", cos, "toward the sun", to_sun)
    assert np.linalg.norm(om) > MIN_LIT_OFFSET_PX, "the sphere must be visibly lit from one side"
    assert cos > LIT_SIDE_MIN_COS
    assert om @ to_sun > 0.0 and ow @ to_sun > 0.0
