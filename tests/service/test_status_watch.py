"""`ftc-controller status --watch` stops on SIGINT, SIGTERM and SIGHUP, also when started with
SIGINT ignored (a shell without job control starts background commands so), and exits 0."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from protocol.codec import encode
from protocol.keys import Keys
from protocol.messages import LoopStats, Mode, RobotStatus, Status, Strategy
from protocol.session import Role, ZenohSettings, open_session
from tests.netutil import STOP_ALLOWED_S, endpoint, free_port, wait_for

pytestmark = [pytest.mark.zenoh, pytest.mark.timeout(60)]

BIN = Path(sys.executable).parent
ROW = RobotStatus("L", Mode.NOMINAL, None, 0.0, 1.0, 0.0, 0.0, True, 0.0, 0.0)


def _status(tick: int) -> Status:
    loop = LoopStats(100.0, tick, 0, *[0.0] * 6)
    return Status(1, tick, tick / 100.0, 2, Strategy.TABLE, 6.0, (ROW,), loop, ())


@pytest.mark.parametrize(
    "signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=["SIGINT", "SIGTERM", "SIGHUP"]
)
def test_the_watch_stops_on_a_signal_even_with_sigint_ignored(
    signum: signal.Signals, tmp_path: Path
) -> None:
    ep = endpoint(free_port())
    out = tmp_path / "watch.jsonl"
    stop = threading.Event()
    with open_session(ZenohSettings(listen=(ep,)), Role.LISTENER) as z:
        pub = z.declare_publisher(Keys().controller_status)

        def publish() -> None:
            tick = 0
            while not stop.wait(0.05):
                tick += 1
                pub.put(encode(_status(tick)))

        publisher = threading.Thread(target=publish, daemon=True)
        publisher.start()
        watch = [str(BIN / "ftc-controller"), "status", "--watch", "--json", "--connect", ep]
        with out.open("w") as sink:
            # `trap '' INT` is what such a shell does: SIGINT ignored, inherited through exec.
            proc = subprocess.Popen(
                ["sh", "-c", 'trap "" INT; exec "$@"', "sh", *watch],
                stdout=sink,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        try:
            wait_for(lambda: out.read_text().count('"type": "status"') >= 2 or None, 20.0, "lines")
            proc.send_signal(signum)
            started = time.monotonic()
            code = proc.wait(timeout=STOP_ALLOWED_S)
            assert code == 0, out.read_text()[-2000:]
            assert time.monotonic() - started <= STOP_ALLOWED_S
        finally:
            stop.set()
            publisher.join(timeout=5.0)
            if proc.poll() is None:
                proc.kill()
                proc.wait()
