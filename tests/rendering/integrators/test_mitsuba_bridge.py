"""warp_rt's scenes rendered by Mitsuba 3 agree with warp_rt where the answer is exact.

Geometry: Mitsuba's camera rays through pixel centres hit the same points with the
same shading normals as warp_rt's raycast AOVs (camera, transforms, meshes and
analytic shapes all agree), and Mitsuba's jittered ``aov`` integrator agrees at
pixels where depth is smooth.  Radiometry: emission seen directly and unshadowed
direct light (warp_rt's raycast is exact there) match Mitsuba's path tracer at
max_depth 1 and 2.  The Cornell box stage renders like Mitsuba's own
``mi.cornell_box()``.
"""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")
pytestmark = pytest.mark.mitsuba  # every test here compares with (or runs) Mitsuba 3

from conftest import STAGES
from mitsuba_bridge import (
    material_bsdf,
    mitsuba_scene_dict,
    mitsuba_variant,
    pixel_centre_hits,
    render_mitsuba,
    world_triangles,
)
from scene_builders import CYLINDER, PLANE, SPHERE, camera, look_at, make_scene, quad_prototype, translate

import warp_rt
from warp_rt.core.camera_model import camera_model
from warp_rt.core.scene import Camera, Light, LightKind, Material, Projection

#: Relative agreement of pixel-centre distances: both renderers intersect in float32.
DISTANCE_RTOL = 2.0e-5
#: Cosine between the two renderers' shading normals at the same hit.
NORMAL_MIN_COS = 0.999
#: Jittered AOV means vs centre values at smooth pixels (the brief's 1 %).
AOV_RTOL = 0.01
#: Second difference of centre depths, relative to the depth, below which a pixel is smooth.
SMOOTH_CURVATURE = 0.01
#: Radiometry: image means of Mitsuba (Monte Carlo) vs warp_rt raycast (exact), 1 %.
MEAN_RTOL = 0.01

LAMBERT = Material(path="/lambert", diffuse_color=(0.5, 0.6, 0.7), use_specular_workflow=True, roughness=1.0)
EMITTER = Material(path="/emitter", diffuse_color=(0.0, 0.0, 0.0), emissive_color=(2.0, 3.0, 4.0),
                   use_specular_workflow=True)


def rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    m = np.eye(4)
    m[1:3, 1:3] = [[c, -s], [s, c]]
    return m


def rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    m = np.eye(4)
    m[0, 0], m[0, 2], m[2, 0], m[2, 2] = c, s, -s, c
    return m


def neighbourhood_all(mask: np.ndarray) -> np.ndarray:
    """True where mask holds at the pixel and its 8 neighbours (False on the border)."""
    out = np.zeros_like(mask)
    inner = np.ones_like(mask[1:-1, 1:-1])
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inner &= mask[1 + dy: mask.shape[0] - 1 + dy, 1 + dx: mask.shape[1] - 1 + dx]
    out[1:-1, 1:-1] = inner
    return out


def flat_normals(normals: np.ndarray) -> np.ndarray:
    """Pixels whose 8 neighbours have (nearly) the same normal: no edge in the 3x3 window."""
    same = np.ones(normals.shape[:2], bool)
    h, w = same.shape
    inner = np.ones((h - 2, w - 2), bool)
    centre = normals[1:-1, 1:-1]
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            other = normals[1 + dy: h - 1 + dy, 1 + dx: w - 1 + dx]
            inner &= np.einsum("hwc,hwc->hw", centre, other) > NORMAL_MIN_COS
    same[:] = False
    same[1:-1, 1:-1] = inner
    return same


def geometry_only(scene_dict: dict) -> dict:
    """Drop the UsdLux lights: their shapes are hit by Mitsuba's rays but not by warp_rt's AOV rays."""
    return {k: v for k, v in scene_dict.items() if not k.startswith("light_")}


