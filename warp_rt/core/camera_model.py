"""Pinhole / orthographic camera model: image window and primary rays (pure numpy).

This is the reference the renderer's Warp kernel re-implements; keep the two in step.

Conventions (USD's, see ``UsdGeomCamera`` and ``GfCamera::GetFrustum``):
    * Camera space: +X right, +Y up, looking down -Z.
    * ``window = (xmin, xmax, ymin, ymax)`` is the image rectangle on the plane
      z = -1 of camera space for a perspective camera (unitless tangents:
      ``(+-aperture/2 + offset) / focalLength``), or on any z plane in scene units for an
      orthographic camera (``(+-aperture/2 + offset) * 0.1``: apertures are authored in
      tenths of a scene unit).
    * Pixel coordinates are continuous: (0, 0) is the top-left corner of the image,
      (width, height) the bottom-right corner, +y points down.  Pixel (i, j)'s centre
      is (i + 0.5, j + 0.5).
    * Perspective rays start at the camera origin; orthographic rays start on the
      camera's z = 0 plane.  Neither is clipped: ``ray_t_range`` gives the ray
      parameter interval inside the clipping range [near, far] (measured along -Z of
      camera space, as in USD).
    * ``camera_to_world`` is orthonormalised (scale and shear removed), as
      ``GfFrustum::SetPositionAndRotationFromMatrix`` does, so distances along rays
      are world distances.

Aspect ratio conform (``UsdRenderSettings.aspectRatioConformPolicy``; the window is
resized about its centre, so aperture offsets are kept — ``CameraUtilConformedWindow``):
    * ``expandAperture`` (default): grow the window in one direction until it has the
      image aspect ratio; all of the authored aperture stays visible.
    * ``cropAperture``: shrink the window in one direction; the image shows part of it.
    * ``adjustApertureWidth``: keep the height, set width = height * image aspect.
    * ``adjustApertureHeight``: keep the width, set height = width / image aspect.
    * ``adjustPixelAspectRatio``: would need non-square pixels, which warp_rt does not
      produce; treated as ``expandAperture``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SettingsError, StageError
from .motion_keys import rigid_part
from .scene import Camera, Projection

#: GfCamera::APERTURE_UNIT / FOCAL_LENGTH_UNIT: apertures and focal length are in
#: tenths of a scene unit.
APERTURE_UNIT = 0.1

CONFORM_POLICIES = (
    "expandAperture",
    "cropAperture",
    "adjustApertureWidth",
    "adjustApertureHeight",
    "adjustPixelAspectRatio",
)


@dataclass(frozen=True, eq=False)
class CameraModel:
    """Everything needed to generate primary rays for one image.

    Attributes:
        camera_to_world: [4, 4] float64, rigid (orthonormal rotation + translation),
            column-vector convention.
        projection: perspective or orthographic.
        window: (xmin, xmax, ymin, ymax) after conforming to the image aspect ratio;
            tangents on the plane z = -1 (perspective) or scene units (orthographic).
        near: near clipping distance along camera -Z [scene units].
        far: far clipping distance along camera -Z [scene units].
        width: image width [pixels].
        height: image height [pixels].
    """

    camera_to_world: np.ndarray
    projection: Projection
    window: tuple[float, float, float, float]
    near: float
    far: float
    width: int
    height: int

    @property
    def position(self) -> np.ndarray:
        """[3] camera origin in world space."""
        return self.camera_to_world[:3, 3].copy()

    @property
    def forward(self) -> np.ndarray:
        """[3] unit viewing direction (camera -Z) in world space."""
        return -self.camera_to_world[:3, 2].copy()


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """[4, 4] camera_to_world of a camera at ``eye`` looking at ``target`` (USD camera space: -Z forward, +Y up).

    ``up`` must not be parallel to ``target - eye``.
    """
    eye, target, up = (np.asarray(v, np.float64) for v in (eye, target, up))
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, true_up, back, eye
    return m


def orthonormalize(m: np.ndarray) -> np.ndarray:
    """Rigid part of an affine [4, 4] matrix (column convention): rotation + translation.

    The rotation is the nearest proper rotation (polar decomposition via SVD), so
    scale and shear are removed; a mirrored matrix keeps its handedness flip out.

    Raises:
        ValueError: if the 3x3 part is singular or not finite.
    """
    m = np.asarray(m, dtype=np.float64)
    if not np.all(np.isfinite(m)) or abs(np.linalg.det(m[:3, :3])) < np.finfo(np.float64).tiny:
        raise ValueError("camera transform is singular or not finite")
    return rigid_part(m)


def authored_window(camera: Camera) -> tuple[float, float, float, float]:
    """The camera's own window (before conforming), as ``GfCamera::GetFrustum`` computes it."""
    hap, vap = camera.horizontal_aperture, camera.vertical_aperture
    hoff, voff = camera.horizontal_aperture_offset, camera.vertical_aperture_offset
    if camera.projection == Projection.PERSPECTIVE:
        scale = 1.0 / camera.focal_length  # both in tenths of a unit: ratio is unitless
    else:
        scale = APERTURE_UNIT
    return (
        (-0.5 * hap + hoff) * scale,
        (0.5 * hap + hoff) * scale,
        (-0.5 * vap + voff) * scale,
        (0.5 * vap + voff) * scale,
    )


