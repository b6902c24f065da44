"""Hard cases of the line lights, dome portals and light/shadow links.

* A line light lying in the floor's plane, on its axis extension and through the floor:
  finite, non-negative images for raycast and path, the same for 1 and 2 threads
  (``helpers.render`` checks both).
* A dome whose only portal is edge-on to the floor, or behind it: finite, and the floor
  (seen from the portal's back side, which NEE never samples) still gets the dome by BSDF
  sampling: not black.
* Rect, disk and cylinder lights scaled beyond float32 areas: finite, the raycast preview capped at pi L.
* Bad input loads with one warning each and no traceback: a zero-length line, a zero-size
  portal, a portals target that is no PortalLight, a link naming a missing prim.
"""

from __future__ import annotations

import numpy as np
import pytest
from scene_builders import camera, make_scene, quad_prototype, translate

from warp_rt.core.scene import Light, LightKind, Material, Projection

from .helpers import render

MAT = Material(diffuse_color=(0.5, 0.5, 0.5), specular_color=(0.0, 0.0, 0.0), use_specular_workflow=1)
INTEGRATORS = ("raycast", "path")


def _floor_scene(lights):
    cam = camera(eye=(0, 0, 10), h_ap=80.0, projection=Projection.ORTHOGRAPHIC)
    return make_scene(prototypes=[quad_prototype(20.0)], placements=[(0, np.eye(4))], cameras=[cam],
                      lights=lights, materials=(MAT,))


LINE_CASES = {
    "in_plane": translate(0.0, 0.0, 0.0),  # the segment lies on the floor (z = 0), along X
    "vertical_through": np.array([[0, 0, 1, 0], [0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1]], float),  # axis Z
    "above": translate(0.3, 0.2, 1e-6),
}


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("case", sorted(LINE_CASES))
def test_degenerate_line_light_is_finite(case, integrator):
    light = Light("/Line", LightKind.LINE, LINE_CASES[case], (5.0,) * 3, length=3.0)
    film = render(_floor_scene([light]), integrator=integrator, spp=2, max_depth=2)
    assert np.all(np.isfinite(film.beauty)) and film.beauty.min() >= 0.0


@pytest.mark.parametrize("behind", [False, True])
def test_dome_through_an_edge_on_or_back_facing_portal(behind):
    # portal plane x = 0 (local -Z -> world +X when rotated), or facing away from the floor (+Z side)
    m = np.array([[0, 0, 1, 0], [0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1]], float) if not behind else translate(0, 0, -1)
    dome = Light("/Dome", LightKind.DOME, np.eye(4), (1.0,) * 3, portals=((m, 2.0, 2.0),))
    film = render(_floor_scene([dome]), integrator="path", spp=4, max_depth=2)
    rgb = film.beauty[..., :3]
    assert np.all(np.isfinite(rgb)) and rgb.min() >= 0.0
    assert rgb.mean() > 0.05  # BSDF sampling still finds the dome (MIS weight 1 where portals have pdf 0)


SCALES = {"one_axis_2e19": (2e19, 1.0, 1.0), "two_axes_3e19": (1.0, 3e19, 3e19), "1e-20_by_1e20": (1e-20, 1e20, 1.0)}
AREA_KINDS = {LightKind.RECT: dict(width=2.0, height=1.0), LightKind.DISK: dict(radius=0.5),
              LightKind.CYLINDER: dict(radius=0.5, length=2.0)}


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("scale", sorted(SCALES))
@pytest.mark.parametrize("kind", sorted(AREA_KINDS, key=int), ids=lambda k: k.name.lower())
def test_area_light_scaled_beyond_float32_areas_is_finite(kind, scale, integrator):
    """A rect, disk or cylinder light scaled by 1e19-1e20 along an axis: its world area overflows float32
    (the squares of its axes did too).  Raycast's far-field preview was inf or NaN on every pixel; it is
    now capped at pi L (no emitter seen from one side delivers more): floor radiance <= albedo * L."""
    m = np.diag([*SCALES[scale], 1.0])
    m[2, 3] = 3.0
    light = Light("/Big", kind, m, (5.0,) * 3, **AREA_KINDS[kind])
    film = render(_floor_scene([light]), integrator=integrator, spp=2, max_depth=2)
    rgb = film.beauty[..., :3]
    assert np.all(np.isfinite(rgb)) and rgb.min() >= 0.0
    if integrator == "raycast":
        assert rgb.max() <= 0.5 * 5.0 * (1.0 + 1e-5)


def _stage(tmp_path, author):
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(tmp_path / "bad.usda"))
    UsdGeom.Sphere.Define(stage, "/World/Ball")
    author(stage)
    stage.Save()
    return str(tmp_path / "bad.usda")


def _zero_line(stage):
    from pxr import UsdLux

    c = UsdLux.CylinderLight.Define(stage, "/World/L")
    c.CreateTreatAsLineAttr(True)
    c.CreateLengthAttr(0.0)


def _zero_portal(stage):
    from pxr import UsdLux

    p = UsdLux.PortalLight.Define(stage, "/World/P")
    p.CreateWidthAttr(0.0)
    UsdLux.DomeLight.Define(stage, "/World/Sky").GetPortalsRel().AddTarget(p.GetPath())


def _portal_not_a_portal(stage):
    from pxr import UsdLux

    UsdLux.DomeLight.Define(stage, "/World/Sky").GetPortalsRel().AddTarget("/World/Ball")


def _link_to_nothing(stage):
    from pxr import UsdLux

    light = UsdLux.SphereLight.Define(stage, "/World/L")
    link = UsdLux.LightAPI(light.GetPrim()).GetLightLinkCollectionAPI()
    link.CreateIncludeRootAttr(False)
    link.GetIncludesRel().AddTarget("/World/Missing")


BAD = {
    "zero_line": (_zero_line, "light with zero emitting area (skipped)"),
    "zero_portal": (_zero_portal, "PortalLight with zero area (ignored)"),
    "portal_not_a_portal": (_portal_not_a_portal, "DomeLight portals target that is no PortalLight (ignored)"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_light_kind_input_warns_once(tmp_path, case):
    import warp_rt

    author, reason = BAD[case]
    scene = warp_rt.load_stage(_stage(tmp_path, author))
    assert reason in scene.warnings.entries
    assert len(scene.warnings.entries[reason]) == 1


def test_light_link_naming_a_missing_prim_lights_nothing(tmp_path):
    import warp_rt

    scene = warp_rt.load_stage(_stage(tmp_path, _link_to_nothing))
    light = next(l for l in scene.lights if l.path == "/World/L")
    assert light.unlit_instances == frozenset(scene.instance_paths)  # includeRoot false, includes nothing real