def warp_aovs(scene, cam_path: str | None, width: int, height: int) -> dict:
    settings = warp_rt.RenderSettings(width=width, height=height, spp=1, integrator="raycast", camera=cam_path,
                                      aovs=("distance_to_camera", "normals"))
    return warp_rt.render(scene, settings).aovs


def assert_pixel_centres_agree(scene, cam: Camera, width: int, height: int) -> int:
    """Mitsuba's pixel-centre hits vs warp_rt's AOVs; returns the number of hit pixels compared."""
    ours = warp_aovs(scene, cam.path, width, height)
    d = geometry_only(mitsuba_scene_dict(scene, cam, width, height, 1, 1, scene.conform_policy))
    dist, normal = pixel_centre_hits(d)
    ref = ours["distance_to_camera"]
    hit_w, hit_m = np.isfinite(ref), np.isfinite(dist)
    # hit/miss may differ only on a silhouette (a tie at the pixel centre)
    interior = neighbourhood_all(hit_w) | neighbourhood_all(~hit_w)
    assert np.array_equal(hit_w[interior], hit_m[interior])
    both = hit_w & hit_m
    assert both.sum() >= 50
    np.testing.assert_allclose(dist[both], ref[both], rtol=DISTANCE_RTOL)
    # normals: everywhere but at a few ties on edges (e.g. a ray into a corner of two walls)
    cos = np.einsum("hwc,hwc->hw", normal, ours["normals"])
    flat = flat_normals(ours["normals"]) & both
    assert np.all(cos[flat] > NORMAL_MIN_COS)
    assert np.mean(cos[both] > NORMAL_MIN_COS) > 0.97
    return int(both.sum())


# ---------------------------------------------------------------------------
# Geometry
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("stage", ["cornell_box.usda", "primitives.usda", "instancing.usda"])
def test_stage_pixel_centre_hits_match_warp_rt(warp_cpu, stage):
    scene = warp_rt.load_stage(str(STAGES / stage))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the sun's 0.53 deg angle
        assert_pixel_centres_agree(scene, scene.cameras[0], 32, 24)


def shapes_scene(cameras):
    """Sphere, rotated axially-scaled cylinder, plane, and a mirrored mesh with corner normals."""
    grey = Material(path="/grey", diffuse_color=(0.5, 0.5, 0.5))
    quad = quad_prototype(1.0, 1)
    tilted = np.array([[[0.3, 0.2, 1.0], [-0.2, 0.3, 1.0], [0.0, -0.4, 2.0]],
                       [[0.3, 0.2, 1.0], [0.0, -0.4, 2.0], [0.4, 0.1, 1.0]]], np.float32)  # unnormalised
    bent = type(quad)("/Bent", quad.points, quad.triangles, tilted, quad.triangle_materials)
    return make_scene(
        prototypes=[quad, bent],
        placements=[(0, translate(0, 1.2, -1) @ np.diag([-1.0, 1, 1, 1]) @ rot_y(0.5)),
                    (1, translate(-1.5, -0.3, 1) @ rot_y(-0.4) @ np.diag([-1.0, 2.0, 0.5, 1.0]))],
        shapes=[
            (SPHERE, translate(-1, 0.5, 0) @ np.diag([1.3, 1.3, 1.3, 1]), (0.6,), 1),
            (CYLINDER, translate(1, 0, 0) @ rot_x(0.7) @ rot_y(0.4) @ np.diag([1, 1, 1.5, 1]), (0.4, 1.0), 1),
            (PLANE, translate(0, -1, 0) @ rot_x(-math.pi / 2), (6, 4), 1),
        ],
        materials=(Material(), grey),
        cameras=cameras,
    )


