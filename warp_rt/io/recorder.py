"""McapRecorder: ROS 2 messages into one MCAP file (``mcap`` + ``mcap-ros2-support`` encode; see ros2.py).

Every producer (``warp-rt lidar -o x.mcap``, ``warp-rt render -o x.mcap``, the dataset job's ``mcap``
writer, scripts) records through this class::

    with warp_rt.io.McapRecorder("drive.mcap") as rec:
        rec.add_scan(points, seconds=0.0, sensor="/World/Car/Lidar", sensor_to_world=pose_m)
        rec.add_scan(detections, seconds=0.0, sensor="/World/Radar", sensor_to_world=pose_m, topic="detections")
        rec.add_capture(rgb8, seconds=0.0, camera="/World/Cam", calibration=calib, depth=depth_m,
                        camera_to_world=pose_cv_m)

Topics: ``/<sensor>/points`` (PointCloud2; a radar's ``/<radar>/detections``), ``/<camera>/image_raw`` (Image rgb8), ``/<camera>/camera_info``,
``/<camera>/depth/image_raw`` (Image 32FC1) and ``/<camera>/depth/camera_info``, ``/tf_static`` and ``/tf``
(TFMessage, ``world`` -> each sensor frame).  The poses are gathered and written on close: a frame whose
pose never changes gets one transform on ``/tf_static``; a moving one gets one transform per stamp on
``/tf``.

The file is written to a hidden temporary beside ``path`` and renamed onto it by :meth:`close`, after the
MCAP summary: a reader finds either a complete recording or none.  Leaving the ``with`` block by an
exception (Ctrl-C included) discards the recording.
"""

from __future__ import annotations

import logging
import os

import numpy as np

from ..core.errors import SettingsError
from . import msgdefs, ros2

_LOG = logging.getLogger("warp_rt")

#: rosbag2's channel metadata for /tf_static: the QoS tf2's static broadcaster offers (keep last 1, reliable,
#: transient local; rmw enum values), so that ``ros2 bag play`` latches the static transforms for late subscribers.
_INFINITE = "{sec: 2147483647, nsec: 4294967295}"
TF_STATIC_QOS = (f"- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n  deadline: {_INFINITE}\n"
                 f"  lifespan: {_INFINITE}\n  liveliness: 1\n  liveliness_lease_duration: {_INFINITE}\n"
                 "  avoid_ros_namespace_conventions: false\n")


