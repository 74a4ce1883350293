"""The message types of protocol v1. Every type here is a frozen dataclass that validates itself."""

from protocol.messages.diagnosis import FaultClass, FaultReport
from protocol.messages.fault import (
    ActiveFault,
    FaultKind,
    FaultOp,
    FaultReply,
    FaultRequest,
    FaultSpec,
    LossAxis,
    WheelSide,
)
from protocol.messages.goal import GoalOp, GoalReply, GoalRequest, Waypoint
from protocol.messages.robot import (
    CMD_TIMEOUT_BIT,
    Command,
    Pose,
    RobotState,
    RobotTruth,
    StateFlag,
    TickDone,
    Twist,
)
from protocol.messages.status import (
    Event,
    LinkQuality,
    LoopStats,
    Mode,
    PlantStatus,
    RejectCount,
    RobotStatus,
    Status,
    Strategy,
    Trigger,
)
from protocol.messages.takeover import TakeoverReply, TakeoverRequest

Message = (
    RobotState
    | Command
    | RobotTruth
    | FaultRequest
    | FaultReply
    | GoalRequest
    | GoalReply
    | Status
    | Event
    | PlantStatus
    | TickDone
    | TakeoverRequest
    | TakeoverReply
)

MESSAGE_TYPES: tuple[type[Message], ...] = (
    RobotState,
    Command,
    RobotTruth,
    FaultRequest,
    FaultReply,
    GoalRequest,
    GoalReply,
    Status,
    Event,
    PlantStatus,
    TickDone,
    TakeoverRequest,
    TakeoverReply,
)

__all__ = [
    "CMD_TIMEOUT_BIT",
    "MESSAGE_TYPES",
    "ActiveFault",
    "Command",
    "Event",
    "FaultClass",
    "FaultKind",
    "FaultOp",
    "FaultReply",
    "FaultReport",
    "FaultRequest",
    "FaultSpec",
    "GoalOp",
    "GoalReply",
    "GoalRequest",
    "LinkQuality",
    "LossAxis",
    "LoopStats",
    "Message",
    "Mode",
    "PlantStatus",
    "Pose",
    "RejectCount",
    "RobotState",
    "RobotStatus",
    "RobotTruth",
    "StateFlag",
    "Status",
    "Strategy",
    "TickDone",
    "Trigger",
    "TakeoverReply",
    "TakeoverRequest",
    "Twist",
    "Waypoint",
    "WheelSide",
]