CAMERAS = [
    camera((0.5, 1, 6), (0, 0, 0), path="/centred"),
    Camera("/offset", look_at((0.5, 1, 6), (0, 0, 0)), Projection.PERSPECTIVE, 30.0, 20.955, 15.29, 3.0, -2.0,
           (0.01, 1000.0)),
    Camera("/ortho", look_at((0.5, 1, 6), (0, 0, 0)), Projection.ORTHOGRAPHIC, 50.0, 60.0, 40.0, 0.0, 0.0,
           (0.01, 1000.0)),
    Camera("/ortho_offset", look_at((0.5, 1, 6), (0, 0, 0)), Projection.ORTHOGRAPHIC, 50.0, 60.0, 40.0, 10.0, 5.0,
           (0.5, 1000.0)),
]


@pytest.mark.parametrize("size", [(32, 24), (20, 30)])
@pytest.mark.parametrize("cam", CAMERAS, ids=lambda c: c.path)
def test_cameras_and_shapes_pixel_centre_hits_match_warp_rt(warp_cpu, cam, size):
    assert_pixel_centres_agree(shapes_scene((cam,)), cam, *size)


@pytest.mark.parametrize("policy", ["cropAperture", "adjustApertureHeight"])
def test_conform_policy_pixel_centre_hits_match_warp_rt(warp_cpu, policy):
    scene = shapes_scene((CAMERAS[1],)).replace(conform_policy=policy)
    assert_pixel_centres_agree(scene, CAMERAS[1], 20, 30)


def test_mirrored_placement_keeps_inverse_transpose_normal():
    quad = quad_prototype(1.0)
    m = translate(1, 2, 3) @ np.diag([-1.0, 2.0, 0.5, 1.0]) @ rot_y(0.3)
    rng = np.random.default_rng(7)
    local_normals = rng.normal(size=(2, 3, 3)) + np.array([0.0, 0.0, 3.0])  # distinct corners, all facing +Z
    corners, normals = world_triangles(quad.points, quad.triangles, local_normals, m)
    inv_t = np.linalg.inv(m[:3, :3]).T
    ng = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    ng /= np.linalg.norm(ng, axis=1, keepdims=True)
    expected_ng = inv_t @ np.array([0, 0, 1.0])
    np.testing.assert_allclose(ng, np.tile(expected_ng / np.linalg.norm(expected_ng), (2, 1)), atol=1e-12)
    # the mirror reverses the winding: corner k of the output is corner order[k] of the input
    order = [0, 2, 1]
    world = quad.points.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
    np.testing.assert_allclose(corners, world[quad.triangles[:, order]], atol=1e-12)
    expected_n = local_normals[:, order] @ inv_t.T
    expected_n /= np.linalg.norm(expected_n, axis=2, keepdims=True)
    np.testing.assert_allclose(normals, expected_n, atol=1e-12)


@pytest.mark.parametrize("eye", [(2.0, -3.0, 4.0), (-1.0, 2.0, -4.0)], ids=["front", "back"])
def test_emissive_shapes_seen_directly_cover_the_same_pixels(warp_cpu, eye):
    """Emission at max_depth 1 (front sides only): sphere, both cylinder caps and tube, plane, mesh.

    Each renderer's image sum is radiance x covered pixels (box filter, 256 jittered
    samples in both), so a missing, misplaced or inward-facing part changes it.
    """
    glow = Material(path="/glow", diffuse_color=(0.0, 0.0, 0.0), emissive_color=(1.0, 1.0, 1.0))
    scene = make_scene(
        prototypes=[quad_prototype(1.0, 1)],
        placements=[(0, translate(0.0, 0.2, -1.0) @ rot_x(0.3))],
        shapes=[
            (SPHERE, translate(-1.2, 0.3, 0.0), (0.5,), 1),
            (CYLINDER, translate(0.9, 0.0, 0.2) @ rot_x(0.4) @ rot_y(0.3), (0.45, 0.9), 1),
            (PLANE, translate(0.0, -1.3, 0.0) @ rot_x(-1.2), (1.5, 0.8), 1),
        ],
        materials=(Material(), glow),
        cameras=(camera(eye, (0, 0, 0), focal=35.0),),
    )
    ours = warp_rt.render(scene, warp_rt.RenderSettings(width=24, height=24, spp=256, max_depth=1, aovs=()))
    image = render_mitsuba(mitsuba_scene_dict(scene, scene.cameras[0], 24, 24, 256, 1))
    covered = ours.beauty[..., 0].sum()
    assert covered > 40.0
    np.testing.assert_allclose(image[..., 0].sum(), covered, rtol=0.02)
    np.testing.assert_allclose(image.mean((0, 1)), ours.beauty[..., :3].mean((0, 1)), rtol=0.02)