def conform_window(
    window: tuple[float, float, float, float], target_aspect: float, policy: str = "expandAperture"
) -> tuple[float, float, float, float]:
    """Resize ``window`` about its centre to the aspect ratio ``target_aspect`` (width/height).

    Raises:
        SettingsError: unknown policy or non-positive aspect.
    """
    if policy not in CONFORM_POLICIES:
        raise SettingsError(f"unknown aspectRatioConformPolicy {policy!r} (known: {', '.join(CONFORM_POLICIES)})")
    if not target_aspect > 0.0:
        raise SettingsError(f"image aspect ratio must be positive, got {target_aspect!r}")
    xmin, xmax, ymin, ymax = window
    w, h = xmax - xmin, ymax - ymin
    cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
    aspect = w / h if h != 0.0 else 1.0
    if policy == "adjustPixelAspectRatio":
        policy = "expandAperture"
    if policy == "adjustApertureWidth":
        keep_height = True
    elif policy == "adjustApertureHeight":
        keep_height = False
    elif policy == "expandAperture":
        keep_height = aspect <= target_aspect  # too narrow: widen
    else:  # cropAperture
        keep_height = aspect > target_aspect  # too wide: narrow
    if keep_height:
        w = h * target_aspect
    else:
        h = w / target_aspect
    return (cx - 0.5 * w, cx + 0.5 * w, cy - 0.5 * h, cy + 0.5 * h)


def camera_model(camera: Camera, width: int, height: int, policy: str = "expandAperture") -> CameraModel:
    """Build the ray-generation model of ``camera`` for a ``width`` x ``height`` image.

    Args:
        camera: the scene camera (apertures/focal length in tenths of a scene unit).
        width: image width [pixels], > 0.
        height: image height [pixels], > 0.
        policy: a ``UsdRenderSettings.aspectRatioConformPolicy`` token.

    Raises:
        SettingsError: bad image size or policy.
        StageError: camera parameters that cannot make an image (names the camera).
    """
    if width <= 0 or height <= 0:
        raise SettingsError(f"image size must be positive, got {width}x{height}")
    if camera.projection == Projection.PERSPECTIVE and not camera.focal_length > 0.0:
        raise StageError(f"{camera.path}: focalLength must be positive, got {camera.focal_length}")
    if not (camera.horizontal_aperture > 0.0 and camera.vertical_aperture > 0.0):
        raise StageError(f"{camera.path}: horizontalAperture and verticalAperture must be positive")
    near, far = (float(v) for v in camera.clipping_range)
    if not (0.0 <= near < far):
        raise StageError(f"{camera.path}: clippingRange must satisfy 0 <= near < far, got ({near}, {far})")
    try:
        camera_to_world = orthonormalize(camera.camera_to_world)
    except ValueError as err:
        raise StageError(f"{camera.path}: {err}") from None
    window = conform_window(authored_window(camera), width / height, policy)
    return CameraModel(
        camera_to_world=camera_to_world,
        projection=Projection(camera.projection),
        window=tuple(float(v) for v in window),
        near=near,
        far=far,
        width=int(width),
        height=int(height),
    )


def camera_space_points(model: CameraModel, px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Window coordinates (x, y) of continuous pixel positions, each [N] float64."""
    xmin, xmax, ymin, ymax = model.window
    px = np.asarray(px, dtype=np.float64).ravel()
    py = np.asarray(py, dtype=np.float64).ravel()
    x = xmin + (px / model.width) * (xmax - xmin)
    y = ymax - (py / model.height) * (ymax - ymin)
    return x, y


def generate_rays(model: CameraModel, px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World-space primary rays through continuous pixel positions.

    Args:
        model: from :func:`camera_model`.
        px: [N] pixel x coordinates (0 = left edge, width = right edge).
        py: [N] pixel y coordinates (0 = top edge, height = bottom edge).

    Returns:
        (origins [N, 3], dirs [N, 3]) float64; dirs are unit length.
    """
    x, y = camera_space_points(model, px, py)
    n = x.shape[0]
    rot = model.camera_to_world[:3, :3]
    pos = model.camera_to_world[:3, 3]
    if model.projection == Projection.PERSPECTIVE:
        d_cam = np.stack([x, y, -np.ones(n)], axis=1)
        d_cam /= np.linalg.norm(d_cam, axis=1, keepdims=True)
        origins = np.broadcast_to(pos, (n, 3)).copy()
    else:
        d_cam = np.broadcast_to(np.array([0.0, 0.0, -1.0]), (n, 3))
        o_cam = np.stack([x, y, np.zeros(n)], axis=1)
        origins = o_cam @ rot.T + pos
    dirs = d_cam @ rot.T
    return origins, dirs


def ray_t_range(model: CameraModel, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray parameter interval [t_near, t_far] inside the clipping range, each [N].

    For perspective rays (unit dirs from the camera origin) the near/far planes are
    z = -near / z = -far in camera space, so t = near / cos(angle to the view axis).
    For orthographic rays t equals the depth directly.
    """
    dirs = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    if model.projection == Projection.ORTHOGRAPHIC:
        n = dirs.shape[0]
        return np.full(n, model.near), np.full(n, model.far)
    cos_axis = dirs @ model.forward
    return model.near / cos_axis, model.far / cos_axis
