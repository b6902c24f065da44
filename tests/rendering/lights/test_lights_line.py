"""CylinderLight ``treatAsLine`` (warp_rt.rendering.lights.line): irradiance of a finite line source.

The line of length l along its local X emits, per element dx, the intensity
I_l sin(theta) dx (theta to the axis), so at a point p (normal n) at distance h from the
line, looking straight at it, E = I_l h^2 integral dx / (h^2 + x^2)^2 in closed form.
Checked: the next-event estimate through the integrators' light sampler (Monte Carlo,
3 sigma), the unshadowed ``irradiance`` raycast uses (closed form to 1e-5), a tilted
surface partly below the horizon against scipy quadrature, and that a thin cylinder and
its line have the same far-field power (toggling treatAsLine changes shadows, not power).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp
from scipy import integrate

from light_estimates import nee_weight
from scene_builders import make_scene
from warp_rt.rendering.device_scene import build_device_scene
from warp_rt.rendering.lights.upload import light_rows
from warp_rt.rendering.device.types import LightData, SceneData
from warp_rt.rendering.features import Features
from warp_rt.rendering.lights.registry import has_extent, is_delta_light, make_light_dispatch
from warp_rt.rendering.lights.sampler import make_light_sampler
from warp_rt.core.scene import Light, LightKind

DEVICE = "cpu"
N = 20_000
I_L = 3.0  # intensity per unit length, broadside

_, _sample_li, _, _, _ = make_light_sampler(Features(lights=True, soft_shadows=True, shadows=True))
_irradiance_row = make_light_dispatch().irradiance_row


@wp.kernel(enable_backward=False)
def nee_kernel(scene: SceneData, p: wp.vec3, n: wp.vec3, u: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    """Per-sample NEE estimate of the unshadowed irradiance (red channel)."""
    i = wp.tid()
    s = _sample_li(scene, p, u[i][0], u[i][1], u[i][2], 0.0)
    out[i] = s.li[0] * nee_weight(s, n)


@wp.kernel(enable_backward=False)
def irradiance_kernel(light: LightData, p: wp.array(dtype=wp.vec3), n: wp.array(dtype=wp.vec3),
                      out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = _irradiance_row(light, p[i], n[i])[0]


def line_light(length: float, m: np.ndarray | None = None) -> Light:
    m = np.eye(4) if m is None else m
    return Light("/Line", LightKind.LINE, m, (I_L, I_L, I_L), length=length)


def closed_form_perpendicular(h: float, x1: float, x2: float) -> float:
    """E at distance h from the line, normal toward it, the segment at abscissae [x1, x2] from the foot."""
    def prim(x: float) -> float:
        return x / (2 * h * h * (h * h + x * x)) + math.atan(x / h) / (2 * h ** 3)
    return I_L * h * h * (prim(x2) - prim(x1))


def quadrature(light: Light, p: np.ndarray, n: np.ndarray) -> float:
    """E by adaptive quadrature of dE = I_l sin(theta) max(cos, 0) / d^2 dx over the world segment."""
    m = light.object_to_world
    axis = m[:3, 0] * light.length
    e = axis / np.linalg.norm(axis)

    def de(t: float) -> float:
        r = m[:3, 3] + axis * (t - 0.5) - p
        d = np.linalg.norm(r)
        return np.linalg.norm(np.cross(r / d, e)) * max(float(n @ r) / d, 0.0) / (d * d)

    val, _ = integrate.quad(de, 0.0, 1.0, limit=200, epsabs=1e-12, epsrel=1e-10)
    return I_L * val * np.linalg.norm(axis)


def nee_estimate(light: Light, p, n, seed: int = 5) -> tuple[float, float]:
    dev = build_device_scene(make_scene(lights=[light]), DEVICE)
    u = wp.array(np.random.default_rng(seed).random((N, 3), dtype=np.float32), dtype=wp.vec3, device=DEVICE)
    out = wp.zeros(N, float, device=DEVICE)
    wp.launch(nee_kernel, dim=N, inputs=[dev.data, wp.vec3(*p), wp.vec3(*n), u, out], device=DEVICE)
    f = out.numpy().astype(np.float64)
    return float(f.mean()), float(f.std() / math.sqrt(N))


def device_irradiance(light: Light, ps: np.ndarray, ns: np.ndarray) -> np.ndarray:
    row = light_rows(make_scene(lights=[light]))[0]
    out = wp.zeros(len(ps), float, device=DEVICE)
    wp.launch(irradiance_kernel, dim=len(ps), device=DEVICE,
              inputs=[row, wp.array(ps.astype(np.float32), dtype=wp.vec3, device=DEVICE),
                      wp.array(ns.astype(np.float32), dtype=wp.vec3, device=DEVICE), out])
    return out.numpy().astype(np.float64)


def test_line_is_delta_with_soft_shadows():
    light = line_light(2.0)
    assert is_delta_light(light) and has_extent(light)  # never hit by rays, still soft shadows


@pytest.mark.parametrize("foot", [0.0, 0.7, 1.6])  # the foot of the perpendicular: centre, inside, beyond the end
def test_line_irradiance_closed_form(warp_cpu, foot):
    length, h = 2.0, 0.8
    light = line_light(length)  # along world X, centred at the origin
    p = np.array([foot, -h, 0.0])
    n = np.array([0.0, 1.0, 0.0])  # facing the line
    expected = closed_form_perpendicular(h, -0.5 * length - foot, 0.5 * length - foot)
    mean, sigma = nee_estimate(light, p, n)
    assert abs(mean - expected) < 3.0 * sigma + 1e-6 * expected, (mean, sigma, expected)
    assert sigma < 0.05 * expected  # the estimate is informative
    np.testing.assert_allclose(device_irradiance(light, p[None], n[None]), expected, rtol=1e-5)
    np.testing.assert_allclose(quadrature(light, p, n), expected, rtol=1e-7)  # the test's own integrator


def test_line_irradiance_tilted_and_clipped_by_horizon(warp_cpu):
    """A rotated, translated line over a tilted surface that sees only part of it."""
    c, s = math.cos(0.6), math.sin(0.6)
    m = np.eye(4)
    m[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1.5, 1.5, 1.5])  # scale 1.5
    m[:3, 3] = (0.3, 1.1, -0.4)
    light = line_light(1.6, m)
    ps = np.array([[0.0, 0.0, 0.0], [1.0, 0.2, 0.5], [-0.7, 0.4, -0.2]])
    ns = np.array([[0.7, 0.5, 0.0], [-0.9, 0.3, 0.2], [0.95, 0.1, 0.0]])
    ns /= np.linalg.norm(ns, axis=1, keepdims=True)
    expected = np.array([quadrature(light, p, n) for p, n in zip(ps, ns)])
    assert np.all(expected > 0.0)
    np.testing.assert_allclose(device_irradiance(light, ps, ns), expected, rtol=2e-5)
    mean, sigma = nee_estimate(light, ps[1], ns[1], seed=9)
    assert abs(mean - expected[1]) < 3.0 * sigma, (mean, sigma, expected[1])


def test_thin_cylinder_matches_its_line(warp_cpu):
    """A cylinder of radius r, radiance L and the line of I_l = 2 r L: the same irradiance far away."""
    r, length, radiance = 0.01, 2.0, I_L / (2 * 0.01)
    cyl = Light("/Cyl", LightKind.CYLINDER, np.eye(4), (radiance,) * 3, radius=r, length=length)
    p, n = np.array([0.4, -1.0, 0.0]), np.array([0.0, 1.0, 0.0])
    expected = closed_form_perpendicular(1.0, -1.0 - 0.4, 1.0 - 0.4)
    mean, sigma = nee_estimate(cyl, p, n, seed=2)
    assert abs(mean - expected) < 3.0 * sigma + 2e-3 * expected, (mean, sigma, expected)  # r / h = 1 %
