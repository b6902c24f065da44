"""``kitti``: the KITTI object benchmark's layout (warp_rt.io.kitti), one 6-digit name per item.

================================  ===================================================================
``image_2/NNNNNN.png``            RGB uint8, the sRGB beauty
``velodyne/NNNNNN.bin``           float32 [N, 4] x y z reflectance (jobs with a ``[lidar]`` table)
``calib/NNNNNN.txt``              P0..P3 = [K | 0], R0_rect = I, Tr_velo_to_cam (identity without a
                                  lidar), Tr_imu_to_velo = I
``label_2/NNNNNN.txt``            one line per labelled visible instance: type (its semantic label),
                                  truncation (the part of its projected box outside the image),
                                  occlusion (0/1/2 from the occluded fraction of its mask), alpha,
                                  the tight 2D box of its mask, its oriented box in the camera frame
================================  ===================================================================

KITTI's images are rectified pinhole images: a camera with lens distortion (or an orthographic one) is
refused with one line naming it.
"""

from __future__ import annotations

import numpy as np

from . import ItemContext, write_bytes, write_png


def kitti_name(frame: str) -> str:
    return f"{int(frame):06d}"


def camera_from_world_m(model, meters_per_unit: float) -> np.ndarray:
    """[4, 4] world (metres) -> KITTI camera frame (metres) of a CameraModel."""
    from ...io.kitti import USD_TO_CAM

    c2w = np.array(model.camera_to_world, np.float64)
    c2w[:3, 3] *= meters_per_unit
    return USD_TO_CAM @ np.linalg.inv(c2w)


def label_lines(ctx: ItemContext) -> list[str]:
    """The ``label_2`` lines of an item's labelled annotations (KITTI camera frame, metres)."""
    from ...io import kitti

    mpu = float(ctx.scene.metrics.meters_per_unit)
    to_m = np.diag([mpu, mpu, mpu, 1.0])
    lines = []
    for a in ctx.annotations:
        if not a.label:
            continue
        h, w, l, loc, ry = kitti.oriented_box(a.box_lo, a.box_hi, to_m @ kitti.USD_TO_CAM @ a.object_to_camera)
        x0, y0, x1, y1 = a.tight
        lines.append(kitti.label_line(kitti.kitti_type(a.label), kitti.truncation(a.loose_extent, ctx.model.width,
                                                                                   ctx.model.height),
                                      kitti.occlusion_level(1.0 - a.visible_fraction), (x0, y0, x1, y1), h, w, l,
                                      loc, ry))
    return lines


class KittiWriter:
    """KITTI object layout (see the module docstring)."""

    def write_item(self, ctx: ItemContext) -> list[str]:
        from ...core.errors import SettingsError
        from ...io import kitti
        from ...io.ros2 import ros_distortion
        from ...output.png import to_srgb8

        calib = ctx.film.metadata.get("calibration")
        dist = ros_distortion(calib) if calib is not None else None
        if calib is None or dist is None or any(dist[1]) or dist[0] == "equidistant":
            raise SettingsError(f"kitti writer: camera {ctx.camera.path} is not an undistorted pinhole "
                                f"({calib['model'] if calib else 'orthographic'}): KITTI needs rectified images")
        n, out = kitti_name(ctx.frame), ctx.out_dir
        mpu = float(ctx.scene.metrics.meters_per_unit)
        cam_from_world = camera_from_world_m(ctx.model, mpu)
        files = [write_png(out, f"image_2/{n}.png", to_srgb8(np.asarray(ctx.film.beauty)))]
        velo_to_cam = np.eye(4)
        scan = ctx.sensors.get("lidar_scan")
        if scan is not None:
            files.append(write_bytes(out, f"velodyne/{n}.bin", kitti.velodyne(scan.points).astype("<f4").tobytes()))
            if ctx.sensors.get("lidar_config", {}).get("frame") == "world":
                velo_to_cam = cam_from_world
            else:
                from ...io.ros2 import in_metres

                velo_to_cam = cam_from_world @ in_metres(scan.sensor_to_world, mpu)
        files.append(write_bytes(out, f"calib/{n}.txt", kitti.calib_text(np.asarray(calib["K"]), velo_to_cam).encode()))
        lines = label_lines(ctx)
        files.append(write_bytes(out, f"label_2/{n}.txt", "".join(line + "\n" for line in lines).encode()))
        return files

    def finish(self, out_dir: str, records: list[dict], padding: int) -> list[str]:
        return []
