"""Case 6: inputs at their limits.  Roughness, metallic and opacity at 0 and 1, emission 0 and 1e6, a
light inside an object, the camera inside an object, zero-size area lights, DistantLight angle 0..180.

Every render also checks the case 7 invariants (finite, non-negative, thread-count independent).
Known answers where they exist: white furnaces (a white surface under a constant dome of L
returns at most L), a DistantLight's irradiance E on a facing Lambert floor (E / pi) for every
angle from 0 to 180 degrees, an opaque box hiding a light inside it completely.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scene_builders import PLANE, SPHERE, camera, make_scene, point_light, translate

import warp_rt
from warp_rt.cli import main
from warp_rt.output.exr import read_exr
from warp_rt.core.scene import Light, LightKind, Material, Projection

from .helpers import WHITE, box_prototype, distant_light, dome, render

L_ENV = 0.8


def white(roughness: float, metallic: float, opacity: float, ior: float = 1.5) -> Material:
    return Material(path=f"/m_r{roughness}_m{metallic}_o{opacity}", diffuse_color=(1.0, 1.0, 1.0),
                    roughness=roughness, metallic=metallic, opacity=opacity, ior=ior)


@pytest.mark.parametrize("roughness, metallic, opacity", list(itertools.product([0.0, 1.0], [0.0, 1.0], [0.0, 1.0])))
def test_material_extremes_in_a_white_furnace(roughness, metallic, opacity):
    """A white sphere under a constant dome: whitted never exceeds L (its dome term is ambient), the path
    tracer's mean stays within noise of <= L, and nothing is NaN for any corner of the material cube."""
    scene = make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 0)], materials=(white(roughness, metallic, opacity),),
                       lights=[dome(L_ENV)], cameras=[camera(eye=(0, -4, 1), target=(0, 0, 0), focal=35.0)])
    w = render(scene, integrator="whitted", max_depth=6, aovs=("instance_id",))
    on = w.aovs["instance_id"] > 0
    assert on.sum() > 50
    assert w.beauty[..., :3].max() <= L_ENV * (1 + 1e-5)
    p = render(scene, integrator="path", max_depth=8, spp=16, aovs=("instance_id",), check_threads=False)
    mean = p.beauty[on][:, :3].mean()
    assert mean <= L_ENV * 1.02, f"path created energy: {mean}"
    # opaque white diffuse (roughness 1, metallic 0) loses only what single-scattering specular does
    if opacity == 1.0 and metallic == 0.0 and roughness == 1.0:
        assert mean >= L_ENV * 0.9


def emitter_scene(emission: float):
    emit = Material(path="/emit", diffuse_color=(0.0, 0.0, 0.0), emissive_color=(emission,) * 3,
                    use_specular_workflow=True, specular_color=(0.0, 0.0, 0.0))  # emission only
    floor = Material(path="/floor", diffuse_color=(0.5, 0.5, 0.5), roughness=0.3)
    return make_scene(shapes=[(SPHERE, translate(0, 0, 1.0), (0.5,), 0), (PLANE, np.eye(4), (20.0, 20.0), 1)],
                      materials=(emit, floor), cameras=[camera(eye=(0, -5, 3), target=(0, 0, 0.5), focal=30.0)])


