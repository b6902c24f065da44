"""The AOVs come from the pixel-centre ray (integrators.shell.make_centre_aov_writer), whatever the integrator.

The jittering integrators (path) trace a separate centre ray for them, whitted re-uses its centre sample: both
go through the same scene query and AOV writer, so at more than one sample per pixel the two must agree to
the bit on every AOV, whatever their beauty.  Renders with other AOV selections keep their own AOVs.
"""

from __future__ import annotations


import numpy as np
import pytest

import warp_rt
from paths import STAGES

CORNELL = STAGES / "cornell_box.usda"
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


def test_path_writes_the_centre_ray_aovs_of_whitted(renders):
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



@pytest.mark.specialised_kernels
def test_other_aov_selections_keep_their_own_aovs(renders, monkeypatch):
    """Path renders alternating between two AOV selections (the specialised kernels, as a user's renders):
    each gets the AOVs of its own selection, equal to the first render of it (a camera kernel shared between
    AOV selections once wrote another selection's AOVs into buffers the film had not allocated)."""
    monkeypatch.setenv("WARP_RT_ALL_EFFECTS_KERNEL", "0")
    scene, films = renders
    first = {}
    for aovs in (("distance_to_camera",), ("normals", "albedo"), ("distance_to_camera",), ("normals", "albedo")):
        film = warp_rt.render(scene, warp_rt.RenderSettings(width=32, height=24, spp=2, integrator="path", aovs=aovs))
        assert set(aovs) <= set(film.aovs) and not {"normals", "albedo", "distance_to_camera"} - set(aovs) & set(film.aovs)
        for name in aovs:
            np.testing.assert_array_equal(film.aovs[name], first.setdefault(name, film.aovs[name]), err_msg=name)
            np.testing.assert_array_equal(film.aovs[name], films["path"].aovs[name], err_msg=name)  # all-effects kernel
