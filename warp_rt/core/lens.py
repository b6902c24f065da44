"""Lens projections and distortion (host side, numpy): the reference for ``warp_rt.rendering.camera.device.lens``.

Models (Omniverse's ``omni:lensdistortion:model`` tokens):

* ``opencvPinhole``: OpenCV's rational + tangential + thin-prism model
  (``cv2.projectPoints`` with 12 coefficients ``k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4``).
* ``opencvFisheye``: OpenCV's fisheye (equidistant) model, ``theta_d = theta (1 + k1 theta^2 +
  k2 theta^4 + k3 theta^6 + k4 theta^8)`` (``cv2.fisheye.projectPoints``); here theta is the angle to
  the optical axis, so rays beyond 90 degrees (fields of view over 180) are generated too.
* ``ftheta``: NVIDIA's f-theta model, the angle to the axis as a polynomial of the pixel
  distance from the optical centre: ``theta = k0 + k1 r + k2 r^2 + k3 r^3 + k4 r^4`` [rad, px],
  for ``theta <= maxFov / 2``.
* ``kannalaBrandtK3``: Kannala-Brandt with four terms, the pixel distance as an odd polynomial of
  the angle, ``r = k0 theta + k1 theta^3 + k2 theta^5 + k3 theta^7`` [px] (warp_rt.core.kannala_brandt):
  OpenCV's fisheye with ``fx = fy = k0`` and ``D = (k1/k0, k2/k0, k3/k0, 0)``.

Pixel coordinates follow OpenCV everywhere (``cx``, ``cy``, ``opticalCenter`` and every projected
point): the centre of the top-left pixel is (0, 0), x right, y down.  (warp_rt's own continuous
pixel coordinates put (0, 0) at the top-left *corner*: ``u = px - 0.5``.)

Camera frame for the projections: OpenCV's, x right, y down, z forward (USD's camera looks
down -Z with +Y up: ``(x, y, z)_cv = (x, -y, -z)_usd``).

When the render resolution differs from the calibrated ``imageSize`` (``nominalWidth/Height``),
the intrinsics are scaled: ``f' = f s``, ``c' = (c + 0.5) s - 0.5`` (pixel edges scale, not
centres); ftheta's pixel radius is scaled by the same factor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import IntEnum

import numpy as np

from .errors import StageError
from .kannala_brandt import invert_odd_polynomial, odd_polynomial


class LensModel(IntEnum):
    """Tag of the lens model (0: the ideal USD pinhole from focalLength and apertures)."""

    NONE = 0
    OPENCV_PINHOLE = 1
    OPENCV_FISHEYE = 2
    FTHETA = 3
    KANNALA_BRANDT_K3 = 4


#: omni:lensdistortion:model token -> LensModel.
MODEL_TOKENS = {
    "opencvPinhole": LensModel.OPENCV_PINHOLE,
    "opencvFisheye": LensModel.OPENCV_FISHEYE,
    "ftheta": LensModel.FTHETA,
    "kannalaBrandtK3": LensModel.KANNALA_BRANDT_K3,
}

#: Coefficient names per model, in the order stored in ``LensDistortion.coeffs`` and in
#: ``camera.json``'s ``dist_coeffs`` (OpenCV's order for the OpenCV models).
COEFF_NAMES = {
    LensModel.OPENCV_PINHOLE: ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4"),
    LensModel.OPENCV_FISHEYE: ("k1", "k2", "k3", "k4"),
    LensModel.FTHETA: ("k0", "k1", "k2", "k3", "k4"),
    LensModel.KANNALA_BRANDT_K3: ("k0", "k1", "k2", "k3"),
}

#: Models whose calibration is an angle polynomial at a nominal size (nominalWidth/Height, opticalCenter).
NOMINAL_MODELS = (LensModel.FTHETA, LensModel.KANNALA_BRANDT_K3)

#: Largest |coefficient| accepted (beyond it float32 ray generation is meaningless).
MAX_COEFF = 1.0e6

#: Newton iterations and the residual [normalised image units] below which an inverse converged.
INVERSE_ITERATIONS = 20
INVERSE_TOLERANCE = 1.0e-5


@dataclass(frozen=True)
class LensDistortion:
    """A calibrated lens (pixel units at ``image_size``; OpenCV pixel convention).

    Attributes:
        model: the LensModel.
        fx, fy: focal lengths [px] (ftheta: unused, 0; kannalaBrandtK3: both k0, the paraxial px per radian).
        cx, cy: principal point / optical centre [px], top-left pixel centre = (0, 0).
        image_size: (width, height) [px] the calibration is for.
        coeffs: the model's coefficients in :data:`COEFF_NAMES` order.
        max_fov: ftheta / fisheye: largest full field of view [deg] rays are generated in.
        path: the camera prim (for messages).
    """

    model: LensModel
    fx: float
    fy: float
    cx: float
    cy: float
    image_size: tuple[int, int]
    coeffs: tuple[float, ...]
    max_fov: float = 360.0
    path: str = ""

    @property
    def token(self) -> str:
        return {v: k for k, v in MODEL_TOKENS.items()}[self.model]

    def validate(self) -> "LensDistortion":
        """StageError (naming the prim) for values that cannot make rays."""
        w, h = self.image_size
        if not (isinstance(w, int) and isinstance(h, int) and w > 0 and h > 0):
            raise StageError(f"{self.path}: lens distortion imageSize must be positive, got {self.image_size}")
        values = (self.fx, self.fy, self.cx, self.cy, self.max_fov, *self.coeffs)
        if not all(math.isfinite(v) for v in values):
            raise StageError(f"{self.path}: lens distortion ({self.token}) has NaN or Inf parameters")
        if any(abs(c) > MAX_COEFF for c in self.coeffs):
            raise StageError(f"{self.path}: lens distortion ({self.token}) coefficient beyond +-{MAX_COEFF:g}")
        if self.model == LensModel.KANNALA_BRANDT_K3 and not self.coeffs[0] > 0.0:
            raise StageError(f"{self.path}: omni:lensdistortion:kannalaBrandtK3:k0 (focal length [px/rad]) must be "
                             f"positive, got {self.coeffs[0]}")
        if self.model != LensModel.FTHETA and not (self.fx > 0.0 and self.fy > 0.0):
            raise StageError(f"{self.path}: lens distortion ({self.token}) fx and fy must be positive, "
                             f"got {self.fx}, {self.fy}")
        if not 0.0 < self.max_fov <= 360.0:
            raise StageError(f"{self.path}: lens distortion maxFov must be in (0, 360] degrees, got {self.max_fov}")
        if self.model == LensModel.FTHETA and not any(c != 0.0 for c in self.coeffs[1:]):
            raise StageError(f"{self.path}: ftheta polynomial k1..k4 is all zero (no field of view)")
        return self

    def scaled(self, width: int, height: int) -> "LensDistortion":
        """The same lens for a ``width`` x ``height`` image (see the module docstring)."""
        sx, sy = width / self.image_size[0], height / self.image_size[1]
        if self.model == LensModel.FTHETA:
            # the polynomial takes radii at the calibrated size: r_cal = r / s (s = sx; square pixels)
            s = sx
            coeffs = tuple(c / s**i for i, c in enumerate(self.coeffs))
            return replace(self, cx=(self.cx + 0.5) * sx - 0.5, cy=(self.cy + 0.5) * sy - 0.5,
                           image_size=(int(width), int(height)), coeffs=coeffs)
        if self.model == LensModel.KANNALA_BRANDT_K3:  # pixel radii scale by s = sx (square pixels)
            return replace(self, fx=self.fx * sx, fy=self.fy * sx, cx=(self.cx + 0.5) * sx - 0.5,
                           cy=(self.cy + 0.5) * sy - 0.5, image_size=(int(width), int(height)),
                           coeffs=tuple(c * sx for c in self.coeffs))
        return replace(self, fx=self.fx * sx, fy=self.fy * sy, cx=(self.cx + 0.5) * sx - 0.5,
                       cy=(self.cy + 0.5) * sy - 0.5, image_size=(int(width), int(height)))

    @property
    def K(self) -> np.ndarray:
        """[3, 3] OpenCV camera matrix (ftheta: focal length from k1, the paraxial px per radian)."""
        fx, fy = (self.fx, self.fy) if self.model != LensModel.FTHETA else (1.0 / self.coeffs[1],) * 2
        return np.array([[fx, 0.0, self.cx], [0.0, fy, self.cy], [0.0, 0.0, 1.0]])


# ---------------------------------------------------------------------------
# Forward projections (camera-frame points -> pixels) and their inverses
# ---------------------------------------------------------------------------


def _pinhole_distort(lens: LensDistortion, x: np.ndarray, y: np.ndarray):
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = lens.coeffs
    r2 = x * x + y * y
    r4 = r2 * r2
    r6 = r4 * r2
    radial = (1 + k1 * r2 + k2 * r4 + k3 * r6) / (1 + k4 * r2 + k5 * r4 + k6 * r6)
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r4
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + s3 * r2 + s4 * r4
    return xd, yd


def _fisheye_theta_d(lens: LensDistortion, theta: np.ndarray) -> np.ndarray:
    return odd_polynomial(1.0, lens.coeffs, theta)


def _ftheta_theta(lens: LensDistortion, r: np.ndarray) -> np.ndarray:
    k0, k1, k2, k3, k4 = lens.coeffs
    return k0 + r * (k1 + r * (k2 + r * (k3 + r * k4)))


def project(lens: LensDistortion, points_cv: np.ndarray) -> np.ndarray:
    """Camera-frame points (OpenCV axes) [N, 3] -> pixels [N, 2] (OpenCV convention).

    For the fisheye and ftheta models the angle is measured from the +z axis, so points behind
    the camera project too (within the model's field).
    """
    p = np.asarray(points_cv, np.float64).reshape(-1, 3)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    if lens.model == LensModel.KANNALA_BRANDT_K3:
        from .kannala_brandt import project as kb3_project

        return kb3_project(lens.coeffs, lens.cx, lens.cy, p)
    if lens.model == LensModel.OPENCV_PINHOLE:
        xd, yd = _pinhole_distort(lens, x / z, y / z)
        return np.stack([lens.fx * xd + lens.cx, lens.fy * yd + lens.cy], axis=1)
    rho = np.hypot(x, y)
    theta = np.arctan2(rho, z)
    safe = np.where(rho > 0, rho, 1.0)
    ux, uy = np.where(rho > 0, x / safe, 0.0), np.where(rho > 0, y / safe, 0.0)
    if lens.model == LensModel.OPENCV_FISHEYE:
        td = _fisheye_theta_d(lens, theta)
        return np.stack([lens.fx * td * ux + lens.cx, lens.fy * td * uy + lens.cy], axis=1)
    # ftheta: invert theta(r) by Newton from the paraxial guess
    k1 = lens.coeffs[1]
    r = (theta - lens.coeffs[0]) / k1
    for _ in range(50):
        f = _ftheta_theta(lens, r) - theta
        k0, c1, c2, c3, c4 = lens.coeffs
        df = c1 + r * (2 * c2 + r * (3 * c3 + r * 4 * c4))
        r = r - f / np.where(np.abs(df) > 1e-12, df, 1e-12)
    return np.stack([r * ux + lens.cx, r * uy + lens.cy], axis=1)


def unproject(lens: LensDistortion, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (OpenCV convention) -> (unit directions [N, 3] in OpenCV axes, valid [N] bool).

    The same algorithm as the device: Newton iterations on the distortion (pinhole: 2-D with
    the analytic model and a finite-difference Jacobian; fisheye: 1-D on theta), a pixel is
    valid when the inverse converged and lies in the model's field of view.
    """
    u = np.asarray(u, np.float64).ravel()
    v = np.asarray(v, np.float64).ravel()
    max_theta = math.radians(lens.max_fov) * 0.5
    if lens.model == LensModel.KANNALA_BRANDT_K3:
        from .kannala_brandt import unproject as kb3_unproject

        return kb3_unproject(lens.coeffs, lens.cx, lens.cy, max_theta, u, v)
    if lens.model == LensModel.OPENCV_PINHOLE:
        xd, yd = (u - lens.cx) / lens.fx, (v - lens.cy) / lens.fy
        x, y = xd.copy(), yd.copy()
        h = 1e-6
        for _ in range(INVERSE_ITERATIONS):
            fx_, fy_ = _pinhole_distort(lens, x, y)
            ex, ey = fx_ - xd, fy_ - yd
            ax, ay = _pinhole_distort(lens, x + h, y)
            bx, by = _pinhole_distort(lens, x, y + h)
            j11, j21 = (ax - fx_) / h, (ay - fy_) / h
            j12, j22 = (bx - fx_) / h, (by - fy_) / h
            det = j11 * j22 - j12 * j21
            det = np.where(np.abs(det) > 1e-12, det, 1e-12)
            x = x - (j22 * ex - j12 * ey) / det
            y = y - (-j21 * ex + j11 * ey) / det
        fx_, fy_ = _pinhole_distort(lens, x, y)
        valid = np.hypot(fx_ - xd, fy_ - yd) < INVERSE_TOLERANCE
        d = np.stack([x, y, np.ones_like(x)], axis=1)
    else:
        if lens.model == LensModel.OPENCV_FISHEYE:
            a, b = (u - lens.cx) / lens.fx, (v - lens.cy) / lens.fy
            td = np.hypot(a, b)
            theta = invert_odd_polynomial(1.0, lens.coeffs, td, INVERSE_ITERATIONS)
            valid = np.abs(_fisheye_theta_d(lens, theta) - td) < INVERSE_TOLERANCE
        else:
            a, b = u - lens.cx, v - lens.cy
            td = np.hypot(a, b)
            theta = _ftheta_theta(lens, td)
            valid = np.ones_like(td, bool)
        valid &= (theta >= 0.0) & (theta <= max_theta)
        safe = np.where(td > 0, td, 1.0)
        s = np.sin(theta)
        d = np.stack([np.where(td > 0, s * a / safe, 0.0), np.where(td > 0, s * b / safe, 0.0), np.cos(theta)], axis=1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d, valid


# ---------------------------------------------------------------------------
# Calibration output (EXR header, camera.json)
# ---------------------------------------------------------------------------

#: USD camera axes (x right, y up, z back) -> OpenCV camera axes (x right, y down, z forward).
USD_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])

