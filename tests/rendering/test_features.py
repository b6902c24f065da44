"""Features: right for every example stage and real asset, with reasons; switches; no needless variants.

The expected effects come from ``usd_features_reference`` (the stage read with pxr
alone), never from ``compute_features`` itself.
"""

from __future__ import annotations

import dataclasses
import functools
import re

import numpy as np
import pytest
from conftest import ASSET_STAGES, ASSETS, STAGES, require_asset
from scene_builders import PLANE, camera, make_scene, point_light
from usd_features_reference import expected_flags, stage_effects

import warp_rt
from warp_rt.cli import main
from warp_rt.rendering.features import Features, compute_features
from warp_rt.core.scene import Material
from warp_rt.core.settings import RenderSettings

STAGE_FILES = sorted(STAGES.glob("*.usda"))
#: The subject is the specialisation: the suite's all-effects kernel (conftest) is off.
pytestmark = pytest.mark.specialised_kernels
INTEGRATORS = ("raycast", "whitted", "path")
#: Features that depend on the content (the reference decides them); the rest are settings.
CONTENT_FLAGS = ("lights", "environment", "emission", "shadows", "soft_shadows", "reflection", "refraction",
                 "glossy", "textures", "alpha_cutouts", "specular", "light_shaping")
#: A prim path, the default material's name or a default light's name inside a reason.
REASON_PATH = re.compile(r"(/[^\s:,()]+|<default[^>]*>)")
#: Switches the settings turn on (with a reason) whatever the content.
SETTINGS_FLAGS = ("russian_roulette",)


def _stage_ids(paths):
    return [p.name for p in paths]


def _asset(root: str):
    path = ASSETS / root
    require_asset(path)
    return path


@functools.cache
def _scene(path: str):
    return warp_rt.load_stage(path)


@functools.cache
def _effects(path: str):
    return stage_effects(path)


def check_features(path, integrator: str) -> Features:
    """compute_features(scene, defaults) against the pxr reference, reasons included."""
    fx = _effects(str(path))
    expected = expected_flags(fx, integrator)
    feats = compute_features(_scene(str(path)), RenderSettings(integrator=integrator, aovs=()).validate())
    why = dict(feats.reasons)
    checked = list(CONTENT_FLAGS)
    got = {name: getattr(feats, name) for name in checked}
    want = {name: bool(expected[name]) for name in checked}
    assert got == want, f"{path.name} {integrator}: features {got} != expected {want}"
    assert feats.integrator == integrator
    assert feats.sampler_sobol == (integrator == "path")  # the default sampler is sobol
    assert not feats.fresnel_schlick and not feats.record and not feats.any_aov
    # every effect that is on names a prim, material or light that calls for it; none other has a reason
    on = {n for n in CONTENT_FLAGS if getattr(feats, n)}
    for name in set(checked) & on:
        assert name in why, f"{name} is on without a reason"
        named = set(REASON_PATH.findall(why[name]))
        assert named & expected[name], f"{name}: reason {why[name]!r} names none of {sorted(expected[name])}"
    assert set(why) - set(SETTINGS_FLAGS) <= on, f"reasons for effects that are off: {set(why) - on}"
    lines = feats.describe()
    for name in on:
        assert f"on  {name}: {why[name]}" in lines
    for name in set(CONTENT_FLAGS) - on:
        assert f"off {name}" in lines
    return feats


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("path", STAGE_FILES, ids=_stage_ids(STAGE_FILES))
def test_features_of_example_stages(path, integrator):
    check_features(path, integrator)


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("root", ASSET_STAGES)
def test_features_of_real_assets(root, integrator):
    check_features(_asset(root), integrator)


def test_example_stage_reference_matches_the_stage_readme():
    """The reference reads what stages/README.md and the issue describe (guards the reference itself)."""
    cornell = expected_flags(_effects(str(STAGES / "cornell_box.usda")), "whitted")
    assert cornell["emission"] == cornell["soft_shadows"] == {"/World/Looks/Light"}
    assert not cornell["lights"] and not cornell["reflection"] and not cornell["refraction"]
    prims = expected_flags(_effects(str(STAGES / "primitives.usda")), "whitted")
    assert prims["soft_shadows"] == {"/World/Lights/SphereLight", "/World/Lights/Sun"}
    assert prims["environment"] == {"/World/Lights/Sky"} and not prims["reflection"]
    mg = expected_flags(_effects(str(STAGES / "mirror_glass.usda")), "whitted")
    assert mg["refraction"] == {"/World/Looks/Glass"} and mg["glossy"] == {"/World/Looks/Gold"}
    assert {"/World/Looks/Mirror", "/World/Looks/Gold"} <= mg["reflection"]
    assert mg["soft_shadows"] == {"/World/Lights/Panel"}  # the Bulb is treatAsPoint: a hard shadow
    assert mg["shadows"] == {"/World/Lights/Panel", "/World/Lights/Bulb"}


# --- user switches ------------------------------------------------------------------


def _features(path, **kw) -> Features:
    return compute_features(_scene(str(path)), RenderSettings(aovs=(), **kw).validate())


