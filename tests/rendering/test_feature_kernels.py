"""A kernel specialised to a stage's Features renders the same image as the all-effects kernel.

The all-effects kernel compiles every effect (lights, dome, emission, shadows,
reflection, refraction, glossy, textures, cut-outs); on a stage that does not use the
effects the specialised kernel leaves out, both must agree to float tolerance, with
the same settings and seed.  Tiny images: this checks code paths, not convergence.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import STAGES

import warp_rt
from warp_rt.rendering.features import EFFECTS, NOT_EFFECTS, Features, all_effects, compute_features
from warp_rt.rendering.renderer import render_with_features
from warp_rt.core.settings import RenderSettings

STAGE_FILES = sorted(STAGES.glob("*.usda"))
#: The subject here is the specialised kernel: the suite's all-effects kernel (conftest) is off.
pytestmark = pytest.mark.specialised_kernels
#: Float tolerance: the two kernels run the same arithmetic on the effects both compile, but
#: LLVM may contract or reorder it differently (a few ulp on values up to ~20).
RTOL, ATOL = 1e-5, 1e-6
#: Image size and samples: enough pixels to hit every object of the stages.
WIDTH, HEIGHT, SPP = 24, 18, 2


def cases():
    for path in STAGE_FILES:
        for integrator in ("whitted", "raycast", "path"):
            marks = []
            yield pytest.param(path, integrator, marks=marks, id=f"{path.name}-{integrator}")


def test_effects_list_is_every_effect_switch():
    """The all-effects kernel below turns on every effect, new ones included (specular, shaping, lobes)."""
    for name in ("specular", "reflection", "glossy", "light_shaping", "rough_transmission", "thin_walled",
                 "absorption", "textures", "alpha_cutouts", "shadows", "soft_shadows"):
        assert name in EFFECTS, name
    identity = {f.name for f in dataclasses.fields(Features) if f.compare and f.name != "reasons"}
    assert NOT_EFFECTS <= {f.name for f in dataclasses.fields(Features)}  # no stale names
    assert identity - set(EFFECTS) - NOT_EFFECTS == {n for n in identity if n.startswith("aov_")}


@pytest.mark.parametrize(("path", "integrator"), list(cases()))
def test_specialised_kernel_matches_the_all_effects_kernel(path, integrator):
    scene = warp_rt.load_stage(str(path))
    settings = RenderSettings(width=WIDTH, height=HEIGHT, spp=SPP, integrator=integrator, aovs=(), max_depth=4,
                              shadow_samples=2, glossy_samples=2, seed=7).validate()
    special = compute_features(scene, settings)
    everything = all_effects(special)
    missing = [name for name in EFFECTS if not getattr(special, name)]
    if integrator != "raycast":
        assert missing, "the specialised kernel should leave some effect out"
    fast = render_with_features(scene, settings, special)
    slow = render_with_features(scene, settings, everything)
    assert fast.beauty.max() > 0.0  # the stage is lit: the comparison is not between two black images
    np.testing.assert_allclose(fast.beauty, slow.beauty, rtol=RTOL, atol=ATOL,
                               err_msg=f"{path.name} {integrator}: kernels without {missing} differ")


def test_the_all_effects_environment_variable_selects_the_general_kernel(monkeypatch):
    """``$WARP_RT_ALL_EFFECTS_KERNEL=1`` (the suite's setting, conftest) makes camera_kernel build the general
    kernel (every effect and AOV) of the Features it is given; unset or 0, the specialised one (building
    compiles nothing)."""
    from warp_rt.rendering.features import ALL_EFFECTS_ENV, AOV_FLAGS, general_kernel_features
    from warp_rt.rendering.integrators.shell import camera_kernel

    scene = warp_rt.load_stage(str(STAGES / "cornell_box.usda"))
    special = compute_features(scene, RenderSettings(integrator="path", aovs=()).validate())
    general = general_kernel_features(special)
    assert general == dataclasses.replace(all_effects(special), **{f"aov_{n}": True for n in AOV_FLAGS})
    assert special != general and general.integrator == "path" and not general.record
    assert camera_kernel(special) is not camera_kernel(general)
    monkeypatch.setenv(ALL_EFFECTS_ENV, "1")
    assert camera_kernel(special) is camera_kernel(general)
    monkeypatch.setenv(ALL_EFFECTS_ENV, "0")
    assert camera_kernel(special) is not camera_kernel(general)


@pytest.mark.parametrize("integrator", ["whitted", "path"])
def test_the_general_kernel_gives_the_images_and_aovs_asked_for(monkeypatch, integrator):
    """The suite's general kernel writes every AOV into a film holding them all; the Film has only the AOVs
    asked for, with the values (and the beauty) the specialised kernel gives."""
    from warp_rt.rendering.features import ALL_EFFECTS_ENV

    scene = warp_rt.load_stage(str(STAGES / "mirror_glass.usda"))
    settings = RenderSettings(width=WIDTH, height=HEIGHT, spp=SPP, integrator=integrator, seed=7, max_depth=4,
                              aovs=("distance_to_camera", "instance_id")).validate()
    special = warp_rt.render(scene, settings)
    monkeypatch.setenv(ALL_EFFECTS_ENV, "1")
    general = warp_rt.render(scene, settings)
    assert sorted(general.aovs) == sorted(special.aovs)  # variance joins the path integrator's AOVs in both
    assert (general.aovs["instance_id"] > 0).any()
    np.testing.assert_array_equal(general.aovs["instance_id"], special.aovs["instance_id"])
    np.testing.assert_allclose(general.aovs["distance_to_camera"], special.aovs["distance_to_camera"], rtol=RTOL)
    np.testing.assert_allclose(general.beauty, special.beauty, rtol=RTOL, atol=ATOL)