class McapRecorder:
    """A ROS 2 recording being written (see the module docstring).

    Args:
        path: the ``.mcap`` file to write (its folder must exist).
        world_frame: the TF parent of every sensor frame.
        compression: MCAP chunk compression, ``"zstd"`` (default: the smallest files), ``"lz4"`` or ``"none"``
            (the fastest to write).

    Raises:
        SettingsError: the path does not end in ``.mcap`` or cannot be written (names it).
    """

    def __init__(self, path: str | os.PathLike, world_frame: str = ros2.WORLD_FRAME, compression: str = "zstd"):
        from mcap.writer import CompressionType
        from mcap_ros2.writer import Writer

        from ..output.atomic import atomic_write

        self.path = os.fspath(path)
        if not self.path.lower().endswith(".mcap"):
            raise SettingsError(f"{self.path}: a ROS 2 recording must end in .mcap")
        self.world_frame = str(world_frame)
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in kinds:
            raise SettingsError(f"{self.path}: compression {compression!r}: expected zstd, lz4 or none")
        self._atomic = atomic_write(self.path)
        tmp = self._atomic.__enter__()  # SettingsError for a missing or unwritable folder
        try:
            self._file = open(tmp, "wb")  # noqa: SIM115 - closed by close() / abort()
            self._writer = Writer(self._file, compression=kinds[compression])
        except BaseException as err:
            self._atomic.__exit__(type(err), err, err.__traceback__)
            raise
        self._schemas: dict = {}
        self._poses: dict[str, list[tuple[float, np.ndarray]]] = {}
        self._sidecars: dict[str, dict] = {}  # camera frame -> calibration ROS has no model for
        self.messages = 0
        self.closed = False
        self.sidecar_paths: list[str] = []  # camera.json files written beside on close

    # -- messages ------------------------------------------------------------------------------------

    def _write(self, topic: str, datatype: str, message, seconds: float, log_ns: int | None = None) -> None:
        if self.closed:
            raise SettingsError(f"{self.path}: the recording is closed")
        schema = self._schemas.get(datatype)
        if schema is None:
            schema = self._schemas[datatype] = self._writer.register_msgdef(datatype, msgdefs.msgdef(datatype))
        if topic == "/tf_static":
            self._register_latched(topic, schema)
        t = ros2.stamp_ns(seconds) if log_ns is None else int(log_ns)
        self._writer.write_message(topic, schema, message, log_time=t, publish_time=t, sequence=self.messages)
        self.messages += 1

    def _register_latched(self, topic: str, schema) -> None:
        """Register ``topic``'s channel with :data:`TF_STATIC_QOS` (mcap-ros2-support's Writer registers channels
        without metadata; its inner mcap Writer takes them).  Skipped if that Writer's layout is not the known one."""
        inner, channels = getattr(self._writer, "_writer", None), getattr(self._writer, "_channel_ids", None)
        if topic in (channels or {}) or not hasattr(inner, "register_channel") or not isinstance(channels, dict):
            return
        channels[topic] = inner.register_channel(topic=topic, message_encoding="cdr", schema_id=schema.id,
                                                 metadata={"offered_qos_profiles": TF_STATIC_QOS})

    def add_pose(self, frame: str, frame_to_world: np.ndarray, seconds: float) -> None:
        """Record ``frame``'s pose in the world frame at ``seconds`` ([4, 4] frame-to-world, metres)."""
        m = np.asarray(frame_to_world, np.float64)
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise SettingsError(f"pose of {frame}: needs a finite 4x4 matrix")
        poses = self._poses.setdefault(str(frame), [])
        if not any(t == seconds for t, _ in poses):  # one transform per sensor per stamp
            poses.append((float(seconds), m.copy()))

    def add_scan(self, points: np.ndarray, seconds: float, sensor: str = "lidar",
                 sensor_to_world: np.ndarray | None = None, frame_id: str | None = None,
                 topic: str = "points") -> str:
        """One PointCloud2 on ``/<sensor>/<topic>`` (``points``; a radar's ``detections``).

        Args:
            points: [N] structured array (``warp_rt.sensors.lidar.POINT_DTYPE`` or any scalar fields).
            seconds: the scan's start time [s] (header.stamp and the log time).
            sensor: the sensor's prim path or name (topic and frame name).
            sensor_to_world: [4, 4] the sensor's pose [m] at the scan's start, for TF; None: no TF.
            frame_id: the cloud's frame (default: the sensor's; ``"world"`` for world-frame points).

        Returns:
            The topic written.
        """
        name = ros2.frame_name(sensor)
        topic = f"/{name}/{topic}"
        self._write(topic, msgdefs.POINT_CLOUD2, ros2.point_cloud2(points, seconds, frame_id or name), seconds)
        if sensor_to_world is not None:
            self.add_pose(name, sensor_to_world, seconds)
        return topic

    def add_capture(self, rgb: np.ndarray, seconds: float, camera: str = "camera", calibration: dict | None = None,
                    depth: np.ndarray | None = None, camera_to_world: np.ndarray | None = None) -> list[str]:
        """One camera capture: the image, its CameraInfo, optionally the depth image, and the camera's pose.

        Args:
            rgb: [H, W, 3] uint8 display-ready RGB (``rgb8``).
            seconds: capture time [s].
            camera: the camera's prim path or name.
            calibration: the ``camera.json`` dict (``warp_rt.core.lens.calibration``); a lens ROS has no
                model for (f-theta, thin prism) gets no CameraInfo: its calibration is written as
                ``<stem>.camera.json`` beside the recording on close, with one warning.
            depth: [H, W] float32 depth [m] along the optical axis (REP 118; +Inf: no hit), or None.
            camera_to_world: [4, 4] pose of the optical frame (OpenCV axes) [m], for TF; None: no TF.

        Returns:
            The topics written.
        """
        name = ros2.frame_name(camera)
        frame = name + ros2.OPTICAL_SUFFIX
        topics = [f"/{name}/image_raw"]
        self._write(topics[0], msgdefs.IMAGE, ros2.image(rgb, seconds, frame), seconds)
        info = ros2.camera_info(calibration, seconds, frame) if calibration is not None else None
        if calibration is not None and info is None and frame not in self._sidecars:
            self._sidecars[frame] = calibration
            _LOG.warning("%s: the %s lens has no ROS camera model: no CameraInfo in %s; its calibration is in %s",
                         camera, calibration.get("model"), self.path, self._sidecar_path(frame))
        if info is not None:
            topics.append(f"/{name}/camera_info")
            self._write(topics[-1], msgdefs.CAMERA_INFO, info, seconds)
        if depth is not None:
            topics.append(f"/{name}/depth/image_raw")
            self._write(topics[-1], msgdefs.IMAGE, ros2.image(np.asarray(depth, np.float32), seconds, frame), seconds)
            if info is not None:
                topics.append(f"/{name}/depth/camera_info")
                self._write(topics[-1], msgdefs.CAMERA_INFO, info, seconds)
        if camera_to_world is not None:
            self.add_pose(frame, camera_to_world, seconds)
        return topics

    # -- closing -------------------------------------------------------------------------------------

    def _sidecar_path(self, frame: str) -> str:
        stem = os.path.splitext(self.path)[0]
        first = next(iter(self._sidecars), frame)
        return f"{stem}.camera.json" if frame == first else f"{stem}.{frame}.camera.json"

    def _write_transforms(self) -> None:
        static, moving = [], []
        for frame, poses in self._poses.items():
            poses.sort(key=lambda p: p[0])
            if all(np.array_equal(poses[0][1], m) for _, m in poses[1:]):
                static.append(ros2.transform(poses[0][1], poses[0][0], self.world_frame, frame))
            else:
                moving.extend((t, ros2.transform(m, t, self.world_frame, frame)) for t, m in poses)
        if static:
            first = min(p[0][0] for p in self._poses.values())
            self._write("/tf_static", msgdefs.TF_MESSAGE, {"transforms": static}, first)
        by_stamp: dict[float, list] = {}
        for t, tf in moving:
            by_stamp.setdefault(t, []).append(tf)
        for t in sorted(by_stamp):
            self._write("/tf", msgdefs.TF_MESSAGE, {"transforms": by_stamp[t]}, t)

    def close(self) -> str:
        """Write the transforms and the MCAP summary, and move the file onto ``path``; returns ``path``."""
        if self.closed:
            return self.path
        try:
            self._write_transforms()
            self._writer.finish()
            self._file.close()
        except BaseException as err:
            self.abort(err)
            raise
        self.closed = True
        self._atomic.__exit__(None, None, None)
        if self._sidecars:
            from ..output.camera_json import write_camera_json

            for frame, calib in self._sidecars.items():
                sidecar = self._sidecar_path(frame)
                write_camera_json(calib, sidecar.removesuffix(".camera.json") + ".mcap")
                self.sidecar_paths.append(sidecar)
        return self.path

    def abort(self, err: BaseException | None = None) -> None:
        """Discard the recording: the temporary file is removed, ``path`` is left as it was."""
        if self.closed:
            return
        self.closed = True
        self._file.close()
        err = err if err is not None else RuntimeError("recording aborted")
        try:
            self._atomic.__exit__(type(err), err, err.__traceback__)
        except BaseException as raised:  # the generator re-raises what it was given
            if raised is not err:
                raise

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc is None:
            self.close()
        else:
            self.abort(exc)


