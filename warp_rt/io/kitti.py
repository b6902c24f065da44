"""KITTI files (pure numpy): velodyne ``.bin`` clouds, ``calib`` text and ``label_2`` 3D boxes.

KITTI's conventions (the object benchmark's devkit, ``readme.txt`` and ``computeBox3D.m``):

* velodyne: float32 [N, 4] rows ``x y z reflectance`` (metres, the lidar's frame, +X forward, +Y left,
  +Z up; reflectance in [0, 1]), no header.
* calib: ``P0..P3`` (3x4 projection of the rectified cameras), ``R0_rect`` (3x3), ``Tr_velo_to_cam`` and
  ``Tr_imu_to_velo`` (3x4 rigid), row-major, one ``name: v v v ...`` line each.  warp_rt renders one
  camera: P0..P3 are all ``[K | 0]``, R0_rect the identity, imu = velodyne.
* camera frame: x right, y down, z forward (metres).  A label line is ``type truncated occluded alpha
  left top right bottom h w l x y z rotation_y``: (x, y, z) is the bottom centre of the box, the box's
  length l lies along its own x axis, height h along -y (up), width w along z, rotated by rotation_y
  about the camera's y axis; alpha = rotation_y - atan2(x, z) (the observation angle).
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..output.atomic import atomic_write
from ..core.errors import SettingsError

#: KITTI's own class spellings (lower-case semantic label -> type).
KITTI_TYPES = {"car": "Car", "van": "Van", "truck": "Truck", "pedestrian": "Pedestrian", "person": "Pedestrian",
               "person_sitting": "Person_sitting", "cyclist": "Cyclist", "tram": "Tram", "misc": "Misc"}
#: Occluded fraction (1 - visible / visible-alone) below which an object is KITTI occlusion 0, 1; else 2.
OCCLUSION_LEVELS = (0.1, 0.5)
#: USD camera axes (x right, y up, z back) -> KITTI's / OpenCV's (x right, y down, z forward).
USD_TO_CAM = np.diag([1.0, -1.0, -1.0, 1.0])


def velodyne(points: np.ndarray) -> np.ndarray:
    """[N, 4] float32 ``x y z reflectance`` of a lidar cloud (reflectance: the calibrated reflectivity
    clipped to [0, 1]; a cloud without it gets 0)."""
    if not isinstance(points, np.ndarray) or points.dtype.names is None or not {"x", "y", "z"} <= set(points.dtype.names):
        raise SettingsError("KITTI velodyne: needs a structured point array with x, y, z fields")
    out = np.zeros((points.shape[0], 4), np.float32)
    for i, name in enumerate("xyz"):
        out[:, i] = points[name]
    if "reflectivity" in points.dtype.names:
        out[:, 3] = np.clip(np.nan_to_num(points["reflectivity"].astype(np.float32)), 0.0, 1.0)
    return out


def write_velodyne(path: str | os.PathLike, points: np.ndarray) -> None:
    """Write :func:`velodyne` of ``points`` to ``path`` (raw little-endian float32), atomically."""
    data = velodyne(points).astype("<f4").tobytes()
    with atomic_write(path) as tmp, open(tmp, "wb") as f:
        f.write(data)


def read_velodyne(path: str | os.PathLike) -> np.ndarray:
    """[N, 4] float32 of a velodyne file (for tests and tools)."""
    return np.fromfile(os.fspath(path), dtype="<f4").reshape(-1, 4)


def _row(values) -> str:
    return " ".join(f"{float(v):.12e}" for v in np.asarray(values, np.float64).reshape(-1))


def calib_text(K: np.ndarray, velo_to_cam: np.ndarray) -> str:
    """KITTI calib file text of one camera (K [3, 3], px) and a lidar (velo_to_cam [4, 4] rigid, metres)."""
    p = np.zeros((3, 4))
    p[:, :3] = np.asarray(K, np.float64)
    lines = [f"P{i}: {_row(p)}" for i in range(4)]
    lines += [f"R0_rect: {_row(np.eye(3))}", f"Tr_velo_to_cam: {_row(np.asarray(velo_to_cam)[:3, :4])}",
              f"Tr_imu_to_velo: {_row(np.eye(4)[:3])}"]
    return "\n".join(lines) + "\n"


def read_calib(text: str) -> dict[str, np.ndarray]:
    """name -> float64 array (3x4 or 3x3) of a calib file's text (for tests and tools)."""
    out = {}
    for line in text.splitlines():
        if ":" in line:
            name, values = line.split(":", 1)
            v = np.array(values.split(), np.float64)
            out[name.strip()] = v.reshape(3, -1)
    return out


