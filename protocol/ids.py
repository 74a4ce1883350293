"""Names that appear inside Zenoh key expressions: fleet names and robot ids.

A name is one key chunk: it must never contain the separators or wildcards of Zenoh's key
expression grammar (`/`, `*`, `$`, `#`, `?`), nor whitespace. We allow a conservative set.
"""

from __future__ import annotations

import functools
import re

NAME_MAX_LEN = 32
_NAME_RE = re.compile(rf"[A-Za-z0-9_.\-]{{1,{NAME_MAX_LEN}}}")

DEFAULT_FLEET = "default"


def name_problem(name: object) -> str | None:
    """Return why `name` is not a valid fleet name or robot id, or None when it is valid."""
    if not isinstance(name, str):
        return f"must be a string, got {type(name).__name__}"
    return _str_problem(name)


# Every message validates its robot id: the handful of ids a fleet has are checked once.
@functools.lru_cache(maxsize=4096)
def _str_problem(name: str) -> str | None:
    if not _NAME_RE.fullmatch(name):
        return (
            f"{name!r} must be 1-{NAME_MAX_LEN} characters of letters, digits, '_', '-' or '.' "
            "(no '/', '*', '$', '#', '?' or whitespace)"
        )
    if name in (".", ".."):
        return f"{name!r} is reserved"
    return None


# Names found valid, for the messages' fast checks: `name in VALID_NAMES` is cheaper than any
# call. Bounded, so that a peer sending made-up names cannot grow it.
VALID_NAMES: set[str] = set()
_VALID_NAMES_MAX = 4096


def str_name_problem(name: str) -> str | None:
    """`name_problem` for a caller that knows it holds a str; a valid name joins VALID_NAMES."""
    problem = _str_problem(name)
    if problem is None and len(VALID_NAMES) < _VALID_NAMES_MAX:
        VALID_NAMES.add(name)
    return problem


def check_name(name: str, what: str = "name") -> str:
    """Return `name` unchanged, or raise ValueError saying why it cannot be a key chunk."""
    problem = name_problem(name)
    if problem is not None:
        raise ValueError(f"invalid {what}: {problem}")
    return name
