"""A Zenoh router for an ftc fleet, from the Python package (no separate zenohd needed).

    .venv/bin/python deploy/router.py -l tcp/0.0.0.0:7447 [--zenoh-config FILE] [--cfg KEY:JSON5]

Every program then runs in client mode and connects here (`--mode client -e tcp/ROUTER:7447`):
the router carries every message between them, so no program needs to reach another directly
and no program needs to listen. Peers attached to a router do not exchange data through it (see
docs/DEPLOY.md): use clients. Takes ftc's session flags and defaults (multicast scouting off,
relative certificate paths from the config file's folder); runs until SIGINT or SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path
from types import FrameType

from protocol.errors import ConfigError
from protocol.session import Role, ZenohSettings, build_config, describe, open_session


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-l", "--listen", action="append", default=[], metavar="ENDPOINT")
    parser.add_argument("-e", "--connect", action="append", default=[], metavar="ENDPOINT")
    parser.add_argument("--zenoh-config", type=Path, default=None, metavar="FILE")
    parser.add_argument("--cfg", action="append", default=[], metavar="KEY:JSON5")
    args = parser.parse_args()
    stop = threading.Event()

    def on_signal(_signum: int, _frame: FrameType | None) -> None:
        stop.set()

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, on_signal)
    try:
        settings = ZenohSettings(
            mode="router",
            listen=tuple(args.listen),
            connect=tuple(args.connect),
            config_file=args.zenoh_config,
            cfg=tuple(args.cfg),
        )
        line = describe(build_config(settings, Role.LISTENER))
        with open_session(settings, Role.LISTENER):
            sys.stderr.write(f"ftc router: {line}\n")
            sys.stderr.flush()
            while not stop.wait(0.2):
                pass
    except ConfigError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 1
    sys.stderr.write("ftc router: stopped\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
