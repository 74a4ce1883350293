"""Print `<monotonic s> PUT|DELETE <key>` for each liveliness change of the ftc programs, as
seen from where this runs (a helper the two-host test runs inside a namespace).

    python tests/deploy/alive_watch.py [ftc Zenoh flags: --fleet, -e, --zenoh-config, ...]
"""

from __future__ import annotations

import signal
import time

import typer
import zenoh

from ftccli.zenoh_flags import zenoh_options
from protocol.session import Role, ZenohSettings, open_session

app = typer.Typer()


@app.command()
@zenoh_options
def watch(link: ZenohSettings) -> None:
    stop: list[int] = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda n, _f: stop.append(n))
    with open_session(link, Role.CONNECTOR) as session:
        key = f"{link.keys.prefix}/alive/*"
        sub = session.liveliness().declare_subscriber(
            key, zenoh.handlers.FifoChannel(64), history=True
        )
        while not stop:
            sample = sub.try_recv()
            if sample is None:
                time.sleep(0.01)
                continue
            kind = "PUT" if sample.kind == zenoh.SampleKind.PUT else "DELETE"
            print(f"{time.monotonic():.3f} {kind} {sample.key_expr}", flush=True)


if __name__ == "__main__":
    app()
