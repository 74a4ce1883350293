"""The parts of docs/CONTROLLER.md that come from code: the mode table and the configuration.

`render(text)` returns the document with every generated block (between `<!-- BEGIN
GENERATED: name -->` and `<!-- END GENERATED: name -->`) replaced by what the code says now;
`python -m tools.gen_docs` writes it, and a test fails when the file is stale. Pure: this
module reads and writes no file.
"""

from __future__ import annotations

import re

from controller.core.config import CoreConfig, describe_fields
from controller.core.kinematics import RobotLimits
from controller.core.modes import markdown_table

_BLOCK = re.compile(
    r"(<!-- BEGIN GENERATED: (?P<name>[a-z-]+) -->\n)(?P<body>.*?)"
    r"(<!-- END GENERATED: (?P=name) -->)",
    re.DOTALL,
)


def _fields_table(cls: type) -> str:
    lines = ["| field | default | unit | meaning and reason |", "|---|---|---|---|"]
    for name, default, unit, doc in describe_fields(cls):
        cell = doc.replace("|", r"\|")
        lines.append(f"| `{name}` | {default} | {unit} | {cell} |")
    return "\n".join(lines) + "\n"


def blocks() -> dict[str, str]:
    """Name -> generated Markdown."""
    return {
        "transitions": markdown_table(),
        "config": _fields_table(CoreConfig),
        "limits": _fields_table(RobotLimits),
    }


def render(text: str) -> str:
    """`text` with every generated block replaced by its current content."""
    generated = blocks()
    missing = set(generated) - {m.group("name") for m in _BLOCK.finditer(text)}
    if missing:
        names = ", ".join(sorted(missing))
        raise ValueError(f"docs/CONTROLLER.md lacks generated block(s): {names}")

    def sub(match: re.Match[str]) -> str:
        name = match.group("name")
        return match.group(1) + generated.get(name, match.group("body")) + match.group(4)

    return _BLOCK.sub(sub, text)
