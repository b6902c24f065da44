"""The ``basic`` writer: Omniverse Replicator BasicWriter's file names and layouts.

Per item N (zero-padded, 4 digits or more), in the output folder, as BasicWriter
with ``colorize_*_segmentation=False``:

================================================  ==================================================
``rgb_N.png``                                     RGBA uint8, sRGB-encoded beauty (alpha = coverage)
``distance_to_camera_N.npy``                      float32 [H, W], inf where nothing is hit
``distance_to_image_plane_N.npy``                 float32 [H, W]
``normals_N.png``                                 RGBA uint8, (n + 1) / 2 * 255 (world normals)
``semantic_segmentation_N.png`` (+ ``_labels_N.json``)     uint16 ids; 0 BACKGROUND, 1 UNLABELLED
``instance_segmentation_N.png``                   uint16 instance ids (0 = background)
``instance_segmentation_mapping_N.json``          {id: prim path}
``instance_segmentation_semantics_mapping_N.json``  {id: {"class": label}}
``bounding_box_2d_tight_N.npy`` (+ ``_labels_N.json``, ``_prim_paths_N.json``)
``bounding_box_2d_loose_N.npy`` (+ labels, prim paths)
``bounding_box_3d_N.npy`` (+ labels, prim paths)  world frame
``bounding_box_3d_camera_N.npy``                  warp_rt extra: the same boxes in the camera frame
``camera_params_N.json``                          Replicator's camera_params keys (+ intrinsics K)
================================================  ==================================================

Structured dtypes are Replicator's (``BBOX_2D_DTYPE``, ``BBOX_3D_DTYPE``); ``semanticId``
keys the ``_labels_`` JSON (``{"2": {"class": "cube"}}``), ``occlusionRatio`` is the
occluded fraction (1 - visible / visible-when-alone).  Matrices use USD's row-vector
layout as Replicator (``transform`` has the translation in its last row).
"""

from __future__ import annotations

import numpy as np

from . import ItemContext, write_json, write_npy, write_png

BBOX_2D_DTYPE = np.dtype([
    ("semanticId", "<u4"), ("x_min", "<i4"), ("y_min", "<i4"), ("x_max", "<i4"), ("y_max", "<i4"),
    ("occlusionRatio", "<f4"),
])
BBOX_3D_DTYPE = np.dtype([
    ("semanticId", "<u4"), ("x_min", "<f4"), ("y_min", "<f4"), ("z_min", "<f4"), ("x_max", "<f4"), ("y_max", "<f4"),
    ("z_max", "<f4"), ("transform", "<f4", (4, 4)), ("occlusionRatio", "<f4"),
])
#: Written semantic ids: Replicator reserves 0 and 1.
BACKGROUND_ID = 0
UNLABELLED_ID = 1
#: Largest id a 16-bit segmentation PNG holds.
MAX_PNG_ID = 65535


def written_semantic_id(semantic_id: int) -> int:
    """warp_rt semantic id (0 = unlabelled) -> the id in basic files (0 background, 1 unlabelled)."""
    return semantic_id + 1


def label_dict(label: str) -> dict:
    """warp_rt label string -> Replicator's {taxonomy: labels}: "car" -> {"class": "car"},
    "shape:round" -> {"shape": "round"}, "" -> {"class": "UNLABELLED"}."""
    if not label:
        return {"class": "UNLABELLED"}
    taxonomy, sep, rest = label.partition(":")
    return {taxonomy: rest} if sep else {"class": label}


def rgba8(film) -> np.ndarray:
    """[H, W, 4] uint8: the sRGB-encoded beauty (exact OETF, clipped) and its coverage as alpha."""
    from ...output.png import srgb_encode

    rgba = np.empty(film.beauty.shape, np.uint8)
    rgba[..., :3] = np.round(np.clip(srgb_encode(film.beauty[..., :3]), 0.0, 1.0) * 255.0).astype(np.uint8)
    rgba[..., 3] = np.round(np.clip(film.beauty[..., 3], 0.0, 1.0) * 255.0).astype(np.uint8)
    return rgba


