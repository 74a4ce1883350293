"""A recording as an MCAP file with the live view's channels (`ftc-controller export`).

Every tick that has a state gives one message on `/tf`, `/fleet/scene`, each robot's
`/robots/<id>/pose` and `/controller/status`, logged at the tick's plant time (its newest
state's `t`); every recorded event one Log on `/controller/events`. The recording does not hold
the plant's faults: given the plant's listing (`ftc-plant fault list --json`, which the demo
saves as faults.json), `/plant/faults` gets a document at the first tick and whenever the set in
force changes; without it the channel has no messages. There is no ground truth in a recording,
so there are no `pose_true` channels.

The file is a function of the recording's ticks and the listing alone: log times are plant
times, channels are created in one order, chunks are compressed on this thread (multi-threaded
zstd need not give the same bytes), and nothing varies from run to run (the random session ids
are left out). Two lockstep runs with one seed therefore give byte-identical files. Knows
nothing of Zenoh.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import foxglove
from foxglove.mcap import MCAPCompression, MCAPWriteOptions

from controller.service.recorder import Recording
from controller.service.setup import CoreSetup
from controller.viz.channels import FleetChannels
from controller.viz.documents import StatusDocuments, faults_document
from controller.viz.frame import in_force
from controller.viz.ticks import CHUNK_BYTES, ExportSummary, finish, partial_of, tick_views
from protocol.messages import ActiveFault


def write_options() -> MCAPWriteOptions:
    return MCAPWriteOptions(
        compression=MCAPCompression.Zstd, chunk_size=CHUNK_BYTES, compression_threads=0
    )


def export(recording: Path, out: Path, faults: Sequence[ActiveFault] = ()) -> ExportSummary:
    """Write `out` from `recording`. Raises RecordingError (not a recording), DamagedRecording,
    ConfigError (its setup cannot be rebuilt), OSError, ExportError. Writes to a temporary file
    beside `out` and renames it, so a failed export leaves no half-written file."""
    partial = partial_of(out)
    with Recording(recording) as rec:
        setup = CoreSetup.from_plain(rec.setup)
        robots = setup.formation.robots
        docs = StatusDocuments()
        context = foxglove.Context()
        ticks = frames = events = fault_updates = 0
        shown: tuple[ActiveFault, ...] | None = None
        writer = foxglove.open_mcap(
            partial, allow_overwrite=True, context=context, writer_options=write_options()
        )
        try:
            writer.write_metadata(
                "ftc",
                {
                    "robots": ",".join(robots),
                    "rate_hz": f"{1.0 / setup.config.period_s:g}",
                    "faults": "from the plant's listing" if faults else "not given",
                },
            )
            channels = FleetChannels(context, robots, truths=False)
            for view in tick_views(rec, setup):
                ticks += 1
                for event in view.events:
                    channels.log_event(event)
                    events += 1
                frame = view.frame
                if frame is None:
                    continue
                frames += 1
                channels.log_frame(frame)
                channels.log_status(docs.document(view.status), frame.t_s)
                if faults:
                    now = in_force(faults, frame.t_s)
                    if now != shown:
                        channels.log_faults(faults_document(frame.t_s, now), frame.t_s)
                        shown, fault_updates = now, fault_updates + 1
            writer.close()
        except BaseException:
            writer.close()
            partial.unlink(missing_ok=True)
            raise
        torn = rec.torn_bytes
    finish(partial, out, recording, ticks)
    return ExportSummary(ticks, frames, events, fault_updates, torn, out.stat().st_size)
