"""Hypothesis strategies that build valid instances of every protocol message."""

from __future__ import annotations

from hypothesis import strategies as st

from protocol.errors import RejectReason
from protocol.messages import (
    ActiveFault,
    Command,
    Event,
    FaultClass,
    FaultKind,
    FaultOp,
    FaultReply,
    FaultReport,
    FaultRequest,
    FaultSpec,
    GoalOp,
    GoalReply,
    GoalRequest,
    LinkQuality,
    LoopStats,
    LossAxis,
    Message,
    Mode,
    PlantStatus,
    Pose,
    RejectCount,
    RobotState,
    RobotStatus,
    RobotTruth,
    Status,
    Strategy,
    TakeoverReply,
    TakeoverRequest,
    TickDone,
    Trigger,
    Twist,
    Waypoint,
    WheelSide,
)

names = st.from_regex(r"[A-Za-z0-9_\-]{1,12}", fullmatch=True)
u64 = st.integers(0, 2**64 - 1)
i63 = st.integers(0, 2**63 - 1)


def floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


times = floats(0.0, 1e6)
poses = st.builds(Pose, floats(-1e3, 1e3), floats(-1e3, 1e3), floats(-10, 10))
twists = st.builds(Twist, floats(-5, 5), floats(-10, 10))
text = st.text(max_size=40)

robot_states = st.builds(
    RobotState,
    names,
    u64,
    i63,
    i63,
    times,
    poses,
    twists,
    st.integers(-1, 2**40),
    st.integers(0, 3),
)
commands = st.builds(Command, names, u64, i63, st.integers(-1, 2**40), twists)
truths = st.builds(RobotTruth, names, u64, i63, times, poses, twists)


@st.composite
def fault_specs(draw: st.DrawFn) -> FaultSpec:
    kind = draw(st.sampled_from(FaultKind))
    kw: dict[str, object] = {}
    gamma = draw(floats(0.01, 1.0))
    if kind in (FaultKind.LOE, FaultKind.WHEEL, FaultKind.RAMP, FaultKind.INTERMITTENT):
        kw["gamma"] = gamma
    if kind in (FaultKind.LOE, FaultKind.RAMP, FaultKind.INTERMITTENT):
        kw["axis"] = draw(st.sampled_from(LossAxis))
    if kind is FaultKind.WHEEL:
        kw["side"] = draw(st.sampled_from(WheelSide))
    if kind is FaultKind.RAMP:
        kw["ramp_s"] = draw(floats(0.01, 100))
    if kind is FaultKind.INTERMITTENT:
        kw["period_s"] = draw(floats(0.01, 10))
        kw["duty"] = draw(floats(0.01, 0.99))
    if kind is FaultKind.NOISE:
        kw["sigma_pos_m"] = draw(floats(0.001, 1.0))
        kw["sigma_theta_rad"] = draw(floats(0.0, 1.0))
    if kind is FaultKind.BIAS:
        kw["bias_x_m"] = draw(floats(-10, 10))
        kw["bias_y_m"] = draw(floats(-10, 10))
        kw["bias_theta_rad"] = draw(floats(-3, 3))
    if kind is FaultKind.DROP:
        kw["probability"] = draw(floats(0.01, 1.0))
    start = draw(st.sampled_from(["none", "at", "after"]))
    if start == "at":
        kw["at_s"] = draw(times)
    elif start == "after":
        kw["after_s"] = draw(floats(0, 100))
    kw["duration_s"] = draw(st.none() | floats(0.01, 100))
    return FaultSpec(robot=draw(names), kind=kind, **kw)  # type: ignore[arg-type]


active_faults = st.builds(
    ActiveFault, st.integers(1, 2**40), fault_specs(), times, st.none() | times
)


@st.composite
def fault_requests(draw: st.DrawFn) -> FaultRequest:
    op = draw(st.sampled_from(FaultOp))
    if op is FaultOp.SET:
        return FaultRequest(op, spec=draw(fault_specs()))
    if op is FaultOp.CLEAR:
        return FaultRequest(
            op, robot=draw(st.none() | names), fault_id=draw(st.none() | st.integers(1, 99))
        )
    return FaultRequest(op)


