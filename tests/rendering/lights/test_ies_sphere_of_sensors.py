"""An IES profile's candela table is reproduced on a sphere of sensors around the light (issue 15).

A point light with an IES profile sits at the centre of a sphere of radius R (white-ish Lambertian
inside); six 90-degree cameras at the centre look along +-X, +-Y, +-Z, so every direction from the
light is one pixel of some face.  The sphere's inner wall faces the light, so its irradiance is
I(theta, phi) / R^2: the shaped render divided by the unshaped one is the normalised candela value in
that pixel's direction, which scipy's independent bilinear interpolation of the table gives (theta
from the light's primary axis, local -Z; phi from +X toward +Y).  The table spans the whole sphere of
vertical angles (0..180 degrees), so the rear hemisphere is checked too, not only the pool a floor sees.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

import warp_rt
from scene_builders import SPHERE, camera, make_scene
from warp_rt.core.camera_model import camera_model, generate_rays
from warp_rt.core.scene import Camera, Light, LightKind, LightShaping, Material, Projection

R = 5.0  # sensor sphere radius
W = 24  # pixels per cube face
FACES = {"-z": (0, 0, -1), "+z": (0, 0, 1), "+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0)}
SETTINGS = warp_rt.RenderSettings(width=W, height=W, max_depth=2, aovs=())  # raycast: unshadowed direct light


def profile():
    vertical = np.array([0.0, 15.0, 40.0, 70.0, 90.0, 120.0, 150.0, 180.0])
    horizontal = np.array([0.0, 60.0, 135.0, 225.0, 300.0, 360.0])
    rng = np.random.default_rng(11)
    candela = rng.uniform(50.0, 1000.0, (len(horizontal), len(vertical)))
    candela[-1] = candela[0]  # 360 = 0
    candela[:, 0] = candela[0, 0]  # one value at each pole, as a real photometric table has
    candela[:, -1] = candela[0, -1]
    return vertical, horizontal, candela / candela.max()


def sensor_scene(shaping: LightShaping | None, face: str) -> warp_rt.Scene:
    light = Light("/Ies", LightKind.POINT, np.eye(4), (10.0, 10.0, 10.0), shaping=shaping)
    if face in ("+y", "-y"):  # along the up axis: the frame written out (camera X = world X, looking down -Z)
        c2w = np.eye(4)
        c2w[:3, 1], c2w[:3, 2] = ((0, 0, 1), (0, -1, 0)) if face == "+y" else ((0, 0, -1), (0, 1, 0))
        cam = Camera("/Camera", c2w, Projection.PERSPECTIVE, 10.0, 20.0, 20.0, 0.0, 0.0, (0.01, 100.0))
    else:
        cam = camera(eye=(0, 0, 0), target=FACES[face], focal=10.0, h_ap=20.0, clip=(0.01, 100.0))  # 90 degrees
    mat = Material(diffuse_color=(0.5, 0.5, 0.5), specular_color=(0.0, 0.0, 0.0), use_specular_workflow=1)
    scene = make_scene(shapes=[(SPHERE, np.eye(4), (R, 0.0, 0.0, 0.0), 0)], cameras=[cam], lights=[light],
                       materials=(mat,))
    # seen and lit from inside: the sphere is double-sided (a single-sided wall's inside is its back)
    return scene.replace(shapes=dataclasses.replace(scene.shapes, double_sided=np.ones(1, bool)))


def face_angles(scene) -> tuple[np.ndarray, np.ndarray]:
    """(theta, phi) [degrees] of each pixel's direction from the light at the centre."""
    model = camera_model(scene.cameras[0], W, W)
    ys, xs = np.mgrid[0:W, 0:W]
    _, d = generate_rays(model, xs.ravel() + 0.5, ys.ravel() + 0.5)
    d = d.reshape(W, W, 3) / np.linalg.norm(d.reshape(W, W, 3), axis=-1, keepdims=True)
    theta = np.degrees(np.arccos(np.clip(-d[..., 2], -1, 1)))
    phi = np.degrees(np.mod(np.arctan2(d[..., 1], d[..., 0]), 2 * np.pi))
    return theta, phi


@pytest.mark.parametrize("face", sorted(FACES))
def test_ies_candela_table_on_a_sphere_of_sensors(face):
    vertical, horizontal, candela = profile()
    shaping = LightShaping(cone_angle=180.0, ies_candela=candela, ies_vertical=vertical, ies_horizontal=horizontal)
    shaped = warp_rt.render(sensor_scene(shaping, face), SETTINGS).beauty[..., 0]
    plain = warp_rt.render(sensor_scene(None, face), SETTINGS).beauty[..., 0]
    assert np.all(plain > 0)  # every pixel sees the lit wall
    np.testing.assert_allclose(plain, plain.mean(), rtol=1e-4)  # isotropic: I0 / R^2 everywhere
    theta, phi = face_angles(sensor_scene(None, face))
    assert np.all(np.isfinite(theta)) and np.all(np.isfinite(phi))
    expected = RegularGridInterpolator((horizontal, vertical), candela)(np.stack([phi, theta], -1))
    np.testing.assert_allclose(shaped / plain, expected, rtol=1e-4, atol=1e-6)
