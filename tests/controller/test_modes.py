"""The mode machine is its table: legal transitions move, illegal ones raise and change nothing;
docs/CONTROLLER.md shows the table as the code has it."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from controller.core.modes import TRANSITIONS, IllegalTransition, ModeMachine, Trigger, allowed
from controller.docs import render
from protocol.errors import FtcError
from protocol.messages import Mode

DOC = Path(__file__).resolve().parents[2] / "docs" / "CONTROLLER.md"


def _machine_in(mode: Mode, before_stale: Mode = Mode.NOMINAL) -> ModeMachine:
    m = ModeMachine(before_stale)
    if mode is Mode.STALE:
        m.fire(Trigger.LOSE)
    else:
        m = ModeMachine(mode)
    return m


@pytest.mark.parametrize("t", TRANSITIONS, ids=lambda t: f"{t.source}-{t.trigger}-{t.target}")
def test_every_row_fires(t: object) -> None:
    from controller.core.modes import Transition

    assert isinstance(t, Transition)
    m = _machine_in(t.source, t.target if t.trigger is Trigger.RESUME else Mode.NOMINAL)
    assert m.fire(t.trigger) == t
    assert m.mode is t.target


@pytest.mark.parametrize(
    ("mode", "trigger"),
    [(m, tr) for m, tr in itertools.product(Mode, Trigger) if not allowed(m, tr)],
)
def test_illegal_transitions_raise_and_change_nothing(mode: Mode, trigger: Trigger) -> None:
    m = _machine_in(mode)
    with pytest.raises(IllegalTransition) as info:
        m.fire(trigger)
    assert isinstance(info.value, FtcError)
    assert m.mode is mode


def test_resume_returns_to_the_mode_held_before_stale() -> None:
    m = ModeMachine(Mode.COMPENSATED)
    m.fire(Trigger.LOSE)
    assert m.mode is Mode.STALE and m.resume_mode is Mode.COMPENSATED
    m.fire(Trigger.RESUME)
    assert m.mode is Mode.COMPENSATED


def test_table_is_deterministic_per_key() -> None:
    for (source, trigger), group in itertools.groupby(
        sorted(TRANSITIONS, key=lambda t: (t.source, t.trigger)),
        key=lambda t: (t.source, t.trigger),
    ):
        targets = [t.target for t in group]
        assert len(targets) == len(set(targets))
        if trigger is not Trigger.RESUME:
            assert len(targets) == 1, (source, trigger)


def test_nominal_cannot_jump_to_failed_or_compensated() -> None:
    assert not allowed(Mode.NOMINAL, Trigger.FAIL)
    assert not allowed(Mode.NOMINAL, Trigger.COMPENSATE)


def test_controller_doc_is_fresh() -> None:
    text = DOC.read_text(encoding="utf-8")
    assert render(text) == text, "docs/CONTROLLER.md is stale: python -m tools.gen_docs"


def test_stale_doc_is_detected() -> None:
    text = DOC.read_text(encoding="utf-8")
    stale = text.replace("| `nominal` | `detect` |", "| `nominal` | `detected` |")
    assert render(stale) != stale
    with pytest.raises(ValueError, match="lacks"):
        render("# nothing generated here\n")


def test_no_guard_holds_without_evidence() -> None:
    from controller.core.modes import Evidence, decide

    for mode in Mode:
        assert decide(mode, Evidence()) is None


def test_the_order_of_a_modes_rows_is_its_priority() -> None:
    from controller.core.modes import Evidence, decide

    both = Evidence(failing=True, clearing=True, resolved=True, saturated=True)
    for mode in (Mode.DETECTED, Mode.COMPENSATED, Mode.SATURATED):
        row = decide(mode, both)
        assert row is not None and row.trigger is Trigger.FAIL
        row = decide(mode, Evidence(clearing=True, resolved=True))
        assert row is not None and row.trigger is Trigger.CLEAR
    row = decide(Mode.DETECTED, Evidence(stuck=True, failing=True))
    assert row is not None and row.trigger is Trigger.STUCK
    # A gain resolved in the mode it asks for is no transition (the gain changes, no event).
    assert decide(Mode.COMPENSATED, Evidence(resolved=True, saturated=False)) is None
    assert decide(Mode.SATURATED, Evidence(resolved=True, saturated=True)) is None


def test_resume_goes_back_only_to_the_mode_it_had() -> None:
    from controller.core.modes import Evidence, decide

    for was in (Mode.NOMINAL, Mode.COMPENSATED, Mode.FAILED):
        row = decide(Mode.STALE, Evidence(resumed=True), resume_to=was)
        assert row is not None and row.target is was


def test_each_row_is_taken_on_its_own_evidence() -> None:
    """Every row's guard holds for the evidence that names it, with nothing else set."""
    from controller.core.modes import Evidence, decide

    named = {
        Trigger.DETECT: Evidence(detected=True),
        Trigger.FAIL: Evidence(failing=True),
        Trigger.CLEAR: Evidence(clearing=True),
        Trigger.STUCK: Evidence(stuck=True),
        Trigger.LOSE: Evidence(silent=True),
        Trigger.RESUME: Evidence(resumed=True),
        Trigger.RESET: Evidence(new_session=True),
        Trigger.RECOVER: Evidence(probe_healthy=True),
        Trigger.OPERATOR: Evidence(operator=True),
        Trigger.SATURATE: Evidence(resolved=True, saturated=True),
        Trigger.COMPENSATE: Evidence(resolved=True, saturated=False),
    }
    for row in TRANSITIONS:
        resume_to = row.target if row.trigger is Trigger.RESUME else Mode.NOMINAL
        assert decide(row.source, named[row.trigger], resume_to) == row
