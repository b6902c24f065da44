"""Ray casting end to end on hand-built scenes: known depths, normals, ids, thread invariance."""

from __future__ import annotations

import numpy as np
import pytest
from scene_builders import CYLINDER, PLANE, SPHERE, camera, make_scene, point_light, quad_prototype, translate

import warp_rt
from warp_rt.core.camera_model import camera_model, generate_rays
from warp_rt.core.scene import Material, Projection

W, H = 40, 30


def rays_for(cam, w=W, h=H):
    model = camera_model(cam, w, h)
    ys, xs = np.mgrid[0:h, 0:w]
    o, d = generate_rays(model, xs.ravel() + 0.5, ys.ravel() + 0.5)
    return o.reshape(h, w, 3), d.reshape(h, w, 3)


@pytest.fixture(scope="module")
def sphere_scene():
    mats = (Material(), Material(path="/red", diffuse_color=(0.8, 0.1, 0.1)))
    return make_scene(
        prototypes=[quad_prototype(20.0)],
        placements=[(0, translate(0, 0, -2))],
        shapes=[(SPHERE, translate(0.3, -0.2, 0), (1.0,), 1)],
        materials=mats,
        lights=[point_light((2, 2, 3), (20, 20, 20))],
        cameras=[camera(eye=(0, 0, 6))],
        labels=("", "ball"),
        semantic_of_object=[0, 1],
    )


def test_depth_matches_closed_form(sphere_scene):
    film = warp_rt.render(sphere_scene, warp_rt.RenderSettings(width=W, height=H))
    o, d = rays_for(sphere_scene.cameras[0])
    # float64 reference: sphere at c, radius 1, else the plane z = -2
    c = np.array([0.3, -0.2, 0.0])
    oc = o - c
    b = np.einsum("hwi,hwi->hw", oc, d)
    disc = b * b - (np.einsum("hwi,hwi->hw", oc, oc) - 1.0)
    t_sphere = np.where(disc >= 0, -b - np.sqrt(np.maximum(disc, 0)), np.inf)
    t_plane = (-2.0 - o[..., 2]) / d[..., 2]
    t = np.minimum(t_sphere, t_plane)
    got = film.aovs["distance_to_camera"]
    np.testing.assert_allclose(got, t, rtol=2e-5)
    # distance to the image plane is the camera-space depth
    np.testing.assert_allclose(film.aovs["distance_to_image_plane"], t * -d[..., 2] * 1.0, rtol=2e-5)
    # instance and semantic ids: the sphere is object 2 with label 1
    on_sphere = np.isfinite(t_sphere) & (t_sphere <= t_plane)
    assert np.all(film.aovs["instance_id"][on_sphere] == 2)
    assert np.all(film.aovs["instance_id"][~on_sphere] == 1)
    assert np.all(film.aovs["semantic_id"][on_sphere] == 1)
    assert film.semantic_map == {1: "ball"}
    # normals: exact sphere normals, unit length, facing the camera
    p = o + t[..., None] * d
    n_ref = np.where(on_sphere[..., None], p - c, [0.0, 0.0, 1.0])
    n_ref /= np.linalg.norm(n_ref, axis=-1, keepdims=True)
    np.testing.assert_allclose(film.aovs["normals"], n_ref, atol=2e-4)
    np.testing.assert_allclose(film.aovs["position"], p, atol=2e-4)
    albedo = film.aovs["albedo"]
    np.testing.assert_allclose(albedo[on_sphere], np.broadcast_to([0.8, 0.1, 0.1], albedo[on_sphere].shape), atol=1e-6)


def test_lambert_point_light_known_answer():
    """Quad facing +Z, point light of intensity I at height h above pixel: L = albedo / pi * I / h^2."""
    mats = (Material(diffuse_color=(0.5, 0.5, 0.5)),)
    scene = make_scene(
        prototypes=[quad_prototype(100.0)],
        placements=[(0, np.eye(4))],
        materials=mats,
        lights=[point_light((0, 0, 2), (8.0, 4.0, 2.0))],
        cameras=[camera(eye=(0, 0, 10), focal=200.0)],
    )
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=W, height=H, aovs=("position",)))
    p = film.aovs["position"]
    to_light = np.array([0, 0, 2.0]) - p
    d2 = np.einsum("hwi,hwi->hw", to_light, to_light)
    cos = to_light[..., 2] / np.sqrt(d2)
    expected = 0.5 / np.pi * np.array([8.0, 4.0, 2.0]) * (cos / d2)[..., None]
    np.testing.assert_allclose(film.beauty[..., :3], expected, rtol=1e-4)
    assert np.all(film.beauty[..., 3] == 1.0)


