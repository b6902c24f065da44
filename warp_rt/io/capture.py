"""A rendered Film as one camera capture of a ROS 2 recording (the arrays McapRecorder.add_capture takes)."""

from __future__ import annotations

import logging
import math

import numpy as np

_LOG = logging.getLogger("warp_rt")


def film_seconds(film, time_codes_per_second: float) -> float:
    """The Film's time on the stage's clock [s]: its time code / timeCodesPerSecond (0 at the default time)."""
    code = float(film.metadata.get("timeCode", float("nan")))
    return code / float(time_codes_per_second) if math.isfinite(code) else 0.0


def record_film(rec, film, seconds: float, exposure: float | str = 0.0) -> list[str]:
    """Add ``film`` to the recorder ``rec``: the tone-mapped beauty (rgb8, as the PNG preview), the
    ``camera.json`` calibration as CameraInfo, ``distance_to_image_plane`` [m] as 32FC1 depth when rendered,
    and the optical frame's pose (metres).  Returns the topics written."""
    from ..core.lens import USD_TO_CV
    from ..output.png import to_srgb8
    from .ros2 import in_metres

    beauty = np.asarray(film.beauty)
    if exposure == "auto":
        from ..core.exposure import auto_exposure_stops

        exposure = auto_exposure_stops(beauty)
    mpu = float(film.metadata.get("metersPerUnit", 1.0))
    calib = film.metadata.get("calibration")
    camera = str(film.metadata.get("camera", "camera"))
    if calib is not None:
        pose = np.asarray(calib["T_world_camera"], np.float64)
    else:
        _LOG.warning("%s: an orthographic camera has no ROS camera model: no CameraInfo in %s", camera, rec.path)
        pose = np.asarray(film.metadata["cameraToWorld"], np.float64).T @ USD_TO_CV
    depth = film.aovs.get("distance_to_image_plane")
    if depth is not None:
        depth = (np.asarray(depth, np.float64) * mpu).astype(np.float32)
    return rec.add_capture(to_srgb8(beauty, float(exposure)), seconds, camera, calibration=calib, depth=depth,
                           camera_to_world=in_metres(pose, mpu))
