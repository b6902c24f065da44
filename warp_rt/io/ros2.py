"""ROS 2 messages from warp_rt's arrays (plain dicts that ``mcap-ros2-support`` encodes; pure numpy).

Conventions (ROS REP 103 / 105 / 118):

* Stamps are seconds on the stage's clock: time code / timeCodesPerSecond (the default time is 0).
* Lengths are metres (a stage in centimetres is scaled by its metersPerUnit).
* A lidar's frame is the sensor's own (REP 103: +X forward, +Y left, +Z up), named after its prim
  (``/World/Car/Lidar`` -> ``Lidar``); a camera's frame is its optical frame (OpenCV axes: x right,
  y down, z forward), ``<camera>_optical``.  ``world`` is the stage's world frame (its up axis kept).
* Depth images are ``32FC1`` metres along the optical axis (REP 118), +Inf where nothing is hit.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ..core.errors import SettingsError

#: numpy kind + size -> sensor_msgs/PointField datatype.
POINT_FIELD_TYPES = {("i", 1): 1, ("u", 1): 2, ("i", 2): 3, ("u", 2): 4, ("i", 4): 5, ("u", 4): 6, ("f", 4): 7,
                     ("f", 8): 8}
WORLD_FRAME = "world"
OPTICAL_SUFFIX = "_optical"


def frame_name(prim_path: str) -> str:
    """A ROS frame / topic name for a prim: its last path element, characters outside [A-Za-z0-9_] as ``_``."""
    leaf = str(prim_path).rstrip("/").rsplit("/", 1)[-1] or "sensor"
    name = re.sub(r"[^A-Za-z0-9_]", "_", leaf)
    return name if not name[0].isdigit() else f"_{name}"


def stamp(seconds: float) -> dict:
    """builtin_interfaces/Time of a time in seconds (nanoseconds rounded to nearest)."""
    if not math.isfinite(seconds):
        raise SettingsError(f"stamp must be a finite time in seconds, got {seconds!r}")
    ns = round(seconds * 1e9)
    sec, nanosec = divmod(ns, 1_000_000_000)
    return {"sec": int(sec), "nanosec": int(nanosec)}


def stamp_ns(seconds: float) -> int:
    """The stamp in integer nanoseconds (an MCAP log time: clamped at 0, MCAP times are unsigned)."""
    t = stamp(seconds)
    return max(0, t["sec"] * 1_000_000_000 + t["nanosec"])


def header(seconds: float, frame_id: str) -> dict:
    return {"stamp": stamp(seconds), "frame_id": str(frame_id)}


def point_fields(dtype: np.dtype) -> list[dict]:
    """sensor_msgs/PointField entries of a structured dtype, in its field order (offsets in bytes)."""
    fields = []
    for name in dtype.names:
        sub, offset = dtype.fields[name][:2]
        key = (sub.kind, sub.itemsize)
        if key not in POINT_FIELD_TYPES or sub.shape:
            raise SettingsError(f"point field {name!r} ({sub}): PointCloud2 holds only scalar ints and floats")
        fields.append({"name": name, "offset": int(offset), "datatype": POINT_FIELD_TYPES[key], "count": 1})
    return fields


def packed_little_endian(points: np.ndarray) -> np.ndarray:
    """The points with their fields packed back to back (no padding), little-endian: the cloud's bytes."""
    if not isinstance(points, np.ndarray) or points.dtype.names is None:
        raise SettingsError("a point cloud must be a numpy structured array")
    dtype = np.dtype([(n, points.dtype.fields[n][0].newbyteorder("<")) for n in points.dtype.names])
    out = np.empty(points.shape[0] if points.ndim else 0, dtype)
    for n in dtype.names:
        out[n] = points[n]
    return out


def point_cloud2(points: np.ndarray, seconds: float, frame_id: str) -> dict:
    """sensor_msgs/msg/PointCloud2 of a structured array [N] (one row, unordered, dense)."""
    packed = packed_little_endian(np.ravel(points))
    n = int(packed.shape[0])
    step = int(packed.dtype.itemsize)  # = the sum of the field sizes (packed)
    return {
        "header": header(seconds, frame_id), "height": 1, "width": n, "fields": point_fields(packed.dtype),
        "is_bigendian": False, "point_step": step, "row_step": step * n, "data": packed.tobytes(),
        "is_dense": True,
    }


