"""Reading the project's TOML files (scenes, formations, tables, schedules, routes): one place
that turns every way a file can be wrong into a ConfigError naming it. Knows nothing of what the
files contain."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from protocol.errors import ConfigError

MAX_BYTES = 16 * 1024 * 1024  # no file of this project is anywhere near: a mistake, not data


def read_toml(path: Path | str, what: str) -> dict[str, Any]:
    """The parsed document. Raises ConfigError "WHAT PATH: no such file | is a directory |
    invalid TOML | nested too deeply | ..."."""
    p = Path(path)
    origin = f"{what} {p}"
    try:
        if p.is_dir():
            raise ConfigError(f"{origin}: is a directory")
        if p.is_file() and p.stat().st_size > MAX_BYTES:
            raise ConfigError(f"{origin}: larger than {MAX_BYTES // 2**20} MiB")
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise ConfigError(f"{origin}: invalid TOML: nested too deeply") from None
    except FileNotFoundError:
        raise ConfigError(f"{origin}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise ConfigError(f"{origin}: cannot read: {reason}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{origin}: invalid TOML: {exc}") from None
