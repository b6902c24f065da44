"""Robotics outputs: ROS 2 recordings (MCAP) and KITTI files, from arrays (no CLI, no USD here).

* :class:`McapRecorder` (``warp_rt.io.recorder``): PointCloud2, Image, CameraInfo and TF messages in one
  ``.mcap`` file, encoded by ``mcap`` + ``mcap-ros2-support`` (imported when a recorder is made).
* ``warp_rt.io.kitti``: KITTI velodyne ``.bin`` clouds, ``calib`` text and ``label_2`` lines.

:data:`OUTPUT_FORMATS` is the one table that maps a command's ``-o`` suffix to its writer.
"""

from __future__ import annotations

import os

from ..core.errors import SettingsError

__all__ = ["OUTPUT_FORMATS", "McapRecorder", "output_format"]

#: command -> {-o suffix: format}: how ``warp-rt lidar`` and ``warp-rt render`` pick a writer.
OUTPUT_FORMATS = {
    "lidar": {".ply": "ply", ".bin": "kitti", ".mcap": "mcap"},
    "render": {".exr": "exr", ".mcap": "mcap"},
    "radar": {".ply": "ply", ".mcap": "mcap"},
}


def output_format(command: str, path: str, option: str = "-o") -> str:
    """The format of ``path`` for ``command`` (by suffix, any case), checked before any work.

    Raises:
        SettingsError: an unknown suffix, or a folder that does not exist (one line naming the path).
    """
    formats = OUTPUT_FORMATS[command]
    suffix = os.path.splitext(str(path))[1].lower()
    if suffix not in formats:
        raise SettingsError(f"{option} {path}: the file must end in {', '.join(formats)}")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise SettingsError(f"{option} {path}: folder {folder} does not exist")
    return formats[suffix]


def __getattr__(name: str):
    if name == "McapRecorder":  # lazily: the recorder imports mcap
        from .recorder import McapRecorder

        return McapRecorder
    raise AttributeError(f"module 'warp_rt.io' has no attribute {name!r}")
