"""Formation tree: validation, TOML, placements and re-referencing around failed robots."""

from __future__ import annotations

from pathlib import Path

import pytest

from controller.core.api import TickInput
from controller.core.config import CoreConfig
from controller.core.controller import Controller
from controller.core.formation import (
    MAX_ROBOTS,
    Formation,
    FormationNode,
    default_formation,
    dump_formation,
)
from controller.core.kinematics import Pose2, compose
from controller.core.table import builtin_table
from controller.files import load_formation
from protocol.errors import ConfigError
from protocol.messages import Pose, RobotState, Twist

F = default_formation()


def test_default_formation() -> None:
    assert F.robots == ("L", "F1", "F2", "F3", "F4")
    assert F.root == "L"
    assert F.children("L") == ("F1", "F2")
    assert F.node("F3").parent == "F1" and F.node("F4").offset == Pose2(-1.0, -1.0, 0.0)
    assert F.placement("F3") == Pose2(-2.0, 2.0, 0.0)
    assert F.placement("F4") == Pose2(-2.0, -2.0, 0.0)
    assert F.descendants("F1") == ("F3",)
    assert F.ancestors("F4") == ("F2", "L")


def test_references_nominal() -> None:
    refs = F.references(())
    assert refs["L"].ref is None
    assert refs["F3"].ref == "F1" and refs["F3"].offset == Pose2(-1.0, 1.0, 0.0)


def test_children_of_a_failed_robot_reference_its_parent_keeping_geometry() -> None:
    refs = F.references({"F1"})
    assert "F1" not in refs
    assert refs["F3"].ref == "L"
    assert refs["F3"].offset == pytest.approx(Pose2(-2.0, 2.0, 0.0))


def test_failed_leader_hands_the_goal_to_its_first_child() -> None:
    refs = F.references({"L"})
    assert refs["F1"].ref is None
    assert refs["F2"].ref == "F1"
    assert refs["F2"].offset == pytest.approx(Pose2(0.0, -2.0, 0.0))  # F2 seen from F1
    assert refs["F3"].ref == "F1" and refs["F4"].ref == "F2"
    refs = F.references({"L", "F1"})
    assert refs["F2"].ref is None
    assert refs["F3"].ref == "F2" and refs["F3"].offset == pytest.approx(Pose2(-1.0, 3.0, 0.0))
    assert F.references(set(F.robots)) == {}


def test_rotated_offsets_compose() -> None:
    f = Formation(
        (
            FormationNode("A"),
            FormationNode("B", "A", 1.0, 0.0, 1.5707963267948966),
            FormationNode("C", "B", 1.0, 0.0, 0.0),
        )
    )
    assert f.placement("C") == pytest.approx(Pose2(1.0, 1.0, 1.5707963267948966))
    ref = f.references({"B"})["C"]
    anchor = Pose2(3.0, 4.0, 0.0)
    assert compose(anchor, ref.offset) == pytest.approx(Pose2(4.0, 5.0, 1.5707963267948966))


def test_any_number_of_robots() -> None:
    chain = Formation(
        (FormationNode("R0"), *(FormationNode(f"R{i}", f"R{i - 1}", -1.0) for i in range(1, 20)))
    )
    assert chain.placement("R19") == Pose2(-19.0, 0.0, 0.0)
    assert Formation((FormationNode("solo"),)).robots == ("solo",)


@pytest.mark.parametrize(
    ("nodes", "message"),
    [
        ((), "at least one robot"),
        ((FormationNode("A", "B"), FormationNode("B", "A")), "exactly one robot without a parent"),
        ((FormationNode("A"), FormationNode("B")), "exactly one robot without a parent"),
        ((FormationNode("A"), FormationNode("B", "X")), "unknown parent 'X'"),
        ((FormationNode("A"), FormationNode("A", "A")), "listed twice"),
        (
            (
                FormationNode("A"),
                FormationNode("B", "C"),
                FormationNode("C", "B"),
            ),
            "cycle B -> C -> B",
        ),
        ((FormationNode("A"), FormationNode("a/b", "A")), "robot id"),
        ((FormationNode("A"), FormationNode("B", "A", float("nan"))), "dx must be finite"),
    ],
)
def test_validation(nodes: tuple[FormationNode, ...], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        Formation(nodes)


def test_toml_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "f.toml"
    path.write_text(dump_formation(F), encoding="utf-8")
    assert load_formation(path) == F


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[[robot]\n", "invalid TOML"),
        ("x = 1\n", "unknown key"),
        ("[[robot]]\nid = 'L'\n[[robot]]\nid = 'F'\nparent = 'Q'\n", "unknown parent 'Q'"),
        ("[[robot]]\nid = 'L'\nparent = 'L'\n", "own parent|exactly one"),
        ("[[robot]]\nid = 1\n", "id must be a string"),
        ("[[robot]]\nid = 'L'\n[[robot]]\nid='F'\nparent='L'\ndx='a'\n", "dx must be a number"),
        ("[[robot]]\nid = 'L'\ndx = 1.0\n", "root takes no offset"),
        ("[[robot]]\nid = 'L'\ncolour = 1\n", "unknown key"),
    ],
)
def test_load_errors(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=message) as info:
        load_formation(path)
    assert str(path) in str(info.value)


def test_load_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="none.toml: no such file"):
        load_formation(tmp_path / "none.toml")


@pytest.mark.timeout(20)  # quadratic loading took 52 s for this chain, cubic stepping forever
def test_a_1000_deep_chain_loads_and_steps_in_linear_time_in_either_order() -> None:
    nodes = [FormationNode("R0")] + [
        FormationNode(f"R{i}", f"R{i - 1}", -1.0, 0.0) for i in range(1, MAX_ROBOTS)
    ]
    for order in (nodes, nodes[::-1]):  # children before parents: no recursion down the chain
        formation = Formation(tuple(order))
        assert formation.placement("R999") == Pose2(-999.0, 0.0, 0.0)
        ctl = Controller(CoreConfig(), formation, builtin_table(), 1)
        states = tuple(
            RobotState(f"R{i}", 1, 0, 0, 0.0, Pose(-float(i), 0.0, 0.0), Twist(0.0, 0.0), -1)
            for i in range(MAX_ROBOTS)
        )
        assert len(ctl.step(TickInput(0, 0.0, states)).commands) == MAX_ROBOTS
        assert ctl.formation.references({"R500"})["R501"].ref == "R499"


def test_formations_are_bounded_like_the_plant_and_refuse_robots_on_one_spot() -> None:
    many = [FormationNode("R0")] + [
        FormationNode(f"R{i}", "R0", -1.0, 0.5 * i) for i in range(1, MAX_ROBOTS + 1)
    ]
    with pytest.raises(ConfigError, match="at most 1000 robots"):
        Formation(tuple(many))
    twins = (FormationNode("L"), FormationNode("A", "L", -1, 1), FormationNode("B", "L", -1, 1))
    with pytest.raises(ConfigError, match="'A' and 'B' have the same place"):
        Formation(twins)
    on_parent = (FormationNode("L"), FormationNode("A", "L", 0.0, 0.0))
    with pytest.raises(ConfigError, match="same place"):
        Formation(on_parent)
