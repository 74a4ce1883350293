"""Decoding and encoding one message, beside msgpack's own speed on the same bytes. Prints JSON.

    .venv/bin/python -m bench.codec [--rounds 15] [--number 2000]

For each robot-stream type (RobotState, Command, RobotTruth, TickDone) and for a Status of five
robots: decoding its bytes with `protocol.codec.decoder(type)` (`protocol.decode` in one call,
as the controller's inbox and the plant take the robot streams) against `msgpack.unpackb` of
the same bytes, and `protocol.encode` against `msgpack.packb` of the same plain map, in the
same process. The two of a pair are timed in alternation, `--number` calls per round, in this
thread's CPU time (so that time preempted by other work on the shared machine counts for
neither); reported: the median over rounds of each (µs per call) and of their ratio. Also the
reference decoder (the one that names refusal reasons, taken only by payloads the fast path
does not accept) on a valid message, for scale. Goal: decoding a RobotState <= 2x `unpackb`.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable

import msgpack

from controller.core.formation import default_formation
from protocol import codec
from protocol.codec import encode, to_wire
from protocol.messages import (
    Command,
    LoopStats,
    Message,
    Mode,
    Pose,
    RobotState,
    RobotStatus,
    RobotTruth,
    Status,
    Strategy,
    TickDone,
    Twist,
)

GOAL_RATIO = 2.0
ROBOTS = default_formation().robots  # the default fleet's, in formation order


def samples() -> dict[str, Message]:
    """One message per type, with values of the size a long run has (large seq, tick, session)."""
    pose, twist = Pose(1.25, -2.5, 0.75), Twist(0.5, 0.1)
    robots = tuple(
        RobotStatus(r, Mode.NOMINAL, "L", 0.1, 1.0, 0.2, 0.05, True, 0.5, 0.1) for r in ROBOTS
    )
    loop = LoopStats(100.0, 10**6, 0, 12.0, 40.0, 90.0, 300.0, 700.0, 900.0)
    return {
        "robot_state": RobotState("F1", 2**63, 10**6, 10**6, 1e4, pose, twist, 10**6),
        "command": Command("F1", 2**63, 10**6, 10**6, twist),
        "robot_truth": RobotTruth("F1", 2**63, 10**6, 1e4, pose, twist),
        "tick_done": TickDone(2**63, 10**6, 1e4, ROBOTS),
        "status": Status(2**63, 10**6, 1e4, 2**62, Strategy.TABLE, 5.0, robots, loop, ()),
    }


def per_call_us(fn: Callable[[], object], number: int) -> float:
    """CPU time of this thread per call, µs: time spent preempted by other work on the machine
    (it is shared) does not count, for either side of a pair."""
    start = time.thread_time_ns()
    for _ in range(number):
        fn()
    return (time.thread_time_ns() - start) / number / 1e3


def compare(
    ours: Callable[[], object], anchor: Callable[[], object], rounds: int, number: int
) -> dict[str, float]:
    """Median µs per call of `ours` and `anchor`, timed in alternation, and of their ratio."""
    ours(), anchor()  # warm
    a, b, r = [], [], []
    for _ in range(rounds):
        x, y = per_call_us(ours, number), per_call_us(anchor, number)
        a.append(x)
        b.append(y)
        r.append(x / y)
    return {
        "ours_us": round(statistics.median(a), 3),
        "anchor_us": round(statistics.median(b), 3),
        "ratio": round(statistics.median(r), 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--number", type=int, default=2000)
    args = parser.parse_args()
    results: dict[str, object] = {}
    for name, msg in samples().items():
        data, wire, decode = encode(msg), to_wire(msg), codec.decoder(type(msg))
        results[name] = {
            "bytes": len(data),
            "decode_vs_unpackb": compare(
                lambda d=data, f=decode: f(d),  # type: ignore[misc]
                lambda d=data: msgpack.unpackb(d),  # type: ignore[misc]
                args.rounds,
                args.number,
            ),
            "encode_vs_packb": compare(
                lambda m=msg: encode(m),  # type: ignore[misc]
                lambda w=wire: msgpack.packb(w),  # type: ignore[misc]
                args.rounds,
                args.number,
            ),
        }
    state = encode(samples()["robot_state"])
    results["robot_state_reference_decoder"] = compare(
        lambda: codec._reference(state, RobotState),
        lambda: msgpack.unpackb(state),
        args.rounds,
        args.number,
    )
    ratio = results["robot_state"]["decode_vs_unpackb"]["ratio"]  # type: ignore[index]
    print(
        json.dumps(
            {
                "rounds": args.rounds,
                "number": args.number,
                "types": results,
                "goal_decode_ratio": GOAL_RATIO,
                "robot_state_decode_ratio": ratio,
                "meets_goal": ratio <= GOAL_RATIO,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
