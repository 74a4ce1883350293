"""The three ROS messages for the independent serializer (mcap-ros2-support), from their
`.msg` definitions in ROS 2's common_interfaces, concatenated the way ROS 2 bags store them.

The tests use this serializer, never rosbags (the adapter's), so that a mistake in one is not
repeated by the other. This module knows nothing of the adapter.
"""

from __future__ import annotations

from typing import Any

from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

_SEP = "\n" + "=" * 80 + "\n"
_VECTOR3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
_TWIST = "MSG: geometry_msgs/Twist\nVector3  linear\nVector3  angular\n"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"

SCHEMAS = {
    "geometry_msgs/msg/Twist": "Vector3  linear\nVector3  angular\n" + _SEP + _VECTOR3,
    "geometry_msgs/msg/TwistStamped": "std_msgs/Header header\nTwist twist\n"
    + _SEP
    + _HEADER
    + _SEP
    + _TWIST
    + _SEP
    + _VECTOR3,
    "nav_msgs/msg/Odometry": (
        "std_msgs/Header header\nstring child_frame_id\n"
        "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n"
    )
    + _SEP
    + _HEADER
    + _SEP
    + "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n"
    + _SEP
    + "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n"
    + _SEP
    + "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
    + _SEP
    + "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
    + _SEP
    + "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n"
    + _SEP
    + _TWIST
    + _SEP
    + _VECTOR3,
}


def _short(name: str) -> str:
    package, _, msg = name.split("/")
    return f"{package}/{msg}"


def encoder(name: str) -> Any:
    return serialize_dynamic(_short(name), SCHEMAS[name])[_short(name)]


def decoder(name: str) -> Any:
    return generate_dynamic(_short(name), SCHEMAS[name])[_short(name)]


def twist(v: float, w: float) -> dict[str, Any]:
    return {"linear": {"x": v, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": w}}


def header(stamp_ns: int, frame_id: str) -> dict[str, Any]:
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}


def odometry(
    stamp_ns: int,
    x: float,
    y: float,
    yaw: float,
    v: float,
    w: float,
    frame_id: str = "odom",
    child: str = "base_link",
) -> dict[str, Any]:
    import math

    return {
        "header": header(stamp_ns, frame_id),
        "child_frame_id": child,
        "pose": {
            "pose": {
                "position": {"x": x, "y": y, "z": 0.0},
                "orientation": {
                    "x": 0.0,
                    "y": 0.0,
                    "z": math.sin(yaw / 2),
                    "w": math.cos(yaw / 2),
                },
            },
            "covariance": [0.0] * 36,
        },
        "twist": {"twist": twist(v, w), "covariance": [0.0] * 36},
    }