def image(array: np.ndarray, seconds: float, frame_id: str) -> dict:
    """sensor_msgs/msg/Image: [H, W, 3] uint8 -> ``rgb8``; [H, W] float32 -> ``32FC1`` (little-endian)."""
    a = np.asarray(array)
    if a.ndim == 3 and a.shape[2] == 3 and a.dtype == np.uint8:
        encoding, channels = "rgb8", 3
    elif a.ndim == 2 and a.dtype == np.float32:
        encoding, channels = "32FC1", 1
    else:
        raise SettingsError(f"image: expected [H, W, 3] uint8 or [H, W] float32, got {a.shape} {a.dtype}")
    a = np.ascontiguousarray(a, a.dtype.newbyteorder("<"))
    h, w = a.shape[:2]
    return {"header": header(seconds, frame_id), "height": int(h), "width": int(w), "encoding": encoding,
            "is_bigendian": 0, "step": int(w * channels * a.dtype.itemsize), "data": a.tobytes()}


def ros_distortion(calib: dict) -> tuple[str, list[float]] | None:
    """(distortion_model, D) of a ``camera.json`` calibration in ROS's terms, or None when ROS has no model.

    ``pinhole`` -> plumb_bob with zeros; OpenCV's pinhole -> ``plumb_bob`` (k1 k2 p1 p2 k3) or
    ``rational_polynomial`` (k1 k2 p1 p2 k3 k4 k5 k6) when k4..k6 are used; OpenCV's fisheye (and
    Kannala-Brandt K3, written as OpenCV's fisheye in camera.json) -> ``equidistant`` (k1..k4).
    None: f-theta, and OpenCV's thin-prism terms s1..s4.
    """
    model = calib.get("model")
    d = [float(c) for c in calib.get("dist_coeffs", [])]
    if model == "pinhole":
        return "plumb_bob", [0.0] * 5
    if model == "opencvPinhole":
        d = (d + [0.0] * 12)[:12]
        if any(d[8:12]):
            return None
        return ("rational_polynomial", d[:8]) if any(d[5:8]) else ("plumb_bob", d[:5])
    if model == "opencvFisheye" or calib.get("opencv_model") == "fisheye":
        return "equidistant", (d + [0.0] * 4)[:4]
    return None


def camera_info(calib: dict, seconds: float, frame_id: str) -> dict | None:
    """sensor_msgs/msg/CameraInfo of a ``camera.json`` calibration (K, D as written there; R = I, P = [K | 0]),
    or None when ROS has no model of the lens (:func:`ros_distortion`)."""
    dist = ros_distortion(calib)
    if dist is None:
        return None
    k = np.asarray(calib["K"], np.float64).reshape(3, 3)
    p = np.zeros((3, 4))
    p[:, :3] = k
    return {"header": header(seconds, frame_id), "height": int(calib["height"]), "width": int(calib["width"]),
            "distortion_model": dist[0], "d": [float(v) for v in dist[1]], "k": k.reshape(-1).tolist(),
            "r": np.eye(3).reshape(-1).tolist(), "p": p.reshape(-1).tolist(), "binning_x": 0, "binning_y": 0,
            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}


def in_metres(rigid: np.ndarray, meters_per_unit: float) -> np.ndarray:
    """A rigid [4, 4] pose in scene units with its translation in metres."""
    m = np.array(rigid, np.float64)
    m[:3, 3] *= float(meters_per_unit)
    return m


def transform(parent_to_child: np.ndarray, seconds: float, parent: str, child: str) -> dict:
    """geometry_msgs/TransformStamped: the pose of ``child`` in ``parent`` ([4, 4] child-to-parent, metres)."""
    from scipy.spatial.transform import Rotation

    m = np.asarray(parent_to_child, np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise SettingsError(f"transform {parent} -> {child}: needs a finite 4x4 matrix")
    x, y, z, w = Rotation.from_matrix(m[:3, :3]).as_quat()
    t = m[:3, 3]
    return {"header": header(seconds, parent), "child_frame_id": str(child),
            "transform": {"translation": {"x": float(t[0]), "y": float(t[1]), "z": float(t[2])},
                          "rotation": {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}}}
