"""The core's queue (controller.core.fifo.Fifo) does what a deque does, item for item."""

from __future__ import annotations

import weakref
from collections import deque
from itertools import islice

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.core.fifo import Fifo

ops = st.lists(
    st.one_of(
        st.tuples(st.just("append"), st.integers(0, 10**6)),
        st.tuples(st.sampled_from(["popleft", "pop", "first", "last", "clear"]), st.just(0)),
        st.tuples(st.sampled_from(["at", "newest"]), st.integers(0, 80)),
        st.tuples(st.just("burst"), st.integers(50, 300)),  # long runs: the dead head dropped
    ),
    max_size=300,
)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from([None, 0, 1, 3, 70]), ops)
def test_a_fifo_is_a_deque(maxlen: int | None, script: list[tuple[str, int]]) -> None:
    fifo: Fifo[int] = Fifo(maxlen)
    ref: deque[int] = deque(maxlen=maxlen)
    for op, arg in script:
        if op == "append":
            fifo.append(arg)
            ref.append(arg)
        elif op == "burst":
            for k in range(arg):
                fifo.append(k)
                ref.append(k)
                if k % 3 and ref:
                    assert fifo.popleft() == ref.popleft()
        elif op == "clear":
            fifo.clear()
            ref.clear()
        elif op == "newest":
            assert fifo.newest(arg) == list(islice(reversed(ref), arg))
        elif not ref:
            reads = {"popleft": fifo.popleft, "pop": fifo.pop, "first": fifo.first}
            read = fifo.last if op == "last" else reads.get(op)
            with pytest.raises(IndexError):
                fifo.at(arg) if read is None else read()
        elif op == "popleft":
            assert fifo.popleft() == ref.popleft()
        elif op == "pop":
            assert fifo.pop() == ref.pop()
        elif op == "first":
            assert fifo.first() == ref[0]
        elif op == "last":
            assert fifo.last() == ref[-1]
        elif arg < len(ref):
            assert fifo.at(arg) == ref[arg]
        else:
            with pytest.raises(IndexError):
                fifo.at(arg)
        assert len(fifo) == len(ref) and bool(fifo) == bool(ref)
        assert fifo.full == (maxlen is not None and len(ref) == maxlen)
        assert fifo.items() == list(ref)


def test_a_negative_maxlen_is_refused_as_by_a_deque() -> None:
    with pytest.raises(ValueError):
        deque(maxlen=-1)
    with pytest.raises(ValueError):
        Fifo(-1)


def test_a_long_run_drops_the_dead_head() -> None:
    """Popped items are only an index moved on, until they are most of the list."""
    fifo: Fifo[int] = Fifo()
    for k in range(10_000):
        fifo.append(k)
        if k >= 10:
            assert fifo.popleft() == k - 10
    assert len(fifo) == 10 and fifo.items() == list(range(9_990, 10_000))
    assert len(fifo._items) < 200


class _Record:
    """An item a weak reference can follow."""

    __slots__ = ("__weakref__",)


def test_a_popped_item_is_let_go_at_once() -> None:
    """Held until the dead head was dropped, every `_DROP_AT` pops freed that many items on one
    tick, in every robot's queues at once (a tick half as long again as its neighbours)."""
    for maxlen in (None, 3):
        fifo: Fifo[_Record] = Fifo(maxlen)
        refs = []
        for _ in range(5):
            item = _Record()
            refs.append(weakref.ref(item))
            fifo.append(item)
        del item
        fifo.popleft()  # the value returned is not kept
        kept = 4 if maxlen is None else 2  # a full queue drops its oldest on each append too
        assert all(ref() is None for ref in refs[: 5 - kept])
        assert all(ref() is not None for ref in refs[5 - kept :])
        assert len(fifo) == kept