@pytest.mark.parametrize("stage", ["cornell_box.usda", "primitives.usda"])
def test_aov_integrator_depth_matches_warp_rt_distance(warp_cpu, stage):
    """Mitsuba's jittered depth/position AOVs (64 spp box-filtered means) vs warp_rt's centre rays.

    Mitsuba's ``depth`` AOV is the ray's t from the near plane (it starts camera rays
    there), so depth + near / cos(angle) is the eye distance; the mean hit
    ``position`` gives it directly.  Compared where warp_rt's depth is smooth.
    """
    scene = warp_rt.load_stage(str(STAGES / stage))
    cam = scene.cameras[0]
    ours = warp_aovs(scene, cam.path, 32, 32)
    aov = {"type": "aov", "aovs": "dd:depth,pp:position,nn:sh_normal"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = geometry_only(mitsuba_scene_dict(scene, cam, 32, 32, 64, 1, scene.conform_policy, integrator=aov))
    image = render_mitsuba(d)
    assert image.shape == (32, 32, 7)
    depth, position = image[..., 0], image[..., 1:4]
    ref = ours["distance_to_camera"]
    finite = np.isfinite(ref)
    r = np.where(finite, ref, 0.0)
    curvature = np.zeros_like(r)  # second differences of the centre depths
    inner = r[1:-1, 1:-1]
    curvature[1:-1, 1:-1] = np.maximum(np.abs(r[1:-1, 2:] + r[1:-1, :-2] - 2 * inner),
                                       np.abs(r[2:, 1:-1] + r[:-2, 1:-1] - 2 * inner))
    smooth = neighbourhood_all(finite) & flat_normals(ours["normals"]) & (curvature < SMOOTH_CURVATURE * r)
    assert smooth.sum() > 0.15 * smooth.size
    model = camera_model(cam, 32, 32, scene.conform_policy)
    eye = model.position
    from_position = np.linalg.norm(position - eye, axis=-1)
    np.testing.assert_allclose(from_position[smooth], ref[smooth], rtol=AOV_RTOL)
    # depth AOV: distance beyond the near plane along the ray
    ys, xs = np.mgrid[0:32, 0:32]
    from warp_rt.core.camera_model import generate_rays

    _, dirs = generate_rays(model, xs.ravel() + 0.5, ys.ravel() + 0.5)
    cos_axis = (dirs @ model.forward).reshape(32, 32)
    np.testing.assert_allclose((depth + model.near / cos_axis)[smooth], ref[smooth], rtol=AOV_RTOL)
    normals = image[..., 4:7]
    normals /= np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-12)
    facing = np.abs(np.einsum("hwc,hwc->hw", normals, ours["normals"]))
    assert facing[smooth].min() > 0.99


# ---------------------------------------------------------------------------
# Radiometry
# ---------------------------------------------------------------------------


def test_emissive_quad_is_seen_as_its_radiance(warp_cpu):
    scene = make_scene([quad_prototype(4.0, 1)], [(0, np.eye(4))], materials=(Material(), EMITTER),
                       cameras=(camera((0, 0, 5), (0, 0, 0)),))
    ours = warp_rt.render(scene, warp_rt.RenderSettings(width=16, height=16, spp=1, max_depth=1, aovs=()))
    image = render_mitsuba(mitsuba_scene_dict(scene, scene.cameras[0], 16, 16, 4, 1))
    expected = np.broadcast_to(EMITTER.emissive_color, (16, 16, 3))
    np.testing.assert_allclose(ours.beauty[..., :3], expected, rtol=1e-6)
    np.testing.assert_allclose(image, expected, rtol=1e-6)


