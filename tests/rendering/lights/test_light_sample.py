"""Light sampling (warp_rt.rendering.lights: each kind's module through the generated dispatch): Monte Carlo irradiance vs closed forms,
pdf consistency and normalisation, emitter selection by power, distant and point lights.

Every light is built through ``upload.emitters.light_rows`` from a ``scene.Light`` with a rotated,
scaled frame, so the world conventions of the builder are exercised too.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from light_estimates import nee_weight
from scene_builders import make_scene
from warp_rt.rendering.device.types import LightData, SceneData
from warp_rt.rendering.features import Features
from warp_rt.rendering.lights.emissive_triangles import (
    emitter_irradiance_unshadowed,
    emitter_pdf,
    emitter_row,
    emitter_select_prob,
    find_emitter,
    sample_emitter,
)
from warp_rt.rendering.lights.hits import make_lights_met
from warp_rt.rendering.lights.rect import MIN_SPHERICAL_RECT_SOLID_ANGLE
from warp_rt.rendering.lights.registry import make_light_dispatch
from warp_rt.core.scene import Light, LightKind, Material, MeshPrototype
from warp_rt.rendering.device_scene import build_device_scene
from warp_rt.rendering.lights.upload import light_rows

N = 20_000
DEVICE = "cpu"
T_FAR = 1.0e30
T_FAR32 = float(np.float32(T_FAR))  # what a float32 kernel returns for T_FAR

# the one generated per-kind dispatch every integrator uses (on bare light rows here)
_LIGHTS = make_light_dispatch()
sample_light = _LIGHTS.sample_row
light_pdf = _LIGHTS.pdf_row
light_intersect = _LIGHTS.intersect_row
light_irradiance_unshadowed = _LIGHTS.irradiance_row
lights_met = make_lights_met(Features(lights=True))

# ---------------------------------------------------------------------------
# Kernels
# ---------------------------------------------------------------------------


@wp.kernel(enable_backward=False)
def sample_kernel(
    light: LightData,
    p: wp.vec3,
    u: wp.array(dtype=wp.vec2),
    wi: wp.array(dtype=wp.vec3),
    dist: wp.array(dtype=float),
    li: wp.array(dtype=wp.vec3),
    pdf: wp.array(dtype=float),
    p_light: wp.array(dtype=wp.vec3),
    n_light: wp.array(dtype=wp.vec3),
    pdf_back: wp.array(dtype=float),
    hit: wp.array(dtype=wp.vec4),
):
    i = wp.tid()
    s = sample_light(light, p, u[i][0], u[i][1])
    wi[i] = s.wi
    dist[i] = s.dist
    li[i] = s.li
    pdf[i] = s.pdf
    p_light[i] = s.p_light
    n_light[i] = s.n_light
    pdf_back[i] = light_pdf(light, p, s.wi)
    h = light_intersect(light, p, s.wi, T_FAR)
    hit[i] = wp.vec4(h.t, h.le[0], h.le[1], h.le[2])


@wp.kernel(enable_backward=False)
def pdf_kernel(light: LightData, p: wp.vec3, wi: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = light_pdf(light, p, wi[i])


@wp.kernel(enable_backward=False)
def light_irradiance_kernel(light: LightData, p: wp.vec3, n: wp.vec3, out: wp.array(dtype=wp.vec3)):
    out[0] = light_irradiance_unshadowed(light, p, n)


@wp.kernel(enable_backward=False)
def emitter_kernel(
    scene: SceneData,
    p: wp.vec3,
    u: wp.array(dtype=wp.vec3),
    index: wp.array(dtype=int),
    wi: wp.array(dtype=wp.vec3),
    dist: wp.array(dtype=float),
    li: wp.array(dtype=wp.vec3),
    pdf: wp.array(dtype=float),
    pdf_back: wp.array(dtype=float),
):
    i = wp.tid()
    k = find_emitter(scene, u[i][0])
    s = sample_emitter(scene, p, u[i][0], u[i][1], u[i][2])
    index[i] = k
    wi[i] = s.wi
    dist[i] = s.dist
    li[i] = s.li
    pdf[i] = s.pdf
    pdf_back[i] = emitter_pdf(scene, k, p, s.wi, s.dist)


@wp.kernel(enable_backward=False)
def emitter_table_kernel(scene: SceneData, p: wp.vec3, n: wp.vec3, prob: wp.array(dtype=float),
                         irradiance: wp.array(dtype=wp.vec3)):
    """Selection probability per emitter row and the exact irradiance summed over rows."""
    e = wp.vec3(0.0, 0.0, 0.0)
    for i in range(scene.light.num_emitters):
        prob[i] = emitter_select_prob(scene, i)
        e = e + emitter_irradiance_unshadowed(scene.light.emitters[i], p, n)
    irradiance[0] = e


@wp.kernel(enable_backward=False)
def emitter_row_kernel(scene: SceneData, obj: wp.array(dtype=int), face: wp.array(dtype=int),
                       row: wp.array(dtype=int), v0: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    r = emitter_row(scene, obj[i], face[i])
    row[i] = r
    if r >= 0:
        v0[i] = scene.light.emitters[r].v0


def make_any_light_kernel():
    """NEE estimates of unshadowed irradiance through warp_rt.rendering.lights.sampler (the integrators' light choice)."""
    from warp_rt.rendering.lights.sampler import make_light_sampler

    _, sample_li, _, _, _ = make_light_sampler(Features(lights=True, emission=True))

    @wp.kernel(enable_backward=False)
    def any_light_kernel(
        scene: SceneData,
        p: wp.vec3,
        n: wp.vec3,
        u: wp.array(dtype=wp.vec3),
        contrib: wp.array(dtype=wp.vec3),
        choice: wp.array(dtype=float),
    ):
        """Per-sample estimate li cos / (pdf * choice) (delta: li cos / choice)."""
        i = wp.tid()
        s = sample_li(scene, p, u[i][0], u[i][1], u[i][2], 0.0)
        contrib[i] = s.li * nee_weight(s, n)
        choice[i] = s.choice

    return any_light_kernel


@wp.kernel(enable_backward=False)
def lights_met_kernel(scene: SceneData, o: wp.vec3, d: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.vec3)):
    """The radiance of the UsdLux lights a BSDF ray meets (warp_rt.rendering.lights.hits, as path/whitted use it)."""
    i = wp.tid()
    out[i] = lights_met(scene, o, d[i], T_FAR, o, 0.0, -1, 0.0)