PIXEL_CONVENTION = "OpenCV: the centre of the top-left pixel is (0, 0), x right, y down"


def pinhole_intrinsics(window: tuple[float, float, float, float], width: int, height: int) -> np.ndarray:
    """[3, 3] K of the ideal USD pinhole with a conformed ``window`` (tangents at z = -1)."""
    xmin, xmax, ymin, ymax = window
    fx = width / (xmax - xmin)
    fy = height / (ymax - ymin)
    return np.array([[fx, 0.0, -xmin * fx - 0.5], [0.0, fy, ymax * fy - 0.5], [0.0, 0.0, 1.0]])


def calibration(model, lens: LensDistortion | None) -> dict:
    """The calibration of a render in OpenCV's conventions (JSON-able).

    Args:
        model: the render's CameraModel (camera_to_world, window, width, height).
        lens: the lens scaled to the render size, or None (ideal pinhole: no distortion).
    """
    cam_to_world = np.asarray(model.camera_to_world, np.float64) @ USD_TO_CV  # T_world_camera (OpenCV axes)
    world_to_camera = np.linalg.inv(cam_to_world)
    if lens is None:
        K, dist, token = pinhole_intrinsics(model.window, model.width, model.height), [], "pinhole"
    else:
        K, dist, token = lens.K, list(lens.coeffs), lens.token
    out = {
        "model": token,
        "width": int(model.width),
        "height": int(model.height),
        "K": K.tolist(),
        "dist_coeffs": [float(c) for c in dist],
        "dist_coeff_names": list(COEFF_NAMES[lens.model]) if lens is not None else [],
        "world_to_camera": world_to_camera.tolist(),
        "T_world_camera": cam_to_world.tolist(),
        "camera_axes": "OpenCV: x right, y down, z forward",
        "pixel_convention": PIXEL_CONVENTION,
    }
    if lens is not None and lens.model != LensModel.OPENCV_PINHOLE:
        out["max_fov_deg"] = float(lens.max_fov)
    if lens is not None and lens.model == LensModel.KANNALA_BRANDT_K3:
        # OpenCV's own form of the same projection: cv2.fisheye with K (fx = fy = k0) and these D
        from .kannala_brandt import opencv_fisheye_d

        out["dist_coeffs"] = [float(c) for c in opencv_fisheye_d(lens.coeffs)]
        out["dist_coeff_names"] = list(COEFF_NAMES[LensModel.OPENCV_FISHEYE])
        out["opencv_model"] = "fisheye"
        out["lens_coeffs"] = {n: float(c) for n, c in zip(COEFF_NAMES[lens.model], lens.coeffs)}
    return out
