"""The view's Foxglove channels and the messages on them: the one module that imports `foxglove`.

Channels (all on one `foxglove.Context`, created in this fixed order so an MCAP file's channel
ids and record order never vary):

- `/tf` (foxglove.FrameTransforms): `world` → each robot (measured) and → `<id>/desired`;
- `/fleet/scene` (foxglove.SceneUpdate): per robot a box, a heading arrow and a label coloured
  by mode, its desired pose as a translucent ghost, a line to the robot it references (magenta
  when that is not its formation parent: a re-reference), its trail; the goal holder's route;
- `/robots/<id>/pose`, `/robots/<id>/pose_true` (foxglove.PoseInFrame): measured and true
  pose (true only with ground truth: live, when the plant sends it);
- `/controller/status` (JSON, schema `ftc.ControllerStatus`): per robot mode, γ̂, gain,
  residual, error, predicted settling (documents.py);
- `/controller/events` (foxglove.Log): every mode transition;
- `/plant/faults` (JSON, schema `ftc.PlantFaults`): the faults in force.

Every message is logged with plant time as its log time. Knows nothing of Zenoh or recordings:
the live observer and the exporter hand it Frames and documents.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence

import foxglove
from foxglove.channels import (
    FrameTransformsChannel,
    LogChannel,
    PoseInFrameChannel,
    SceneUpdateChannel,
)
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    FrameTransform,
    FrameTransforms,
    KeyValuePair,
    LinePrimitive,
    Log,
    LogLevel,
    Point3,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from controller.core.kinematics import Pose2
from controller.viz.documents import (
    FAULTS_SCHEMA_NAME,
    STATUS_SCHEMA_NAME,
    dumps,
    event_level,
    event_text,
    faults_schema,
    status_schema,
)
from controller.viz.frame import Frame
from controller.viz.topics import (
    TOPIC_EVENTS,
    TOPIC_FAULTS,
    TOPIC_SCENE,
    TOPIC_STATUS,
    TOPIC_TF,
    WORLD,
    desired_frame,
    pose_topic,
    true_pose_topic,
)
from protocol.messages import Event, Mode

# Drawn sizes, m: about a small lab robot; the scene is for looking, not for measuring.
BODY_M = (0.30, 0.24, 0.12)
LABEL_Z_M = 0.35

# RGBA per mode: green is fine, amber and orange need a look, blue is compensated, red failed.
MODE_RGB: dict[Mode, tuple[float, float, float]] = {
    Mode.NOMINAL: (0.20, 0.75, 0.35),
    Mode.DETECTED: (0.98, 0.78, 0.10),
    Mode.COMPENSATED: (0.20, 0.50, 0.98),
    Mode.SATURATED: (0.98, 0.45, 0.10),
    Mode.FAILED: (0.90, 0.15, 0.15),
    Mode.STALE: (0.55, 0.55, 0.55),
}
UNKNOWN_RGB = (0.85, 0.85, 0.85)  # before the controller has reported
ROUTE_RGB = (0.95, 0.95, 0.95)
REREF_RGB = (0.90, 0.20, 0.90)  # a follower referencing another robot than its parent

_LEVELS = {"error": LogLevel.Error, "warning": LogLevel.Warning, "info": LogLevel.Info}


def nanoseconds(t_s: float) -> int:
    """Plant time as a log time: integer ns, never negative."""
    return max(0, round(t_s * 1e9))


def stamp(t_s: float) -> Timestamp:
    sec, nsec = divmod(nanoseconds(t_s), 1_000_000_000)
    return Timestamp(sec, nsec)


def _color(rgb: tuple[float, float, float], alpha: float = 1.0) -> Color:
    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=alpha)


def _quat(theta_rad: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(theta_rad / 2.0), w=math.cos(theta_rad / 2.0))


def _pose(x: float, y: float, theta: float, z: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=_quat(theta))


def _json_schema(name: str, schema: dict[str, object]) -> foxglove.Schema:
    return foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(schema).encode())


class FleetChannels:
    """The view's channels on one context; `log_*` never blocks (Foxglove queues per sink)."""

    def __init__(self, context: foxglove.Context, robots: Sequence[str], *, truths: bool) -> None:
        self.robots = tuple(robots)
        self.tf = FrameTransformsChannel(TOPIC_TF, context=context)
        self.scene = SceneUpdateChannel(TOPIC_SCENE, context=context)
        self.pose = {r: PoseInFrameChannel(pose_topic(r), context=context) for r in robots}
        self.pose_true = (
            {r: PoseInFrameChannel(true_pose_topic(r), context=context) for r in robots}
            if truths
            else {}
        )
        self.status = foxglove.Channel(
            TOPIC_STATUS,
            schema=_json_schema(STATUS_SCHEMA_NAME, status_schema(robots)),
            message_encoding="json",
            context=context,
        )
        self.events = LogChannel(TOPIC_EVENTS, context=context)
        self.faults = foxglove.Channel(
            TOPIC_FAULTS,
            schema=_json_schema(FAULTS_SCHEMA_NAME, faults_schema()),
            message_encoding="json",
            context=context,
        )

    def topics(self) -> list[str]:
        own = [TOPIC_TF, TOPIC_SCENE, *(pose_topic(r) for r in self.robots)]
        own += [true_pose_topic(r) for r in self.pose_true]
        return own + [TOPIC_STATUS, TOPIC_EVENTS, TOPIC_FAULTS]

    # -- logging ------------------------------------------------------------------------------

    def log_frame(self, frame: Frame) -> None:
        """/tf, /fleet/scene and the pose channels for one frame, at the frame's plant time."""
        log_time = nanoseconds(frame.t_s)
        # Building a message costs more than logging it: only for channels someone reads (no
        # viewer subscribed, nothing built; an MCAP writer reads every channel).
        if self.tf.has_sinks():
            self.tf.log(transforms(frame), log_time=log_time)
        if self.scene.has_sinks():
            self.scene.log(scene(frame), log_time=log_time)
        for rid, state in frame.states.items():
            if not self.pose[rid].has_sinks():
                continue
            self.pose[rid].log(
                PoseInFrame(
                    timestamp=stamp(state.t),
                    frame_id=WORLD,
                    pose=_pose(state.pose.x, state.pose.y, state.pose.theta),
                ),
                log_time=log_time,
            )
        for rid, truth in frame.truths.items():
            channel = self.pose_true.get(rid)
            if channel is not None and channel.has_sinks():
                channel.log(
                    PoseInFrame(
                        timestamp=stamp(truth.t),
                        frame_id=WORLD,
                        pose=_pose(truth.pose.x, truth.pose.y, truth.pose.theta),
                    ),
                    log_time=log_time,
                )

    def log_status(self, document: dict[str, object], t_s: float) -> None:
        self.status.log(dumps(document), log_time=nanoseconds(t_s))

    def log_event(self, event: Event) -> None:
        self.events.log(
            Log(
                timestamp=stamp(event.t),
                level=_LEVELS[event_level(event)],
                message=event_text(event),
                name=f"ftc-controller/{event.robot}",
            ),
            log_time=nanoseconds(event.t),
        )

    def log_faults(self, document: dict[str, object], t_s: float) -> None:
        self.faults.log(dumps(document), log_time=nanoseconds(t_s))

    def close(self) -> None:
        channels: list[object] = [self.tf, self.scene, *self.pose.values()]
        channels += [*self.pose_true.values(), self.status, self.events, self.faults]
        for channel in channels:
            channel.close()  # type: ignore[attr-defined]


