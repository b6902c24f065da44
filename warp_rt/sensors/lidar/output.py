"""Lidar outputs: PLY point clouds (plyfile) and organized range-image EXRs (OpenEXR), written atomically.

``write_ply`` is the one PLY writer of the project (datasets reuse it): a structured array becomes the
``vertex`` element, field by field, little-endian binary by default.
"""

from __future__ import annotations

import os

import numpy as np

from ...output.atomic import atomic_write
from ...core.errors import SettingsError


def check_output_path(path: str, suffix: str, option: str) -> None:
    """SettingsError unless ``path`` ends in ``suffix`` in an existing folder (checked before any work)."""
    folder = os.path.dirname(os.path.abspath(path))
    if not str(path).lower().endswith(suffix):
        raise SettingsError(f"{option} {path}: the file must end in {suffix}")
    if not os.path.isdir(folder):
        raise SettingsError(f"{option} {path}: folder {folder} does not exist")


def write_ply(path, points: np.ndarray, binary: bool = True, comments: tuple[str, ...] = ()) -> None:
    """Write a structured array as a PLY ``vertex`` element (one property per field), atomically.

    Raises:
        SettingsError: ``points`` is not a structured array, or the path cannot be written.
    """
    from plyfile import PlyData, PlyElement

    path = os.fspath(path)
    if not isinstance(points, np.ndarray) or points.dtype.names is None:
        raise SettingsError(f"write_ply {path}: needs a numpy structured array of points")
    element = PlyElement.describe(np.ascontiguousarray(points), "vertex")
    data = PlyData([element], text=not binary, byte_order="<", comments=list(comments))
    with atomic_write(path) as tmp:
        data.write(tmp)


def read_ply(path) -> np.ndarray:
    """The ``vertex`` element of a PLY file as a structured array (for tests and tools)."""
    from plyfile import PlyData

    return PlyData.read(os.fspath(path))["vertex"].data


def write_range_image(path, result) -> None:
    """Write a ScanResult's organized images as one EXR: ``range`` [m] (0: no return), ``intensity``,
    ``reflectivity`` (FLOAT) and ``instance_id`` (UINT), rows = rings, columns = columns."""
    import OpenEXR

    path = os.fspath(path)
    channels = {
        "range": np.ascontiguousarray(result.range_image, np.float32),
        "intensity": np.ascontiguousarray(result.intensity_image, np.float32),
        "reflectivity": np.ascontiguousarray(result.reflectivity_image, np.float32),
        "instance_id": np.ascontiguousarray(result.instance_image, np.uint32),
    }
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "lidar": str(result.spec.name), "rangeUnits": "m; 0 = no return"}
    with atomic_write(path) as tmp:
        try:
            OpenEXR.File(header, channels).write(tmp)
        except OSError as err:
            raise SettingsError(f"cannot write {path}: {err.strerror or err}") from None