@pytest.mark.parametrize("integrator", ("whitted", "path"))
def test_user_switches_turn_effects_off(integrator):
    stage = STAGES / "mirror_glass.usda"
    full = _features(stage, integrator=integrator)
    assert full.shadows and full.soft_shadows and full.reflection and full.refraction and full.glossy

    def changed(**kw):
        f = _features(stage, integrator=integrator, **kw)
        return {n for n in CONTENT_FLAGS if getattr(f, n) != getattr(full, n)}, f

    assert changed(shadows=False)[0] == {"shadows", "soft_shadows"}
    assert changed(reflection=False)[0] == {"reflection", "glossy"}
    assert changed(refraction=False)[0] == {"refraction"}
    assert changed(glossy=False)[0] == {"glossy"}
    diff, none = changed(shadows=False, reflection=False, refraction=False, glossy=False)
    assert diff == {"shadows", "soft_shadows", "reflection", "refraction", "glossy"}
    assert none.lights and none.environment  # lights still light the scene, unoccluded
    assert not {"shadows", "soft_shadows", "reflection", "refraction", "glossy"} & set(dict(none.reasons))


def test_raycast_features_ignore_the_tracing_switches():
    stage = STAGES / "mirror_glass.usda"
    base = _features(stage, integrator="raycast")
    off = _features(stage, integrator="raycast", shadows=False, reflection=False, refraction=False, glossy=False,
                    fresnel="schlick", shadow_samples=9, glossy_samples=7, min_weight=0.5)
    assert off == base


def test_knobs_that_cannot_matter_make_no_new_variant():
    """Settings with no effect on a scene's code give an equal (and equally hashed) Features value."""
    glassless = STAGES / "primitives.usda"  # no refraction: the Fresnel mode cannot matter
    base = _features(glassless, integrator="whitted")
    for kw in ({"fresnel": "schlick"}, {"shadow_samples": 16}, {"glossy_samples": 16}, {"spp": 8}, {"seed": 3},
               {"max_depth": 2}, {"width": 7, "height": 5}, {"sampler": "independent"}, {"threads": 1}):
        other = _features(glassless, integrator="whitted", **kw)
        assert other == base and hash(other) == hash(base), kw
    glass = STAGES / "mirror_glass.usda"
    assert _features(glass, integrator="whitted", fresnel="schlick").fresnel_schlick  # here it matters
    assert (_features(glass, integrator="whitted", fresnel="schlick", refraction=False)
            == _features(glass, integrator="whitted", refraction=False))
    diffuse = lambert_scene()
    plain = compute_features(diffuse, RenderSettings(integrator="whitted", aovs=()).validate())
    assert not plain.glossy and not plain.reflection
    for kw in ({"glossy": False}, {"reflection": False}, {"refraction": False}, {"fresnel": "schlick"}):
        assert compute_features(diffuse, RenderSettings(integrator="whitted", aovs=(), **kw).validate()) == plain


def test_kernels_are_cached_by_the_features_value():
    from warp_rt.rendering.integrators.shell import camera_kernel

    kernels = set()
    for integrator in ("whitted", "raycast", "path"):
        f = _features(STAGES / "cornell_box.usda", integrator=integrator)
        same = dataclasses.replace(f, reasons=(("emission", "another reason"),))
        assert same == f and camera_kernel(same) is camera_kernel(f)
        assert camera_kernel(dataclasses.replace(f, lights=not f.lights)) is not camera_kernel(f)
        kernels.add(camera_kernel(f))
    assert len(kernels) == 3  # the integrator is part of the Features value: one kernel each
    # a flag the whitted code never reads gives the very same kernel (Warp keys modules by their code)
    f = _features(STAGES / "cornell_box.usda", integrator="whitted")
    assert camera_kernel(dataclasses.replace(f, russian_roulette=True)) is camera_kernel(f)


def test_kernel_cache_is_a_bounded_lru(monkeypatch):
    """At most KERNEL_CACHE_SIZE kernels stay cached; a hit refreshes, the least recently used goes first
    (building a kernel does not compile it: nothing is launched here)."""
    from warp._src import context as wp_context

    from warp_rt.rendering.integrators import shell

    monkeypatch.setattr(shell, "KERNEL_CACHE_SIZE", 2)
    monkeypatch.setattr(shell, "_KERNELS", type(shell._KERNELS)())
    base = _features(STAGES / "cornell_box.usda", integrator="raycast")
    a, b, c = base, dataclasses.replace(base, lights=not base.lights), dataclasses.replace(base, record=not base.record)
    assert len({a, b, c}) == 3
    ka, kb = shell.camera_kernel(a), shell.camera_kernel(b)
    assert shell.camera_kernel(a) is ka  # hit: a is now the most recent
    kc = shell.camera_kernel(c)  # evicts b (least recently used), keeps a
    assert list(shell._KERNELS) == [a, c]
    assert wp_context.user_modules.get(kb.module.name) is not kb.module  # Warp's module table forgets it too
    assert shell.camera_kernel(a) is ka and shell.camera_kernel(c) is kc
    shell.camera_kernel(b)  # rebuilt on demand
    assert list(shell._KERNELS) == [c, b]


