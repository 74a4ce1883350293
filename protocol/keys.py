"""Every Zenoh key expression of the ftc protocol, built here and nowhere else.

See docs/PROTOCOL.md for who declares each key, its rate and its QoS. This module knows nothing
of message contents.
"""

from __future__ import annotations

from dataclasses import dataclass

from protocol.ids import DEFAULT_FLEET, check_name

ROOT = "ftc"


@dataclass(frozen=True, slots=True)
class Keys:
    """The key expressions of one fleet."""

    fleet: str = DEFAULT_FLEET

    def __post_init__(self) -> None:
        check_name(self.fleet, "fleet")

    @property
    def prefix(self) -> str:
        return f"{ROOT}/{self.fleet}"

    def state(self, robot: str) -> str:
        """Plant -> controller: measured `RobotState` of one robot."""
        return f"{self.prefix}/robot/{check_name(robot, 'robot id')}/state"

    def cmd(self, robot: str) -> str:
        """Controller -> plant: `Command` for one robot."""
        return f"{self.prefix}/robot/{check_name(robot, 'robot id')}/cmd"

    def truth(self, robot: str) -> str:
        """Plant -> analysis tools: noise-free `RobotTruth`. Controllers must not subscribe."""
        return f"{self.prefix}/robot/{check_name(robot, 'robot id')}/truth"

    @property
    def all_states(self) -> str:
        return f"{self.prefix}/robot/*/state"

    @property
    def all_cmds(self) -> str:
        return f"{self.prefix}/robot/*/cmd"

    @property
    def all_truths(self) -> str:
        return f"{self.prefix}/robot/*/truth"

    @property
    def plant_fault(self) -> str:
        """Queryable of the plant: `FaultRequest` -> `FaultReply`."""
        return f"{self.prefix}/plant/fault"

    @property
    def plant_status(self) -> str:
        """Plant -> anyone: `PlantStatus` at 2 Hz (counters, late steps)."""
        return f"{self.prefix}/plant/status"

    @property
    def plant_tick(self) -> str:
        """Plant -> controller, lockstep only: `TickDone` after each tick's states."""
        return f"{self.prefix}/plant/tick"

    @property
    def controller_status(self) -> str:
        return f"{self.prefix}/controller/status"

    @property
    def controller_event(self) -> str:
        return f"{self.prefix}/controller/event"

    @property
    def controller_goal(self) -> str:
        """Queryable of the controller: `GoalRequest` -> `GoalReply`."""
        return f"{self.prefix}/controller/goal"

    @property
    def controller_takeover(self) -> str:
        """Queryable of the controller: `TakeoverRequest` -> `TakeoverReply`."""
        return f"{self.prefix}/controller/takeover"

    @property
    def alive_plant(self) -> str:
        return f"{self.prefix}/alive/plant"

    @property
    def alive_controller(self) -> str:
        return f"{self.prefix}/alive/controller"

    def alive_plant_session(self, session: int) -> str:
        """The liveliness token of one plant incarnation (Zenoh merges the tokens of one key:
        `alive/plant` stays up while any plant runs; this one goes with its own session)."""
        return f"{self.prefix}/alive/plant/{session:016x}"

    def alive_controller_session(self, session: int) -> str:
        """The liveliness token of one controller incarnation."""
        return f"{self.prefix}/alive/controller/{session:016x}"

    @property
    def all_alive_plant_sessions(self) -> str:
        return f"{self.prefix}/alive/plant/*"

    @property
    def all_alive_controller_sessions(self) -> str:
        return f"{self.prefix}/alive/controller/*"

    def session_of(self, key: str) -> int | None:
        """The session of an `alive/{plant,controller}/{session}` key, or None."""
        parts = str(key).split("/")
        if len(parts) == 5 and parts[:3] == [ROOT, self.fleet, "alive"]:
            try:
                return int(parts[4], 16)
            except ValueError:
                return None
        return None

    def robot_of(self, key: str) -> str | None:
        """The robot id in a `robot/{id}/...` key of this fleet, or None for any other key."""
        parts = str(key).split("/")
        if len(parts) == 5 and parts[:3] == [ROOT, self.fleet, "robot"]:
            return parts[3]
        return None