@pytest.mark.parametrize("emission", [0.0, 1.0, 1e6])
def test_emission_zero_to_a_million(emission):
    """Emitter radiance 0, 1 and 1e6: the emitter's own pixels show exactly its radiance, the lit floor
    scales linearly with it (the estimators have no fixed thresholds), and 1e6 stays finite."""
    films = {}
    for integrator in ("raycast", "whitted", "path"):
        films[integrator] = render(emitter_scene(emission), integrator=integrator, spp=4, max_depth=3,
                                   aovs=("instance_id",), check_threads=integrator != "path")
    ids = films["raycast"].aovs["instance_id"]
    # the emitter's interior pixels (all 8 neighbours on it too): jittered samples never leave it
    on = ids == 1
    pad = np.pad(on, 1)
    emitter_px = on & np.all([pad[1 + dy:1 + dy + on.shape[0], 1 + dx:1 + dx + on.shape[1]]
                              for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)
    assert emitter_px.sum() > 10
    for integrator, film in films.items():
        np.testing.assert_allclose(film.beauty[emitter_px][:, :3], emission, rtol=1e-5, err_msg=integrator)
    if emission > 0:
        unit = render(emitter_scene(1.0), integrator="whitted", spp=4, max_depth=3, check_threads=False)
        floor = ids == 2
        np.testing.assert_allclose(films["whitted"].beauty[floor][:, :3] / emission, unit.beauty[floor][:, :3],
                                   rtol=1e-4, atol=1e-7)


def test_emission_1e6_through_the_command_line_writes_no_inf(tmp_path, capsys, caplog):
    """The default half-float EXR cannot hold 1e6: values are clamped to 65504 with a warning, not +inf."""
    stage = tmp_path / "hot.usda"
    stage.write_text(
        '#usda 1.0\ndef Sphere "ball" (\n    prepend apiSchemas = ["MaterialBindingAPI"]\n) {\n'
        '    rel material:binding = </M>\n}\ndef Material "M" {\n    token outputs:surface.connect = </M/S.outputs:surface>\n'
        '    def Shader "S" {\n        uniform token info:id = "UsdPreviewSurface"\n'
        '        color3f inputs:emissiveColor = (1000000, 1000000, 1000000)\n        token outputs:surface\n    }\n}\n')
    out = tmp_path / "hot.exr"
    assert main(["render", str(stage), "-o", str(out), "--width", "16", "--height", "12"]) == 0
    assert any("clamped" in r.getMessage() and "beauty" in r.getMessage() for r in caplog.records)
    channels = read_exr(str(out))
    for name in ("R", "G", "B", "A"):
        assert np.all(np.isfinite(channels[name].astype(np.float32))), name
    assert channels["R"].astype(np.float32).max() == np.float32(np.finfo(np.float16).max)
    out32 = tmp_path / "hot32.exr"
    assert main(["render", str(stage), "-o", str(out32), "--width", "16", "--height", "12", "--float"]) == 0
    assert read_exr(str(out32))["R"].max() == pytest.approx(1e6, rel=1e-6)


@pytest.mark.parametrize("angle", [0.0, 0.53, 30.0, 90.0, 150.0, 180.0])
def test_distant_light_angle_0_to_180(angle):
    """A DistantLight of irradiance E (UsdLux normalized: on a surface facing it) lights a facing white
    Lambert floor to E / pi for every angular size, whitted and path alike (an escaping ray must find a
    wide sun: it lies exactly at t_max)."""
    E = math.pi
    scene = make_scene(shapes=[(PLANE, np.eye(4), (100.0, 100.0), 0)], materials=(WHITE,),
                       lights=[distant_light((0.0, 0.0, 1.0), E, angle=angle)],
                       cameras=[camera(eye=(0, 0, 10), target=(0, 0, 0), h_ap=20.0,
                                       projection=Projection.ORTHOGRAPHIC)])
    w = render(scene, width=8, height=8, integrator="whitted", spp=16, shadow_samples=16, max_depth=2)
    p = render(scene, width=8, height=8, integrator="path", spp=64, max_depth=2, check_threads=False)
    # Monte Carlo over a cone of half-angle angle/2: relative noise ~0.6 / sqrt(samples) at 180 degrees
    tol = 1e-5 if angle == 0.0 else 0.01
    assert abs(w.beauty[..., 0].mean() - 1.0) <= tol
    assert abs(p.beauty[..., 0].mean() - 1.0) <= max(tol, 0.01)


def test_light_inside_an_opaque_box_is_hidden():
    """A point light and a sphere light inside a closed opaque box, the camera outside: pure black
    (raycast's unshadowed Lambert is the exception by design: no shadows at all)."""
    box = box_prototype((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0), material=0, subdivisions=2)
    lights = [point_light((0.2, 0.1, -0.3), (100.0,) * 3),
              Light("/Bulb", LightKind.SPHERE, translate(-0.3, 0.2, 0.1), (50.0,) * 3, radius=0.2)]
    scene = make_scene(prototypes=[box], placements=[(0, np.eye(4))], shapes=[(PLANE, translate(0, 0, -1.0),
                       (20.0, 20.0), 0)], materials=(WHITE,), lights=lights,
                       cameras=[camera(eye=(3, -4, 2.5), target=(0, 0, 0), focal=30.0)])
    for integrator in ("whitted", "path"):
        film = render(scene, integrator=integrator, spp=2, max_depth=4, check_threads=integrator == "whitted")
        assert np.all(film.beauty[..., :3] == 0.0), f"{integrator}: light escaped the box"


def test_light_inside_a_glass_sphere_is_finite_and_bounded():
    """A sphere light inside a glass ball: seen through the glass, never brighter than the light itself."""
    glass = Material(path="/glass", diffuse_color=(0, 0, 0), use_specular_workflow=True, specular_color=(0, 0, 0),
                     roughness=0.0, opacity=0.0, ior=1.5)
    bulb = Light("/Bulb", LightKind.SPHERE, np.eye(4), (5.0,) * 3, radius=0.3)
    scene = make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 0), (PLANE, translate(0, 0, -1.0), (20.0, 20.0), 1)],
                       materials=(glass, WHITE), lights=[bulb], cameras=[camera(eye=(0, -4, 1), target=(0, 0, 0))])
    whitted = render(scene, integrator="whitted", spp=4, max_depth=8, aovs=("instance_id",))
    assert whitted.beauty[..., :3].max() <= 5.0 * (1 + 1e-5)
    ball = whitted.aovs["instance_id"] == 1
    assert whitted.beauty[ball][:, 0].max() >= 4.5  # the magnified bulb is seen through the ball (T ~ 0.96)
    # a path sample may meet the bulb twice (refracted, then once more after an internal reflection)
    path = render(scene, integrator="path", spp=16, max_depth=8, check_threads=False)
    assert path.beauty[..., :3].max() <= 2 * 5.0 * (1 + 1e-5)
    assert abs(path.beauty[ball][:, 0].mean() - whitted.beauty[ball][:, 0].mean()) <= 0.25