fault_replies = st.builds(
    FaultReply,
    st.booleans(),
    text,
    times,
    st.none() | active_faults,
    st.lists(active_faults, max_size=3).map(tuple),
)
waypoints = st.builds(Waypoint, floats(-1e3, 1e3), floats(-1e3, 1e3), floats(-4, 4))


@st.composite
def goal_requests(draw: st.DrawFn) -> GoalRequest:
    op = draw(st.sampled_from(GoalOp))
    if op is GoalOp.GOAL:
        return GoalRequest(op, waypoints=(draw(waypoints),))
    if op is GoalOp.ROUTE:
        return GoalRequest(op, waypoints=tuple(draw(st.lists(waypoints, min_size=1, max_size=5))))
    if op is GoalOp.TARGET:
        return GoalRequest(op, target_settling_s=draw(floats(0.01, 100)))
    if op is GoalOp.RESET:
        return GoalRequest(op, robot=draw(names))
    return GoalRequest(op)


goal_replies = st.builds(
    GoalReply, st.booleans(), text, i63, st.lists(waypoints, max_size=4).map(tuple), floats(0, 100)
)
links = st.builds(LinkQuality, floats(0, 1e3), i63, st.none() | floats(0, 1e3), st.booleans())
unit = st.none() | floats(0, 1)
fault_reports = st.builds(
    FaultReport,
    st.sampled_from(FaultClass),
    unit,
    unit,
    unit,
    unit,
    st.none() | floats(0, 10),
    st.none() | floats(-100, 100),
    st.none() | floats(-100, 100),
    st.none() | floats(-3, 3),
    st.none() | floats(0, 1),
    unit,
)
robot_statuses = st.builds(
    RobotStatus,
    names,
    st.sampled_from(Mode),
    st.none() | names,
    floats(0, 1),
    floats(0, 100),
    floats(0, 1e3),
    floats(0, 1e3),
    st.booleans(),
    floats(-5, 5),
    floats(-10, 10),
    st.none() | floats(0, 100),
    st.none() | links,
    st.none() | fault_reports,
)
loop_stats = st.builds(LoopStats, floats(0, 1e4), i63, i63, *[floats(0, 1e6)] * 6)
rejected = st.lists(
    st.builds(RejectCount, st.sampled_from(RejectReason), i63),
    max_size=4,
    unique_by=lambda r: r.reason,
).map(tuple)
statuses = st.builds(
    Status,
    u64,
    i63,
    times,
    st.none() | u64,
    st.sampled_from(Strategy),
    floats(0.01, 100),
    st.lists(robot_statuses, max_size=5, unique_by=lambda r: r.robot).map(tuple),
    loop_stats,
    rejected,
    st.none() | floats(0, 100),
    st.none() | floats(0, 5),
    st.none() | u64,
)
events = st.builds(
    Event,
    u64,
    i63,
    i63,
    times,
    names,
    st.sampled_from(Mode),
    st.sampled_from(Mode),
    text,
    floats(0, 1),
    floats(0, 100),
    st.none() | st.sampled_from(Trigger),
    st.none() | floats(0, 100),
    st.none() | fault_reports,
)
plant_statuses = st.builds(PlantStatus, u64, i63, times, st.booleans(), i63, i63, i63, rejected)
tick_dones = st.builds(
    TickDone, u64, i63, times, st.lists(names, max_size=5, unique=True).map(tuple)
)
plant_statuses = st.builds(
    PlantStatus,
    u64,
    i63,
    times,
    st.booleans(),
    i63,
    i63,
    i63,
    rejected,
    st.none() | u64,
    st.none() | u64,
)
takeover_requests = st.builds(TakeoverRequest, u64)
takeover_replies = st.builds(TakeoverReply, st.booleans(), text, u64)

messages: st.SearchStrategy[Message] = st.one_of(
    robot_states,
    commands,
    truths,
    fault_requests(),
    fault_replies,
    goal_requests(),
    goal_replies,
    statuses,
    events,
    plant_statuses,
    tick_dones,
    takeover_requests,
    takeover_replies,
)
