"""Two "hosts" on one machine: two network namespaces joined by a veth pair, with their own
private addresses (10.77.0.1 and 10.77.0.2) and their own loopback. Removed on exit, also on
failure; every process still inside is killed first (only this test starts processes there).

Needs root and iproute2's `ip`; `TwoHosts.skip_reason()` says why not, for pytest.skip.
"""

from __future__ import annotations

import itertools
import os
import shutil
import signal
import subprocess

SUBNET = "10.77.0"
_COUNTER = itertools.count()


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10, check=check)


class TwoHosts:
    """`plant` (10.77.0.1) and `controller` (10.77.0.2) namespaces; use as a context manager."""

    def __init__(self) -> None:
        tag = f"ftc{os.getpid()}n{next(_COUNTER)}"
        self.plant_ns, self.controller_ns = f"{tag}p", f"{tag}c"
        self.plant_addr, self.controller_addr = f"{SUBNET}.1", f"{SUBNET}.2"
        self._plant_if, self._controller_if = "ftcp0", "ftcc0"
        self._made: list[str] = []

    @staticmethod
    def skip_reason() -> str | None:
        if os.geteuid() != 0:
            return "network namespaces need root (ip netns add); run the tests as root"
        if shutil.which("ip") is None:
            return "iproute2's `ip` is not installed (apt-get install iproute2)"
        return None

    def exec(self, ns: str) -> list[str]:
        """The prefix that runs a command inside namespace `ns`."""
        return ["ip", "netns", "exec", ns]

    def __enter__(self) -> TwoHosts:
        try:
            for ns in (self.plant_ns, self.controller_ns):
                _ip("netns", "add", ns)
                self._made.append(ns)
            _ip(
                "link", "add", self._plant_if, "netns", self.plant_ns, "type", "veth",
                "peer", "name", self._controller_if, "netns", self.controller_ns,
            )  # fmt: skip
            for ns, dev, addr in (
                (self.plant_ns, self._plant_if, self.plant_addr),
                (self.controller_ns, self._controller_if, self.controller_addr),
            ):
                _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
                _ip("-n", ns, "link", "set", dev, "up")
                _ip("-n", ns, "link", "set", "lo", "up")
        except BaseException:
            self.remove()
            raise
        return self

    def cut(self) -> None:
        """Pull the cable: the controller's side of the link goes down (no FIN, no RST)."""
        _ip("-n", self.controller_ns, "link", "set", self._controller_if, "down")

    def restore(self) -> None:
        """Plug the cable back in."""
        _ip("-n", self.controller_ns, "link", "set", self._controller_if, "up")

    def remove(self) -> None:
        """Kill what still runs inside, delete the namespaces (their veth ends go with them)."""
        for ns in reversed(self._made):
            pids = _ip("netns", "pids", ns, check=False).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except ProcessLookupError:
                    pass
            _ip("netns", "del", ns, check=False)
        self._made.clear()

    def __exit__(self, *_: object) -> None:
        self.remove()


def namespaces() -> list[str]:
    out = _ip("netns", "list", check=False).stdout
    return [line.split()[0] for line in out.splitlines() if line.strip()]