class BasicWriter:
    """Replicator BasicWriter layout (see the module docstring)."""

    def write_item(self, ctx: ItemContext) -> list[str]:
        film, n, out = ctx.film, ctx.frame, ctx.out_dir
        files = []
        files.append(write_png(out, f"rgb_{n}.png", rgba8(film)))
        for name in ("distance_to_camera", "distance_to_image_plane"):
            files.append(write_npy(out, f"{name}_{n}.npy", film.aovs[name].astype(np.float32)))
        ids = film.aovs["instance_id"]
        hit = ids != 0
        normals = np.zeros(film.beauty.shape, np.uint8)
        unit = np.clip((np.nan_to_num(film.aovs["normals"]) + 1.0) * 0.5, 0.0, 1.0)
        normals[..., :3] = np.round(unit * 255.0).astype(np.uint8)
        normals[..., 3] = np.where(hit, 255, 0)
        files.append(write_png(out, f"normals_{n}.png", normals))

        # --- segmentation --------------------------------------------------------------
        sem = np.where(hit, film.aovs["semantic_id"].astype(np.int64) + 1, BACKGROUND_ID)
        if sem.max(initial=0) > MAX_PNG_ID or ids.max(initial=0) > MAX_PNG_ID:
            from ...core.errors import SettingsError

            raise SettingsError(f"{ctx.scene.source}: more than {MAX_PNG_ID} instances or labels: "
                                "the 16-bit segmentation PNGs cannot hold them")
        files.append(write_png(out, f"semantic_segmentation_{n}.png", sem.astype(np.uint16)))
        labels = ctx.scene.semantic_labels
        sem_labels = {"0": {"class": "BACKGROUND"}}
        for s in np.unique(sem):
            if s != BACKGROUND_ID:
                sem_labels[str(int(s))] = label_dict(labels[int(s) - 1])
        files.append(write_json(out, f"semantic_segmentation_labels_{n}.json", sem_labels))
        files.append(write_png(out, f"instance_segmentation_{n}.png", ids.astype(np.uint16)))
        mapping = {"0": "BACKGROUND"}
        semantics = {}
        for a in ctx.annotations:
            mapping[str(a.instance_id)] = a.prim
            if a.label:
                semantics[str(a.instance_id)] = label_dict(a.label)
        files.append(write_json(out, f"instance_segmentation_mapping_{n}.json", mapping))
        files.append(write_json(out, f"instance_segmentation_semantics_mapping_{n}.json", semantics))

        # --- boxes ----------------------------------------------------------------------
        anns = ctx.annotations
        box_labels = {str(written_semantic_id(a.semantic_id)): label_dict(a.label) for a in anns}
        prim_paths = [a.prim for a in anns]
        for kind in ("tight", "loose"):
            arr = np.zeros(len(anns), BBOX_2D_DTYPE)
            for i, a in enumerate(anns):
                x0, y0, x1, y1 = getattr(a, kind)
                arr[i] = (written_semantic_id(a.semantic_id), x0, y0, x1, y1, 1.0 - a.visible_fraction)
            files.append(write_npy(out, f"bounding_box_2d_{kind}_{n}.npy", arr))
            files.append(write_json(out, f"bounding_box_2d_{kind}_labels_{n}.json", box_labels))
            files.append(write_json(out, f"bounding_box_2d_{kind}_prim_paths_{n}.json", prim_paths))
        for suffix, attr in (("3d", "object_to_world"), ("3d_camera", "object_to_camera")):
            arr = np.zeros(len(anns), BBOX_3D_DTYPE)
            for i, a in enumerate(anns):
                arr[i] = (written_semantic_id(a.semantic_id), *a.box_lo, *a.box_hi,
                          np.asarray(getattr(a, attr)).T, 1.0 - a.visible_fraction)
            files.append(write_npy(out, f"bounding_box_{suffix}_{n}.npy", arr))
            if suffix == "3d":
                files.append(write_json(out, f"bounding_box_3d_labels_{n}.json", box_labels))
                files.append(write_json(out, f"bounding_box_3d_prim_paths_{n}.json", prim_paths))
        files.append(write_json(out, f"camera_params_{n}.json", camera_params(ctx)))
        return files

    def finish(self, out_dir: str, records: list[dict], padding: int) -> list[str]:
        return []


def camera_params(ctx: ItemContext) -> dict:
    """Replicator's camera_params keys (matrices flattened row-major, USD row-vector layout),
    plus ``intrinsics`` (K, OpenCV convention) and ``cameraToWorld`` (column convention)."""
    from ...core.scene import Projection
    from ..annotations import intrinsics

    model, cam = ctx.model, ctx.camera
    c2w = np.asarray(model.camera_to_world, np.float64)
    w2c = np.linalg.inv(c2w)
    xmin, xmax, ymin, ymax = model.window
    n, f = float(model.near), float(model.far)
    if model.projection == Projection.PERSPECTIVE:
        proj = np.array([
            [2 / (xmax - xmin), 0, (xmax + xmin) / (xmax - xmin), 0],
            [0, 2 / (ymax - ymin), (ymax + ymin) / (ymax - ymin), 0],
            [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)],
            [0, 0, -1, 0],
        ])
    else:
        proj = np.array([
            [2 / (xmax - xmin), 0, 0, -(xmax + xmin) / (xmax - xmin)],
            [0, 2 / (ymax - ymin), 0, -(ymax + ymin) / (ymax - ymin)],
            [0, 0, -2 / (f - n), -(f + n) / (f - n)],
            [0, 0, 0, 1],
        ])
    return {
        "cameraAperture": [float(cam.horizontal_aperture), float(cam.vertical_aperture)],
        "cameraApertureOffset": [float(cam.horizontal_aperture_offset), float(cam.vertical_aperture_offset)],
        "cameraFocalLength": float(cam.focal_length),
        "cameraModel": "pinhole" if model.projection == Projection.PERSPECTIVE else "orthographic",
        "cameraNearFar": [n, f],
        "cameraProjection": [float(v) for v in proj.T.reshape(-1)],
        "cameraViewTransform": [float(v) for v in w2c.T.reshape(-1)],
        "metersPerSceneUnit": float(ctx.scene.metrics.meters_per_unit),
        "renderProductResolution": [int(model.width), int(model.height)],
        "intrinsics": [[float(v) for v in row] for row in intrinsics(model)],
        "cameraToWorld": [[float(v) for v in row] for row in c2w],
        "cameraPath": ctx.camera.path,
    }
