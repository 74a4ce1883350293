"""Regenerate the parts of docs/CONTROLLER.md that come from code.

    python -m tools.gen_docs           # rewrite the generated blocks in place
    python -m tools.gen_docs --check   # exit 1 if the file is stale (what the test checks)

A generated block sits between `<!-- BEGIN GENERATED: name -->` and `<!-- END GENERATED: name -->`;
everything outside the markers is hand-written and left alone.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from controller.core.config import CoreConfig, describe_fields
from controller.core.kinematics import RobotLimits
from controller.core.modes import markdown_table

DOC = Path(__file__).resolve().parents[1] / "docs" / "CONTROLLER.md"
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


def main(argv: list[str]) -> int:
    text = DOC.read_text(encoding="utf-8")
    fresh = render(text)
    if "--check" in argv:
        if fresh != text:
            print(f"{DOC} is stale: run `python -m tools.gen_docs`", file=sys.stderr)
            return 1
        return 0
    if fresh != text:
        DOC.write_text(fresh, encoding="utf-8")
        print(f"updated {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