# ---------------------------------------------------------------------------
# Host helpers
# ---------------------------------------------------------------------------


def rotation(axis, angle: float) -> np.ndarray:
    """Rodrigues rotation matrix about ``axis`` by ``angle`` radians."""
    a = np.asarray(axis, np.float64)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


R_TEST = rotation((0.3, -0.5, 0.8), 0.9)  # an arbitrary orientation for light frames


def xform(rot=np.eye(3), scale=1.0, t=(0.0, 0.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = np.asarray(rot) @ np.diag(np.broadcast_to(np.asarray(scale, np.float64), (3,)))
    m[:3, 3] = t
    return m


def light_row(kind: LightKind, m: np.ndarray, radiance=(1.0, 1.0, 1.0), **sizes) -> LightData:
    """A LightData row built by the device builder from a scene.Light."""
    light = Light("/L", kind, m, tuple(float(x) for x in radiance), **sizes)
    return light_rows(make_scene(lights=[light]))[0]


def uniforms(n: int, dim: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).random((n, dim), dtype=np.float32)


def run_samples(light: LightData, p, n: int = N, seed: int = 1) -> dict:
    u = wp.array(uniforms(n, 2, seed), dtype=wp.vec2, device=DEVICE)
    out = {
        "wi": wp.zeros(n, wp.vec3, device=DEVICE),
        "dist": wp.zeros(n, float, device=DEVICE),
        "li": wp.zeros(n, wp.vec3, device=DEVICE),
        "pdf": wp.zeros(n, float, device=DEVICE),
        "p_light": wp.zeros(n, wp.vec3, device=DEVICE),
        "n_light": wp.zeros(n, wp.vec3, device=DEVICE),
        "pdf_back": wp.zeros(n, float, device=DEVICE),
        "hit": wp.zeros(n, wp.vec4, device=DEVICE),
    }
    wp.launch(sample_kernel, dim=n, inputs=[light, wp.vec3(*p), u] + list(out.values()), device=DEVICE)
    return {k: v.numpy().astype(np.float64) for k, v in out.items()}


def irradiance_estimate(s: dict, n) -> tuple[float, float]:
    """(mean, standard error) of li_r * max(cos, 0) / pdf; delta samples (pdf 0) count li_r * cos."""
    cos = np.maximum(s["wi"] @ np.asarray(n, np.float64), 0.0)
    pdf = s["pdf"]
    w = np.where(pdf > 0, cos / np.where(pdf > 0, pdf, 1.0), cos)
    f = s["li"][:, 0] * w
    return float(f.mean()), float(f.std() / math.sqrt(len(f)))


def assert_within_3_sigma(mean: float, sigma: float, expected: float, floor_rel: float = 1e-4) -> None:
    """|mean - expected| < 3 sigma, with a float32 rounding floor for near-zero-variance estimators."""
    tol = max(3.0 * sigma, floor_rel * abs(expected))
    assert abs(mean - expected) < tol, f"estimate {mean:.6g} vs expected {expected:.6g} (3 sigma = {3 * sigma:.3g})"


def corner_form_factor(a: float, b: float, h: float) -> float:
    """Point-to-parallel-rectangle form factor, the point under a corner of an a x b rectangle at height h."""
    x, y = a / h, b / h
    return (x / math.sqrt(1 + x * x) * math.atan(y / math.sqrt(1 + x * x))
            + y / math.sqrt(1 + y * y) * math.atan(x / math.sqrt(1 + y * y))) / (2 * math.pi)


def polygon_irradiance(corners: np.ndarray, p, n, radiance: float) -> float:
    """Lambert's formula for a Lambertian polygon wholly above the horizon of (p, n), in float64."""
    v = np.asarray(corners, np.float64) - np.asarray(p, np.float64)
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    total = 0.0
    for i in range(len(v)):
        a, b = v[i], v[(i + 1) % len(v)]
        c = np.cross(a, b)
        total += math.atan2(np.linalg.norm(c), a @ b) * (np.asarray(n) @ c) / np.linalg.norm(c)
    return 0.5 * radiance * abs(total)


def rect_corners(m: np.ndarray, width: float, height: float) -> np.ndarray:
    ax, ay, c = m[:3, 0], m[:3, 1], m[:3, 3]
    return np.array([c + sx * 0.5 * width * ax + sy * 0.5 * height * ay
                     for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


def numpy_rect_solid_angle(m: np.ndarray, width: float, height: float, p) -> float:
    c = rect_corners(m, width, height) - np.asarray(p)

    def tri(a, b, d):
        la, lb, ld = (np.linalg.norm(x) for x in (a, b, d))
        num = abs(a @ np.cross(b, d))
        return 2 * math.atan2(num, la * lb * ld + (a @ b) * ld + (a @ d) * lb + (b @ d) * la)

    return tri(c[0], c[1], c[2]) + tri(c[0], c[2], c[3])


def cylinder_irradiance_numpy(m: np.ndarray, radius: float, length: float, radiance: float, p, n,
                              nx: int = 600, nphi: int = 1200) -> float:
    """Brute-force midpoint-rule area integral of L cos_s cos_l / d^2 over the outward-facing side."""
    ax, ay, az, c = m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3]
    x = ((np.arange(nx) + 0.5) / nx - 0.5) * length
    phi = (np.arange(nphi) + 0.5) / nphi * 2 * np.pi
    xx, pp = np.meshgrid(x, phi, indexing="ij")
    cp, sp = np.cos(pp)[..., None], np.sin(pp)[..., None]
    q = c + xx[..., None] * ax + radius * (cp * ay + sp * az)
    tangent = radius * (-sp * ay + cp * az)
    cross = np.cross(np.broadcast_to(ax, tangent.shape), tangent)
    da = np.linalg.norm(cross, axis=-1) * (length / nx) * (2 * np.pi / nphi)
    normal = cross / np.linalg.norm(cross, axis=-1, keepdims=True)
    normal *= np.sign(np.sum(normal * (cp * ay + sp * az), axis=-1))[..., None]  # outward
    to = q - np.asarray(p)
    d2 = np.sum(to * to, axis=-1)
    w = to / np.sqrt(d2)[..., None]
    cos_l = np.maximum(-np.sum(normal * w, axis=-1), 0.0)
    cos_s = np.maximum(w @ np.asarray(n, np.float64), 0.0)
    return float(radiance * np.sum(cos_s * cos_l / d2 * da))


def unit(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


# ---------------------------------------------------------------------------
# Light configurations: (light row, shading point, bounding radius of the light for pdf integration)
# ---------------------------------------------------------------------------

L_RAD = 2.5  # radiance of the area lights in the tests


def config(name: str):
    if name == "sphere":
        m = xform(R_TEST, 2.0, (0.5, 3.0, -1.0))  # world radius 0.5 * 2 = 1
        return light_row(LightKind.SPHERE, m, (L_RAD,) * 3, radius=0.5), (0.5, 0.0, -1.0), 1.0
    if name == "sphere_far":  # world radius 1 at distance 1e4: 1 - cos(theta_max) = 5e-9, below float32's ulp of 1
        m = xform(R_TEST, 2.0, (0.5, 1.0e4, -1.0))
        return light_row(LightKind.SPHERE, m, (L_RAD,) * 3, radius=0.5), (0.5, 0.0, -1.0), 1.0
    if name == "sphere_inside":
        m = xform(R_TEST, 2.0, (0.5, 3.0, -1.0))
        return light_row(LightKind.SPHERE, m, (L_RAD,) * 3, radius=0.5), (0.5, 3.3, -0.8), None
    if name == "rect_near":
        m = xform(R_TEST, 1.5, (0.2, 0.1, 0.3))  # 3 x 1.5 world
        p = m[:3, 3] - 1.0 * m[:3, 2] / 1.5 + 0.4 * m[:3, 0] / 1.5  # 1 unit in front, off-centre
        return light_row(LightKind.RECT, m, (L_RAD,) * 3, width=2.0, height=1.0), p, 1.7
    if name == "rect_far":
        m = xform(R_TEST, 1.5, (0.2, 0.1, 0.3))
        p = m[:3, 3] - 100.0 * m[:3, 2] / 1.5
        return light_row(LightKind.RECT, m, (L_RAD,) * 3, width=2.0, height=1.0), p, 1.7
    if name == "rect_sheared":
        m = xform(R_TEST, 1.0, (0.0, 0.0, 2.0))
        m[:3, 1] += 0.5 * m[:3, 0]  # shear: a parallelogram, area sampling
        p = m[:3, 3] - 1.2 * m[:3, 2]
        return light_row(LightKind.RECT, m, (L_RAD,) * 3, width=2.0, height=1.0), p, 1.8
    if name == "disk":
        m = xform(R_TEST, 1.5, (1.0, -1.0, 0.5))  # world radius 0.6 * 1.5 = 0.9
        p = m[:3, 3] - 0.8 * m[:3, 2] / 1.5
        return light_row(LightKind.DISK, m, (L_RAD,) * 3, radius=0.6), p, 0.9
    if name == "cylinder":
        m = xform(R_TEST, (2.0, 1.5, 1.0), (0.0, 1.0, 0.0))  # elliptic section, length 1.5 * 2 = 3
        p = m[:3, 3] + 0.3 * m[:3, 0] / 2.0 + 1.2 * unit(m[:3, 1]) + 0.5 * unit(m[:3, 2])
        return light_row(LightKind.CYLINDER, m, (L_RAD,) * 3, radius=0.4, length=1.5), p, 1.7
    if name == "distant_cone":
        m = xform(R_TEST, 1.0, (5.0, 5.0, 5.0))
        return light_row(LightKind.DISTANT, m, (2.0,) * 3, angle=30.0), (0.0, 0.0, 0.0), None
    raise ValueError(name)


NON_DELTA = ["sphere", "sphere_far", "sphere_inside", "rect_near", "rect_far", "rect_sheared", "disk", "cylinder",
             "distant_cone"]


# ---------------------------------------------------------------------------
# Irradiance: Monte Carlo vs closed forms
# ---------------------------------------------------------------------------


def test_sphere_irradiance_matches_cap_formula(warp_cpu):
    """E = pi L sin^2(theta_max) cos(psi) for a sphere wholly above the horizon; also lights.py's value."""
    light, p, _ = config("sphere")
    centre = np.array([0.5, 3.0, -1.0])
    d = np.linalg.norm(centre - p)
    wc = (centre - p) / d
    n = rotation(np.cross(wc, (1.0, 0.0, 0.0)), math.radians(30.0)) @ wc  # tilted 30 deg from the centre
    sin2 = (1.0 / d) ** 2
    expected = math.pi * L_RAD * sin2 * math.cos(math.radians(30.0))
    mean, sigma = irradiance_estimate(run_samples(light, p), n)
    assert_within_3_sigma(mean, sigma, expected)
    ref = wp.zeros(1, wp.vec3, device=DEVICE)
    wp.launch(light_irradiance_kernel, dim=1, inputs=[light, wp.vec3(*p), wp.vec3(*n), ref], device=DEVICE)
    assert ref.numpy()[0, 0] == pytest.approx(expected, rel=1e-5)


def test_far_sphere_irradiance_keeps_float32_precision(warp_cpu):
    """A sphere subtending 1e-4 rad: E = pi L (r/d)^2 cos(psi), though 1 - cos_max = 5e-9 < float32 eps."""
    light, p, _ = config("sphere_far")
    n = unit((0.0, 1.0, 0.5))
    expected = math.pi * L_RAD * (1.0 / 1.0e4) ** 2 * n[1]
    mean, sigma = irradiance_estimate(run_samples(light, p), n)
    assert_within_3_sigma(mean, sigma, expected)


def test_sphere_irradiance_from_inside_is_pi_l(warp_cpu):
    light, p, _ = config("sphere_inside")
    n = unit((0.2, 1.0, -0.4))
    s = run_samples(light, p)
    assert np.all(s["pdf"] > 0) and np.all(s["li"][:, 0] == pytest.approx(L_RAD))
    mean, sigma = irradiance_estimate(s, n)
    assert_within_3_sigma(mean, sigma, math.pi * L_RAD)


def test_disk_on_axis_irradiance(warp_cpu):
    """pi L r^2 / (r^2 + h^2) on the axis of a disk facing the receiver (r, h in world units)."""
    light, p, _ = config("disk")
    r, h = 0.9, 0.8
    n = unit(R_TEST @ np.array([0.0, 0.0, 1.0]))  # facing the light: toward local +Z
    mean, sigma = irradiance_estimate(run_samples(light, p), n)
    assert_within_3_sigma(mean, sigma, math.pi * L_RAD * r * r / (r * r + h * h))


@pytest.mark.parametrize("name, spherical", [("rect_near", True), ("rect_far", False)])
def test_rect_irradiance_matches_corner_form_factors(warp_cpu, name, spherical):
    """Four corner rectangles' form factors (Siegel & Howell), for both sampling techniques."""
    light, p, _ = config(name)
    m = xform(R_TEST, 1.5, (0.2, 0.1, 0.3))
    omega = numpy_rect_solid_angle(m, 2.0, 1.0, p)
    assert (omega >= MIN_SPHERICAL_RECT_SOLID_ANGLE) == spherical  # the case exercises the intended technique
    ex, ey, ez = unit(m[:3, 0]), unit(m[:3, 1]), unit(m[:3, 2])
    rel = np.asarray(p) - m[:3, 3]
    a, b, h = rel @ ex, rel @ ey, -(rel @ ez)
    w, hh = 3.0, 1.5
    f = sum(corner_form_factor(w / 2 + sa * a, hh / 2 + sb * b, h) for sa in (-1, 1) for sb in (-1, 1))
    s = run_samples(light, p)
    mean, sigma = irradiance_estimate(s, ez)
    assert_within_3_sigma(mean, sigma, math.pi * L_RAD * f)
    # a tilted receiver (still above the horizon) against Lambert's polygon formula
    n_tilt = unit(ez + 0.3 * ex - 0.2 * ey)
    mean, sigma = irradiance_estimate(s, n_tilt)
    assert_within_3_sigma(mean, sigma, polygon_irradiance(rect_corners(m, 2.0, 1.0), p, n_tilt, L_RAD))
    # uniform solid-angle sampling makes li / pdf the constant L * Omega
    ratio = s["li"][:, 0] / s["pdf"]
    assert ratio.mean() == pytest.approx(L_RAD * omega, rel=2e-3 if not spherical else 1e-4)
    if spherical:
        assert ratio.std() / ratio.mean() < 1e-3
    else:
        assert ratio.std() / ratio.mean() > 1e-5  # area sampling: d^2 / cos varies over the light


def test_sheared_rect_irradiance(warp_cpu):
    light, p, _ = config("rect_sheared")
    m = xform(R_TEST, 1.0, (0.0, 0.0, 2.0))
    m[:3, 1] += 0.5 * m[:3, 0]
    n = unit(R_TEST @ np.array([0.1, 0.0, 1.0]))
    mean, sigma = irradiance_estimate(run_samples(light, p), n)
    assert_within_3_sigma(mean, sigma, polygon_irradiance(rect_corners(m, 2.0, 1.0), p, n, L_RAD))


def test_cylinder_irradiance_matches_area_integral(warp_cpu):
    light, p, _ = config("cylinder")
    m = xform(R_TEST, (2.0, 1.5, 1.0), (0.0, 1.0, 0.0))
    n = unit(-(unit(m[:3, 1]) * 1.2 + unit(m[:3, 2]) * 0.5) + 0.3 * unit(m[:3, 0]))
    expected = cylinder_irradiance_numpy(m, 0.4, 1.5, L_RAD, p, n)
    s = run_samples(light, p)
    mean, sigma = irradiance_estimate(s, n)
    assert_within_3_sigma(mean, sigma, expected, floor_rel=1e-3)
    # the direction also passing through the far side (pdf summed) reports the near, visible point
    t_near = s["dist"][s["pdf"] > 0]
    assert np.allclose(s["hit"][s["pdf"] > 0, 0], t_near, rtol=1e-4)


def test_distant_light_angle_zero_is_exact_and_cone_converges(warp_cpu):
    e = 2.0
    m = xform(R_TEST, 1.0, (5.0, 5.0, 5.0))
    to_light = unit(m[:3, 2])
    n = rotation(np.cross(to_light, (0.0, 1.0, 0.0)), math.radians(40.0)) @ to_light
    delta = light_row(LightKind.DISTANT, m, (e,) * 3, angle=0.0)
    s = run_samples(delta, (0.0, 0.0, 0.0), n=64)
    assert np.all(s["pdf"] == 0.0)
    np.testing.assert_allclose(s["wi"], np.broadcast_to(to_light, s["wi"].shape), atol=1e-6)
    np.testing.assert_allclose(s["li"][:, 0] * (s["wi"] @ n), e * math.cos(math.radians(40.0)), rtol=1e-6)
    assert np.all(s["dist"] == pytest.approx(T_FAR32)) and np.all(s["hit"][:, 0] == T_FAR32)  # never hit
    # a 30 deg cone: disc radiance L = E / (pi sin^2 15 deg) (UsdLux sizeFactor), so a facing
    # surface receives exactly E and a tilted one E cos(40 deg) (the cone is wholly above its horizon)
    light, p, _ = config("distant_cone")
    mean, sigma = irradiance_estimate(run_samples(light, p), n)
    assert_within_3_sigma(mean, sigma, e * math.cos(math.radians(40.0)))
    # a sun-sized cone (0.53 deg) gives E cos on the receiver to 1e-5
    sun = light_row(LightKind.DISTANT, m, (e,) * 3, angle=0.53)
    mean, _ = irradiance_estimate(run_samples(sun, p, n=2000), n)
    assert mean == pytest.approx(e * math.cos(math.radians(40.0)), rel=1e-4)


def test_point_light_is_a_delta_of_intensity_over_d2(warp_cpu):
    intensity = 7.0
    light = light_row(LightKind.POINT, xform(R_TEST, 3.0, (1.0, 2.0, 2.0)), (intensity,) * 3)
    s = run_samples(light, (0.0, 0.0, 0.0), n=16)
    assert np.all(s["pdf"] == 0.0)
    np.testing.assert_allclose(s["li"][:, 0], intensity / 9.0, rtol=1e-6)
    np.testing.assert_allclose(s["wi"], np.broadcast_to(unit((1.0, 2.0, 2.0)), (16, 3)), atol=1e-6)
    np.testing.assert_allclose(s["dist"], 3.0, rtol=1e-6)
    assert np.all(s["hit"][:, 0] == T_FAR32) and np.all(s["pdf_back"] == 0.0)


# ---------------------------------------------------------------------------
# pdf consistency and normalisation
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", NON_DELTA)
def test_pdf_matches_sampler_and_intersection(warp_cpu, name):
    light, p, _ = config(name)
    s = run_samples(light, p, n=4000, seed=7)
    ok = s["pdf"] > 0
    assert ok.mean() > 0.99  # from these points every sample is visible (the cylinder's via the near side)
    np.testing.assert_allclose(s["pdf_back"][ok], s["pdf"][ok], rtol=1e-3)
    np.testing.assert_allclose(np.linalg.norm(s["wi"], axis=1), 1.0, atol=1e-5)
    if name != "distant_cone":
        np.testing.assert_allclose(s["hit"][ok, 0], s["dist"][ok], rtol=1e-3)
        np.testing.assert_allclose(s["p_light"][ok], np.asarray(p) + s["wi"][ok] * s["dist"][ok, None],
                                   atol=1e-4 * max(1.0, s["dist"].max()))
        nl = s["n_light"][ok]
        np.testing.assert_allclose(np.linalg.norm(nl, axis=1), 1.0, atol=1e-5)
        assert np.all(np.sum(nl * s["wi"][ok], axis=1) < 0.0)  # faces the shading point
    if name.startswith("sphere"):  # sampled points lie on the sphere (world radius 1)
        r = np.linalg.norm(s["p_light"] - np.array(light.position), axis=1)
        np.testing.assert_allclose(r, 1.0, atol=2e-6 * np.linalg.norm(np.array(light.position)))  # ~16 ulp
    np.testing.assert_allclose(s["hit"][ok, 1], s["li"][ok, 0], rtol=1e-6)


def integrate_pdf(light: LightData, p, pole, theta_bound: float | None) -> float:
    """Midpoint rule of light_pdf over the sphere of directions: fine inside theta_bound of the pole."""
    pole = unit(pole)
    t = unit(np.cross(pole, (0.3, 0.7, 0.1)))
    b = np.cross(pole, t)
    total = 0.0
    bands = [(0.0, math.pi, 1200, 1200)] if theta_bound is None else \
        [(0.0, theta_bound, 900, 900), (theta_bound, math.pi, 150, 300)]
    for lo, hi, nt, nphi in bands:
        th = lo + (np.arange(nt) + 0.5) / nt * (hi - lo)
        ph = (np.arange(nphi) + 0.5) / nphi * 2 * np.pi
        tt, pp = np.meshgrid(th, ph, indexing="ij")
        dirs = (np.sin(tt)[..., None] * (np.cos(pp)[..., None] * t + np.sin(pp)[..., None] * b)
                + np.cos(tt)[..., None] * pole).reshape(-1, 3)
        wi = wp.array(dirs.astype(np.float32), dtype=wp.vec3, device=DEVICE)
        out = wp.zeros(len(dirs), float, device=DEVICE)
        wp.launch(pdf_kernel, dim=len(dirs), inputs=[light, wp.vec3(*p), wi, out], device=DEVICE)
        weights = (np.sin(tt) * ((hi - lo) / nt) * (2 * np.pi / nphi)).reshape(-1)
        total += float(np.sum(out.numpy().astype(np.float64) * weights))
    return total


@pytest.mark.parametrize("name", NON_DELTA)
def test_pdf_integrates_to_one(warp_cpu, name):
    light, p, bound = config(name)
    if name == "distant_cone":
        pole = np.array(light.axis_z)
        theta_bound = math.radians(15.0) * 1.05
    else:
        centre = np.array(light.position)
        pole = centre - np.asarray(p)
        theta_bound = None if bound is None else min(math.asin(min(bound / np.linalg.norm(pole), 1.0)) * 1.1, math.pi)
    assert integrate_pdf(light, p, pole, theta_bound) == pytest.approx(1.0, abs=5e-3)


@pytest.mark.parametrize("name", ["rect_near", "disk"])
def test_one_sided_lights_are_black_from_behind(warp_cpu, name):
    light, p, _ = config(name)
    behind = 2.0 * np.array(light.position) - np.asarray(p)  # mirrored through the light's centre
    s = run_samples(light, behind, n=256)
    assert np.all(s["li"] == 0.0) and np.all(s["pdf"] == 0.0)
    toward = unit(np.array(light.position) - behind)
    d = wp.array(np.array([toward], np.float32), dtype=wp.vec3, device=DEVICE)
    out = wp.zeros(1, float, device=DEVICE)
    wp.launch(pdf_kernel, dim=1, inputs=[light, wp.vec3(*behind), d, out], device=DEVICE)
    assert out.numpy()[0] == 0.0
    assert np.all(s["hit"][:, 0] == T_FAR32)  # back faces are misses
    # and from the front the same direction (reversed) is hit at the centre
    front = run_samples(light, p, n=1)
    assert front["pdf"][0] > 0.0


def test_cylinder_is_black_from_inside(warp_cpu):
    light, _, _ = config("cylinder")
    s = run_samples(light, np.array(light.position) + 0.1 * np.array(light.axis_y), n=512)
    assert np.all(s["li"] == 0.0) and np.all(s["pdf"] == 0.0)


# ---------------------------------------------------------------------------
# Emissive triangles
# ---------------------------------------------------------------------------


def trapezoid_scene(double_sided: bool = False, rot=R_TEST, t=(0.3, -0.2, 1.0)):
    """Two emissive triangles of areas 1.5 and 1.0 (x scale^2) with radiance 1 and 3: powers 1.5 : 3."""
    pts = np.array([[0, 0, 0], [3, 0, 0], [2, 1, 0], [0, 1, 0]], np.float32)
    tris = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    proto = MeshPrototype("/Lamp", pts, tris, None, np.array([1, 2], np.int32), double_sided)
    mats = (Material(), Material(path="/E1", emissive_color=(1.0, 1.0, 1.0)),
            Material(path="/E3", emissive_color=(3.0, 3.0, 3.0)))
    m = xform(rot, 0.8, t)
    return make_scene(prototypes=[proto], placements=[(0, m)], materials=mats), m


def run_emitters(data: SceneData, p, n: int = N, seed: int = 3) -> dict:
    u = wp.array(uniforms(n, 3, seed), dtype=wp.vec3, device=DEVICE)
    out = {
        "index": wp.zeros(n, int, device=DEVICE),
        "wi": wp.zeros(n, wp.vec3, device=DEVICE),
        "dist": wp.zeros(n, float, device=DEVICE),
        "li": wp.zeros(n, wp.vec3, device=DEVICE),
        "pdf": wp.zeros(n, float, device=DEVICE),
        "pdf_back": wp.zeros(n, float, device=DEVICE),
    }
    wp.launch(emitter_kernel, dim=n, inputs=[data, wp.vec3(*p), u] + list(out.values()), device=DEVICE)
    return {k: v.numpy() for k, v in out.items()}


def emitter_reference(data: SceneData, p, n) -> tuple[np.ndarray, float]:
    prob = wp.zeros(data.light.num_emitters, float, device=DEVICE)
    irr = wp.zeros(1, wp.vec3, device=DEVICE)
    wp.launch(emitter_table_kernel, dim=1, inputs=[data, wp.vec3(*p), wp.vec3(*n), prob, irr], device=DEVICE)
    return prob.numpy(), float(irr.numpy()[0, 0])


def test_emitter_selection_by_power_and_irradiance(warp_cpu):
    scene, m = trapezoid_scene()
    dev = build_device_scene(scene, DEVICE)
    normal = unit(m[:3, 2])  # emitting side: the quad's +Z
    p = m[:3, 3] + m[:3, :3] @ np.array([1.2, 0.5, 0.0]) + 0.9 * normal
    n = -normal
    prob, expected = emitter_reference(dev.data, p, n)
    np.testing.assert_allclose(prob, [1.0 / 3.0, 2.0 / 3.0], rtol=1e-6)
    s = run_emitters(dev.data, p)
    counts = np.bincount(s["index"], minlength=2)
    sigma = math.sqrt(N * (1 / 3) * (2 / 3))
    assert abs(counts[0] - N / 3) < 3 * sigma
    assert np.all(s["pdf"] > 0)
    np.testing.assert_allclose(s["pdf_back"], s["pdf"], rtol=1e-3)
    np.testing.assert_allclose(s["li"][:, 0], np.where(s["index"] == 0, 1.0, 3.0))
    mean, sigma = irradiance_estimate({k: s[k].astype(np.float64) for k in ("wi", "li", "pdf")}, n)
    assert_within_3_sigma(mean, sigma, expected)


@pytest.mark.parametrize("double_sided", [False, True])
def test_emitter_back_side(warp_cpu, double_sided):
    scene, m = trapezoid_scene(double_sided)
    dev = build_device_scene(scene, DEVICE)
    normal = unit(m[:3, 2])
    p = m[:3, 3] + m[:3, :3] @ np.array([1.0, 0.5, 0.0]) - 0.7 * normal  # behind the emitting side
    s = run_emitters(dev.data, p, n=4000)
    if not double_sided:
        assert np.all(s["li"] == 0.0) and np.all(s["pdf"] == 0.0) and np.all(s["pdf_back"] == 0.0)
        return
    _, expected = emitter_reference(dev.data, p, normal)
    np.testing.assert_allclose(s["pdf_back"], s["pdf"], rtol=1e-3)
    mean, sigma = irradiance_estimate({k: s[k].astype(np.float64) for k in ("wi", "li", "pdf")}, normal)
    assert expected > 0.0
    assert_within_3_sigma(mean, sigma, expected)


def test_emitter_row_of_hit_triangles(warp_cpu):
    """(object, face) -> emitter row, for a non-emissive mesh and two placements of a lamp with one dark face."""
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    tris = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1]], np.int32)  # the third triangle is not emissive
    lamp = MeshPrototype("/Lamp", pts, tris, None, np.array([1, 0, 1], np.int32))
    dark = MeshPrototype("/Dark", pts, tris[:2], None, np.zeros(2, np.int32))
    mats = (Material(), Material(path="/E", emissive_color=(2.0, 2.0, 2.0)))
    m0, m1 = xform(t=(0.0, 0.0, 1.0)), xform(R_TEST, 2.0, (3.0, 0.0, 0.0))
    scene = make_scene(prototypes=[dark, lamp], placements=[(0, np.eye(4)), (1, m0), (1, m1)], materials=mats)
    dev = build_device_scene(scene, DEVICE)
    obj = np.array([0, 0, 1, 1, 1, 2, 2, 2], np.int32)
    face = np.array([0, 1, 0, 1, 2, 0, 1, 2], np.int32)
    row = wp.zeros(len(obj), int, device=DEVICE)
    v0 = wp.zeros(len(obj), wp.vec3, device=DEVICE)
    wp.launch(emitter_row_kernel, dim=len(obj), inputs=[dev.data, wp.array(obj, dtype=int, device=DEVICE),
                                                         wp.array(face, dtype=int, device=DEVICE), row, v0],
              device=DEVICE)
    assert row.numpy().tolist() == [-1, -1, 0, -1, 1, 2, -1, 3]
    for k in (2, 4, 5, 7):
        m = (m0, m1)[int(obj[k]) - 1]
        expected = m[:3, :3] @ pts[tris[face[k], 0]] + m[:3, 3]
        np.testing.assert_allclose(v0.numpy()[k], expected, atol=1e-6)


# ---------------------------------------------------------------------------
# One sample among all lights
# ---------------------------------------------------------------------------


def test_light_sampler_sums_lights_and_emitters(warp_cpu):
    """Point + rect + emissive triangles: the NEE estimate is the sum of the three exact irradiances."""
    lamp, _ = trapezoid_scene(rot=rotation((1.0, 0.0, 0.0), math.pi), t=(-1.2, 0.6, 1.0))  # emits down
    p = np.array([0.0, 0.0, -0.5])
    n = unit((0.0, 0.1, 1.0))
    rect_m = xform(t=p + (-2.0, 0.5, 1.5))  # identity frame: emits toward -Z, i.e. down onto p
    lights = [Light("/P", LightKind.POINT, xform(t=p + (1.0, 0.0, 3.0)), (5.0, 5.0, 5.0)),
              Light("/R", LightKind.RECT, rect_m, (0.7, 1.4, 2.1), width=1.0, height=2.0)]
    scene = lamp.replace(lights=tuple(lights))
    dev = build_device_scene(scene, DEVICE)
    assert dev.data.light.num_lights == 2 and dev.data.light.num_emitters == 2
    _, e_emit = emitter_reference(dev.data, p, n)
    # point light: I cos / d^2; rect: Lambert polygon formula per channel
    to_pt = np.array([1.0, 0.0, 3.0])
    e_point = 5.0 * max(unit(to_pt) @ n, 0.0) / (to_pt @ to_pt)
    e_rect = [polygon_irradiance(rect_corners(rect_m, 1.0, 2.0), p, n, c) for c in (0.7, 1.4, 2.1)]
    u = wp.array(uniforms(3 * N, 3, 11), dtype=wp.vec3, device=DEVICE)
    contrib = wp.zeros(3 * N, wp.vec3, device=DEVICE)
    choice = wp.zeros(3 * N, float, device=DEVICE)
    wp.launch(make_any_light_kernel(), dim=3 * N, inputs=[dev.data, wp.vec3(*p), wp.vec3(*n), u, contrib, choice],
              device=DEVICE)
    assert np.all(choice.numpy() == np.float32(1.0 / 3.0))  # two UsdLux lights and the emitter set, uniformly
    c = contrib.numpy().astype(np.float64)
    for ch in range(3):
        expected = e_point + e_rect[ch] + e_emit
        assert_within_3_sigma(c[:, ch].mean(), c[:, ch].std() / math.sqrt(len(c)), expected)
    assert min(e_point, e_rect[0], e_emit) > 0.0  # all three contribute: the test can see a missing one
    # a ray toward the rect's centre meets its radiance, one toward the point light nothing
    d = wp.array(np.array([unit(rect_m[:3, 3] - p), unit(to_pt)], np.float32), dtype=wp.vec3, device=DEVICE)
    met = wp.zeros(2, wp.vec3, device=DEVICE)
    wp.launch(lights_met_kernel, dim=2, inputs=[dev.data, wp.vec3(*p), d, met], device=DEVICE)
    h = met.numpy()
    np.testing.assert_allclose(h[0], (0.7, 1.4, 2.1), rtol=1e-6)
    assert np.all(h[1] == 0.0)
