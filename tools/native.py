"""Compile the controller core with mypyc into build/native/: `make native`.

    .venv/bin/python -m tools.native           # build when the build is missing or stale
    .venv/bin/python -m tools.native --check   # exit 1 (saying why) unless the build is fresh
    .venv/bin/python -m tools.native --force   # rebuild

The modules of `controller.native.MODULES`, from their Python source, as one mypyc group
(calls between them are C calls), compiled with gcc into a temporary folder. mypyc reads a copy
of the packages the core imports, in which tools/inits.py has written out the compiled modules'
dataclass `__init__`s (the one `dataclasses` writes would run interpreted); only a complete
build replaces build/native/, with a manifest of every module's SHA-256 and the interpreter it
was built for, written last. `controller.native.select` uses the build only while that manifest
matches the source (docs/CONTROLLER.md, "The compiled core").
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from controller.native import (
    GROUP,
    MANIFEST,
    MODULES,
    NATIVE_DIR,
    ROOT,
    digest,
    interpreter,
    source_path,
    stale,
)
from tools.inits import written_out

LOG = NATIVE_DIR.parent / "native.log"
PACKAGES = ("controller", "protocol")  # what the core imports of the repository


@contextmanager
def _output_to(log: Path) -> Iterator[None]:
    """This process's stdout and stderr, and its children's (gcc), into `log`: mypyc and
    setuptools print every command, which buries `make test`'s own output."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with log.open("wb") as sink:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def build() -> float:
    """Compile into a fresh folder and swap it in; the seconds it took. The build's output
    goes to build/native.log; when it fails, its tail is printed and the error raised."""
    NATIVE_DIR.parent.mkdir(exist_ok=True)
    try:
        with _output_to(LOG):
            return _build()
    except BaseException:
        tail = LOG.read_text(encoding="utf-8", errors="replace").splitlines()[-40:]
        print("\n".join(["compiled core: the build failed; the end of its log:", *tail]))
        raise


def _mirror(folder: Path) -> Path:
    """The source mypyc compiles: the core's packages and mypy's settings, copied into
    `folder`, with the compiled modules' dataclass __init__s written out (tools/inits.py).
    The same relative paths as in the repository, so that tracebacks name the source."""
    for package in PACKAGES:
        shutil.copytree(
            ROOT / package, folder / package, ignore=shutil.ignore_patterns("__pycache__")
        )
    shutil.copy2(ROOT / "pyproject.toml", folder / "pyproject.toml")
    for module in MODULES:
        path = folder / source_path(module).relative_to(ROOT)
        text, _ = written_out(path.read_text(encoding="utf-8"))
        path.write_text(text, encoding="utf-8")
    return folder


def _build() -> float:
    from mypyc.build import mypycify  # the dev extra's mypy: a build tool, not a dependency
    from setuptools import Distribution

    start = time.monotonic()
    work = Path(tempfile.mkdtemp(prefix="native-", dir=NATIVE_DIR.parent))
    try:
        out = work / "out"
        here = Path.cwd()
        hashes = {m: digest(source_path(m)) for m in MODULES}
        os.chdir(_mirror(work / "src"))  # mypy resolves the core's imports from there
        try:
            paths = [str(source_path(m).relative_to(ROOT)) for m in MODULES]
            extensions = mypycify(
                paths,
                opt_level="3",
                debug_level="0",
                group_name=GROUP,
                target_dir=str(work / "c"),
            )
            dist = Distribution({"name": "ftc-native", "ext_modules": extensions})
            dist.script_args = [
                "build_ext", "--build-lib", str(out), "--build-temp", str(work / "o"),
            ]  # fmt: skip
            dist.parse_command_line()
            dist.run_commands()
        finally:
            os.chdir(here)
        if any(digest(source_path(m)) != h for m, h in hashes.items()):
            raise SystemExit("tools.native: the source changed during the build; run it again")
        manifest = {"interpreter": interpreter(), "modules": hashes}
        (out / MANIFEST.name).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
        old = work / "old"
        if NATIVE_DIR.exists():
            NATIVE_DIR.rename(old)
        out.rename(NATIVE_DIR)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return time.monotonic() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="only say whether it is fresh")
    parser.add_argument("--force", action="store_true", help="rebuild even when fresh")
    args = parser.parse_args()
    problem = stale()
    if args.check:
        print(f"compiled core: {problem or 'fresh'}", file=sys.stderr)
        return 0 if problem is None else 1
    if problem is None and not args.force:
        print("compiled core: fresh", file=sys.stderr)
        return 0
    print(f"compiled core: building ({problem or 'forced'}) ...", file=sys.stderr, flush=True)
    took = build()
    after = stale()
    if after is not None:  # pragma: no cover - the manifest was just written from the source
        print(f"compiled core: still not usable: {after}", file=sys.stderr)
        return 1
    print(f"compiled core: built in {took:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
