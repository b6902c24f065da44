"""Whitted ray tracing against known answers: mirrors, shadows, penumbrae, glass, kernel specialisation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scene_builders import PLANE, SPHERE, camera, make_scene, point_light, quad_prototype, translate

import warp_rt
from warp_rt.core.camera_model import camera_model, generate_rays
from warp_rt.core.scene import Light, LightKind, Material, Projection

LAMBERT_WHITE = Material(path="/white", diffuse_color=(1.0, 1.0, 1.0), use_specular_workflow=True,
                         specular_color=(0.0, 0.0, 0.0), roughness=1.0)
MIRROR = Material(path="/mirror", diffuse_color=(1.0, 1.0, 1.0), metallic=1.0, roughness=0.0)
BLACK = Material(path="/black", diffuse_color=(0.0, 0.0, 0.0), use_specular_workflow=True,
                 specular_color=(0.0, 0.0, 0.0), roughness=1.0)


def whitted(scene, **kw):
    kw.setdefault("integrator", "whitted")
    kw.setdefault("aovs", ())
    return warp_rt.render(scene, warp_rt.RenderSettings(**kw))


def pixel_rays(scene, w, h):
    model = camera_model(scene.cameras[0], w, h)
    ys, xs = np.mgrid[0:h, 0:w]
    o, d = generate_rays(model, xs.ravel() + 0.5, ys.ravel() + 0.5)
    return o.reshape(h, w, 3), d.reshape(h, w, 3)


def test_mirror_shows_the_object_where_reflection_geometry_says():
    """Camera above a perfect mirror (F = 1); an emissive quad beside it is seen only in reflection."""
    L = 2.5
    emit = Material(path="/emit", diffuse_color=(0, 0, 0), emissive_color=(L, L, L))
    face_down = np.diag([1.0, -1.0, -1.0, 1.0])
    face_down[:3, 3] = (2.0, 0.0, 3.0)
    scene = make_scene(
        prototypes=[quad_prototype(1.0, material=1)],
        placements=[(0, face_down)],
        shapes=[(PLANE, np.eye(4), (40.0, 40.0), 0)],
        materials=(MIRROR, emit),
        cameras=[camera(eye=(0, 0, 5), target=(0, 0, 0), focal=20.0)],
    )
    w = h = 48
    film = whitted(scene, width=w, height=h, max_depth=3)
    o, d = pixel_rays(scene, w, h)
    t0 = -o[..., 2] / d[..., 2]
    p0 = o + t0[..., None] * d
    dr = d * [1, 1, -1]
    t1 = (3.0 - p0[..., 2]) / dr[..., 2]
    p1 = p0 + t1[..., None] * dr
    lx, ly = np.abs(p1[..., 0] - 2.0), np.abs(p1[..., 1])
    inside = (lx < 0.5 - 0.03) & (ly < 0.5 - 0.03)
    outside = (lx > 0.5 + 0.03) | (ly > 0.5 + 0.03)
    assert inside.sum() > 20
    np.testing.assert_allclose(film.beauty[inside][:, :3], L, rtol=1e-4)
    assert np.all(film.beauty[outside][:, :3] == 0.0)
    # max_depth 1: only what the camera sees directly (the mirror emits nothing)
    direct = whitted(scene, width=w, height=h, max_depth=1)
    assert np.all(direct.beauty[..., :3] == 0.0)


def occluder_scene(light: Light, occluder_size=2.0, height=1.0, occluder_x=0.0):
    """A white Lambert floor z = 0, a black square occluder at z = height, camera straight above."""
    occ = translate(occluder_x, 0.0, height)
    return make_scene(
        prototypes=[quad_prototype(occluder_size, material=1, double_sided=True)],
        placements=[(0, occ)],
        shapes=[(PLANE, np.eye(4), (40.0, 40.0), 0)],
        materials=(LAMBERT_WHITE, BLACK),
        lights=[light],
        cameras=[camera(eye=(0, 0, 30), target=(0, 0, 0), h_ap=160.0, projection=Projection.ORTHOGRAPHIC)],
    )


def test_point_light_shadow_edge_falls_where_geometry_says():
    H, h, a = 4.0, 1.0, 1.0  # light height, occluder height, occluder half size
    lx = 2.0
    scene = occluder_scene(point_light((lx, 0.0, H), (40.0, 40.0, 40.0)), 2 * a, h)
    w = hh = 128
    film = whitted(scene, width=w, height=hh, aovs=("position", "instance_id"))
    p = film.aovs["position"]
    ground = film.aovs["instance_id"] == 2
    # shadow of the square: the projection from the light of |x|,|y| <= a at z = h onto z = 0
    scale = H / (H - h)
    sx = lx + (np.array([-a, a]) - lx) * scale
    sy = np.array([-a, a]) * scale
    px, py = p[..., 0], p[..., 1]
    margin = 16.0 / w  # one pixel of the 16-unit-wide orthographic view
    in_shadow = ground & (px > sx[0] + margin) & (px < sx[1] - margin) & (py > sy[0] + margin) & (py < sy[1] - margin)
    lit = ground & ((px < sx[0] - margin) | (px > sx[1] + margin) | (py < sy[0] - margin) | (py > sy[1] + margin))
    assert in_shadow.sum() > 20 and lit.sum() > 200
    assert np.all(film.beauty[in_shadow][:, :3] == 0.0)
    # lit pixels: exact Lambert under a point light (no acne: none darkened)
    to_l = np.array([lx, 0.0, H]) - p
    d2 = (to_l**2).sum(-1)
    expected = 40.0 / np.pi * (to_l[..., 2] / np.sqrt(d2)) / d2
    np.testing.assert_allclose(film.beauty[lit][:, 0], expected[lit], rtol=1e-4)


def test_disk_light_penumbra_has_the_analytic_width_and_profile():
    """A disk light of radius R at height H, a straight occluder edge at height h: E/E0 = visible disk fraction."""
    H, h, R, xl = 5.0, 1.0, 0.8, -3.0
    disk_frame = translate(xl, 0.0, H)  # UsdLux disks emit toward local -Z: straight down
    L = 10.0
    disk = Light("/Disk", LightKind.DISK, disk_frame, (L, L, L), radius=R)
    # occluder: a half-plane x < 0 at height h, as a big square from x = -20 to 0
    w = 96
    view = camera(eye=(1.5, 0, 30), target=(1.5, 0, 0), h_ap=40.0, v_ap=40.0 * 8 / w,
                  projection=Projection.ORTHOGRAPHIC)  # x in [-0.5, 3.5], 4 units over 96 px
    scene = occluder_scene(disk, occluder_size=20.0, height=h, occluder_x=-10.0).replace(cameras=(view,))
    free = make_scene(shapes=[(PLANE, np.eye(4), (40.0, 40.0), 0)], materials=(LAMBERT_WHITE,), lights=[disk],
                      cameras=[view])
    kw = dict(width=w, height=8, spp=4, shadow_samples=256, seed=1)
    shadowed = whitted(scene, aovs=("position", "instance_id"), **kw)
    unoccluded = whitted(free, **kw)
    p = shadowed.aovs["position"]
    ground = shadowed.aovs["instance_id"] == 2
    ratio = shadowed.beauty[..., 0] / np.maximum(unoccluded.beauty[..., 0], 1e-12)
    # ground point g sees light point s iff s_x > g_x (1 - H/h); the exact unoccluded fraction of the
    # disk's irradiance (weights cos_g cos_l / d^2 = H^2 / d^4) by quadrature over the disk
    rr, aa = np.meshgrid((np.arange(160) + 0.5) / 160, (np.arange(160) + 0.5) / 160 * 2 * np.pi, indexing="ij")
    sx = (xl + R * np.sqrt(rr) * np.cos(aa)).ravel()  # uniform in area
    sy = (R * np.sqrt(rr) * np.sin(aa)).ravel()
    gx, gy = p[..., 0].ravel(), p[..., 1].ravel()
    d2 = (sx[None, :] - gx[:, None]) ** 2 + (sy[None, :] - gy[:, None]) ** 2 + H * H
    wgt = 1.0 / (d2 * d2)
    seen = sx[None, :] > gx[:, None] * (1.0 - H / h)
    fraction = ((wgt * seen).sum(1) / wgt.sum(1)).reshape(p.shape[:2])
    width = 2 * R * h / (H - h)
    centre = -xl * h / (H - h)
    penumbra = ground & (np.abs(p[..., 0] - centre) < width / 2)
    assert penumbra.sum() >= 2 * 8 * 3  # several pixel columns inside the penumbra
    # cos factors vary little across the small disk: the profile follows the visible area fraction
    np.testing.assert_allclose(ratio[ground], fraction[ground], atol=0.06)
    assert np.all(ratio[ground & (p[..., 0] < centre - width / 2 - 0.2)] == 0.0)  # umbra
    np.testing.assert_allclose(ratio[ground & (p[..., 0] > centre + width / 2 + 0.2)], 1.0, rtol=1e-5)


def test_glass_slab_shifts_the_image_by_the_lateral_displacement():
    """Orthographic view at angle theta through a slab of thickness t: the edge moves by t sin(theta-theta_t)/cos(theta_t)."""
    ior, t, theta = 1.5, 0.5, math.radians(35.0)
    glass = Material(path="/glass", diffuse_color=(1, 1, 1), opacity=0.0, ior=ior, roughness=0.0)
    emit = Material(path="/emit", diffuse_color=(0, 0, 0), emissive_color=(1.0, 1.0, 1.0))
    # background: an emissive half-plane x > 0 at z = -3 facing +Z
    half = translate(10.0, 0.0, -3.0)
    slab_faces = [(translate(0, 0, 0.0), False), (translate(0, 0, -t), True)]
    protos = [quad_prototype(20.0, material=1), quad_prototype(20.0, material=0)]
    placements = [(0, half)]
    for m, flip in slab_faces:
        if flip:
            m = m @ np.diag([1.0, -1.0, -1.0, 1.0])
        placements.append((1, m))
    eye = np.array([math.sin(theta), 0.0, math.cos(theta)]) * 10.0
    w = 400
    cam = camera(eye=tuple(eye), target=(0, 0, 0), h_ap=40.0, v_ap=40.0 * 4 / w, projection=Projection.ORTHOGRAPHIC)
    with_slab = make_scene(prototypes=protos, placements=placements, materials=(glass, emit), cameras=[cam])
    without = make_scene(prototypes=protos, placements=placements[:1], materials=(glass, emit), cameras=[cam])
    a = whitted(with_slab, width=w, height=4, max_depth=8).beauty[2, :, 0]
    b = whitted(without, width=w, height=4, max_depth=8).beauty[2, :, 0]

    def edge(row):  # sub-pixel column where the row crosses half its maximum
        half_max = 0.5 * row.max()
        i = int(np.nonzero(row > half_max)[0][0]) if row[0] < half_max else int(np.nonzero(row < half_max)[0][0])
        return i - 1 + (half_max - row[i - 1]) / (row[i] - row[i - 1])

    pixel = 4.0 / w  # the orthographic window is 40 tenths = 4 units wide
    theta_t = math.asin(math.sin(theta) / ior)
    expected = t * math.sin(theta - theta_t) / math.cos(theta_t)
    shift = abs(edge(a) - edge(b)) * pixel
    assert shift == pytest.approx(expected, abs=1.5 * pixel)


@pytest.mark.specialised_kernels
def test_specialised_kernel_matches_the_all_effects_kernel():
    """On a diffuse scene the Features-specialised kernel and the all-effects kernel give the same image."""
    from warp_rt.rendering.features import compute_features

    scene = make_scene(
        prototypes=[quad_prototype(10.0)],
        placements=[(0, np.eye(4))],
        shapes=[(SPHERE, translate(0, 0, 1), (0.8,), 0)],
        materials=(LAMBERT_WHITE,),
        lights=[point_light((2, 2, 4), (30, 30, 30))],
        cameras=[camera(eye=(0, -6, 4), target=(0, 0, 0.5))],
    )
    settings = warp_rt.RenderSettings(width=32, height=24, integrator="whitted", aovs=()).validate()
    special = compute_features(scene, settings)
    assert not special.reflection and not special.refraction and not special.soft_shadows
    fast = warp_rt.render(scene, settings)
    from warp_rt.rendering import renderer

    everything = special.__class__(**{**special.__dict__, "reflection": True, "refraction": True, "glossy": True,
                                      "soft_shadows": True, "emission": True, "environment": True})
    slow = renderer.render_with_features(scene, settings, everything)
    np.testing.assert_allclose(fast.beauty, slow.beauty, rtol=1e-5, atol=1e-7)
