"""PortalLight: a closed room lit by a constant DomeLight through one window.

With the window's PortalLight in the dome's ``portals``, next-event estimation aims at the
window (warp_rt.rendering.lights.dome.portal_sample); without it the dome is sampled over the whole
sphere and most shadow rays hit the walls.  Both are unbiased: the image means agree
within their standard errors (the portal-less render with 4x the samples), and the
variance per sample is far lower with the portal.
"""

from __future__ import annotations

import math

import numpy as np

import warp_rt
from warp_rt.core.settings import RenderSettings

W, H = 32, 24
SPP_PORTAL, SPP_PLAIN = 16, 64


def _room(tmp_path, name: str, with_portal: bool) -> str:
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

    path = tmp_path / f"{name}.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.Xform.Define(stage, "/World")
    # a 4 x 3 x 4 room; the +X wall has a window y in [1, 2], z in [-0.75, 0.75]
    quads = [
        [(-2, 0, -2), (2, 0, -2), (2, 0, 2), (-2, 0, 2)],  # floor
        [(-2, 3, -2), (-2, 3, 2), (2, 3, 2), (2, 3, -2)],  # ceiling
        [(-2, 0, -2), (-2, 0, 2), (-2, 3, 2), (-2, 3, -2)],  # -X wall
        [(-2, 0, -2), (-2, 3, -2), (2, 3, -2), (2, 0, -2)],  # -Z wall
        [(-2, 0, 2), (2, 0, 2), (2, 3, 2), (-2, 3, 2)],  # +Z wall
        # +X wall around the window
        [(2, 0, -2), (2, 3, -2), (2, 3, -0.75), (2, 0, -0.75)],
        [(2, 0, 0.75), (2, 3, 0.75), (2, 3, 2), (2, 0, 2)],
        [(2, 0, -0.75), (2, 1, -0.75), (2, 1, 0.75), (2, 0, 0.75)],
        [(2, 2, -0.75), (2, 3, -0.75), (2, 3, 0.75), (2, 2, 0.75)],
    ]
    mesh = UsdGeom.Mesh.Define(stage, "/World/Room")
    mesh.CreatePointsAttr([p for q in quads for p in q])
    mesh.CreateFaceVertexCountsAttr([4] * len(quads))
    mesh.CreateFaceVertexIndicesAttr(list(range(4 * len(quads))))
    mesh.CreateSubdivisionSchemeAttr("none")
    mesh.CreateDoubleSidedAttr(True)
    dome = UsdLux.DomeLight.Define(stage, "/World/Sky")
    dome.CreateIntensityAttr(1.0)
    portal = UsdLux.PortalLight.Define(stage, "/World/Window")
    portal.CreateWidthAttr(1.5)  # local X -> world -Z
    portal.CreateHeightAttr(1.0)  # local Y -> world Y
    xf = UsdGeom.XformCommonAPI(portal)
    xf.SetTranslate(Gf.Vec3d(2.0, 1.5, 0.0))
    xf.SetRotate(Gf.Vec3f(0.0, 90.0, 0.0))  # local -Z (the direction light passes) -> world -X: into the room
    if with_portal:
        dome.GetPortalsRel().AddTarget(Sdf.Path("/World/Window"))
    cam = UsdGeom.Camera.Define(stage, "/World/Camera")
    cam.CreateFocalLengthAttr(18.0)
    m = Gf.Matrix4d().SetLookAt(Gf.Vec3d(-1.8, 2.6, 1.6), Gf.Vec3d(0.5, 0.0, -0.8), Gf.Vec3d(0, 1, 0)).GetInverse()
    cam.AddTransformOp().Set(m)
    stage.Save()
    return str(path)


def _render(path: str, spp: int):
    scene = warp_rt.load_stage(path)
    settings = RenderSettings(width=W, height=H, spp=spp, integrator="path", max_depth=2, seed=11,
                              aovs=("variance",)).validate()
    film = warp_rt.render(scene, settings)
    return scene, film.beauty[..., :3].mean(axis=2), film.aovs["variance"]


def test_portal_matches_the_plain_dome_with_lower_variance(warp_cpu, tmp_path):
    scene, portal_img, portal_var = _render(_room(tmp_path, "portal", True), SPP_PORTAL)
    dome = next(l for l in scene.lights if l.path == "/World/Sky")
    assert len(dome.portals) == 1
    assert warp_rt.rendering.features.compute_features(scene, RenderSettings(integrator="path")).dome_portals
    plain_scene, plain_img, plain_var = _render(_room(tmp_path, "plain", False), SPP_PLAIN)
    assert not warp_rt.rendering.features.compute_features(plain_scene, RenderSettings(integrator="path")).dome_portals
    n = portal_img.size
    se = math.sqrt(portal_var.sum() / n ** 2 + plain_var.sum() / n ** 2)  # standard error of the mean difference
    diff = float(portal_img.mean() - plain_img.mean())
    assert portal_img.mean() > 0.02  # the room is lit through the window
    assert abs(diff) < 4.0 * se + 1e-6, (portal_img.mean(), plain_img.mean(), se)
    # variance per sample (the AOV is the variance of each pixel's mean luminance); the median pixel,
    # since pixels that see the window's edge are dominated by pixel-jitter variance in both renders
    per_sample_portal = float(np.median(portal_var)) * SPP_PORTAL
    per_sample_plain = float(np.median(plain_var)) * SPP_PLAIN
    assert per_sample_plain > 0.0
    assert per_sample_portal < 0.05 * per_sample_plain, (per_sample_portal, per_sample_plain)  # measured: ~1e-3
