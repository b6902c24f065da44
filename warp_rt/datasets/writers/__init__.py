"""Item writers: a registry of name -> Writer (``output.writers`` in a job file).

A writer knows only an :class:`ItemContext` (the Film, its Scene and camera model,
the annotations): ``write_item`` writes one item's files into the output folder
and returns their paths relative to it; ``finish`` writes job-level files (a COCO
file gathering every item) from the manifest records of the finished items.

This is the seam for other sensors: the lidar writer (``lidar_ply``: PLY clouds from
``warp_rt.sensors.lidar``, added to every job with a ``[lidar]`` table) reads its sensor
output from ``ItemContext.sensors``.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ...output.atomic import atomic_write


@dataclass
class ItemContext:
    """What a writer gets for one item.

    Attributes:
        out_dir: the job's output folder.
        frame: the zero-padded item index used in file names ("0007").
        item: the ``warp_rt.datasets.job.Item``.
        film: the rendered ``warp_rt.Film``.
        scene: the ``warp_rt.core.scene.Scene`` it was rendered from.
        model: the ``warp_rt.core.camera_model.CameraModel`` of the image.
        camera: the ``warp_rt.core.scene.Camera``.
        annotations: list of ``InstanceAnnotation`` (visible instances).
        sensors: other sensor outputs by name (lidar, when a job has one).
    """

    out_dir: str
    frame: str
    item: object
    film: object
    scene: object
    model: object
    camera: object
    annotations: list
    sensors: dict = field(default_factory=dict)


class Writer(Protocol):
    def write_item(self, ctx: ItemContext) -> list[str]: ...

    def finish(self, out_dir: str, records: list[dict], padding: int) -> list[str]: ...


WRITERS: dict[str, Writer] = {}


def register_writer(name: str, writer: Writer) -> None:
    """Make ``writer`` available as ``output.writers = [name]``."""
    WRITERS[name] = writer


def write_bytes(out_dir: str, rel: str, data: bytes) -> str:
    """Write ``data`` atomically to ``out_dir/rel`` (folders created); returns ``rel``."""
    path = os.path.join(out_dir, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with atomic_write(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
    return rel


def write_json(out_dir: str, rel: str, value) -> str:
    """Canonical JSON (sorted keys, no spaces): the same value gives the same bytes."""
    return write_bytes(out_dir, rel, json.dumps(value, sort_keys=True, separators=(",", ":")).encode())


def write_npy(out_dir: str, rel: str, array: np.ndarray) -> str:
    import io

    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=False)
    return write_bytes(out_dir, rel, buf.getvalue())


def write_png(out_dir: str, rel: str, array: np.ndarray) -> str:
    """uint8 [H, W] / [H, W, 3|4] or uint16 [H, W] array -> PNG (Pillow; no time stamps, same bytes)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(array)).save(buf, format="PNG")
    return write_bytes(out_dir, rel, buf.getvalue())


def sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _register_builtin() -> None:
    from .basic import BasicWriter
    from .coco import CocoWriter
    from .kitti import KittiWriter
    from .lidar_ply import LidarPlyWriter
    from .mcap_writer import McapSequenceWriter, McapWriter

    register_writer("basic", BasicWriter())
    register_writer("coco", CocoWriter())
    register_writer("lidar_ply", LidarPlyWriter())
    register_writer("mcap", McapWriter())  # ROS 2 recording per item (warp_rt.io)
    register_writer("mcap_sequence", McapSequenceWriter())  # ... and one of the whole job
    register_writer("kitti", KittiWriter())  # KITTI object layout (warp_rt.io.kitti)


_register_builtin()