def floor_scene(light: Light):
    """A 30 x 30 Lambert floor (y = 0, facing up) filling the view, one light."""
    return make_scene([quad_prototype(30.0, 1)], [(0, rot_x(-math.pi / 2))], materials=(Material(), LAMBERT),
                      lights=(light,), cameras=(camera((0, 3, 4), (0, 0, 0)),))


DOWN = rot_x(-math.pi / 2)  # local -Z -> world -Y
LIGHTS = {
    "point": Light("/L", LightKind.POINT, translate(0.3, 2, 0.5), (10.0, 20.0, 5.0)),
    "sphere": Light("/L", LightKind.SPHERE, translate(0.3, 2, 0.5), (100.0, 200.0, 50.0), radius=0.1),
    "rect": Light("/L", LightKind.RECT, translate(0.3, 3, 0.5) @ DOWN, (100.0, 200.0, 50.0), width=0.2, height=0.1),
    "disk": Light("/L", LightKind.DISK, translate(0.3, 3, 0.5) @ DOWN, (100.0, 200.0, 50.0), radius=0.1),
    "distant": Light("/L", LightKind.DISTANT, rot_x(-math.pi / 2 + 0.5), (1.0, 2.0, 3.0)),
    "dome": Light("/L", LightKind.DOME, np.eye(4), (0.2, 0.3, 0.4)),
}


@pytest.mark.parametrize("name", list(LIGHTS))
def test_direct_light_on_a_floor_matches_raycast(warp_cpu, name):
    """Path tracing at max_depth 2 = unshadowed direct light = warp_rt's raycast (nothing occludes).

    RECT and DISK are 0.2 m at 3 m: warp_rt's far-field formula is within 0.1 % there.
    """
    scene = floor_scene(LIGHTS[name])
    ours = warp_rt.render(scene, warp_rt.RenderSettings(width=16, height=16, spp=64, max_depth=2, aovs=()))
    image = render_mitsuba(mitsuba_scene_dict(scene, scene.cameras[0], 16, 16, 256, 2))
    mean_ours, mean_mi = ours.beauty[..., :3].mean((0, 1)), image.mean((0, 1))
    print(f"{name}: warp_rt {mean_ours}, Mitsuba {mean_mi}")
    assert np.all(mean_ours > 0.0)
    np.testing.assert_allclose(mean_mi, mean_ours, rtol=MEAN_RTOL)


def test_authored_normals_against_the_winding_are_flipped_like_warp_rt(warp_cpu):
    """Corner normals pointing below a floor that winds upward: warp_rt keeps ns on ng's side."""
    scene = floor_scene(LIGHTS["point"])
    proto = scene.prototypes[0]
    down = np.tile(np.array([0.2, 0.0, -1.0], np.float32), (proto.num_triangles, 3, 1))
    scene = scene.replace(prototypes=(type(proto)(proto.path, proto.points, proto.triangles, down,
                                                  proto.triangle_materials),))
    ours = warp_rt.render(scene, warp_rt.RenderSettings(width=16, height=16, spp=64, max_depth=2, aovs=()))
    image = render_mitsuba(mitsuba_scene_dict(scene, scene.cameras[0], 16, 16, 64, 2))
    assert ours.beauty[..., :3].mean() > 0.0
    np.testing.assert_allclose(image.mean((0, 1)), ours.beauty[..., :3].mean((0, 1)), rtol=MEAN_RTOL)


