"""The receive rules of docs/PROTOCOL.md: one sender session followed, plausible seqs only, and a
bounded front door that counts everything it does not pass on."""

from __future__ import annotations

import threading

import pytest

from protocol.errors import RejectReason
from protocol.intake import PER_KEY, Intake
from protocol.keys import Keys
from protocol.messages import Command
from protocol.receive import RESYNC_S, SEQ_WINDOW, Held, RejectCounters, StreamGate

pytestmark = pytest.mark.timeout(30)
HELD = Held.HELD


def gate() -> tuple[StreamGate, RejectCounters]:
    counters = RejectCounters()
    return StreamGate(counters), counters


def test_one_session_followed_and_another_refused_while_it_is_in_charge() -> None:
    g, counters = gate()
    assert g.admit("L", 1, 0, 0.0) is None
    assert g.admit("F1", 2, 0, 0.1) is RejectReason.SESSION_CONFLICT
    assert g.admit("F1", 1, 0, 0.2) is None  # every robot follows the same session
    assert (g.followed, g.other) == (1, 2)
    assert counters.get(RejectReason.SESSION_CONFLICT) == 1


def test_a_silent_sender_is_replaced_from_the_second_message_of_the_new_session() -> None:
    g, _ = gate()
    assert g.admit("L", 1, 5, 0.0) is None
    assert g.admit("L", 2, 0, RESYNC_S - 0.01) is RejectReason.SESSION_CONFLICT
    assert g.admit("L", 2, 1, RESYNC_S) is HELD  # one message alone takes nothing over
    assert g.admit("F1", 2, 1, RESYNC_S + 0.01) is None
    assert g.followed == 2 and g.other is None
    assert g.admit("L", 1, 6, RESYNC_S + 0.02) is RejectReason.SESSION_CONFLICT
    assert g.admit("L", 1, 5, RESYNC_S + 0.02) is RejectReason.OLD_SEQ  # remembered


def test_a_lost_sender_is_replaced_at_once() -> None:
    g, _ = gate()
    assert g.admit("L", 1, 0, 0.0) is None
    g.sender_lost()
    assert g.admit("L", 2, 0, 0.01) is HELD
    assert g.admit("L", 2, 1, 0.02) is None
    assert g.followed == 2


def test_after_the_shared_token_went_a_message_of_the_followed_sender_puts_it_back() -> None:
    g, _ = gate()
    assert g.admit("L", 1, 0, 0.0) is None
    g.sender_lost()  # the shared token: it may have been a blip
    assert g.admit("L", 1, 1, 0.01) is None
    assert g.admit("L", 2, 0, 0.02) is RejectReason.SESSION_CONFLICT


def test_after_its_own_token_went_only_its_token_puts_the_sender_back() -> None:
    g, _ = gate()
    assert g.admit("L", 1, 0, 0.0) is None
    g.sender_lost(2)  # another session's token: nothing changes
    assert g.in_charge(0.01)
    g.sender_lost(1)
    assert g.admit("L", 1, 1, 0.01) is None  # its last messages, flushed after its token
    assert not g.in_charge(0.02)
    g.sender_back(1)
    assert g.in_charge(0.02)
    g.sender_lost(1)
    assert g.admit("L", 2, 0, 0.03) is HELD
    assert g.admit("L", 2, 1, 0.04) is None and g.followed == 2


def test_old_and_repeated_seqs_are_refused() -> None:
    g, counters = gate()
    assert g.admit("L", 1, 10, 0.0) is None
    assert g.admit("L", 1, 10, 0.0) is RejectReason.OLD_SEQ
    assert g.admit("L", 1, 3, 0.0) is RejectReason.OLD_SEQ
    assert g.admit("L", 1, 10 + SEQ_WINDOW, 0.0) is None  # lost messages: a gap
    assert counters.get(RejectReason.OLD_SEQ) == 2