def test_background_and_miss():
    scene = make_scene(shapes=[(SPHERE, translate(0, 0, 0), (0.5,), 0)], cameras=[camera(eye=(0, 0, 5))])
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=W, height=H))
    corner = (0, 0)
    assert np.isinf(film.aovs["distance_to_camera"][corner])
    assert np.isinf(film.aovs["distance_to_image_plane"][corner])
    assert film.aovs["instance_id"][corner] == 0
    assert np.all(film.beauty[corner] == 0.0)


def test_instances_share_one_mesh():
    """Many placements of one prototype: each gets its own id, depth is per placement."""
    n = 5
    scene = make_scene(
        prototypes=[quad_prototype(1.0)],
        placements=[(0, translate(2.0 * i - 4.0, 0, -float(i))) for i in range(n)],
        cameras=[camera(eye=(0, 0, 10), focal=20.0)],
    )
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=80, height=20))
    ids = set(np.unique(film.aovs["instance_id"])) - {0}
    assert ids == set(range(1, n + 1))
    for i in range(1, n + 1):
        depth = film.aovs["distance_to_image_plane"][film.aovs["instance_id"] == i]
        np.testing.assert_allclose(depth, 10.0 + (i - 1), rtol=1e-5)


def test_analytic_cylinder_and_plane_depth():
    rot_x = np.eye(4)
    rot_x[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # local +Z -> world -Y... axis along Y
    scene = make_scene(
        shapes=[(CYLINDER, rot_x, (1.0, 2.0), 0), (PLANE, translate(0, 0, -5), (50.0, 50.0), 0)],
        cameras=[camera(eye=(0, 0, 10))],
    )
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=W, height=H))
    o, d = rays_for(scene.cameras[0])
    # cylinder axis along world Y, radius 1, |y| <= 1: side hit at x^2 + z^2 = 1
    a = d[..., 0] ** 2 + d[..., 2] ** 2
    b = o[..., 0] * d[..., 0] + o[..., 2] * d[..., 2]
    c = o[..., 0] ** 2 + o[..., 2] ** 2 - 1
    disc = b * b - a * c
    t_side = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0))) / a, np.inf)
    y = o[..., 1] + t_side * d[..., 1]
    t_side = np.where(np.abs(y) <= 1, t_side, np.inf)
    t_plane = (-5 - o[..., 2]) / d[..., 2]
    t = np.minimum(t_side, t_plane)
    ok = np.abs(np.abs(y) - 1) > 1e-3  # leave out rays through the rim itself
    np.testing.assert_allclose(film.aovs["distance_to_camera"][ok], t[ok], rtol=2e-5)


def test_orthographic_depth_is_flat():
    cam = camera(eye=(0, 0, 7), h_ap=40.0, projection=Projection.ORTHOGRAPHIC)
    scene = make_scene(prototypes=[quad_prototype(100.0)], placements=[(0, np.eye(4))], cameras=[cam])
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=W, height=H))
    np.testing.assert_allclose(film.aovs["distance_to_image_plane"], 7.0, rtol=1e-6)
    np.testing.assert_allclose(film.aovs["distance_to_camera"], 7.0, rtol=1e-6)


def test_clipping_range_clips():
    scene = make_scene(
        prototypes=[quad_prototype(100.0)],
        placements=[(0, np.eye(4))],
        shapes=[(SPHERE, translate(0, 0, 4), (0.5,), 0)],
        cameras=[camera(eye=(0, 0, 5), clip=(2.0, 100.0))],
    )
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=W, height=H))
    # the sphere is nearer than the near plane: only the quad at depth 5 is seen
    np.testing.assert_allclose(film.aovs["distance_to_image_plane"], 5.0, rtol=1e-5)