def test_cylinder_light_axis_follows_local_x(warp_cpu):
    """A thin CylinderLight along X beside the view: the projected area 2 r l sin(angle to X) must match.

    warp_rt's raycast uses the far-field intensity (error ~ r / distance, 0.3 % here);
    Mitsuba samples the tube by area (noisy), hence the 3 % bound; the light turned
    along Z instead would be ~40 % brighter on these pixels.
    """
    light = Light("/L", LightKind.CYLINDER, translate(3.0, 1.5, 0.0), (100.0, 200.0, 50.0), radius=0.01, length=0.3)
    scene = floor_scene(light)
    ours = warp_rt.render(scene, warp_rt.RenderSettings(width=8, height=8, spp=16, max_depth=2, aovs=()))
    image = render_mitsuba(mitsuba_scene_dict(scene, scene.cameras[0], 8, 8, 4096, 2))
    np.testing.assert_allclose(image.mean((0, 1)), ours.beauty[..., :3].mean((0, 1)), rtol=0.03)
    turned = Light("/L", LightKind.CYLINDER, translate(3.0, 1.5, 0.0) @ rot_y(math.pi / 2), light.radiance,
                   radius=0.01, length=0.3)
    wrong = warp_rt.render(floor_scene(turned), warp_rt.RenderSettings(width=8, height=8, spp=16, max_depth=2,
                                                                       aovs=()))
    assert abs(wrong.beauty[..., 0].mean() / ours.beauty[..., 0].mean() - 1.0) > 0.2


def test_single_sided_surface_is_black_from_behind_unless_double_sided(warp_cpu):
    light = Light("/L", LightKind.POINT, translate(0.0, -2.0, 0.0), (10.0, 10.0, 10.0))
    below = make_scene([quad_prototype(30.0, 1)], [(0, rot_x(-math.pi / 2))], materials=(Material(), LAMBERT),
                       lights=(light,), cameras=(camera((0, -3, 4), (0, 0, 0)),))
    image = render_mitsuba(mitsuba_scene_dict(below, below.cameras[0], 8, 8, 4, 2))
    assert np.all(image == 0.0)
    proto = below.prototypes[0]
    two = below.replace(prototypes=(type(proto)(proto.path, proto.points, proto.triangles, None,
                                                proto.triangle_materials, True),))
    ours = warp_rt.render(two, warp_rt.RenderSettings(width=8, height=8, spp=16, max_depth=2, aovs=()))
    image = render_mitsuba(mitsuba_scene_dict(two, two.cameras[0], 8, 8, 64, 2))
    np.testing.assert_allclose(image.mean((0, 1)), ours.beauty[..., :3].mean((0, 1)), rtol=MEAN_RTOL)


# ---------------------------------------------------------------------------
# Materials and the Cornell box
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "mat, double_sided, plugin",
    [
        (LAMBERT, False, "diffuse"),
        (LAMBERT, True, "twosided"),
        (Material(metallic=1.0, roughness=0.3, diffuse_color=(0.9, 0.6, 0.2)), False, "principled"),
        (Material(opacity=0.0, roughness=0.0, ior=1.33), True, "dielectric"),
        (Material(opacity=0.4, roughness=0.2), True, "principled"),
        (Material(), False, "principled"),  # metallic workflow, ior 1.5: F0 = 0.04
        (Material(use_specular_workflow=True, specular_color=(0.1, 0.1, 0.1), clearcoat=0.5), True, "twosided"),
    ],
)
def test_material_mapping_loads_and_renders(mat, double_sided, plugin):
    bsdf = material_bsdf(mat, double_sided)
    assert bsdf["type"] == plugin
    if bsdf["type"] == "principled":
        assert math.isclose(bsdf["spec_trans"], 1.0 - mat.opacity)
        assert math.isclose(bsdf["roughness"], mat.roughness)
    mitsuba_variant()
    scene = make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 1)], materials=(Material(), mat),
                       lights=(Light("/L", LightKind.POINT, translate(2, 2, 3), (20.0, 20.0, 20.0)),
                               Light("/D", LightKind.DOME, np.eye(4), (0.1, 0.1, 0.1))),
                       cameras=(camera((0, 0, 5), (0, 0, 0)),))
    image = render_mitsuba(mitsuba_scene_dict(scene, scene.cameras[0], 8, 8, 4, 4))
    assert np.all(np.isfinite(image)) and image.max() > 0.0


