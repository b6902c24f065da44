"""Kannala-Brandt K3 lens model (Omniverse ``omni:lensdistortion:model = "kannalaBrandtK3"``), host math.

Attributes (``OmniLensDistortionKannalaBrandtK3API``, names checked against the schema docs; read by
``warp_rt.usd.lens`` into a ``warp_rt.core.lens.LensDistortion`` with ``LensModel.KANNALA_BRANDT_K3``):
``omni:lensdistortion:kannalaBrandtK3:k0`` .. ``k3``, ``:nominalWidth``, ``:nominalHeight``,
``:opticalCenter`` (float2, px), ``:maxFov`` (deg).

The projection is Kannala & Brandt's (2006) generic radially symmetric model truncated to four
terms, the distance from the optical centre in pixels (at the nominal size) as an odd polynomial
of the angle theta to the optical axis:

    ``r(theta) = k0 theta + k1 theta^3 + k2 theta^5 + k3 theta^7``  [px],  theta <= maxFov / 2.

Factoring out k0 gives OpenCV's fisheye model exactly: ``fx = fy = k0`` and
``D = (k1/k0, k2/k0, k3/k0, 0)`` (``cv2.fisheye.projectPoints``: ``r = f theta (1 + D1 theta^2 +
D2 theta^4 + D3 theta^6 + D4 theta^8)``), which the tests use as the independent reference and
``camera.json`` writes as its ``K``/``dist_coeffs``.  The schema has no separate fx/fy: k0 is the
paraxial focal length [px per radian].  Rays beyond 90 degrees (fields of view over 180) are
generated where r(theta) keeps increasing.

Pixel coordinates follow OpenCV (the centre of the top-left pixel is (0, 0)); camera axes OpenCV's
(x right, y down, z forward).  At another render size the radius scales by ``s = width /
nominalWidth`` (all coefficients times s) and the centre by ``c' = (c + 0.5) s - 0.5``
(``LensDistortion.scaled``).

Written here rather than taken from OpenCV because OpenCV has no inverse for theta beyond 90
degrees and none on the device; ``warp_rt.rendering.camera.device.kannala_brandt`` is the device copy of ``unproject``
(its Newton inverse is ``radial.odd_poly_inverse``, shared with the fisheye model).
"""

from __future__ import annotations

import numpy as np

#: Newton iterations of the inverse and the residual [px] below which it converged.
ITERATIONS = 20
TOLERANCE_PX = 1.0e-3


def odd_polynomial(c0: float, c, theta: np.ndarray) -> np.ndarray:
    """``theta (c0 + c[0] theta^2 + c[1] theta^4 + c[2] theta^6 + c[3] theta^8)`` (Horner; ``c`` 4 values).

    The image radius of the radially symmetric models: Kannala-Brandt (``c0 = k0``) and OpenCV's
    fisheye ``theta_d`` (``c0 = 1``, ``warp_rt.core.lens``).
    """
    t2 = theta * theta
    return theta * (c0 + t2 * (c[0] + t2 * (c[1] + t2 * (c[2] + t2 * c[3]))))


def invert_odd_polynomial(c0: float, c, target: np.ndarray, iterations: int = ITERATIONS) -> np.ndarray:
    """theta with ``odd_polynomial(c0, c, theta) = target``: Newton's method from ``target / c0``.

    The numpy reference of ``warp_rt.rendering.camera.device.radial.odd_poly_inverse``; the
    caller checks the residual and the field of view.
    """
    theta = target / c0
    for _ in range(iterations):
        t2 = theta * theta
        f = odd_polynomial(c0, c, theta) - target
        df = c0 + t2 * (3 * c[0] + t2 * (5 * c[1] + t2 * (7 * c[2] + t2 * 9 * c[3])))
        theta = theta - f / np.where(np.abs(df) > 1e-12, df, 1e-12)
    return theta


def radius(k, theta: np.ndarray) -> np.ndarray:
    """r(theta) [px] for coefficients ``k = (k0, k1, k2, k3)``."""
    return odd_polynomial(k[0], (k[1], k[2], k[3], 0.0), theta)


def opencv_fisheye_d(k) -> np.ndarray:
    """[4] cv2.fisheye distortion coefficients D of the same projection (with fx = fy = k0)."""
    k0, k1, k2, k3 = k
    return np.array([k1 / k0, k2 / k0, k3 / k0, 0.0])


def project(k, cx: float, cy: float, points_cv: np.ndarray) -> np.ndarray:
    """Camera-frame points (OpenCV axes) [N, 3] -> pixels [N, 2] (angles from +z: behind the camera too)."""
    p = np.asarray(points_cv, np.float64).reshape(-1, 3)
    rho = np.hypot(p[:, 0], p[:, 1])
    theta = np.arctan2(rho, p[:, 2])
    safe = np.where(rho > 0, rho, 1.0)
    r = radius(k, theta)
    return np.stack([cx + r * np.where(rho > 0, p[:, 0] / safe, 0.0),
                     cy + r * np.where(rho > 0, p[:, 1] / safe, 0.0)], axis=1)


def unproject(k, cx: float, cy: float, max_theta: float, u: np.ndarray, v: np.ndarray):
    """Pixels -> (unit directions [N, 3] in OpenCV axes, valid [N]): Newton on r(theta) from r / k0.

    ``max_theta`` [rad]: half the field of view; a pixel whose angle is beyond it is invalid.
    """
    a = np.asarray(u, np.float64).ravel() - cx
    b = np.asarray(v, np.float64).ravel() - cy
    r = np.hypot(a, b)
    theta = invert_odd_polynomial(k[0], (k[1], k[2], k[3], 0.0), r)
    valid = (np.abs(radius(k, theta) - r) < TOLERANCE_PX) & (theta >= 0.0) & (theta <= max_theta)
    safe = np.where(r > 0, r, 1.0)
    s = np.sin(theta)
    d = np.stack([np.where(r > 0, s * a / safe, 0.0), np.where(r > 0, s * b / safe, 0.0), np.cos(theta)], axis=1)
    return d / np.linalg.norm(d, axis=1, keepdims=True), valid
