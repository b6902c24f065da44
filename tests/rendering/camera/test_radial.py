"""rendering/camera/device/radial: the one Newton inverse of an odd polynomial in theta, against numpy roots
and the host reference (core/kannala_brandt.invert_odd_polynomial), for the fisheye (c0 = 1) and the
Kannala-Brandt (c0 = k0 [px]) coefficients."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from warp_rt.core.kannala_brandt import invert_odd_polynomial, odd_polynomial
from warp_rt.rendering.camera.device.radial import dir_from_angle, odd_poly, odd_poly_inverse


@wp.kernel
def _invert(c0: float, c: wp.vec4, target: wp.array(dtype=float), theta: wp.array(dtype=float),
            back: wp.array(dtype=float)):
    i = wp.tid()
    t = odd_poly_inverse(c0, c, target[i])
    theta[i] = t
    back[i] = odd_poly(c0, c, t)


@wp.kernel
def _direction(theta: wp.array(dtype=float), out: wp.array(dtype=wp.vec4)):
    i = wp.tid()
    out[i] = dir_from_angle(3.0, 4.0, 5.0, theta[i], 1.5, 1.0)


@pytest.mark.parametrize("c0, c", [(1.0, (0.05, -0.01, 0.002, -0.0005)),  # OpenCV fisheye (test_lens FISHEYE)
                                   (30.0, (1.6, -0.35, 0.05, 0.0))])  # Kannala-Brandt K3 (test_lens KB3), [px]
def test_inverse_matches_numpy_roots_and_the_host_reference(warp_cpu, c0, c):
    theta_true = np.linspace(0.0, 1.7, 41)  # up to ~97 degrees: beyond 90, where OpenCV has no inverse
    target = odd_polynomial(c0, c, theta_true)
    assert np.all(np.diff(target) > 0)  # monotonic here: one root each
    th = wp.zeros(len(target), dtype=float)
    back = wp.zeros(len(target), dtype=float)
    targets = wp.array(target.astype(np.float32), dtype=float)
    wp.launch(_invert, len(target), inputs=[c0, wp.vec4(*c), targets, th, back])
    device = th.numpy()
    # independent answer: the real root in [0, 2] of the degree-9 polynomial (numpy.roots)
    roots = []
    for r in target:
        coeffs = [c[3], 0, c[2], 0, c[1], 0, c[0], 0, c0, -r]
        real = [z.real for z in np.roots(coeffs) if abs(z.imag) < 1e-9 and -1e-9 <= z.real <= 2.0]
        roots.append(min(real, key=lambda z: abs(z - (r / c0))))
    np.testing.assert_allclose(device, roots, atol=2e-6)
    np.testing.assert_allclose(invert_odd_polynomial(c0, c, target), theta_true, atol=1e-12)
    np.testing.assert_allclose(back.numpy(), target, rtol=1e-5, atol=1e-5 * c0)


def test_direction_at_an_angle_is_a_unit_vector_towards_the_offset(warp_cpu):
    theta = np.array([0.0, 0.3, 1.2, 1.6, -0.1], np.float32)  # the last two: outside [0, max_theta = 1.5]
    out = wp.zeros(len(theta), dtype=wp.vec4)
    wp.launch(_direction, len(theta), inputs=[wp.array(theta, dtype=float), out])
    d = out.numpy()
    expected = np.stack([np.sin(theta) * 0.6, np.sin(theta) * 0.8, np.cos(theta)], 1)
    np.testing.assert_allclose(d[:, :3], expected, atol=1e-6)
    assert d[:, 3].tolist() == [1.0, 1.0, 1.0, 0.0, 0.0]