# -- messages -----------------------------------------------------------------------------------


def transforms(frame: Frame) -> FrameTransforms:
    ts = stamp(frame.t_s)
    out = []
    for rid, state in frame.states.items():
        p = state.pose
        out.append(
            FrameTransform(
                timestamp=ts,
                parent_frame_id=WORLD,
                child_frame_id=rid,
                translation=Vector3(x=p.x, y=p.y, z=0.0),
                rotation=_quat(p.theta),
            )
        )
    for rid in frame.robots:
        d = frame.desired.get(rid)
        if d is not None:
            out.append(
                FrameTransform(
                    timestamp=ts,
                    parent_frame_id=WORLD,
                    child_frame_id=desired_frame(rid),
                    translation=Vector3(x=d.x, y=d.y, z=0.0),
                    rotation=_quat(d.theta),
                )
            )
    return FrameTransforms(transforms=out)


def _mode_of(frame: Frame, robot: str) -> tuple[Mode | None, str]:
    row = frame.status.row(robot) if frame.status is not None else None
    if row is None:
        return None, f"{robot}"
    return row.mode, f"{robot} {row.mode.value}\nγ̂ {row.gamma_est:.2f}  x {row.gain:.2f}"


def _body(
    x: float, y: float, theta: float, rgb: tuple[float, float, float], alpha: float
) -> tuple[CubePrimitive, ArrowPrimitive]:
    length, width, height = BODY_M
    cube = CubePrimitive(
        pose=_pose(x, y, theta, height / 2.0),
        size=Vector3(x=length, y=width, z=height),
        color=_color(rgb, alpha),
    )
    arrow = ArrowPrimitive(
        pose=_pose(x, y, theta, height + 0.02),
        shaft_length=0.25,
        shaft_diameter=0.03,
        head_length=0.10,
        head_diameter=0.07,
        color=_color(rgb, alpha),
    )
    return cube, arrow


