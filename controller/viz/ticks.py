"""A recording read as what the view shows: one `TickView` per recorded tick.

The recording holds every tick's core inputs and outputs; the view also needs two things that
live only inside the core — the goal holder's remaining route and the target settling time in
force — so the core is re-run on the recorded inputs, as `ftc-controller replay` does (it is
deterministic: the run is reproduced bit for bit). Everything the view shows of a tick (poses,
modes, γ̂, gains, events) comes from the recorded values themselves.

Knows nothing of Foxglove, Zenoh or MCAP; reads no clock.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import msgpack

from controller.core.api import TickInput, TickOutput
from controller.service.recorder import Recording
from controller.service.setup import CoreSetup
from controller.viz.frame import Frame, FrameBuilder, StatusView
from protocol.codec import decode, from_plain
from protocol.errors import DecodeError, FtcError
from protocol.messages import ActiveFault, Command, Event, FaultReply

CHUNK_BYTES = 1 << 20  # uncompressed bytes per chunk: Foxglove reads a chunk at a time


class ExportError(FtcError):
    """The export cannot be made; the message says which file and why."""


@dataclass(frozen=True, slots=True)
class ExportSummary:
    ticks: int  # tick records read
    frames: int  # ticks with a state: messages on each per-tick channel
    events: int
    fault_updates: int
    torn_bytes: int  # bytes of a torn last record, not exported (the run was killed mid-write)
    size_bytes: int


def partial_of(out: Path) -> Path:
    """Where an export is written until it is complete, so that `out` is never half a file."""
    return out.with_name(f".{out.name}.partial")


def finish(partial: Path, out: Path, recording: Path, ticks: int) -> None:
    """Put a complete export in place of `out`; drop it when the recording held no ticks."""
    if ticks == 0:
        partial.unlink(missing_ok=True)
        raise ExportError(f"{recording}: the recording holds no ticks")
    os.replace(partial, out)


def load_faults(path: Path) -> tuple[ActiveFault, ...]:
    """The faults of a plant listing as `ftc-plant fault list --json` prints it (a FaultReply),
    decoded through the protocol's codec. Raises ExportError saying what is wrong."""
    try:
        wire = json.loads(path.read_text())
    except OSError as exc:
        raise ExportError(f"{path}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise ExportError(f"{path}: not JSON ({exc})") from None
    try:
        reply = decode(msgpack.packb(wire, use_bin_type=True), FaultReply)
    except (DecodeError, TypeError, ValueError) as exc:
        raise ExportError(
            f"{path}: not a fault listing as `ftc-plant fault list --json` prints it ({exc})"
        ) from None
    return reply.faults


class DamagedRecording(FtcError):
    """The recording cannot be read to its end (bytes that are not msgpack, a record that is
    not a tick, a tick whose fields do not decode)."""


@dataclass(frozen=True, slots=True)
class TickView:
    tick: int
    frame: Frame | None  # None for a tick before any state (nothing to draw, no plant time)
    status: StatusView
    events: tuple[Event, ...]
    commands: tuple[Command, ...]


def tick_views(recording: Recording, setup: CoreSetup) -> Iterator[TickView]:
    """Every tick of `recording`, in order. Raises DamagedRecording at the first damage (after
    the ticks before it were yielded: the caller decides whether a partial result is kept)."""
    core = setup.build()
    builder = FrameBuilder(setup.formation)
    strategy = core.strategy
    for n, record in enumerate(recording.ticks()):
        try:
            inputs = from_plain(TickInput, record.inputs)
            outputs = from_plain(TickOutput, record.outputs)
        except DecodeError as exc:
            raise DamagedRecording(
                f"{recording.path}: tick record {n} does not decode: {exc}"
            ) from None
        core.step(inputs)
        status = StatusView(
            outputs.tick, inputs.t, strategy, core.target_settling_s, outputs.robots
        )
        frame = builder.build(inputs.states, (), status, core.route)
        yield TickView(outputs.tick, frame, status, outputs.events, outputs.commands)
    if recording.damage is not None:
        raise DamagedRecording(f"{recording.path}: damaged: {recording.damage}")
