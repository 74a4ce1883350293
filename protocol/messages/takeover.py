"""The controller's `controller/takeover` queryable: a new controller (`ftc-controller run
--takeover`) asks the running one to stand down, and it answers before it stops commanding."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from protocol.messages import _checks as check


@dataclass(frozen=True, slots=True)
class TakeoverRequest:
    TYPE: ClassVar[str] = "takeover_request"

    session: int  # the session of the controller that takes over

    def __post_init__(self) -> None:
        check.integer("session", self.session, 0, check.UINT64_MAX)


@dataclass(frozen=True, slots=True)
class TakeoverReply:
    TYPE: ClassVar[str] = "takeover_reply"

    ok: bool  # True: the answering controller stands down now
    reason: str  # why not, when not ok
    session: int  # the session of the controller that answered

    def __post_init__(self) -> None:
        check.text("reason", self.reason)
        check.integer("session", self.session, 0, check.UINT64_MAX)
