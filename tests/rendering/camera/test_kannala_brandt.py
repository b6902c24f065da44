"""kannalaBrandtK3 (issue 13 item 5): projection vs OpenCV's fisheye (KB with 4 coefficients), device inverse."""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from warp_rt.core.kannala_brandt import opencv_fisheye_d
from warp_rt.core.lens import LensDistortion, LensModel, project, unproject
from warp_rt.rendering.camera.device.kannala_brandt import kb3_direction
from warp_rt.core.errors import StageError

LENS = LensDistortion(LensModel.KANNALA_BRANDT_K3, fx=300.0, fy=300.0, cx=319.3, cy=241.7, image_size=(640, 480),
                      coeffs=(300.0, -12.0, 1.5, -0.08), max_fov=200.0)


def read_kannala_brandt_k3(prim, time, path):
    from warp_rt.core.scene import WarningLog
    from warp_rt.usd.lens import read_lens

    return read_lens(prim, time, WarningLog())


@wp.kernel
def _directions(k: wp.vec4, cx: float, cy: float, max_theta: float, uv: wp.array(dtype=wp.vec2),
                out: wp.array(dtype=wp.vec4)):
    i = wp.tid()
    out[i] = kb3_direction(k, cx, cy, max_theta, uv[i][0], uv[i][1])


def test_projection_matches_opencv_fisheye():
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-2, 2, 200), rng.uniform(-1.5, 1.5, 200), rng.uniform(0.5, 4, 200)])
    ours = project(LENS, pts)
    ref, _ = cv2.fisheye.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), LENS.K,
                                       opencv_fisheye_d(LENS.coeffs))
    assert np.abs(ours - ref.reshape(-1, 2)).max() < 1e-6


def test_device_inverse_round_trips_beyond_90_degrees():
    rng = np.random.default_rng(4)
    theta = rng.uniform(0.0, math.radians(99.0), 300)  # up to a 198 degree field of view
    phi = rng.uniform(0, 2 * math.pi, 300)
    d = np.column_stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
    uv = project(LENS, d)
    out = wp.zeros(len(uv), dtype=wp.vec4, device="cpu")
    wp.launch(_directions, dim=len(uv), inputs=[wp.vec4(*LENS.coeffs), LENS.cx, LENS.cy, math.radians(100.0),
                                                wp.array(uv.astype(np.float32), dtype=wp.vec2), out], device="cpu")
    got = out.numpy()
    assert np.all(got[:, 3] == 1.0)
    back = project(LENS, got[:, :3].astype(np.float64))  # float32 directions land within 0.05 px
    assert np.abs(back - uv).max() < 0.05
    host, valid = unproject(LENS, uv[:, 0], uv[:, 1])
    assert valid.all() and np.abs(host - d).max() < 1e-9
    # beyond maxFov / 2: invalid
    far = project(LENS, np.array([[math.sin(math.radians(101)), 0.0, math.cos(math.radians(101))]]))
    assert not unproject(LENS, far[:, 0], far[:, 1])[1][0]


def test_scaled_lens_keeps_the_projection_in_pixel_edges():
    half = LENS.scaled(320, 240)
    p = np.array([[0.3, -0.2, 1.0]])
    assert np.allclose((project(half, p) + 0.5) * 2.0, project(LENS, p) + 0.5)


def test_usd_attributes_and_bad_values(tmp_path):
    from pxr import Gf, Sdf, Usd, UsdGeom

    stage = Usd.Stage.CreateInMemory()
    prim = UsdGeom.Camera.Define(stage, "/cam").GetPrim()
    prim.CreateAttribute("omni:lensdistortion:model", Sdf.ValueTypeNames.Token).Set("kannalaBrandtK3")
    for i, v in enumerate(LENS.coeffs):
        prim.CreateAttribute(f"omni:lensdistortion:kannalaBrandtK3:k{i}", Sdf.ValueTypeNames.Float).Set(v)
    prim.CreateAttribute("omni:lensdistortion:kannalaBrandtK3:opticalCenter", Sdf.ValueTypeNames.Float2).Set(
        Gf.Vec2f(LENS.cx, LENS.cy))
    prim.CreateAttribute("omni:lensdistortion:kannalaBrandtK3:nominalWidth", Sdf.ValueTypeNames.Float).Set(640)
    prim.CreateAttribute("omni:lensdistortion:kannalaBrandtK3:nominalHeight", Sdf.ValueTypeNames.Float).Set(480)
    prim.CreateAttribute("omni:lensdistortion:kannalaBrandtK3:maxFov", Sdf.ValueTypeNames.Float).Set(200)
    lens = read_kannala_brandt_k3(prim, Usd.TimeCode.Default(), "/cam")
    assert lens.model == LensModel.KANNALA_BRANDT_K3 and lens.token == "kannalaBrandtK3"
    assert np.allclose(lens.coeffs, LENS.coeffs, rtol=1e-6) and abs(lens.cx - LENS.cx) < 1e-4
    assert lens.image_size == (640, 480) and lens.fx == lens.fy == lens.coeffs[0] and lens.max_fov == 200.0
    prim.GetAttribute("omni:lensdistortion:kannalaBrandtK3:k0").Set(0.0)
    with pytest.raises(StageError, match="k0"):
        read_kannala_brandt_k3(prim, Usd.TimeCode.Default(), "/cam")
    prim.GetAttribute("omni:lensdistortion:kannalaBrandtK3:k0").Set(float("nan"))
    with pytest.raises(StageError, match="NaN"):
        read_kannala_brandt_k3(prim, Usd.TimeCode.Default(), "/cam")