def merge_recordings(paths: list[str], out_path: str) -> str:
    """One recording of several (a dataset sequence): every message by log time, re-encoded from its decoded
    form; the transforms are gathered again, so a frame whose pose never changes across the recordings gets
    one ``/tf_static`` transform and a moving one a ``/tf`` transform per stamp.  Returns ``out_path``."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from scipy.spatial.transform import Rotation

    messages = []
    for k, path in enumerate(paths):
        with open(path, "rb") as f:
            for schema, channel, msg, decoded in make_reader(f, decoder_factories=[DecoderFactory()]
                                                             ).iter_decoded_messages():
                messages.append((msg.log_time, k, msg.sequence, channel.topic, schema.name, decoded))
    messages.sort(key=lambda m: m[:3])
    with McapRecorder(out_path) as rec:
        for log_ns, _, _, topic, datatype, decoded in messages:
            if datatype != msgdefs.TF_MESSAGE:
                rec._write(topic, datatype, decoded, 0.0, log_ns=log_ns)
                continue
            for tf in decoded.transforms:
                m = np.eye(4)
                q, t = tf.transform.rotation, tf.transform.translation
                m[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
                m[:3, 3] = (t.x, t.y, t.z)
                rec.add_pose(tf.child_frame_id, m, tf.header.stamp.sec + tf.header.stamp.nanosec * 1e-9)
    return out_path