def test_cutout_material_leaves_geometry_out():
    cut = Material(path="/cut", opacity=0.2, opacity_threshold=0.5)
    scene = make_scene([quad_prototype(4.0, 1)], [(0, np.eye(4))], shapes=[(SPHERE, np.eye(4), (1.0,), 1)],
                       materials=(Material(), cut), cameras=(camera(),))
    d = mitsuba_scene_dict(scene, scene.cameras[0], 8, 8, 1, 1)
    assert not [k for k in d if k.startswith(("mesh_", "shape_"))]


def test_non_uniformly_scaled_sphere_is_refused():
    scene = make_scene(shapes=[(SPHERE, np.diag([1.0, 2.0, 1.0, 1.0]), (1.0,), 0)], cameras=(camera(),))
    with pytest.raises(ValueError, match="/Shape0: Mitsuba spheres need a uniform scale"):
        mitsuba_scene_dict(scene, scene.cameras[0], 8, 8, 1, 1)


def test_double_sided_emitter_warns():
    scene = make_scene([quad_prototype(1.0, 1, double_sided=True)], [(0, np.eye(4))],
                       materials=(Material(), EMITTER), cameras=(camera(),))
    with pytest.warns(UserWarning, match="one-sided"):
        mitsuba_scene_dict(scene, scene.cameras[0], 8, 8, 1, 1)


def test_cornell_box_reference_matches_mitsubas_own_cornell_box(warp_cpu):
    """The stage through the bridge vs ``mi.cornell_box()`` (same layout), 64x64, 64 spp.

    The stage's light quad is black (diffuseColor 0), Mitsuba's is white: made black
    for the comparison.  Pixels wholly inside the light are exactly its radiance.
    """
    scene = warp_rt.load_stage(str(STAGES / "cornell_box.usda"))
    image = render_mitsuba(mitsuba_scene_dict(scene, scene.cameras[0], 64, 64, 64, 8, scene.conform_policy))
    mitsuba_variant()
    ref_dict = mi.cornell_box()
    ref_dict["sensor"]["film"] = {"type": "hdrfilm", "width": 64, "height": 64, "rfilter": {"type": "box"}}
    ref_dict["sensor"]["sampler"] = {"type": "independent", "sample_count": 64}
    ref_dict["light"]["bsdf"] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}}
    ref = np.array(mi.render(mi.load_dict(ref_dict), seed=1))[..., :3]
    print(f"Cornell box 64x64 mean RGB: bridge {image.mean((0, 1))}, mi.cornell_box() {ref.mean((0, 1))}")
    assert np.all(np.isfinite(image))
    np.testing.assert_allclose(image.mean((0, 1)), ref.mean((0, 1)), rtol=0.03)
    # the light quad seen directly (max_depth 1): same pixel coverage in both renderers
    ours = warp_rt.render(scene, warp_rt.RenderSettings(width=64, height=64, spp=256, max_depth=1, aovs=()))
    direct = render_mitsuba(mitsuba_scene_dict(scene, scene.cameras[0], 64, 64, 256, 1, scene.conform_policy))
    radiance = np.array(scene.materials[4].emissive_color, np.float32)
    seen = ours.beauty[..., :3].sum((0, 1)) / radiance  # pixels' worth of light quad
    assert seen.min() > 10.0
    np.testing.assert_allclose(direct.sum((0, 1)) / radiance, seen, rtol=0.02)
    assert direct.max() <= radiance.max() * (1 + 1e-6)
    # left wall red, right wall green (middle rows, outer columns)
    left, right = image[24:40, 2:6].mean((0, 1)), image[24:40, 58:62].mean((0, 1))
    assert left[0] > 2 * left[1] and right[1] > 2 * right[0]


