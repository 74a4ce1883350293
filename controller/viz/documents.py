"""The JSON documents of the view's non-geometric channels, their JSON schemas, and the words of
an event's log line.

`/controller/status` carries one document per controller tick (export) or Status (live):

    {"tick": 812, "t_s": 8.12, "strategy": "table", "target_settling_s": 2.0,
     "robots": {"L": {"mode": "compensated", "mode_index": 2, "ref": null, "gamma_est": 0.5,
                      "gain": 4.647, "residual": 0.5, "error_m": 0.03, "settled": false,
                      "predicted_settling_s": 2.0, "v_mps": 0.4, "w_radps": 0.0}, ...},
     "rows": [{"robot": "L", ...the same fields...}, ...]}

`robots` is keyed by robot id so a Plot panel path is plain (`/controller/status.robots.F1.gain`);
`rows` is the same data as a list, for the Table panel. `mode_index` is the mode's position in
`Mode` (nominal 0 … stale 5), for plotting. `predicted_settling_s` is the controller's own
promise from its RobotStatus (what its table predicts for γ̂ at the gain in force; null while
the robot is nominal, failed or stale), so the view never needs the table. Sessions
are left out on purpose: two lockstep runs with one seed differ only in their random session
ids, and their files must be identical.

Pure: knows nothing of Foxglove, Zenoh or files.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from controller.viz.frame import StatusView
from protocol.codec import plain
from protocol.messages import ActiveFault, Event, Mode, RobotStatus

MODE_ORDER = tuple(Mode)
STATUS_SCHEMA_NAME = "ftc.ControllerStatus"
FAULTS_SCHEMA_NAME = "ftc.PlantFaults"

_NUMBER = {"type": "number"}
_ROW_PROPERTIES: dict[str, Any] = {
    "mode": {"type": "string", "enum": [m.value for m in MODE_ORDER]},
    "mode_index": {"type": "integer", "description": "position in nominal..stale, for plots"},
    "ref": {"type": ["string", "null"], "description": "robot it references; null: goal"},
    "gamma_est": {**_NUMBER, "description": "estimated translation loss, 0..1"},
    "gain": {**_NUMBER, "description": "scalar gain x in force"},
    "residual": {**_NUMBER, "description": "normalised residual of the last excited tick"},
    "error_m": {**_NUMBER, "description": "distance from the desired position, m"},
    "settled": {"type": "boolean"},
    "predicted_settling_s": {
        "type": ["number", "null"],
        "description": "table's settling time for gamma_est at gain, s",
    },
    "v_mps": {**_NUMBER, "description": "commanded forward speed, m/s"},
    "w_radps": {**_NUMBER, "description": "commanded turn rate, rad/s"},
}


def dumps(document: object) -> bytes:
    """Compact, stable JSON (insertion order, no NaN): identical documents, identical bytes."""
    return json.dumps(document, separators=(",", ":"), allow_nan=False).encode()


def status_schema(robots: Sequence[str]) -> dict[str, Any]:
    """The JSON schema of the status document for a formation of `robots`."""
    row = {"type": "object", "properties": _ROW_PROPERTIES}
    row_with_id = {
        "type": "object",
        "properties": {"robot": {"type": "string"}, **_ROW_PROPERTIES},
    }
    return {
        "title": STATUS_SCHEMA_NAME,
        "type": "object",
        "properties": {
            "tick": {"type": "integer"},
            "t_s": {**_NUMBER, "description": "controller time, s"},
            "strategy": {"type": "string"},
            "target_settling_s": _NUMBER,
            "robots": {"type": "object", "properties": {r: row for r in robots}},
            "rows": {"type": "array", "items": row_with_id},
        },
    }


class StatusDocuments:
    """Makes status documents."""

    def _row(self, row: RobotStatus) -> dict[str, Any]:
        return {
            "mode": row.mode.value,
            "mode_index": MODE_ORDER.index(row.mode),
            "ref": row.ref,
            "gamma_est": row.gamma_est,
            "gain": row.gain,
            "residual": row.residual,
            "error_m": row.error_m,
            "settled": row.settled,
            "predicted_settling_s": row.predicted_settling_s,
            "v_mps": row.v,
            "w_radps": row.w,
        }

    def document(self, status: StatusView) -> dict[str, Any]:
        rows = {r.robot: self._row(r) for r in status.rows}
        return {
            "tick": status.tick,
            "t_s": status.t_s,
            "strategy": status.strategy.value,
            "target_settling_s": status.target_settling_s,
            "robots": rows,
            "rows": [{"robot": rid, **row} for rid, row in rows.items()],
        }


def faults_schema() -> dict[str, Any]:
    fault = {
        "type": "object",
        "properties": {
            "id": {"type": "integer"},
            "robot": {"type": "string"},
            "kind": {"type": "string"},
            "gamma": _NUMBER,
            "start_s": {**_NUMBER, "description": "plant time it took effect, s"},
            "end_s": {"type": ["number", "null"], "description": "plant time it ends, s"},
            "spec": {"type": "object", "description": "the FaultSpec as injected"},
        },
    }
    return {
        "title": FAULTS_SCHEMA_NAME,
        "type": "object",
        "properties": {
            "t_s": {**_NUMBER, "description": "plant time, s"},
            "faults": {"type": "array", "items": fault},
            "robots": {
                "type": "object",
                "description": "robot id -> kinds of the faults in force on it, comma-separated",
            },
        },
    }


def faults_document(t_s: float, faults: Sequence[ActiveFault]) -> dict[str, Any]:
    """The faults in force at plant time `t_s` (the caller chooses which: `frame.in_force`)."""
    robots: dict[str, list[str]] = {}
    for f in faults:
        robots.setdefault(f.spec.robot, []).append(f.spec.kind.value)
    return {
        "t_s": t_s,
        "faults": [
            {
                "id": f.id,
                "robot": f.spec.robot,
                "kind": f.spec.kind.value,
                "gamma": f.spec.gamma,
                "start_s": f.start_t,
                "end_s": f.end_t,
                "spec": plain(f.spec),
            }
            for f in faults
        ],
        "robots": {robot: ",".join(kinds) for robot, kinds in robots.items()},
    }


# A transition into these is something an operator must look at; the rest is good news.
_WARNING_MODES = frozenset({Mode.DETECTED, Mode.SATURATED, Mode.STALE})


def event_level(event: Event) -> str:
    """`error`, `warning` or `info`: Foxglove's Log panel colours and filters by it."""
    if event.to_mode is Mode.FAILED:
        return "error"
    return "warning" if event.to_mode in _WARNING_MODES else "info"


def event_text(event: Event) -> str:
    return (
        f"{event.robot}: {event.from_mode.value} -> {event.to_mode.value} "
        f"(gamma_est {event.gamma_est:.3f}, gain {event.gain:.3f}) at t={event.t:.3f} s: "
        f"{event.reason}"
    )
