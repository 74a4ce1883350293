"""Compile the controller core and the plant with mypyc into build/: `make native`.

    .venv/bin/python -m tools.native           # build what is missing or stale
    .venv/bin/python -m tools.native --check   # exit 1 (saying why) unless every build is fresh
    .venv/bin/python -m tools.native --force   # rebuild both

Each build (`BUILDS`: controller.native.BUILD, plant.native.BUILD) is its package's modules,
from their Python source, as one mypyc group (calls between them are C calls), compiled with
gcc into a temporary folder. mypyc reads a copy of the repository's packages, in which
tools/inits.py has written out the compiled modules' dataclass `__init__`s (the one
`dataclasses` writes would run interpreted); only a complete build replaces its folder, with a
manifest of every module's SHA-256 and the interpreter it was built for, written last.
`ftccli.native.Build.select` uses a build only while that manifest matches the source
(docs/CONTROLLER.md, "The compiled core"; docs/PLANT.md, "The compiled plant").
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

from controller.native import BUILD as CORE_BUILD
from ftccli.native import BUILD_DIR, ROOT, Build, interpreter
from plant.native import BUILD as PLANT_BUILD
from tools.inits import written_out

BUILDS = (CORE_BUILD, PLANT_BUILD)
PACKAGES = ("controller", "ftccli", "plant", "protocol")  # what the compiled modules import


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


def log_of(build: Build) -> Path:
    return BUILD_DIR / f"{build.folder.name}.log"


def build(target: Build) -> float:
    """Compile `target` into a fresh folder and swap it in; the seconds it took. The build's
    output goes to build/<folder>.log; when it fails, its tail is printed and the error raised."""
    BUILD_DIR.mkdir(exist_ok=True)
    log = log_of(target)
    try:
        with _output_to(log):
            return _build(target)
    except BaseException:
        tail = log.read_text(encoding="utf-8", errors="replace").splitlines()[-40:]
        print("\n".join([f"{target.what}: the build failed; the end of its log:", *tail]))
        raise


def _mirror(target: Build, folder: Path) -> Path:
    """The source mypyc compiles: the repository's packages and mypy's settings, copied into
    `folder`, with the compiled modules' dataclass __init__s written out (tools/inits.py).
    The same relative paths as in the repository, so that tracebacks name the source."""
    for package in PACKAGES:
        shutil.copytree(
            ROOT / package, folder / package, ignore=shutil.ignore_patterns("__pycache__")
        )
    shutil.copy2(ROOT / "pyproject.toml", folder / "pyproject.toml")
    for module in target.modules:
        path = folder / target.source_path(module).relative_to(ROOT)
        text, _ = written_out(path.read_text(encoding="utf-8"))
        path.write_text(text, encoding="utf-8")
    return folder


def _build(target: Build) -> float:
    from mypyc.build import mypycify  # the dev extra's mypy: a build tool, not a dependency
    from setuptools import Distribution

    start = time.monotonic()
    work = Path(tempfile.mkdtemp(prefix=f"{target.folder.name}-", dir=BUILD_DIR))
    try:
        out = work / "out"
        here = Path.cwd()
        hashes = target.hashes()
        os.chdir(_mirror(target, work / "src"))  # mypy resolves the imports from there
        try:
            paths = [str(target.source_path(m).relative_to(ROOT)) for m in target.modules]
            extensions = mypycify(
                paths,
                opt_level="3",
                debug_level="0",
                group_name=target.group,
                target_dir=str(work / "c"),
            )
            dist = Distribution({"name": f"ftc-{target.group}", "ext_modules": extensions})
            dist.script_args = [
                "build_ext", "--build-lib", str(out), "--build-temp", str(work / "o"),
            ]  # fmt: skip
            dist.parse_command_line()
            dist.run_commands()
        finally:
            os.chdir(here)
        if target.hashes() != hashes:
            raise SystemExit("tools.native: the source changed during the build; run it again")
        manifest = {"interpreter": interpreter(), "modules": hashes}
        (out / target.manifest.name).write_text(
            json.dumps(manifest, indent=1) + "\n", encoding="utf-8"
        )
        old = work / "old"
        if target.folder.exists():
            target.folder.rename(old)
        out.rename(target.folder)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return time.monotonic() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="only say whether they are fresh")
    parser.add_argument("--force", action="store_true", help="rebuild even when fresh")
    args = parser.parse_args()
    status = 0
    for target in BUILDS:
        problem = target.stale()
        if args.check:
            print(f"{target.what}: {problem or 'fresh'}", file=sys.stderr)
            status = status if problem is None else 1
            continue
        if problem is None and not args.force:
            print(f"{target.what}: fresh", file=sys.stderr)
            continue
        print(f"{target.what}: building ({problem or 'forced'}) ...", file=sys.stderr, flush=True)
        took = build(target)
        after = target.stale()
        if after is not None:  # pragma: no cover - the manifest was just written from the source
            print(f"{target.what}: still not usable: {after}", file=sys.stderr)
            return 1
        print(f"{target.what}: built in {took:.0f} s", file=sys.stderr)
    return status


if __name__ == "__main__":
    raise SystemExit(main())
