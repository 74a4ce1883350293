"""A recording as a rosbag2-style MCAP file (`ftc-controller export --profile ros2`): ROS 2 message
types in CDR, so `ros2 bag`, PlotJuggler and ROS tools read it.

- `/tf` (tf2_msgs/msg/TFMessage): `world` → each robot (measured) and → `<id>/desired`;
- `/robots/<id>/odom` (nav_msgs/msg/Odometry): measured pose, and body velocity in the
  robot's frame;
- `/robots/<id>/cmd_vel` (geometry_msgs/msg/Twist): the command the controller sent;
- `/controller/status` (std_msgs/msg/String): the Foxglove profile's status document, JSON;
- `/controller/events` (std_msgs/msg/String): one line per mode transition.

Per-tick topics get one message per tick that has a state, at the tick's plant time, like the
Foxglove profile; the file is as deterministic (the MCAP writer runs on this thread, no clock).
The message definitions are the ROS 2 interfaces' fields, written out here so that no ROS
install is needed (tests decode the bytes with rosbags' own definitions). Knows nothing of
Foxglove or Zenoh.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType
from mcap_ros2.writer import Writer

from controller.service.recorder import Recording
from controller.service.setup import CoreSetup
from controller.viz.documents import StatusDocuments, dumps, event_text
from controller.viz.frame import Frame
from controller.viz.ticks import CHUNK_BYTES, ExportSummary, finish, partial_of, tick_views
from controller.viz.topics import TOPIC_EVENTS, TOPIC_STATUS, TOPIC_TF, WORLD, desired_frame

_SEP = "=" * 80 + "\n"
_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
_VECTOR3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
_POINT = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
_QUAT = "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
_POSE = (
    "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
)
_TWIST = "MSG: geometry_msgs/Twist\ngeometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n"


def _msgdef(main: str, *deps: str) -> str:
    return main + "".join(_SEP + d for d in deps)


ODOMETRY = _msgdef(
    "std_msgs/Header header\nstring child_frame_id\n"
    "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    _HEADER,
    _TIME,
    "MSG: geometry_msgs/PoseWithCovariance\ngeometry_msgs/Pose pose\nfloat64[36] covariance\n",
    _POSE,
    _POINT,
    _QUAT,
    "MSG: geometry_msgs/TwistWithCovariance\ngeometry_msgs/Twist twist\nfloat64[36] covariance\n",
    _TWIST,
    _VECTOR3,
)
TWIST = _msgdef("geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n", _VECTOR3)
TF_MESSAGE = _msgdef(
    "geometry_msgs/TransformStamped[] transforms\n",
    "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n"
    "geometry_msgs/Transform transform\n",
    _HEADER,
    _TIME,
    "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\n"
    "geometry_msgs/Quaternion rotation\n",
    _VECTOR3,
    _QUAT,
)
STRING = "string data\n"
_ZERO36 = [0.0] * 36


def _time(t_s: float) -> dict[str, int]:
    sec, nsec = divmod(max(0, round(t_s * 1e9)), 1_000_000_000)
    return {"sec": sec, "nanosec": nsec}


def _quat(theta: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2.0), "w": math.cos(theta / 2.0)}


def _transform(t_s: float, child: str, x: float, y: float, theta: float) -> dict[str, Any]:
    return {
        "header": {"stamp": _time(t_s), "frame_id": WORLD},
        "child_frame_id": child,
        "transform": {"translation": {"x": x, "y": y, "z": 0.0}, "rotation": _quat(theta)},
    }


def tf_message(frame: Frame) -> dict[str, Any]:
    out = [
        _transform(frame.t_s, rid, s.pose.x, s.pose.y, s.pose.theta)
        for rid, s in frame.states.items()
    ]
    out += [
        _transform(frame.t_s, desired_frame(rid), d.x, d.y, d.theta)
        for rid in frame.robots
        if (d := frame.desired.get(rid)) is not None
    ]
    return {"transforms": out}


def odometry(frame: Frame, robot: str) -> dict[str, Any]:
    s = frame.states[robot]
    return {
        "header": {"stamp": _time(s.t), "frame_id": WORLD},
        "child_frame_id": robot,
        "pose": {
            "pose": {
                "position": {"x": s.pose.x, "y": s.pose.y, "z": 0.0},
                "orientation": _quat(s.pose.theta),
            },
            "covariance": _ZERO36,
        },
        "twist": {
            "twist": {
                "linear": {"x": s.twist.v, "y": 0.0, "z": 0.0},
                "angular": {"x": 0.0, "y": 0.0, "z": s.twist.w},
            },
            "covariance": _ZERO36,
        },
    }


def export_ros2(recording: Path, out: Path) -> ExportSummary:
    """Write `out` from `recording`; raises like `export.export`."""
    partial = partial_of(out)
    with Recording(recording) as rec:
        setup = CoreSetup.from_plain(rec.setup)
        robots = setup.formation.robots
        docs = StatusDocuments()
        ticks = frames = events = 0
        with partial.open("wb") as stream:
            writer = Writer(stream, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
            try:
                tf = writer.register_msgdef("tf2_msgs/msg/TFMessage", TF_MESSAGE)
                odom = writer.register_msgdef("nav_msgs/msg/Odometry", ODOMETRY)
                twist = writer.register_msgdef("geometry_msgs/msg/Twist", TWIST)
                text = writer.register_msgdef("std_msgs/msg/String", STRING)
                for view in tick_views(rec, setup):
                    ticks += 1
                    for event in view.events:
                        t_ns = max(0, round(event.t * 1e9))
                        writer.write_message(TOPIC_EVENTS, text, {"data": event_text(event)}, t_ns)
                        events += 1
                    frame = view.frame
                    if frame is None:
                        continue
                    frames += 1
                    t_ns = max(0, round(frame.t_s * 1e9))
                    writer.write_message(TOPIC_TF, tf, tf_message(frame), t_ns)
                    for rid in robots:
                        if rid in frame.states:
                            writer.write_message(
                                f"/robots/{rid}/odom", odom, odometry(frame, rid), t_ns
                            )
                    for cmd in view.commands:
                        writer.write_message(
                            f"/robots/{cmd.robot}/cmd_vel",
                            twist,
                            {
                                "linear": {"x": cmd.twist.v, "y": 0.0, "z": 0.0},
                                "angular": {"x": 0.0, "y": 0.0, "z": cmd.twist.w},
                            },
                            t_ns,
                        )
                    document = dumps(docs.document(view.status)).decode()
                    writer.write_message(TOPIC_STATUS, text, {"data": document}, t_ns)
                writer.finish()  # type: ignore[no-untyped-call]
            except BaseException:
                partial.unlink(missing_ok=True)
                raise
        torn = rec.torn_bytes
    finish(partial, out, recording, ticks)
    return ExportSummary(ticks, frames, events, 0, torn, out.stat().st_size)
