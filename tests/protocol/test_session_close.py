"""A stopping program waits a bounded time for Zenoh's close (protocol.session.closing), and
then ends without it (ftccli.exits.end): a close that stalls (eclipse-zenoh/zenoh#2675, a peer
host cut off) costs a warning and at most `bound_s`, never a program that will not stop."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import pytest
import zenoh

from ftccli import exits
from protocol import session as zsession
from protocol.session import close_abandoned, closing

pytestmark = pytest.mark.timeout(60)


class FakeSession:
    """A session whose close returns, raises, or waits until released."""

    def __init__(self, raises: bool = False, blocks: bool = False) -> None:
        self.raises, self.blocks = raises, blocks
        self.release = threading.Event()
        self.closes = 0

    def close(self) -> None:
        self.closes += 1
        if self.blocks:
            self.release.wait()
        if self.raises:
            raise zenoh.ZError("close operation timed out")


@pytest.fixture(autouse=True)
def fresh_flag() -> Iterator[None]:
    """The flag is the process's: leave it as found, or a later exit would be an os._exit."""
    zsession._ABANDONED.clear()
    yield
    zsession._ABANDONED.clear()


def test_a_close_that_returns_is_waited_for_and_says_nothing(
    capsys: pytest.CaptureFixture[str],
) -> None:
    fake = FakeSession()
    with closing(fake, "prog") as got:  # type: ignore[arg-type]
        assert got is fake
    assert fake.closes == 1 and not close_abandoned()
    assert capsys.readouterr().err == ""


def test_a_close_that_raises_is_a_warning(capsys: pytest.CaptureFixture[str]) -> None:
    fake = FakeSession(raises=True)
    with closing(fake, "prog"):  # type: ignore[arg-type]
        pass
    err = capsys.readouterr().err
    assert err.startswith("prog: warning: the Zenoh session did not close cleanly"), err
    assert "close operation timed out" in err and not close_abandoned()


def test_a_close_that_stalls_is_left_after_the_bound(capsys: pytest.CaptureFixture[str]) -> None:
    fake = FakeSession(blocks=True)
    began = time.monotonic()
    try:
        with closing(fake, "prog", bound_s=0.2):  # type: ignore[arg-type]
            pass
        took = time.monotonic() - began
    finally:
        fake.release.set()  # let its thread end
    assert 0.2 <= took < 5.0, took
    assert fake.closes == 1 and close_abandoned()
    err = capsys.readouterr().err
    assert err == (
        "prog: warning: the Zenoh session did not close within 0.2 s (a peer's host probably "
        "vanished); stopping without waiting for it\n"
    )


def test_the_exit_skips_the_interpreters_shutdown_only_after_an_abandoned_close(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    ended: list[int] = []

    class Ended(Exception):
        pass

    def fake_exit(code: int) -> None:
        ended.append(code)
        raise Ended

    monkeypatch.setattr(exits.os, "_exit", fake_exit)
    with pytest.raises(SystemExit) as normal:
        exits.end(3)
    assert normal.value.code == 3 and ended == []
    zsession._ABANDONED.set()
    with pytest.raises(Ended):
        exits.end(0)
    assert ended == [0]


PROGRAM = """
import threading, typer
from ftccli.exits import main
from protocol.session import closing

class Stuck:
    def close(self):
        threading.Event().wait()  # never returns

app = typer.Typer()

@app.command()
def run() -> None:
    with closing(Stuck(), "stuck", bound_s=0.3):
        print("work done", flush=True)

main(app)
"""


def test_a_program_whose_close_never_returns_still_exits_0_with_its_output() -> None:
    """The whole path, in a process of its own: the command's work, the bounded close, the
    warning and exit code 0, the output flushed, well within the time a test allows a stop."""
    began = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-c", PROGRAM], capture_output=True, text=True, timeout=30
    )
    took = time.monotonic() - began
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "work done\n"
    assert "stuck: warning: the Zenoh session did not close within 0.3 s" in proc.stderr
    assert took < 20.0, took


def test_a_close_that_fails_otherwise_raises_in_the_callers_thread() -> None:
    class Broken(FakeSession):
        def close(self) -> None:
            raise RuntimeError("not a timeout")

    with pytest.raises(RuntimeError, match="not a timeout"):
        with closing(Broken(), "prog"):  # type: ignore[arg-type]
            pass
    assert not close_abandoned()
