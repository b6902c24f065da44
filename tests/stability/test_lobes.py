"""The dielectric layer's, the sheen's and Oren-Nayar's hard cases (warp_rt.rendering.bsdf.dielectric, sheen, oren_nayar).

One furnace scene (dome of radiance 1) holds a grid of spheres: rough glass at roughness
1e-4 .. 1 and ior 1 .. 3, thin-walled and absorbing glass, and white Lambert spheres under a
sheen of roughness 0 and 1 (the 1/r exponent's extreme).  Every integrator's image must be
finite, non-negative and thread-independent (``render``), and nothing in a furnace may be
brighter than the dome: clear dielectrics, absorbers and sheen only lose energy.
"""

from __future__ import annotations

import pytest
from scene_builders import SPHERE, camera, make_scene, translate

from warp_rt.core.scene import Material

from .helpers import dome, render

ROUGH = (1e-4, 0.01, 0.3, 1.0)
IORS = (1.0, 1.5, 3.0)


def lobe_grid_scene():
    mats, shapes = [], []
    glass = dict(diffuse_color=(0.0, 0.0, 0.0), use_specular_workflow=True, specular_color=(0.0, 0.0, 0.0),
                 opacity=0.0)
    for i, r in enumerate(ROUGH):
        for j, ior in enumerate(IORS):
            mats.append(Material(path=f"/rough_{i}_{j}", ior=ior, roughness=r, rough_transmission=True, **glass))
            shapes.append((SPHERE, translate(2.2 * i - 3.3, 2.2 * j - 3.3, 0.0), (1.0,), len(mats) - 1))
    extras = [
        Material(path="/thin", ior=1.5, thin_walled=True, transmission_color=(0.2, 0.5, 0.9), **glass),
        Material(path="/absorbing", ior=1.5, roughness=0.4, rough_transmission=True,
                 transmission_color=(0.1, 0.5, 0.9), transmission_depth=0.3, **glass),
        # with the Oren-Nayar (EON) diffuse at its extremes of roughness (1e-4: ~Lambert, 1: flattest)
        Material(path="/sheen0", diffuse_color=(1.0, 1.0, 1.0), sheen=1.0, sheen_roughness=0.0,
                 diffuse_roughness=1.0),
        Material(path="/sheen1", diffuse_color=(1.0, 1.0, 1.0), sheen=1.0, sheen_roughness=1.0, clearcoat=1.0,
                 coat_color=(0.3, 0.6, 0.9), coat_ior=3.0, diffuse_roughness=1e-4),
    ]
    for k, m in enumerate(extras):
        mats.append(m)
        shapes.append((SPHERE, translate(2.2 * k - 3.3, 3.3, 0.0), (1.0,), len(mats) - 1))
    cam = camera(eye=(0, 0, 30), target=(0, 0, 0), h_ap=6.0)
    return make_scene(shapes=shapes, materials=tuple(mats), lights=[dome(1.0)], cameras=[cam])


@pytest.mark.parametrize("integrator", ["whitted", "path", "reference"])
def test_lobe_grid_is_finite_and_never_brighter_than_the_furnace(integrator):
    film = render(lobe_grid_scene(), integrator=integrator, spp=8, max_depth=12, width=32, height=32)
    rgb = film.beauty[..., :3]
    if integrator == "path":
        # NEE + MIS: one sample's contribution may exceed 1 (the expectation may not): the image mean
        assert rgb.mean() <= 1.0 + 5e-3, rgb.mean()
        assert rgb.max() <= 2.0, rgb.max()
    else:
        # BSDF sampling (and Whitted's splits) only: every lobe's weight is <= 1, so no pixel exceeds the dome
        assert rgb.max() <= 1.0 + 1e-3, rgb.max()
