"""The demo's run as an MCAP file: run.mcap beside the plots, and faults.json, the plant's
listing of the faults injected, as `ftc-plant fault list --json` prints it (the recording does
not hold the faults; the export shows them on /plant/faults from it).

Knows nothing of Zenoh or processes: it reads the DemoRun and the recording.
"""

from __future__ import annotations

import json
from pathlib import Path

from protocol.codec import to_wire
from protocol.messages import FaultReply
from tools.demo.scenario import DemoRun


def write_mcap(run: DemoRun) -> Path | None:
    """Write faults.json and run.mcap into the run's directory; None (and a note) when the
    optional viz extra is not installed."""
    from controller.viz.extra import ExtraMissing, require

    out = run.options.out
    faults = tuple(sorted(run.faults.values(), key=lambda f: f.id))
    listing = FaultReply(ok=True, reason="", t=max(0.0, run.route_t0), faults=faults)
    (out / "faults.json").write_text(json.dumps(to_wire(listing)) + "\n")
    try:
        require("export")
    except ExtraMissing as exc:
        print(f"demo: no run.mcap: {exc}")
        return None
    from controller.viz.export import export

    path = out / "run.mcap"
    summary = export(run.recording, path, faults)
    print(
        f"demo: {path} ({summary.frames} ticks, {summary.events} events; open it in Foxglove "
        "with docs/foxglove-layout.json)"
    )
    return path
