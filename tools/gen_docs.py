"""Regenerate the parts of docs/CONTROLLER.md that come from code (controller.docs).

python -m tools.gen_docs           # rewrite the generated blocks in place
python -m tools.gen_docs --check   # exit 1 if the file is stale
"""

from __future__ import annotations

import sys
from pathlib import Path

from controller.docs import render

DOC = Path(__file__).resolve().parents[1] / "docs" / "CONTROLLER.md"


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
