"""ROS 2 message definitions (the ``ros2msg`` schema text a ROS 2 bag stores for each topic type).

These are the standard definitions of ROS 2 Humble (``sensor_msgs``, ``tf2_msgs``, ``geometry_msgs``,
``std_msgs``, ``builtin_interfaces``; Apache-2.0), comments removed, dependencies appended in the
``=====`` / ``MSG:`` form rosbag2 writes.  ``mcap-ros2-support`` builds its CDR encoder from this text;
nothing here encodes a message.
"""

from __future__ import annotations

_SEP = "=" * 80 + "\n"

_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_TIME = "int32 sec\nuint32 nanosec\n"
_DEPS = {
    "std_msgs/Header": _HEADER,
    "builtin_interfaces/Time": _TIME,
    "sensor_msgs/PointField": ("uint8 INT8=1\nuint8 UINT8=2\nuint8 INT16=3\nuint8 UINT16=4\nuint8 INT32=5\n"
                               "uint8 UINT32=6\nuint8 FLOAT32=7\nuint8 FLOAT64=8\nstring name\nuint32 offset\n"
                               "uint8 datatype\nuint32 count\n"),
    "sensor_msgs/RegionOfInterest": "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
    "geometry_msgs/TransformStamped": "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
    "geometry_msgs/Transform": "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
}

_MAIN = {
    "sensor_msgs/msg/PointCloud2": (
        ("std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\nbool is_bigendian\n"
         "uint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n"),
        ("std_msgs/Header", "builtin_interfaces/Time", "sensor_msgs/PointField")),
    "sensor_msgs/msg/Image": (
        ("std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\n"
         "uint8[] data\n"),
        ("std_msgs/Header", "builtin_interfaces/Time")),
    "sensor_msgs/msg/CameraInfo": (
        ("std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\n"
         "float64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi\n"),
        ("std_msgs/Header", "builtin_interfaces/Time", "sensor_msgs/RegionOfInterest")),
    "tf2_msgs/msg/TFMessage": (
        "geometry_msgs/TransformStamped[] transforms\n",
        ("geometry_msgs/TransformStamped", "std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Transform",
         "geometry_msgs/Vector3", "geometry_msgs/Quaternion")),
}

#: The message types a recording uses.
POINT_CLOUD2 = "sensor_msgs/msg/PointCloud2"
IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"


def msgdef(datatype: str) -> str:
    """The full definition text of ``datatype`` (one of the four types above) with its dependencies."""
    main, deps = _MAIN[datatype]
    return main + "".join(f"{_SEP}MSG: {d}\n{_DEPS[d]}" for d in deps)
