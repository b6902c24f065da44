"""``mcap``: each item as one ROS 2 recording ``ros2_NNNN.mcap`` (warp_rt.io.McapRecorder); ``mcap_sequence``:
the same files, and when the job ends one ``ros2_sequence.mcap`` holding every finished item's messages by
stamp (a camera or lidar that moves between items gets ``/tf`` transforms, a fixed one ``/tf_static``).

The camera's Image (rgb8, the sRGB beauty), CameraInfo, 32FC1 depth [m] (distance_to_image_plane, when
rendered), the lidar's PointCloud2 when the job has a ``[lidar]`` table, and ``/tf_static`` (world ->
each sensor frame), stamped at the item's time code / timeCodesPerSecond.
"""

from __future__ import annotations

import os


class McapWriter:
    """Writes one ``.mcap`` per item (and ``ros2_NNNN.camera.json`` for a lens ROS has no model for)."""

    def write_item(self, ctx) -> list[str]:
        from ...io import McapRecorder
        from ...io.capture import film_seconds, record_film
        from ...io.ros2 import WORLD_FRAME, in_metres

        rel = f"ros2_{ctx.frame}.mcap"
        os.makedirs(ctx.out_dir, exist_ok=True)
        metrics = ctx.scene.metrics
        with McapRecorder(os.path.join(ctx.out_dir, rel)) as rec:
            record_film(rec, ctx.film, film_seconds(ctx.film, metrics.time_codes_per_second))
            scan = ctx.sensors.get("lidar_scan")
            if scan is not None:
                cfg = ctx.sensors.get("lidar_config", {})
                rec.add_scan(scan.points, scan.stamp_seconds, cfg.get("sensor", "lidar"),
                             in_metres(scan.sensor_to_world, metrics.meters_per_unit),
                             frame_id=WORLD_FRAME if cfg.get("frame") == "world" else None)
        return [rel] + [os.path.relpath(p, ctx.out_dir) for p in rec.sidecar_paths]

    def finish(self, out_dir: str, records: list[dict], padding: int) -> list[str]:
        return []


class McapSequenceWriter(McapWriter):
    """``mcap``'s item files, merged into ``ros2_sequence.mcap`` by :meth:`finish`."""

    SEQUENCE = "ros2_sequence.mcap"

    def finish(self, out_dir: str, records: list[dict], padding: int) -> list[str]:
        from ...io.recorder import merge_recordings

        items = sorted({rel for r in records if r.get("status") == "done" for rel in r.get("files", {})
                        if rel.startswith("ros2_") and rel.endswith(".mcap") and rel != self.SEQUENCE})
        if not items:
            return []
        merge_recordings([os.path.join(out_dir, rel) for rel in items], os.path.join(out_dir, self.SEQUENCE))
        return [self.SEQUENCE]
