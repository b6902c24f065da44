"""Read ``UsdGeom.Camera`` prims into :class:`warp_rt.core.scene.Camera`; frame a scene automatically.

Cameras are not gprims: their ``visibility`` does not hide them, so every active,
defined camera is returned (in stage traversal order).  Instance proxies are
included (a camera inside an instanceable asset is still a camera).

Exposure is read through ``UsdGeom.Camera.ComputeLinearExposureScale()`` (the beauty is
multiplied by it).  Stereo, depth of field (fStop/focusDistance), shutter and clippingPlanes
are not modelled; each is reported once per camera in the WarningLog when authored
to a value that would change the image.
"""

from __future__ import annotations

import math

import numpy as np
from pxr import Gf, Usd, UsdGeom

from ..core.errors import StageError
from ..core.scene import Camera, Projection, WarningLog

#: Relative tolerance for "the camera transform has no scale".
SCALE_TOLERANCE = 1e-6

from ..core.auto_camera import CAMERA_POSITION_MAX  # noqa: E402  (one home: the automatic camera's module)


def _matrix(gf: Gf.Matrix4d) -> np.ndarray:
    """Gf row-vector matrix -> [4, 4] float64 column-vector matrix."""
    return np.array(gf, dtype=np.float64).T


def _check_finite(path: str, name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise StageError(f"{path}: {name} is NaN or Inf")
    return value


def read_camera(prim: Usd.Prim, time: Usd.TimeCode, xform_cache: UsdGeom.XformCache, warnings: WarningLog) -> Camera:
    """Convert one ``UsdGeom.Camera`` prim.

    Raises:
        StageError: NaN/Inf values, non-positive focal length or apertures, or an
            invalid clipping range (names the prim and attribute).
    """
    cam = UsdGeom.Camera(prim)
    path = str(prim.GetPath())
    projection_token = cam.GetProjectionAttr().Get(time)
    if projection_token == UsdGeom.Tokens.orthographic:
        projection = Projection.ORTHOGRAPHIC
    elif projection_token == UsdGeom.Tokens.perspective:
        projection = Projection.PERSPECTIVE
    else:
        raise StageError(f"{path}: projection {projection_token!r} is neither perspective nor orthographic")

    focal = _check_finite(path, "focalLength", cam.GetFocalLengthAttr().Get(time))
    hap = _check_finite(path, "horizontalAperture", cam.GetHorizontalApertureAttr().Get(time))
    vap = _check_finite(path, "verticalAperture", cam.GetVerticalApertureAttr().Get(time))
    hoff = _check_finite(path, "horizontalApertureOffset", cam.GetHorizontalApertureOffsetAttr().Get(time))
    voff = _check_finite(path, "verticalApertureOffset", cam.GetVerticalApertureOffsetAttr().Get(time))
    clip = cam.GetClippingRangeAttr().Get(time)
    near = _check_finite(path, "clippingRange", clip[0])
    far = _check_finite(path, "clippingRange", clip[1])

    if projection == Projection.PERSPECTIVE and focal <= 0.0:
        raise StageError(f"{path}: focalLength must be positive, got {focal}")
    if hap <= 0.0 or vap <= 0.0:
        raise StageError(f"{path}: horizontalAperture and verticalAperture must be positive, got {hap}, {vap}")
    if not (0.0 <= near < far):
        raise StageError(f"{path}: clippingRange must satisfy 0 <= near < far, got ({near}, {far})")

    m = _matrix(xform_cache.GetLocalToWorldTransform(prim))
    if not np.all(np.isfinite(m)):
        raise StageError(f"{path}: camera transform contains NaN or Inf")
    if np.abs(m[:3, 3]).max() > CAMERA_POSITION_MAX:
        raise StageError(f"{path}: camera position {m[:3, 3].tolist()} is beyond the float32 range the "
                         "renderer works in")
    lin = m[:3, :3]
    if abs(np.linalg.det(lin)) < np.finfo(np.float64).tiny:
        raise StageError(f"{path}: camera transform is singular (zero scale)")
    gram = lin.T @ lin
    if not np.allclose(gram, np.eye(3), rtol=0.0, atol=SCALE_TOLERANCE * max(1.0, float(np.abs(gram).max()))):
        warnings.add("camera transform has scale or shear (ignored: camera made rigid)", path)

    exposure_scale = _check_finite(path, "exposure (ComputeLinearExposureScale)",
                                   cam.ComputeLinearExposureScale(time))
    if exposure_scale < 0.0:
        raise StageError(f"{path}: exposure attributes give a negative linear exposure scale {exposure_scale:g} "
                         "(exposure:time, exposure:iso, exposure:fStop and exposure:responsivity must be >= 0)")
    from .lens import read_lens

    lens = read_lens(prim, time, warnings)
    f_stop = _check_finite(path, "fStop", cam.GetFStopAttr().Get(time) or 0.0)
    focus = _check_finite(path, "focusDistance", cam.GetFocusDistanceAttr().Get(time) or 0.0)
    if f_stop < 0.0:
        raise StageError(f"{path}: fStop must be >= 0 (0 = pinhole), got {f_stop:g}")
    if f_stop > 0.0 and projection == Projection.PERSPECTIVE and not focus > 0.0:
        raise StageError(f"{path}: fStop {f_stop:g} needs a positive focusDistance [scene units], got {focus:g}")
    _warn_unsupported(cam, time, path, warnings)
    return Camera(
        path=path,
        camera_to_world=m,
        projection=projection,
        focal_length=focal,
        horizontal_aperture=hap,
        vertical_aperture=vap,
        horizontal_aperture_offset=hoff,
        vertical_aperture_offset=voff,
        clipping_range=(near, far),
        exposure_scale=exposure_scale,
        f_stop=f_stop if projection == Projection.PERSPECTIVE else 0.0,
        focus_distance=focus,
        lens=lens,
        exposure_time=max(_check_finite(path, "exposure:time", cam.GetExposureTimeAttr().Get(time)), 0.0),
    )


def _warn_unsupported(cam: UsdGeom.Camera, time: Usd.TimeCode, path: str, warnings: WarningLog) -> None:
    """Warn about authored camera features that would change the image (schema fallbacks are "off")."""
    fstop = cam.GetFStopAttr().Get(time)
    if fstop is not None and fstop > 0.0 and cam.GetProjectionAttr().Get(time) == UsdGeom.Tokens.orthographic:
        warnings.add("camera depth of field (fStop) on an orthographic camera not supported (no blur)", path)
    planes = cam.GetClippingPlanesAttr().Get(time)
    if planes is not None and len(planes) > 0:
        warnings.add("camera clippingPlanes not supported yet (ignored)", path)
    role = cam.GetStereoRoleAttr().Get(time)
    if role not in (None, UsdGeom.Tokens.mono):
        warnings.add("camera stereoRole not supported (rendered as mono)", path)


def read_cameras(
    stage: Usd.Stage, time: Usd.TimeCode, xform_cache: UsdGeom.XformCache, warnings: WarningLog
) -> tuple[Camera, ...]:
    """All active, defined ``UsdGeom.Camera`` prims, in traversal order (instance proxies included)."""
    predicate = Usd.TraverseInstanceProxies(Usd.PrimIsActive & Usd.PrimIsDefined & ~Usd.PrimIsAbstract)
    cameras = []
    for prim in stage.Traverse(predicate):
        if prim.IsA(UsdGeom.Camera):
            cameras.append(read_camera(prim, time, xform_cache, warnings))
    return tuple(cameras)


# The automatic camera lives in warp_rt.core.auto_camera (no pxr: the renderer uses it for
# hand-built Scenes too); re-exported here for the importer's callers.
from ..core.auto_camera import (  # noqa: E402, F401 (re-exports)
    AUTO_CAMERA_PATH,
    AUTO_CLIP_MARGIN,
    AUTO_DEGENERATE_RADIUS,
    AUTO_FOCAL_LENGTH,
    AUTO_HORIZONTAL_APERTURE,
    AUTO_UP,
    AUTO_VIEW_DIRECTION,
    auto_camera,
)