def test_same_image_for_any_thread_count(sphere_scene):
    settings = warp_rt.RenderSettings(width=W, height=H, spp=4, seed=7)
    one = warp_rt.render(sphere_scene, settings.replace(threads=1))
    two = warp_rt.render(sphere_scene, settings.replace(threads=2))
    three = warp_rt.render(sphere_scene, settings.replace(threads=3))
    for other in (two, three):
        np.testing.assert_array_equal(one.beauty, other.beauty)
        for name in one.aovs:
            np.testing.assert_array_equal(one.aovs[name], other.aovs[name])


def test_seed_changes_jitter_only(sphere_scene):
    a = warp_rt.render(sphere_scene, warp_rt.RenderSettings(width=W, height=H, spp=4, seed=1))
    b = warp_rt.render(sphere_scene, warp_rt.RenderSettings(width=W, height=H, spp=4, seed=2))
    assert not np.array_equal(a.beauty, b.beauty)
    np.testing.assert_array_equal(a.aovs["distance_to_camera"], b.aovs["distance_to_camera"])


def test_spp1_beauty_is_the_centre_ray(sphere_scene):
    """With spp 1 the beauty ray is the pixel-centre ray: alpha equals the AOV hit mask."""
    scene = make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 0)], cameras=[camera(eye=(0, 0, 5))],
                       lights=[point_light((0, 0, 5))])
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=W, height=H, spp=1))
    np.testing.assert_array_equal(film.beauty[..., 3] == 1.0, np.isfinite(film.aovs["distance_to_camera"]))


def test_aov_selection():
    scene = make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 0)], cameras=[camera()])
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=8, height=6, aovs=("normals",)))
    assert set(film.aovs) == {"normals"}
    with pytest.raises(warp_rt.SettingsError, match="unknown AOV"):
        warp_rt.render(scene, warp_rt.RenderSettings(aovs=("depth",)))


def test_emissive_quad_lights_by_polygon_formula():
    """A large emissive square (radiance L, side 2a) at height h over a diffuse point: E = 4 L * form factor.

    Closed form for a point under the centre of an a x a rectangle corner (Siegel & Howell):
    F = 1/(2 pi) [X/sqrt(1+X^2) atan(Y/sqrt(1+X^2)) + Y/sqrt(1+Y^2) atan(X/sqrt(1+Y^2))], X = Y = a/h.
    """
    a, h, L = 1.0, 0.5, 3.0
    light = quad_prototype(2 * a, material=1)
    flip = np.diag([1.0, -1.0, -1.0, 1.0])  # face down (-Z)
    flip[2, 3] = h
    mats = (Material(diffuse_color=(1.0, 1.0, 1.0)), Material(path="/L", diffuse_color=(0, 0, 0),
                                                            emissive_color=(L, L, L)))
    floor = quad_prototype(0.02)
    scene = make_scene(prototypes=[floor, light], placements=[(0, np.eye(4)), (1, flip)], materials=mats,
                       cameras=[camera(eye=(0, 0, 0.3), focal=500.0, clip=(0.01, 10))])
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=4, height=4, aovs=("instance_id",)))
    x = a / h
    f = 1 / (2 * np.pi) * 2 * (x / np.sqrt(1 + x * x) * np.arctan(x / np.sqrt(1 + x * x)))
    e = 4 * f * np.pi * L  # irradiance = pi L F (four corner rectangles)
    assert np.all(film.aovs["instance_id"] == 1)
    np.testing.assert_allclose(film.beauty[..., 0], e / np.pi, rtol=2e-3)


def test_cut_out_material_is_absent_and_threshold_makes_opaque():
    """opacity < opacityThreshold removes the surface; opacity >= threshold is opaque (presence only)."""
    mats = (Material(), Material(path="/cut", opacity=0.2, opacity_threshold=0.5),
            Material(path="/kept", opacity=0.7, opacity_threshold=0.5))
    front = quad_prototype(4.0, material=1)
    scene = make_scene(prototypes=[front, quad_prototype(4.0, material=0)],
                       placements=[(0, translate(0, 0, 1)), (1, np.eye(4))],
                       shapes=[(SPHERE, translate(0, 0, 2), (0.2,), 1)], cameras=[camera(eye=(0, 0, 5))],
                       materials=mats)
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=8, height=6))
    centre = film.aovs["instance_id"][3, 4]
    assert centre == 2  # the cut-out quad and the cut-out sphere are not there
    from warp_rt.rendering.materials.upload import material_rows
    assert material_rows(scene)[2].opacity == 1.0
