"""`ftc-controller replay FILE`: re-run the core on a recording and compare bit for bit."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import msgpack
import typer

from ftccli.exits import EXIT_DIFFERS, guard
from protocol.codec import from_plain, plain
from protocol.errors import ConfigError, DecodeError

app = typer.Typer()


def _packed(obj: object) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)  # type: ignore[no-any-return]


@app.command()
@guard
def replay(
    file: Annotated[Path, typer.Argument(help="A recording made with `run --record FILE`.")],
) -> None:
    """Re-run the core on every recorded tick: exit 0 only if every output matches exactly."""
    # Imported here, not at the top: the other commands must start fast (no numpy).
    from controller.core.api import TickInput
    from controller.service.recorder import Recording, RecordingError
    from controller.service.setup import CoreSetup

    try:
        with Recording(file) as recording:
            core = CoreSetup.from_plain(recording.setup).build()
            count = 0
            for record in recording.ticks():
                inputs = from_plain(TickInput, record.inputs)
                produced = plain(core.step(inputs))
                if _packed(produced) != _packed(record.outputs):
                    typer.echo(f"tick {inputs.tick}: output differs from the recording", err=True)
                    _explain(record.outputs, produced)
                    raise typer.Exit(EXIT_DIFFERS)
                count += 1
    except OSError as exc:
        raise ConfigError(f"{file}: {exc.strerror or exc}") from None
    except (RecordingError, DecodeError) as exc:
        raise ConfigError(str(exc)) from None
    if count == 0:
        raise ConfigError(f"{file}: the recording holds no ticks")
    typer.echo(f"replayed {count} ticks: identical")


def _explain(recorded: object, produced: object, path: str = "out") -> None:
    """Print the first differing field, so a mismatch is actionable."""
    if isinstance(recorded, dict) and isinstance(produced, dict):
        for key in recorded.keys() | produced.keys():
            if recorded.get(key) != produced.get(key):
                _explain(recorded.get(key), produced.get(key), f"{path}.{key}")
                return
    if isinstance(recorded, list) and isinstance(produced, list):
        for i, (a, b) in enumerate(zip(recorded, produced, strict=False)):
            if a != b:
                _explain(a, b, f"{path}[{i}]")
                return
        if len(recorded) != len(produced):
            typer.echo(f"  {path}: {len(recorded)} recorded vs {len(produced)} produced", err=True)
            return
    typer.echo(f"  {path}: recorded {recorded!r}, produced {produced!r}", err=True)
