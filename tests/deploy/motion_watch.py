"""Print `<monotonic s> <plant t> <fastest |v| of any robot> <robots flagging cmd_timeout>` once
per plant tick (the monotonic clock is the machine's, the same in every namespace),
from the plant's ground truth and states as seen from where this runs (a helper the partition
test runs inside the plant's namespace, so it keeps seeing the robots while the cable is out).

    python tests/deploy/motion_watch.py [ftc Zenoh flags: --fleet, -e, --zenoh-config, ...]
"""

from __future__ import annotations

import signal
import threading
import time

import typer
import zenoh

from ftccli.zenoh_flags import zenoh_options
from protocol.codec import decode
from protocol.messages import RobotState, RobotTruth, StateFlag
from protocol.session import Role, ZenohSettings, open_session

app = typer.Typer()


@app.command()
@zenoh_options
def watch(link: ZenohSettings) -> None:
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda _n, _f: stop.set())
    speeds: dict[str, float] = {}
    timeouts: dict[str, bool] = {}
    lock = threading.Lock()
    lines: list[str] = []

    def on_truth(sample: zenoh.Sample) -> None:
        truth = decode(sample.payload.to_bytes(), RobotTruth)
        with lock:
            speeds[truth.robot] = abs(truth.twist.v)
            if truth.robot == "L":  # one line per tick
                flagged = sum(timeouts.values())
                now = time.monotonic()
                lines.append(f"{now:.4f} {truth.t:.3f} {max(speeds.values()):.4f} {flagged}")

    def on_state(sample: zenoh.Sample) -> None:
        state = decode(sample.payload.to_bytes(), RobotState)
        with lock:
            timeouts[state.robot] = bool(state.state_flags & StateFlag.CMD_TIMEOUT)

    with open_session(link, Role.CONNECTOR) as session:
        session.declare_subscriber(link.keys.all_truths, on_truth)
        session.declare_subscriber(link.keys.all_states, on_state)
        while not stop.is_set():
            time.sleep(0.05)
            with lock:
                out, lines[:] = list(lines), []
            if out:
                print("\n".join(out), flush=True)


if __name__ == "__main__":
    app()
