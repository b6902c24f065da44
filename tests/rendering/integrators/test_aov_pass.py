"""The split AOV pass (integrators.shell.aov_pass_split): path renders write their AOVs from a kernel of
their own, compiled beside the camera kernel, and get the same AOVs as an integrator whose camera kernel
writes them itself.

Both come from the same pixel-centre ray through the same scene query and AOV writer, so at more than
one sample per pixel the whitted render (one kernel) and the path render (two kernels) must agree to
the bit on every AOV, whatever their beauty.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import warp_rt
from warp_rt.rendering.features import compute_features
from warp_rt.rendering.integrators.shell import aov_pass_split, camera_kernel, camera_kernels

CORNELL = Path(__file__).resolve().parents[3] / "stages" / "cornell_box.usda"
AOVS = ("distance_to_camera", "distance_to_image_plane", "normals", "albedo", "position", "instance_id",
        "semantic_id")


@pytest.fixture(scope="module")
def renders():
    scene = warp_rt.load_stage(str(CORNELL))
    films = {}
    for integrator in ("path", "whitted"):
        settings = warp_rt.RenderSettings(width=32, height=24, spp=2, integrator=integrator, aovs=AOVS)
        films[integrator] = warp_rt.render(scene, settings)
    return scene, films


def test_path_kernel_has_an_aov_pass_and_whitted_does_not(renders):
    scene, _ = renders
    split = {}
    for integrator in ("path", "whitted", "raycast"):
        features = compute_features(scene, warp_rt.RenderSettings(width=8, height=8, integrator=integrator))
        kernels = camera_kernels(camera_kernel(features))
        split[integrator] = (aov_pass_split(features), len(kernels))
        assert len({k.module.name for k in kernels}) == len(kernels)  # one module each
    assert split == {"path": (True, 2), "whitted": (False, 1), "raycast": (False, 1)}
    no_aovs = compute_features(scene, warp_rt.RenderSettings(width=8, height=8, integrator="path", aovs=()))
    assert not aov_pass_split(no_aovs) or not no_aovs.any_aov


def test_split_aov_pass_writes_the_aovs_of_the_one_kernel_integrator(renders):
    _, films = renders
    path, whitted = films["path"], films["whitted"]
    assert not np.array_equal(path.beauty, whitted.beauty)  # different integrators ...
    for name in AOVS:
        a, b = np.asarray(path.aovs[name]), np.asarray(whitted.aovs[name])
        assert a.shape == b.shape and a.shape[:2] == (24, 32)
        np.testing.assert_array_equal(a, b, err_msg=name)  # ... the same centre-ray AOVs, to the bit
    d = np.asarray(path.aovs["distance_to_camera"])
    assert np.isfinite(d[:, 8:24]).all() and (d[np.isfinite(d)] > 0).all()  # the box fills the middle columns
    assert not np.isfinite(d[:, :2]).any()  # a 4:3 frame of the square box: its edges miss
    assert len(np.unique(np.asarray(path.aovs["instance_id"]))) >= 5  # walls and blocks told apart


def test_other_aovs_change_only_the_aov_pass(renders, monkeypatch):
    monkeypatch.setenv("WARP_RT_ALL_EFFECTS_KERNEL", "0")  # the specialised kernels, as a user's renders
    scene, _ = renders
    keys = {}
    for aovs in (("distance_to_camera",), ("normals", "albedo")):
        features = compute_features(scene, warp_rt.RenderSettings(width=8, height=8, integrator="path", aovs=aovs))
        main, aov = camera_kernels(camera_kernel(features))
        keys[aovs] = (main.module.get_module_identifier(1), aov.module.get_module_identifier(1))
    (main_a, aov_a), (main_b, aov_b) = keys.values()
    assert main_a == main_b  # the camera kernel's cache entry is shared ...
    assert aov_a != aov_b  # ... the AOV pass is compiled per AOV selection