@pytest.mark.parametrize("forged", [2**63 - 1, 10**6, 10 + SEQ_WINDOW + 1])
def test_one_forged_seq_never_makes_the_real_stream_old(forged: int) -> None:
    g, counters = gate()
    assert g.admit("L", 1, 10, 0.0) is None
    assert g.admit("L", 1, forged, 0.001) is HELD
    for seq in range(11, 20):
        assert g.admit("L", 1, seq, 0.01 * seq) is None
    assert counters.get(RejectReason.SEQ_JUMP) == 1 and counters.total == 1


def test_a_real_jump_is_taken_when_the_stream_goes_on_from_it() -> None:
    g, counters = gate()
    assert g.admit("L", 1, 10, 0.0) is None
    assert g.admit("L", 1, 500, 2.0) is HELD  # back from a partition
    assert g.admit("L", 1, 503, 2.03) is None  # some lost since: still onwards from 500
    assert g.admit("L", 1, 504, 2.04) is None
    assert counters.total == 0


def test_a_lower_jump_replaces_a_held_one() -> None:
    g, counters = gate()
    assert g.admit("L", 1, 10, 0.0) is None
    assert g.admit("L", 1, 10**9, 0.01) is HELD  # forged
    assert g.admit("L", 1, 40, 0.02) is HELD  # real, after 29 lost
    assert g.admit("L", 1, 41, 0.03) is None
    assert counters.get(RejectReason.SEQ_JUMP) == 1


def test_superseded_sessions_are_bounded() -> None:
    g, _ = gate()
    for session in range(50):
        g.sender_lost()
        g.admit("L", session, 0, float(session))
        g.admit("L", session, 1, float(session))
        assert g.followed == session
    assert len(g._superseded) == 8  # noqa: SLF001 - white box: a flood of sessions


class _Bytes:
    def __init__(self, data: bytes) -> None:
        self.data = data

    def __len__(self) -> int:
        return len(self.data)

    def to_bytes(self) -> bytes:
        return self.data


def test_the_intake_refuses_oversize_from_the_length_and_bounds_each_key() -> None:
    keys = Keys("f")
    woken: list[int] = []
    intake = Intake(keys, ("L", "F1"), Command, on_arrival=lambda: woken.append(1))
    intake.offer(keys.cmd("L"), _Bytes(b"x" * 70_000))
    for i in range(PER_KEY + 5):
        intake.offer(keys.cmd("L"), _Bytes(bytes([i])))
    intake.offer(keys.cmd("F1"), _Bytes(b"a"))
    for i in range(PER_KEY + 3):  # unknown keys share one bounded queue
        intake.offer(f"ftc/f/robot/X{i}/cmd", _Bytes(b"u"))
    items, refused = intake.drain()
    assert refused == {RejectReason.OVERSIZE: 1, RejectReason.OVERFLOW: 5 + 3}
    intake.mark("x")
    assert intake.drain() == ([("x", None)], {})
    on_l = [payload for key, payload in items if key == keys.cmd("L")]
    assert on_l == [bytes([i]) for i in range(5, PER_KEY + 5)]  # the newest, in order
    assert len(items) == PER_KEY + 1 + PER_KEY
    assert intake.arrived == 1 + PER_KEY + 5 + 1 + PER_KEY + 3
    assert len(woken) == PER_KEY + 5 + 1  # known robots only
    assert intake.drain() == ([], {})


def test_the_intake_loses_nothing_between_threads() -> None:
    keys = Keys("f")
    intake = Intake(keys, ("L",), Command, per_key=10**6)
    n = 20_000

    def produce() -> None:
        for i in range(n):
            intake.offer(keys.cmd("L"), _Bytes(i.to_bytes(4, "big")))

    thread = threading.Thread(target=produce)
    thread.start()
    got: list[bytes] = []
    while thread.is_alive():
        got += [payload for _, payload in intake.drain()[0]]
    thread.join()
    got += [payload for _, payload in intake.drain()[0]]
    assert [int.from_bytes(p, "big") for p in got] == list(range(n))