def kitti_type(label: str) -> str:
    """The KITTI type of a semantic label ("class:car" or "car" -> "Car"; other labels capitalised)."""
    text = label.split(":", 1)[1] if ":" in label else label
    text = text.strip().replace(" ", "_")
    return KITTI_TYPES.get(text.lower(), text[:1].upper() + text[1:]) or "DontCare"


def oriented_box(lo: np.ndarray, hi: np.ndarray, object_to_cam: np.ndarray) -> tuple[float, float, float,
                                                                                       np.ndarray, float]:
    """KITTI's (h, w, l, bottom-centre location [3], rotation_y) of a local box in the camera frame.

    Args:
        lo, hi: [3] the local box [object units].
        object_to_cam: [4, 4] object-to-camera (KITTI axes, metres; scale allowed).

    The local axis nearest the camera's vertical is the height; of the two others the lower-indexed one
    (the object's x, unless x is vertical) is the length, whose direction in the x-z plane gives rotation_y.
    """
    m = np.asarray(object_to_cam, np.float64)
    axes = m[:3, :3] * (np.asarray(hi, np.float64) - np.asarray(lo, np.float64))  # edge vectors (columns)
    length = np.linalg.norm(axes, axis=0)
    if not np.all(length > 0):
        raise SettingsError("KITTI label: an instance with a flat or empty box")
    v = int(np.argmax(np.abs(axes[1]) / length))
    lidx, widx = [i for i in range(3) if i != v]
    centre = m[:3, :3] @ (0.5 * (np.asarray(lo, np.float64) + np.asarray(hi, np.float64))) + m[:3, 3]
    h, w, l = float(length[v]), float(length[widx]), float(length[lidx])
    d = axes[:, lidx]
    ry = math.atan2(-d[2], d[0])  # R_y(ry) @ (1, 0, 0) = (cos ry, 0, -sin ry)
    location = centre + np.array([0.0, 0.5 * h, 0.0])
    return h, w, l, location, ry


def box_corners(h: float, w: float, l: float, location: np.ndarray, ry: float) -> np.ndarray:
    """[8, 3] corners of a KITTI box in the camera frame (the devkit's computeBox3D order)."""
    x = np.array([l, l, -l, -l, l, l, -l, -l]) / 2
    y = np.array([0, 0, 0, 0, -h, -h, -h, -h], np.float64)
    z = np.array([w, -w, -w, w, w, -w, -w, w]) / 2
    c, s = math.cos(ry), math.sin(ry)
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return (rot @ np.stack([x, y, z])).T + np.asarray(location, np.float64)


def wrap_angle(a: float) -> float:
    """An angle in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def occlusion_level(occluded_fraction: float) -> int:
    """KITTI's occluded flag: 0 fully visible, 1 partly occluded, 2 largely occluded (:data:`OCCLUSION_LEVELS`)."""
    part, large = OCCLUSION_LEVELS
    return 0 if occluded_fraction < part else (1 if occluded_fraction < large else 2)


def truncation(extent: tuple[float, float, float, float], width: int, height: int) -> float:
    """The fraction of the object's projected extent (u0, v0, u1, v1) [px] outside the image, in [0, 1]."""
    u0, v0, u1, v1 = extent
    area = max(u1 - u0, 0.0) * max(v1 - v0, 0.0)
    if area <= 0.0:
        return 0.0
    inside = max(min(u1, width) - max(u0, 0.0), 0.0) * max(min(v1, height) - max(v0, 0.0), 0.0)
    return float(min(max(1.0 - inside / area, 0.0), 1.0))


def label_line(kind: str, truncated: float, occluded: int, box2d: tuple[float, float, float, float], h: float,
               w: float, l: float, location: np.ndarray, ry: float) -> str:
    """One ``label_2`` line (KITTI's field order and precision)."""
    x, y, z = (float(c) for c in location)
    ry = wrap_angle(ry)
    alpha = wrap_angle(ry - math.atan2(x, z))
    left, top, right, bottom = (float(c) for c in box2d)
    return (f"{kind} {truncated:.2f} {int(occluded)} {alpha:.2f} {left:.2f} {top:.2f} {right:.2f} {bottom:.2f} "
            f"{h:.2f} {w:.2f} {l:.2f} {x:.2f} {y:.2f} {z:.2f} {ry:.2f}")


def read_labels(text: str) -> list[dict]:
    """Parse ``label_2`` text into dicts (for tests and tools)."""
    out = []
    for line in text.splitlines():
        f = line.split()
        if not f:
            continue
        v = [float(x) for x in f[1:]]
        out.append({"type": f[0], "truncated": v[0], "occluded": int(v[1]), "alpha": v[2], "bbox": v[3:7],
                    "dimensions": v[7:10], "location": v[10:13], "rotation_y": v[13]})
    return out
