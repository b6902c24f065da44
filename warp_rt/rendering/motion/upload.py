"""Host -> device: motion-blur key tables (moving objects, cameras and lights) and deforming meshes.

Builds the ``MotionData`` sub-struct of SceneData (``warp_rt.rendering.device.types``) and the camera's
shutter fields; the device side that reads them is ``warp_rt.rendering.motion.device``.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..device.types import CameraData, MotionData
from ..accel.bounds import round_down, round_up


def deform_rows(motion, prototypes, device: str, keep: list) -> dict:
    """Host: the deforming prototypes' tables and triangle BVHs (boxes: union over the keys, padded
    outwards by a relative 1e-6 of the prototype's size and rounded outwards to float32)."""
    n_proto = max(len(prototypes), 1)
    bvh = np.zeros(n_proto, np.uint64)
    t_first = np.zeros(n_proto, np.int32)
    t_count = np.zeros(n_proto, np.int32)
    p_first = np.zeros(n_proto, np.int32)
    p_num = np.zeros(n_proto, np.int32)
    tri_first = np.zeros(n_proto, np.int32)
    times, points, tris = [np.zeros(1, np.float32)], [np.zeros((1, 3), np.float32)], [np.zeros(3, np.int32)]
    rows_t, rows_p, rows_tri = 1, 1, 3
    for index, keys in sorted((motion.prototypes if motion is not None else {}).items()):
        proto = prototypes[index]
        tri = np.asarray(proto.triangles, np.int32).reshape(-1, 3)
        if not len(tri):
            continue
        corners = keys.points[:, tri]  # [K, T, 3, 3]
        lo = corners.min(axis=(0, 2)).astype(np.float64)
        hi = corners.max(axis=(0, 2)).astype(np.float64)
        pad = 1e-6 * float(np.linalg.norm(hi.max(0) - lo.min(0))) + 1e-30
        b_lo = wp.array(round_down(lo - pad), dtype=wp.vec3, device=device)
        b_hi = wp.array(round_up(hi + pad), dtype=wp.vec3, device=device)
        tree = wp.Bvh(b_lo, b_hi)
        keep += [b_lo, b_hi, tree]
        bvh[index] = tree.id
        t_first[index], t_count[index] = rows_t, len(keys.times)
        p_first[index], p_num[index] = rows_p, keys.points.shape[1]
        tri_first[index] = rows_tri
        times.append(keys.times.astype(np.float32))
        points.append(keys.points.reshape(-1, 3).astype(np.float32))
        tris.append(tri.reshape(-1))
        rows_t += len(keys.times)
        rows_p += keys.points.shape[0] * keys.points.shape[1]
        rows_tri += tri.size
    return {"bvh": bvh, "t_first": t_first, "t_count": t_count, "p_first": p_first, "p_num": p_num,
            "tri_first": tri_first, "times": np.concatenate(times), "points": np.concatenate(points),
            "tris": np.concatenate(tris)}


