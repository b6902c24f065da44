"""The ``camera.json`` sidecar: a render's camera calibration (intrinsics, distortion in OpenCV's terms)."""

from __future__ import annotations

import json
import os

from .atomic import atomic_write


def write_camera_json(calib: dict, exr_path: str) -> str:
    """Write ``OUT.camera.json`` beside ``OUT.exr`` atomically (``calib``: warp_rt.core.lens.calibration's
    dict); returns its path."""
    stem, _ = os.path.splitext(os.fspath(exr_path))
    path = f"{stem}.camera.json"
    with atomic_write(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(calib, f, indent=2)
            f.write("\n")
    return path