# --- hand-built scenes: thresholds that the stages do not exercise --------------------


def lambert_scene(*extra: Material):
    lambert = Material(path="/lambert", diffuse_color=(0.5, 0.5, 0.5), use_specular_workflow=True,
                       specular_color=(0.0, 0.0, 0.0), roughness=1.0)
    mats = (lambert, *extra)
    shapes = [(PLANE, np.eye(4), (4.0, 4.0), i) for i in range(len(mats))]
    return make_scene(shapes=shapes, materials=mats, lights=[point_light((0, 0, 2), (1, 1, 1))],
                      cameras=[camera(eye=(0, 0, 5), target=(0, 0, 0))])


def test_reflection_needs_a_specular_response_above_min_weight():
    """F0 = 1e-5 reaches at most F90 = 16.5 * sum(F0) ~ 5e-4 (device preview_f90): below 1e-3, above 1e-4."""
    faint = Material(path="/faint", use_specular_workflow=True, specular_color=(1e-5, 1e-5, 1e-5), roughness=0.0)
    scene = lambert_scene(faint)
    assert not compute_features(scene, RenderSettings(integrator="whitted", aovs=()).validate()).reflection
    on = compute_features(scene, RenderSettings(integrator="whitted", aovs=(), min_weight=1e-4).validate())
    assert on.reflection and "/faint" in dict(on.reasons)["reflection"] and not on.glossy


def test_opacity_threshold_makes_a_cutout_not_glass():
    cut = Material(path="/cut", opacity=0.3, opacity_threshold=0.5, roughness=1.0, use_specular_workflow=True)
    glass = Material(path="/glass", opacity=0.3, roughness=0.0)
    s = RenderSettings(integrator="whitted", aovs=()).validate()
    assert not compute_features(lambert_scene(cut), s).refraction
    f = compute_features(lambert_scene(glass), s)
    assert f.refraction and "/glass" in dict(f.reasons)["refraction"]


def test_aov_flags_follow_the_settings():
    f = compute_features(lambert_scene(), RenderSettings(aovs=("normals", "instance_id")).validate())
    assert f.aov_normals and f.aov_instance_id and not f.aov_albedo and f.any_aov
    assert f.describe()[-1] == "AOVs: normals, instance_id"


# --- the command line -------------------------------------------------------------------


def test_info_prints_the_features_with_reasons(capsys):
    assert main(["info", str(STAGES / "cornell_box.usda")]) == 0
    out = capsys.readouterr().out.splitlines()
    head = out.index("features (raycast, default settings otherwise):")
    expected = compute_features(_scene(str(STAGES / "cornell_box.usda")), RenderSettings()).describe()
    assert out[head + 1: head + 1 + len(expected)] == [f"  {line}" for line in expected]
    assert "  on  emission: emissive material /World/Looks/Light" in out


def test_info_integrator_prints_that_integrators_features(capsys):
    """``info --integrator path``: the Features the path kernel compiles (shadows on, unlike raycast's)."""
    assert main(["info", str(STAGES / "cornell_box.usda"), "--integrator", "path"]) == 0
    out = capsys.readouterr().out.splitlines()
    head = out.index("features (path, default settings otherwise):")
    settings = RenderSettings(integrator="path").validate()
    expected = compute_features(_scene(str(STAGES / "cornell_box.usda")), settings).describe()
    assert expected != compute_features(_scene(str(STAGES / "cornell_box.usda")), RenderSettings()).describe()
    assert out[head + 1: head + 1 + len(expected)] == [f"  {line}" for line in expected]
    assert "  integrator path" in out and any(line.startswith("  on  shadows") for line in out)


def test_render_verbose_prints_the_features_with_reasons(tmp_path, capsys):
    stage = str(STAGES / "mirror_glass.usda")
    common = ["render", stage, "-o", str(tmp_path / "a.exr"), "--width", "8", "--height", "6",
              "--integrator", "whitted", "--aov", "none", "--verbose"]
    assert main(common) == 0
    err = capsys.readouterr().err.splitlines()
    feats = compute_features(_scene(stage), RenderSettings(integrator="whitted", aovs=()).validate())
    assert [l for l in err if l.startswith("feature ")] == [f"feature {l}" for l in feats.describe()]
    fx = expected_flags(_effects(stage), "whitted")
    for name in ("shadows", "soft_shadows", "refraction", "lights", "environment"):
        line = next(l for l in err if l.startswith(f"feature on  {name}: "))
        assert set(REASON_PATH.findall(line)) & fx[name], line
    assert "feature off emission" in err and "feature integrator whitted" in err
    assert main(common + ["--no-shadows", "--no-reflection", "--no-refraction", "--no-glossy"]) == 0
    err = capsys.readouterr().err.splitlines()
    for name in ("shadows", "soft_shadows", "reflection", "refraction", "glossy"):
        assert f"feature off {name}" in err
    assert any(l.startswith("feature on  lights: ") for l in err)
