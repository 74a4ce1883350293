"""The pure parts of the view: desired poses from the wire, trails, faults in force, the status
document and the shipped layout."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

from controller.core.formation import default_formation
from controller.core.kinematics import Pose2, compose
from controller.viz import layout
from controller.viz.documents import StatusDocuments, faults_document, status_schema
from controller.viz.frame import StatusView, Trails, desired_poses, in_force, references
from protocol.messages import (
    ActiveFault,
    FaultKind,
    FaultSpec,
    Mode,
    RobotStatus,
    Strategy,
    Waypoint,
)

FORMATION = default_formation()
POSES = {
    "L": Pose2(1.0, 0.0, 0.5),
    "F1": Pose2(0.0, 1.0, 0.2),
    "F2": Pose2(0.0, -1.0, 0.0),
    "F3": Pose2(-1.0, 2.0, 0.0),
    "F4": Pose2(-1.0, -2.0, 0.0),
}
ROUTE = (Waypoint(3.0, 0.0, 0.0), Waypoint(5.0, 1.0, 0.0))


def _row(
    robot: str,
    mode: Mode,
    ref: str | None,
    gamma: float = 0.0,
    gain: float = 1.0,
    promised_s: float | None = None,
) -> RobotStatus:
    return RobotStatus(
        robot, mode, ref, gamma, gain, 0.0, 0.0, False, 0.0, 0.0, predicted_settling_s=promised_s
    )


def test_the_goal_holder_wants_its_waypoint_and_followers_their_place() -> None:
    refs = references(FORMATION, None)
    desired = desired_poses(FORMATION, refs, POSES, ROUTE)
    assert desired["L"] == Pose2(3.0, 0.0, 0.0)
    # F1 is placed in L's measured frame (L holds the goal); F3 in F1's measured position with
    # the heading F1 is meant to have.
    f1 = compose(POSES["L"], FORMATION.relative("L", "F1"))
    assert desired["F1"] == f1
    f3 = compose(Pose2(POSES["F1"].x, POSES["F1"].y, f1.theta), FORMATION.relative("F1", "F3"))
    assert desired["F3"] == f3


def test_a_failed_parent_hands_its_child_to_its_grandparent() -> None:
    rows = (
        _row("L", Mode.NOMINAL, None),
        _row("F1", Mode.FAILED, None, gamma=0.9),
        _row("F2", Mode.NOMINAL, "L"),
        _row("F3", Mode.NOMINAL, "L"),  # re-referenced past its failed parent F1
        _row("F4", Mode.NOMINAL, "F2"),
    )
    status = StatusView(1, 0.01, Strategy.TABLE, 2.0, rows)
    refs = references(FORMATION, status)
    assert "F1" not in refs and refs["F3"] == "L"
    desired = desired_poses(FORMATION, refs, POSES, ROUTE)
    assert "F1" not in desired
    assert desired["F3"] == compose(POSES["L"], FORMATION.relative("L", "F3"))


def test_without_a_route_the_holder_has_no_desired_pose_and_nor_do_its_followers() -> None:
    desired = desired_poses(FORMATION, references(FORMATION, None), POSES, ())
    assert "L" not in desired
    assert set(desired) == {"F1", "F2", "F3", "F4"}  # placed in L's measured frame


def test_trails_keep_a_point_every_spacing_and_the_newest_few() -> None:
    trails = Trails(spacing_m=2.5, points=3)
    for i in range(50):
        trails.add("L", float(i), 0.0)
    assert trails.snapshot()["L"] == ((42.0, 0.0), (45.0, 0.0), (48.0, 0.0))


def test_faults_in_force_by_plant_time() -> None:
    spec = FaultSpec(robot="F2", kind=FaultKind.LOE, gamma=0.2)
    early = ActiveFault(2, spec, start_t=1.0, end_t=2.0)
    late = ActiveFault(1, spec, start_t=1.5, end_t=None)
    assert in_force((early, late), 0.5) == ()
    assert in_force((late, early), 1.6) == (late, early)  # by id
    assert in_force((early, late), 2.0) == (late,)
    doc = faults_document(2.0, (late,))
    assert doc["robots"] == {"F2": "loe"} and doc["faults"][0]["end_s"] is None


def test_the_status_document_carries_the_controllers_promise() -> None:
    docs = StatusDocuments()
    rows = (
        _row("L", Mode.COMPENSATED, None, gamma=0.5, gain=4.647, promised_s=2.0),
        _row("F1", Mode.STALE, "L"),
    )
    doc = docs.document(StatusView(7, 0.07, Strategy.TABLE, 2.0, rows))
    assert doc["robots"]["L"]["predicted_settling_s"] == 2.0
    assert doc["robots"]["F1"]["predicted_settling_s"] is None
    assert doc["robots"]["L"]["mode_index"] == 2
    assert [r["robot"] for r in doc["rows"]] == ["L", "F1"]
    schema = status_schema(("L", "F1"))
    assert set(schema["properties"]["robots"]["properties"]["L"]["properties"]) == set(
        doc["robots"]["L"]
    )
    json.dumps(doc, allow_nan=False)


def test_the_shipped_layout_is_current_and_names_real_channels() -> None:
    shipped = Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json"
    assert shipped.read_text() == layout.text(), "run: python -m controller.viz.layout > " + str(
        shipped
    )
    config = json.loads(shipped.read_text())["configById"]
    paths = [
        p["value"] for key in ("Plot!ftc-gamma", "Plot!ftc-gain") for p in config[key]["paths"]
    ]
    fields = set(
        status_schema(FORMATION.robots)["properties"]["robots"]["properties"]["L"]["properties"]
    )
    for path in paths:
        topic, _, rest = path.partition(".")
        assert topic == "/controller/status"
        _, robot, field = rest.split(".")
        assert robot in FORMATION.robots and field in fields
    assert config["RosOut!ftc-events"]["topicToRender"] == "/controller/events"
    assert "/fleet/scene" in config["3D!ftc-scene"]["topics"]
    assert not math.isnan(config["3D!ftc-scene"]["cameraState"]["distance"])


def test_the_other_commands_never_load_the_view() -> None:
    """`ftc-controller run`, `status` and the rest import the command line, not the view: its
    optional extra is loaded only by `view` and `export`."""
    probe = (
        "import sys; from controller.cli import app; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('foxglove', 'mcap', "
        "'mcap_ros2') or m.startswith('controller.viz')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, check=True
    )
    assert out.stdout.strip() == "[]", out.stdout
