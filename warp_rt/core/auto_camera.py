"""The automatic camera: a perspective view framing a scene's bounds (host, numpy only, no pxr).

Used by the renderer when a stage (or a hand-built Scene) has no camera.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import StageError
from .scene import Camera, Projection

# ---------------------------------------------------------------------------
# Automatic camera
# ---------------------------------------------------------------------------

#: Direction from the scene centre to the automatic camera, per stage up axis: a
#: three-quarter view from the front-right, elevated by asin(1/sqrt(3)) ~ 35.3 deg.
#: Y up: front is +Z (a default USD camera looks down -Z), right is +X.
#: Z up: front is -Y (the camera looks along +Y), right is +X.
AUTO_VIEW_DIRECTION = {
    "Y": np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0),
    "Z": np.array([1.0, -1.0, 1.0]) / math.sqrt(3.0),
}
AUTO_UP = {"Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}

#: Focal length and horizontal aperture of the automatic camera (UsdGeomCamera
#: fallbacks: a 35 mm-style 50 / 20.955 lens, ~23.6 deg horizontal field of view).
AUTO_FOCAL_LENGTH = 50.0
AUTO_HORIZONTAL_APERTURE = 20.955

#: The clipping range covers the bounding sphere with this relative margin on each side.
AUTO_CLIP_MARGIN = 0.05

#: Radius used when the bounds are a single point (nothing to size the view by).
AUTO_DEGENERATE_RADIUS = 1.0

AUTO_CAMERA_PATH = "<auto>"

#: Largest camera coordinate [scene units]: rays are generated in float32 (max 3.4e38), and a
#: camera past 1e30 could not see anything closer than float32 rounding of its own position.
CAMERA_POSITION_MAX = 1.0e30


def auto_camera(bounds_lo, bounds_hi, up_axis: str, width: int, height: int) -> Camera:
    """A perspective camera that sees the whole bounding sphere of [bounds_lo, bounds_hi].

    The camera looks at the box centre from :data:`AUTO_VIEW_DIRECTION` ``[up_axis]``
    with the world up axis up.  Its aperture has the image's aspect ratio, and it
    stands at distance ``r / sin(half_fov)`` where ``half_fov`` is the smaller half
    field of view, so the bounding sphere (radius r) touches the frame on the
    narrower side.  The clipping range is [d - r, d + r] widened by
    :data:`AUTO_CLIP_MARGIN`.

    Args:
        bounds_lo: [3] world-space minimum corner.
        bounds_hi: [3] world-space maximum corner.
        up_axis: the stage up axis, "Y" or "Z".
        width: image width [pixels].
        height: image height [pixels].

    Raises:
        StageError: non-finite bounds, or bounds so large the camera would stand beyond float32.
        ValueError: unknown up axis or non-positive image size.
    """
    if up_axis not in AUTO_VIEW_DIRECTION:
        raise ValueError(f"up_axis must be 'Y' or 'Z', got {up_axis!r}")
    if width <= 0 or height <= 0:
        raise ValueError(f"image size must be positive, got {width}x{height}")
    lo = np.asarray(bounds_lo, dtype=np.float64).reshape(3)
    hi = np.asarray(bounds_hi, dtype=np.float64).reshape(3)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise StageError("scene bounds are not finite; cannot place an automatic camera")
    center = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    if radius <= 0.0:
        radius = AUTO_DEGENERATE_RADIUS

    hap = AUTO_HORIZONTAL_APERTURE
    vap = hap * height / width
    half_fov = math.atan(0.5 * min(hap, vap) / AUTO_FOCAL_LENGTH)
    distance = radius / math.sin(half_fov)

    view_dir = AUTO_VIEW_DIRECTION[up_axis]
    eye = center + distance * view_dir
    forward = -view_dir
    right = np.cross(forward, AUTO_UP[up_axis])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    m = np.eye(4)
    m[:3, 0] = right
    m[:3, 1] = up
    m[:3, 2] = -forward
    m[:3, 3] = eye
    if np.abs(eye).max() > CAMERA_POSITION_MAX:  # it would overflow the float32 camera (a raw numpy warning)
        raise StageError(f"{AUTO_CAMERA_PATH}: no camera in the stage, and an automatic camera framing bounds "
                         f"up to {np.abs(np.concatenate([lo, hi])).max():.3g} would stand beyond the float32 range "
                         "the renderer works in; add a camera to the stage")

    near = (distance - radius) * (1.0 - AUTO_CLIP_MARGIN)
    far = (distance + radius) * (1.0 + AUTO_CLIP_MARGIN)
    return Camera(
        path=AUTO_CAMERA_PATH,
        camera_to_world=m,
        projection=Projection.PERSPECTIVE,
        focal_length=AUTO_FOCAL_LENGTH,
        horizontal_aperture=hap,
        vertical_aperture=vap,
        horizontal_aperture_offset=0.0,
        vertical_aperture_offset=0.0,
        clipping_range=(near, far),
    )
