"""`make demo`: placeholder until the HIL issue lands; shows what exists so far."""

from __future__ import annotations

import subprocess
import sys


def main() -> int:
    for program in ("ftc-plant", "ftc-controller"):
        subprocess.run([program, "--help"], check=True)
    print("The end-to-end demo lands with the HIL issue; for now both programs are installed.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