# ---------------------------------------------------------------------------
# tools/mitsuba_reference.py
# ---------------------------------------------------------------------------

TOOL = STAGES.parent / "tools" / "mitsuba_reference.py"


def run_tool(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(TOOL), *args], check=False, capture_output=True, text=True, timeout=300)


@pytest.mark.subprocess
def test_reference_tool_writes_the_bridge_render(tmp_path):
    from warp_rt.output.exr import read_exr, read_exr_header

    out = tmp_path / "cornell.exr"
    result = run_tool(str(STAGES / "cornell_box.usda"), "-o", str(out), "--width", "16", "--height", "16",
                      "--spp", "16", "--max-depth", "4", "--seed", "3", "--full-float")
    assert result.returncode == 0, result.stderr
    assert "samples/s" in result.stdout
    channels = read_exr(out)
    assert sorted(channels) == ["A", "B", "G", "R"]
    header = read_exr_header(out)
    assert header["renderer"].startswith("mitsuba") and header["camera"] == "/World/Camera"
    scene = warp_rt.load_stage(str(STAGES / "cornell_box.usda"))
    expected = render_mitsuba(mitsuba_scene_dict(scene, scene.cameras[0], 16, 16, 16, 4, scene.conform_policy),
                              seed=3)
    got = np.stack([channels[c] for c in "RGB"], axis=-1)
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-7)  # same seed, same samples
    assert np.all((channels["A"] >= 0.0) & (channels["A"] <= 1.0)) and channels["A"].mean() > 0.5


@pytest.mark.subprocess
@pytest.mark.parametrize("args, message", [
    (("missing.usda", "-o", "x.exr"), "missing.usda"),
    ((str(STAGES / "cornell_box.usda"), "-o", "x.png"), "-o x.png"),
    ((str(STAGES / "cornell_box.usda"), "-o", "x.exr", "--spp", "0"), "--spp"),
    ((str(STAGES / "cornell_box.usda"), "-o", "x.exr", "--variant", "cuda_ad_rgb"), "--variant"),
])
def test_reference_tool_rejects_bad_input_in_one_line(tmp_path, args, message):
    result = subprocess.run([sys.executable, str(TOOL), *args], check=False, capture_output=True, text=True,
                            timeout=300, cwd=tmp_path)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0]
    assert not list(tmp_path.iterdir())


LLVM_PROBE = """
import mitsuba as mi
mi.set_variant("llvm_ad_rgb")
scene = mi.cornell_box()
scene["sensor"]["film"].update(width=4, height=4)
mi.render(mi.load_dict(scene), spp=1)
"""


@pytest.mark.subprocess
@pytest.mark.slow
def test_reference_tool_llvm_variant_matches_scalar(tmp_path):
    """llvm_ad_rgb (in a subprocess: Dr.Jit's libLLVM and Warp's LLVM must not share a process)."""
    probe = subprocess.run([sys.executable, "-c", LLVM_PROBE], check=False, capture_output=True, text=True,
                           timeout=300)
    if probe.returncode != 0:
        pytest.skip("Dr.Jit's LLVM backend does not render here (needs libLLVM >= 16)")
    from warp_rt.output.exr import read_exr

    means = {}
    for variant in ("llvm_ad_rgb", "scalar_rgb"):
        out = tmp_path / f"{variant}.exr"
        result = run_tool(str(STAGES / "cornell_box.usda"), "-o", str(out), "--width", "32", "--height", "32",
                          "--spp", "64", "--variant", variant)
        assert result.returncode == 0, result.stderr
        assert variant in result.stdout
        channels = read_exr(out)
        means[variant] = np.array([channels[c].astype(np.float64).mean() for c in "RGB"])
    np.testing.assert_allclose(means["llvm_ad_rgb"], means["scalar_rgb"], rtol=0.02)
