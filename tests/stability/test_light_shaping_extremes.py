"""Light shaping hard cases: cone angle 0 and 180, softness 0 and 1, a huge focus, IES at its range ends.

No NaN/Inf/negative radiance in any integrator, the same image for 1 and 2 threads, and
the known limits: a cone of 0 deg lights nothing off-axis (the floor stays black but for a
pixel centre exactly on the axis), a cone of 180 deg with softness 0 equals the unshaped
light, and a huge focus with a black tint leaves only the on-axis direction.
"""

from __future__ import annotations

import numpy as np
import pytest
from scene_builders import camera, make_scene, quad_prototype, translate

from warp_rt.core.scene import Light, LightKind, LightShaping, Material, Projection

from .helpers import render

MAT = Material(diffuse_color=(0.5, 0.5, 0.5), specular_color=(0.0, 0.0, 0.0), use_specular_workflow=1)
INTEGRATORS = ("raycast", "path")  # whitted shares the sampler's shaping code (exact-profile checks: test_light_shaping)

CASES = {
    "cone0": LightShaping(cone_angle=0.0),
    "cone0_soft": LightShaping(cone_angle=0.0, cone_softness=1.0),
    "cone180_soft1": LightShaping(cone_angle=180.0, cone_softness=1.0),
    "huge_focus": LightShaping(cone_angle=180.0, focus=1.0e30, focus_tint=(0.0, 0.0, 0.0)),
    "huge_focus_tint": LightShaping(cone_angle=90.0, cone_softness=1.0, focus=3.0e38, focus_tint=(0.3, 1.0, 2.0)),
    "ies_edges": LightShaping(cone_angle=180.0, ies_candela=np.array([[1.0, 0.0]]), ies_vertical=np.array([0.0, 0.0]),
                              ies_horizontal=np.array([0.0]), ies_angle_scale=-1e-30),
}


def scene(shaping):
    light = Light("/Spot", LightKind.POINT, translate(0.3, 0.0, 2.0), (10.0,) * 3, shaping=shaping)
    cam = camera(eye=(0, 0, 10), h_ap=80.0, projection=Projection.ORTHOGRAPHIC)
    return make_scene(prototypes=[quad_prototype(100.0)], placements=[(0, np.eye(4))], cameras=[cam],
                      lights=[light], materials=(MAT,))


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("case", sorted(CASES))
def test_extreme_shaping_is_finite(case, integrator):
    film = render(scene(CASES[case]), integrator=integrator, spp=2, max_depth=3)
    rgb = film.beauty[..., :3]
    if case.startswith("cone0") or case == "huge_focus":
        assert rgb.max() == 0.0  # no pixel centre lies exactly on the axis (x = 0.3 is between centres)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_cone_180_hard_is_the_unshaped_light(integrator):
    a = render(scene(LightShaping(cone_angle=180.0)), integrator=integrator, spp=2, max_depth=3, check_threads=False)
    b = render(scene(None), integrator=integrator, spp=2, max_depth=3, check_threads=False)
    np.testing.assert_allclose(a.beauty, b.beauty, rtol=1e-6, atol=1e-9)