def _point(x: float, y: float, z: float = 0.0) -> Point3:
    return Point3(x=x, y=y, z=z)


def scene(frame: Frame) -> SceneUpdate:
    """The whole scene of the frame: every entity is replaced, none persists on its own, so
    seeking in a recording shows exactly the frame at that time."""
    ts = stamp(frame.t_s)
    entities: list[SceneEntity] = []

    refs = {}
    if frame.status is not None:
        refs = {r.robot: r.ref for r in frame.status.rows}
    for rid in frame.robots:
        mode, label = _mode_of(frame, rid)
        rgb = MODE_RGB[mode] if mode is not None else UNKNOWN_RGB
        state = frame.states.get(rid)
        if state is not None:
            p = state.pose
            cube, arrow = _body(p.x, p.y, p.theta, rgb, 1.0)
            text = TextPrimitive(
                pose=_pose(p.x, p.y, 0.0, LABEL_Z_M),
                billboard=True,
                font_size=14.0,
                scale_invariant=True,
                color=_color(rgb),
                text=label,
            )
            meta = [KeyValuePair(key="robot", value=rid)]
            meta.append(KeyValuePair(key="mode", value=mode.value if mode else "unknown"))
            entities.append(
                SceneEntity(
                    timestamp=ts,
                    frame_id=WORLD,
                    id=f"robot/{rid}",
                    metadata=meta,
                    cubes=[cube],
                    arrows=[arrow],
                    texts=[text],
                )
            )
        desired: Pose2 | None = frame.desired.get(rid)
        if desired is not None:
            cube, arrow = _body(desired.x, desired.y, desired.theta, rgb, 0.25)
            entities.append(
                SceneEntity(
                    timestamp=ts, frame_id=WORLD, id=f"ghost/{rid}", cubes=[cube], arrows=[arrow]
                )
            )
        ref = refs.get(rid)
        if state is not None and ref is not None and ref in frame.states:
            other = frame.states[ref].pose
            line_rgb = rgb if ref == frame.parents.get(rid) else REREF_RGB
            entities.append(
                SceneEntity(
                    timestamp=ts,
                    frame_id=WORLD,
                    id=f"link/{rid}",
                    lines=[
                        LinePrimitive(
                            thickness=0.015,
                            points=[_point(p.x, p.y, 0.05), _point(other.x, other.y, 0.05)],
                            color=_color(line_rgb, 0.8),
                        )
                    ],
                )
            )
        trail = frame.trails.get(rid, ())
        if len(trail) >= 2:
            entities.append(
                SceneEntity(
                    timestamp=ts,
                    frame_id=WORLD,
                    id=f"trail/{rid}",
                    lines=[
                        LinePrimitive(
                            thickness=0.01,
                            points=[_point(x, y) for x, y in trail],
                            color=_color(rgb, 0.6),
                        )
                    ],
                )
            )
    entities.append(_route(frame, ts))
    return SceneUpdate(entities=entities)


def _route(frame: Frame, ts: Timestamp) -> SceneEntity:
    holder = None
    if frame.status is not None:
        holder = next(
            (r.robot for r in frame.status.rows if r.ref is None and r.mode is not Mode.FAILED),
            None,
        )
    points = []
    if holder is not None and holder in frame.states:
        hp = frame.states[holder].pose
        points.append(_point(hp.x, hp.y, 0.02))
    points += [_point(w.x, w.y, 0.02) for w in frame.route]
    lines = []
    if len(points) >= 2:
        lines.append(LinePrimitive(thickness=0.02, points=points, color=_color(ROUTE_RGB, 0.7)))
    spheres = [
        SpherePrimitive(
            pose=_pose(w.x, w.y, 0.0, 0.05),
            size=Vector3(x=0.1, y=0.1, z=0.1),
            color=_color(ROUTE_RGB, 0.9),
        )
        for w in frame.route
    ]
    return SceneEntity(timestamp=ts, frame_id=WORLD, id="route", lines=lines, spheres=spheres)
