"""Run chosen tests many times, optionally beside CPU-bound load, and report every failure.

    .venv/bin/python -m tools.stress tests/hil -n 20 [--load 1] [--out runs/stress] [-- PYTEST ARGS]
    make stress TESTS=tests/hil N=20 LOAD=1

Each run is a fresh `pytest` process (so a leak or a stuck process of one run cannot hide in the
next). With `--load K`, K processes spin on the CPU for the whole stress run, like `yes >
/dev/null` beside CI: a test that passes only on an idle machine shows up here. The output of
each failed run goes to `OUT/run-<i>.log`; the summary, printed as JSON at the end, lists per
run the time taken and the ids of the failed tests. Exit status 1 if any run failed.

This module knows nothing of the tests it runs.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import re
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

_FAILED = re.compile(r"^(?:FAILED|ERROR) (\S+)", re.MULTILINE)


@dataclass(frozen=True, slots=True)
class RunResult:
    run: int
    code: int
    seconds: float
    failed: tuple[str, ...]
    log: str | None  # the run's full output, kept only when it failed


def _spin() -> None:  # pragma: no cover - runs in a child process until terminated
    while True:
        pass


def run_once(index: int, targets: list[str], extra: list[str], out: Path) -> RunResult:
    argv = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *targets, *extra]
    start = time.monotonic()
    proc = subprocess.run(argv, capture_output=True, text=True)
    took = time.monotonic() - start
    text = proc.stdout + proc.stderr
    log: str | None = None
    if proc.returncode != 0:
        path = out / f"run-{index}.log"
        path.write_text(text)
        log = str(path)
    return RunResult(index, proc.returncode, round(took, 1), tuple(_FAILED.findall(text)), log)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    extra: list[str] = []
    if "--" in args:
        cut = args.index("--")
        args, extra = args[:cut], args[cut + 1 :]
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("targets", nargs="+", help="test files, folders or node ids")
    parser.add_argument("-n", "--runs", type=int, default=10, help="how many runs (10)")
    parser.add_argument("--load", type=int, default=0, help="CPU-bound processes beside (0)")
    parser.add_argument("--out", type=Path, default=Path("runs/stress"), help="failed runs' logs")
    parser.add_argument("--stop-on-failure", action="store_true")
    opts = parser.parse_args(args)
    if opts.runs < 1 or opts.load < 0:
        parser.error("--runs must be >= 1 and --load >= 0")
    opts.out.mkdir(parents=True, exist_ok=True)
    hogs = [multiprocessing.Process(target=_spin, daemon=True) for _ in range(opts.load)]
    for hog in hogs:
        hog.start()
    results: list[RunResult] = []
    try:
        for i in range(1, opts.runs + 1):
            result = run_once(i, opts.targets, extra, opts.out)
            results.append(result)
            verdict = (
                "ok" if result.code == 0 else f"FAILED {', '.join(result.failed) or result.code}"
            )
            print(f"run {i}/{opts.runs}: {result.seconds:.1f} s {verdict}", file=sys.stderr)
            if result.code != 0 and opts.stop_on_failure:
                break
    finally:
        for hog in hogs:
            hog.terminate()
            hog.join()
    failures = [r for r in results if r.code != 0]
    times = sorted(r.seconds for r in results)
    summary = {
        "targets": opts.targets,
        "runs": len(results),
        "load": opts.load,
        "failed_runs": len(failures),
        "seconds_median": times[len(times) // 2],
        "seconds_max": times[-1],
        "results": [asdict(r) for r in results],
    }
    print(json.dumps(summary, indent=2))
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
