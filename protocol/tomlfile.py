"""Reading the project's TOML files (scenes, formations, tables, schedules, routes): one place
that turns every way a file can be wrong into a ConfigError naming it. Knows nothing of what the
files contain."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from protocol.errors import ConfigError


def read_toml(path: Path | str, what: str) -> dict[str, Any]:
    """The parsed document. Raises ConfigError "WHAT PATH: no such file | invalid TOML | ..."."""
    p = Path(path)
    origin = f"{what} {p}"
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{origin}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise ConfigError(f"{origin}: cannot read: {reason}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{origin}: invalid TOML: {exc}") from None