def test_camera_inside_an_object_sees_its_inside():
    """Camera inside an opaque sphere with the near clip past nothing: every pixel hits (distance = radius
    from the centre), and with a light only outside, whitted and path are black."""
    scene = make_scene(shapes=[(SPHERE, np.eye(4), (2.0,), 0)], materials=(WHITE,),
                       lights=[point_light((0, 0, 5), (100.0,) * 3)], cameras=[camera(eye=(0, 0, 0), target=(0.3, 0.2, 1))])
    film = render(scene, aovs=("distance_to_camera", "instance_id"))
    assert np.all(film.aovs["instance_id"] == 1)
    np.testing.assert_allclose(film.aovs["distance_to_camera"], 2.0, rtol=1e-5)
    for integrator in ("whitted", "path"):
        assert np.all(render(scene, integrator=integrator, max_depth=3).beauty[..., :3] == 0.0)


ZERO_LIGHTS = {
    "rect_w0": Light("/L", LightKind.RECT, translate(0, 0, 2), (10.0,) * 3, width=0.0, height=1.0),
    "rect_00": Light("/L", LightKind.RECT, translate(0, 0, 2), (10.0,) * 3, width=0.0, height=0.0),
    "disk_r0": Light("/L", LightKind.DISK, translate(0, 0, 2), (10.0,) * 3, radius=0.0),
    "sphere_r0": Light("/L", LightKind.SPHERE, translate(0, 0, 2), (10.0,) * 3, radius=0.0),
    "cylinder_l0": Light("/L", LightKind.CYLINDER, translate(0, 0, 2), (10.0,) * 3, radius=0.5, length=0.0),
    "cylinder_r0": Light("/L", LightKind.CYLINDER, translate(0, 0, 2), (10.0,) * 3, radius=0.0, length=1.0),
    "scaled_to_zero": Light("/L", LightKind.RECT, translate(0, 0, 2) @ np.diag([1e-30, 1e-30, 1.0, 1.0]),
                            (10.0,) * 3, width=1.0, height=1.0),
}


@pytest.mark.parametrize("name", sorted(ZERO_LIGHTS))
def test_zero_size_area_lights_emit_nothing(name):
    """Area lights of zero area (or zero radius) have no power: the image is black and finite."""
    scene = make_scene(shapes=[(PLANE, np.eye(4), (10.0, 10.0), 0)], materials=(WHITE,), lights=[ZERO_LIGHTS[name]],
                       cameras=[camera(eye=(0, -3, 3), target=(0, 0, 0))])
    for integrator in ("raycast", "whitted", "path"):
        film = render(scene, integrator=integrator, spp=2, max_depth=3, check_threads=integrator == "whitted")
        assert film.beauty[..., :3].max() <= 1e-20, f"{integrator}: {film.beauty[..., :3].max()}"


@pytest.mark.parametrize("kind", ["RectLight", "DiskLight", "SphereLight", "CylinderLight"])
def test_zero_size_normalized_usd_lights_are_skipped_not_infinite(kind, tmp_path):
    """UsdLux normalize divides by the area: a zero-size normalized light is dropped with a warning,
    never turned into an infinite radiance."""
    size = {"RectLight": "float inputs:width = 0", "DiskLight": "float inputs:radius = 0",
            "SphereLight": "float inputs:radius = 0", "CylinderLight": "float inputs:length = 0"}[kind]
    stage = tmp_path / "zero.usda"
    stage.write_text(f'#usda 1.0\ndef Sphere "ball" {{\n}}\ndef {kind} "lamp" {{\n    {size}\n'
                     '    bool inputs:normalize = 1\n}\n')
    scene = warp_rt.load_stage(str(stage))
    for light in scene.lights:
        assert all(math.isfinite(c) for c in light.radiance)
    film = render(scene, width=8, height=6, integrator="path", spp=2, check_threads=False)
    assert film.beauty[..., :3].max() < 1e3


def test_roughness_and_metallic_beyond_their_range_are_clamped():
    """UsdPreviewSurface inputs outside [0, 1] (authored -0.5 or 2) render like the clamped values."""
    base = dict(diffuse_color=(0.8, 0.6, 0.4), ior=1.5)
    scene_kw = dict(shapes=[(SPHERE, np.eye(4), (1.0,), 0)], lights=[point_light((2, -3, 4), (60.0,) * 3)],
                    cameras=[camera(eye=(0, -4, 1), target=(0, 0, 0))])
    outside = make_scene(materials=(Material(path="/o", roughness=2.0, metallic=-0.5, **base),), **scene_kw)
    clamped = make_scene(materials=(Material(path="/c", roughness=1.0, metallic=0.0, **base),), **scene_kw)
    a = render(outside, integrator="whitted").beauty
    b = render(clamped, integrator="whitted").beauty
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)