def motion_rows(motion, inst_rows: np.ndarray, n_shape: int, camera_paths,
                light_paths=()) -> tuple[dict, dict, dict]:
    """Host: key tables for the device (numpy), camera path -> (first, count) and light path -> (first, count)
    (the moving ones among ``light_paths``: ``LightData.key_first/key_count``, build_emitters).

    Object rows are mesh placements (``inst_rows``, the drawn instance rows) then shapes, as in
    build_device_scene.
    """
    n_obj = len(inst_rows) + n_shape
    first = np.full(max(n_obj, 1), -1, np.int32)
    count = np.zeros(max(n_obj, 1), np.int32)
    parts = []
    rows = 0

    def add(keys) -> tuple[int, int]:
        nonlocal rows
        parts.append(keys)
        rows += len(keys.times)
        return rows - len(keys.times), len(keys.times)

    cams, lights = {}, {}
    if motion is not None:
        for obj, row in enumerate(inst_rows):
            k = motion.instances.get(int(row))
            if k is not None:
                first[obj], count[obj] = add(k)
        for j in range(n_shape):
            k = motion.shapes.get(j)
            if k is not None:
                first[len(inst_rows) + j], count[len(inst_rows) + j] = add(k)
        for path in camera_paths:
            k = motion.cameras.get(path)
            if k is not None:
                cams[path] = add(k)
        for path in light_paths:
            k = motion.lights.get(path)
            if k is not None and path not in lights:
                lights[path] = add(k)
    if parts:
        table = {
            "time": np.concatenate([k.times for k in parts]).astype(np.float32),
            "translation": np.concatenate([k.translation for k in parts]).astype(np.float32),
            "rotation": np.concatenate([k.rotation for k in parts]).astype(np.float32),
            "stretch": np.concatenate([k.stretch for k in parts]).astype(np.float32),
        }
    else:
        table = {"time": np.zeros(1, np.float32), "translation": np.zeros((1, 3), np.float32),
                 "rotation": np.array([[0, 0, 0, 1]], np.float32), "stretch": np.eye(3, dtype=np.float32)[None]}
    table["first"], table["count"] = first, count
    return table, cams, lights


def upload_motion(table: dict, device: str, keep: list, deform: dict | None = None) -> MotionData:
    """MotionData from motion_rows' table and deform_rows' (None: no deforming mesh)."""
    md = MotionData()
    if deform is None:
        deform = deform_rows(None, [], device, keep)
    md.proto_deform_bvh = wp.array(deform["bvh"], dtype=wp.uint64, device=device)
    md.proto_deform_time_first = wp.array(deform["t_first"], dtype=int, device=device)
    md.proto_deform_time_count = wp.array(deform["t_count"], dtype=int, device=device)
    md.proto_deform_point_first = wp.array(deform["p_first"], dtype=int, device=device)
    md.proto_deform_num_points = wp.array(deform["p_num"], dtype=int, device=device)
    md.proto_deform_tri_first = wp.array(deform["tri_first"], dtype=int, device=device)
    md.deform_time = wp.array(deform["times"], dtype=float, device=device)
    md.deform_points = wp.array(deform["points"], dtype=wp.vec3, device=device)
    md.deform_tris = wp.array(deform["tris"], dtype=int, device=device)
    keep += [md.proto_deform_bvh, md.proto_deform_time_first, md.proto_deform_time_count, md.proto_deform_point_first,
             md.proto_deform_num_points, md.proto_deform_tri_first, md.deform_time, md.deform_points, md.deform_tris]
    md.key_time = wp.array(table["time"], dtype=float, device=device)
    md.key_translation = wp.array(table["translation"], dtype=wp.vec3, device=device)
    md.key_rotation = wp.array(table["rotation"], dtype=wp.quat, device=device)
    md.key_stretch = wp.array(table["stretch"], dtype=wp.mat33, device=device)
    md.obj_key_first = wp.array(table["first"], dtype=int, device=device)
    md.obj_key_count = wp.array(table["count"], dtype=int, device=device)
    keep += [md.key_time, md.key_translation, md.key_rotation, md.key_stretch, md.obj_key_first, md.obj_key_count]
    return md


def set_camera_shutter(cam: CameraData, scene, settings, camera_path: str, dev) -> None:
    """Fill CameraData's shutter fields and camera keys for a render with the motion features."""
    from ...core.shutter import render_shutter

    shutter = render_shutter(scene, settings, camera_path)
    cam.shutter_open = float(shutter.open)
    cam.exposure = float(shutter.exposure)
    cam.line_time = float(shutter.line_time) if shutter.rolling else 0.0
    cam.scan_order = int(shutter.scan_order)
    cam.blur = int(shutter.blur)
    first, count = (dev.camera_keys or {}).get(camera_path, (-1, 0))
    cam.key_first = int(first)
    cam.key_count = int(count)
