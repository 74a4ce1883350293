"""Recording of a controller run: every tick's core inputs and outputs as a msgpack stream.

File layout: a sequence of msgpack maps. The first is the header (`kind: "header"`), holding what
is needed to rebuild the core exactly (`setup`); then one map per tick (`kind: "tick"`) with `in`
and `out`, the plain forms of `TickInput` and `TickOutput`. The file is flushed at least twice a
second, so a run killed with SIGKILL is readable up to its last flush (a torn last record is
ignored by the reader, which says so in `torn_bytes`; bytes that are not msgpack at all, or
records that are not ticks, are damage and are reported in `damage`).

The file is capped (`max_bytes`): a recording replays only from its first tick, so it is never
rotated into pieces; at the cap the recorder stops writing, says so once, and the run goes on.
A write error (a full disk) also ends the recording, not the run. `check_path` checks a path
before the run starts; the file itself is opened (and an existing one replaced) only when the
run starts, so a run refused at start-up leaves an existing recording alone.

Knows nothing of Zenoh or of what the core computes.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, cast

import msgpack

from controller.core.api import TickInput, TickOutput
from protocol.codec import plain
from protocol.errors import ConfigError

FORMAT = "ftc-recording"
FORMAT_VERSION = 1
_FLUSH_EVERY_S = 0.5
DEFAULT_MAX_BYTES = 1024 * 1024 * 1024  # 1 GiB: about 95 minutes at 100 Hz with 5 robots

log = logging.getLogger(__name__)


class RecordingError(ConfigError):
    """The file is not an ftc recording, is damaged before its first tick, or cannot be
    written."""


def check_path(path: Path) -> None:
    """Refuse (RecordingError) a path a recording cannot be written to, without touching it: a
    directory, a missing or unwritable folder, an existing file that is not writable."""
    if path.is_dir():
        raise RecordingError(f"--record {path}: is a directory")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise RecordingError(f"--record {path}: no such directory {folder}")
    if path.exists():
        if not os.access(path, os.W_OK):
            raise RecordingError(f"--record {path}: not writable")
    elif not os.access(folder, os.W_OK | os.X_OK):
        raise RecordingError(f"--record {path}: cannot create files in {folder}")


class Recorder:
    """Appends ticks to a recording; use as a context manager so the file is closed.

    Raises RecordingError when the file cannot be created or its header cannot be written.
    """

    def __init__(
        self, path: Path, setup: dict[str, Any], max_bytes: int = DEFAULT_MAX_BYTES
    ) -> None:
        self.path = path
        self.max_bytes = max_bytes
        self.written = 0
        self.capped = False
        self._packer = msgpack.Packer(use_bin_type=True)
        self._next_flush = time.monotonic() + _FLUSH_EVERY_S
        header = {"kind": "header", "format": FORMAT, "version": FORMAT_VERSION, "setup": setup}
        try:
            self._file: IO[bytes] = path.open("wb")
        except OSError as exc:
            raise RecordingError(f"--record {path}: {exc.strerror or exc}") from None
        try:
            self._write(self._packer.pack(header))
            self._file.flush()
        except OSError as exc:
            try:
                self._file.close()
            except OSError:
                pass  # the same failure again, flushing what could not be written
            raise RecordingError(f"--record {path}: {exc.strerror or exc}") from None

    def _write(self, data: bytes) -> None:
        self._file.write(data)
        self.written += len(data)

    def write_tick(self, inputs: TickInput, outputs: TickOutput) -> None:
        if self.capped:
            return
        record = self._packer.pack({"kind": "tick", "in": plain(inputs), "out": plain(outputs)})
        if self.written + len(record) > self.max_bytes:
            self._stop(f"reached its cap of {self.max_bytes} bytes at tick {inputs.tick}")
            return
        try:
            self._write(record)
            now = time.monotonic()
            if now >= self._next_flush:
                self._file.flush()  # to the kernel: survives SIGKILL of this process
                self._next_flush = now + _FLUSH_EVERY_S
        except OSError as exc:
            self._stop(f"cannot be written at tick {inputs.tick}: {exc.strerror or exc}")

    def _stop(self, why: str) -> None:
        """End the recording (it stays replayable up to here); the run goes on."""
        self.capped = True
        log.warning("recording %s %s; the run goes on unrecorded", self.path, why)
        try:
            self._file.flush()
        except OSError:
            pass

    def close(self) -> None:
        """Flush and close. Never raises: a run must end in order even on a full disk."""
        if self._file.closed:
            return
        try:
            self._file.close()  # flushes first
        except OSError as exc:
            log.warning("recording %s: the last flush failed: %s", self.path, exc.strerror or exc)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


@dataclass(frozen=True, slots=True)
class TickRecord:
    inputs: dict[str, Any]  # plain TickInput
    outputs: dict[str, Any]  # plain TickOutput


class Recording:
    """Reads a recording: `setup` from the header, then `ticks()`."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file = path.open("rb")
        self._unpacker = msgpack.Unpacker(self._file, raw=False, strict_map_key=False)
        try:
            header = next(self._unpacker)
        except (StopIteration, ValueError, msgpack.ExtraData) as exc:
            self._file.close()
            raise RecordingError(f"{path}: not an ftc recording ({exc or 'empty'})") from None
        if not (isinstance(header, dict) and header.get("format") == FORMAT):
            self._file.close()
            raise RecordingError(f"{path}: not an ftc recording")
        if header.get("version") != FORMAT_VERSION:
            self._file.close()
            raise RecordingError(f"{path}: recording format {header.get('version')} not supported")
        self.setup = cast(dict[str, Any], header["setup"])
        # What `ticks()` found besides ticks, once it has run to its end.
        self.torn_bytes = 0  # bytes of an incomplete last record (the run was killed mid-write)
        self.damage: str | None = None  # the first damage seen, in words; None: none

    def ticks(self) -> Iterator[TickRecord]:
        """Every complete tick record, in order. Stops at the first undecodable bytes (and says
        so in `damage`); skips records that are not ticks (also noted in `damage`)."""
        count = 0
        # Where the last complete record ended: msgpack 1.2's tell() at the end of the file
        # counts the bytes of an incomplete record it was given too, so it is kept here.
        end = self._unpacker.tell()
        while True:
            try:
                record = next(self._unpacker)
            except StopIteration:
                self.torn_bytes = self.path.stat().st_size - end
                return
            except ValueError as exc:  # bytes that are not msgpack: damage, not a torn end
                self._note(f"undecodable bytes after tick record {count} ({exc or 'format'})")
                return
            end = self._unpacker.tell()
            if (
                isinstance(record, dict)
                and record.get("kind") == "tick"
                and isinstance(record.get("in"), dict)
                and isinstance(record.get("out"), dict)
            ):
                count += 1
                yield TickRecord(record["in"], record["out"])
            else:
                self._note(f"a record after tick record {count} is not a tick")

    def _note(self, damage: str) -> None:
        if self.damage is None:
            self.damage = damage

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
