"""docs/PROTOCOL.md and the code cannot drift: every struct's table lists exactly its fields, with
the same types, every enum's table exactly its values, and every key is documented."""

from __future__ import annotations

import dataclasses
import enum
import re
import types
import typing
from pathlib import Path

import pytest

from protocol.errors import RejectReason
from protocol.keys import Keys
from protocol.messages import MESSAGE_TYPES

DOC = Path(__file__).resolve().parents[2] / "docs" / "PROTOCOL.md"
_HEADING = re.compile(r"^#### (enum )?`(\w+)`")
_CELL_SPLIT = re.compile(r"(?<!\\)\|")


def _tables() -> dict[str, list[list[str]]]:
    """Heading name -> rows (cells) of the first table under it."""
    tables: dict[str, list[list[str]]] = {}
    current: str | None = None
    for line in DOC.read_text(encoding="utf-8").splitlines():
        match = _HEADING.match(line)
        if match:
            current = match.group(2)
            tables[current] = []
        elif current is not None and line.startswith("|"):
            cells = [c.strip().replace("\\|", "|") for c in _CELL_SPLIT.split(line)[1:-1]]
            if not set("".join(cells)) <= set("-"):
                tables[current].append(cells)
        elif current is not None and tables[current] and not line.strip():
            current = None
    return tables


def _render(hint: object) -> str:
    args = typing.get_args(hint)
    if isinstance(hint, types.UnionType):
        inner = next(a for a in args if a is not type(None))
        return f"{_render(inner)} | nil"
    if typing.get_origin(hint) is tuple:
        return f"[{_render(args[0])}]"
    assert isinstance(hint, type)
    return hint.__name__


def _reachable() -> tuple[list[type], list[type[enum.Enum]]]:
    structs: list[type] = []
    enums: list[type[enum.Enum]] = [RejectReason]
    pending: list[object] = list(MESSAGE_TYPES)
    while pending:
        hint = pending.pop()
        if isinstance(hint, type) and issubclass(hint, enum.Enum):
            if hint not in enums:
                enums.append(hint)
        elif isinstance(hint, type) and dataclasses.is_dataclass(hint):
            if hint not in structs:
                structs.append(hint)
                pending.extend(typing.get_type_hints(hint).values())
        else:
            pending.extend(typing.get_args(hint))
    return structs, enums


STRUCTS, ENUMS = _reachable()
TABLES = _tables()


@pytest.mark.parametrize("cls", STRUCTS, ids=lambda c: c.__name__)
def test_struct_table_matches_fields(cls: type) -> None:
    assert cls.__name__ in TABLES, f"PROTOCOL.md has no '#### `{cls.__name__}`' table"
    rows = TABLES[cls.__name__][1:]  # skip the header row
    documented = [(row[0].strip("`"), row[1]) for row in rows]
    hints = typing.get_type_hints(cls)
    encoded = [(f.name, _render(hints[f.name])) for f in dataclasses.fields(cls)]
    assert documented == encoded


@pytest.mark.parametrize("cls", ENUMS, ids=lambda c: c.__name__)
def test_enum_table_matches_values(cls: type[enum.Enum]) -> None:
    assert cls.__name__ in TABLES, f"PROTOCOL.md has no '#### enum `{cls.__name__}`' table"
    documented = [row[0].strip("`") for row in TABLES[cls.__name__][1:]]
    assert documented == [str(member.value) for member in cls]


def test_message_headings_name_their_wire_type() -> None:
    text = DOC.read_text(encoding="utf-8")
    for cls in MESSAGE_TYPES:
        assert f"#### `{cls.__name__}` (type `{cls.TYPE}`)" in text


def test_every_key_is_documented() -> None:
    text = DOC.read_text(encoding="utf-8")
    keys = Keys("FLEET")
    built = [keys.state("ID"), keys.cmd("ID"), keys.truth("ID")] + [
        getattr(keys, name)
        for name in dir(Keys)
        if isinstance(getattr(Keys, name), property)
        and name not in ("prefix",)
        and not name.startswith("all_")
    ]
    for key in built:
        documented = key.replace("FLEET", "{fleet}").replace("/ID/", "/{id}/")
        assert f"`{documented}`" in text, f"{documented} is not in PROTOCOL.md"
