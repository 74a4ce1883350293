"""A protocol-level stand-in for the plant, for testing the controller service over real Zenoh:
publishes a valid RobotState for each robot at 100 Hz from a thread and records the commands."""

from __future__ import annotations

import threading
import time
from types import TracebackType

import zenoh

from protocol.codec import decode, encode
from protocol.keys import Keys
from protocol.messages import Command, Pose, RobotState, Twist

PLACES = {
    "L": (0.0, 0.0),
    "F1": (-1.0, 1.0),
    "F2": (-1.0, -1.0),
    "F3": (-2.0, 2.0),
    "F4": (-2.0, -2.0),
}


class FakePlant:
    def __init__(self, session: zenoh.Session, keys: Keys, session_id: int = 4242) -> None:
        self.keys = keys
        self.session_id = session_id
        self._pubs = {r: session.declare_publisher(keys.state(r)) for r in PLACES}
        self._raw = session
        self.commands: dict[str, Command] = {}
        self._lock = threading.Lock()
        session.declare_subscriber(keys.all_cmds, self._on_cmd)
        self.sent: list[RobotState] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.token = session.liveliness().declare_token(keys.alive_plant)

    def _on_cmd(self, sample: zenoh.Sample) -> None:
        cmd = decode(sample.payload.to_bytes(), Command)
        with self._lock:
            self.commands[cmd.robot] = cmd

    def last_commands(self) -> dict[str, Command]:
        with self._lock:
            return dict(self.commands)

    def _run(self) -> None:
        tick = 0
        start = time.monotonic()
        while not self._stop.is_set():
            for robot, (x, y) in PLACES.items():
                state = RobotState(
                    robot,
                    self.session_id,
                    tick,
                    tick,
                    tick * 0.01,
                    Pose(x, y, 0.0),
                    Twist(0.0, 0.0),
                    -1,
                )
                self._pubs[robot].put(encode(state))
                if tick == 5:
                    self.sent.append(state)
            tick += 1
            time.sleep(max(0.0, start + tick * 0.01 - time.monotonic()))

    def put_raw(self, key: str, payload: bytes) -> None:
        self._raw.put(key, payload)

    def __enter__(self) -> FakePlant:
        self._thread.start()
        return self

    def __exit__(
        self, _t: type[BaseException] | None, _e: BaseException | None, _tb: TracebackType | None
    ) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
