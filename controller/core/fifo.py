"""A first-in first-out queue of records on a list and the index of its head: what the core
used `collections.deque` for, with its items read in C.

Compiled (controller.native), a deque is a Python object like any other: every `append`,
`popleft` and `[0]` is a method call through Python's (~0.1 µs each), and the core makes a
dozen a robot and tick. A list's items are read and appended in C, and a popped head is only
an index moved on: the list drops its dead head once it is `_DROP_AT` items and at least
half of it, so each item costs O(1) however long the queue runs.

This module knows nothing but the queue.
"""

from __future__ import annotations

from typing import Final, Generic, TypeVar, cast

T = TypeVar("T")

_DROP_AT: Final = 64


class Fifo(Generic[T]):
    """Items oldest first. With a `maxlen`, appending to a full queue drops its oldest item, as a
    deque with that `maxlen` does (0: every item at once)."""

    __slots__ = ("_items", "_head", "_maxlen")

    def __init__(self, maxlen: int | None = None) -> None:
        if maxlen is not None and maxlen < 0:
            raise ValueError("maxlen must be non-negative")
        self._items: list[T] = []
        self._head = 0
        self._maxlen = -1 if maxlen is None else maxlen  # an int: compiled, no box to test

    def __len__(self) -> int:
        return len(self._items) - self._head

    def __bool__(self) -> bool:
        return len(self._items) > self._head

    @property
    def full(self) -> bool:
        """A `maxlen` is set and the queue holds that many items (a deque never says)."""
        return self._maxlen >= 0 and len(self._items) - self._head >= self._maxlen

    def append(self, item: T) -> None:
        self._items.append(item)
        if self._maxlen >= 0 and len(self._items) - self._head > self._maxlen:
            self.popleft()

    def popleft(self) -> T:
        """The oldest item, removed (IndexError when empty, as a deque's)."""
        items, head = self._items, self._head
        if head >= len(items):
            raise IndexError("pop from an empty Fifo")
        item = items[head]
        # The slot lets go of it now, so that each item is freed as the queue leaves it: held
        # until the head is dropped, the `_DROP_AT` items were all freed on one tick, and as
        # the robots' queues fill in step, that tick took half as long again as its neighbours.
        items[head] = cast(T, None)
        head += 1
        if head >= _DROP_AT and 2 * head >= len(items):
            del items[:head]
            head = 0
        self._head = head
        return item

    def pop(self) -> T:
        """The newest item, removed (IndexError when empty, as a deque's)."""
        if self._head >= len(self._items):
            raise IndexError("pop from an empty Fifo")
        return self._items.pop()

    def first(self) -> T:
        """The oldest item (IndexError when empty)."""
        if self._head >= len(self._items):
            raise IndexError("first of an empty Fifo")
        return self._items[self._head]

    def last(self) -> T:
        """The newest item (IndexError when empty)."""
        if self._head >= len(self._items):
            raise IndexError("last of an empty Fifo")
        return self._items[-1]

    def at(self, k: int) -> T:
        """The `k`-th oldest item, 0 the oldest (IndexError outside the queue)."""
        if not 0 <= k < len(self._items) - self._head:
            raise IndexError("Fifo index out of range")
        return self._items[self._head + k]

    def clear(self) -> None:
        self._items.clear()
        self._head = 0

    def items(self) -> list[T]:
        """Every item, oldest first (a new list)."""
        return self._items[self._head :]

    def newest(self, count: int) -> list[T]:
        """The newest `count` items (all when fewer), newest first (a new list)."""
        items = self._items
        return items[max(self._head, len(items) - count) :][::-1]
