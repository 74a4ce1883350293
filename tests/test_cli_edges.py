"""The edges of every command: each bad argument or file ends as one `error:` line on stderr and
the documented exit code (README, "Exit codes"; `ftccli.exits`), never a traceback and never a
silent acceptance. One row per case, each run as a user runs it: a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from lab.fleet import free_port

pytestmark = pytest.mark.timeout(60)
BIN = Path(sys.executable).parent
DEEP = "a = " + "[" * 5000 + "]" * 5000 + "\n"
TABLE = "[[level]]\ngamma = 0.2\na = {a}\nb = {b}\nc = 1.5\n"
WAYPOINTS = "[[waypoint]]\nx = {x}\ny = 2\n"
TWINS = '[[robot]]\nid="L"\n[[robot]]\nid="A"\nparent="L"\ndx=-1.0\ndy=1.0\n' + (
    '[[robot]]\nid="B"\nparent="L"\ndx=-1.0\ndy=1.0\n'
)
# A chain listed child first, then one robot on the root's own spot (1000 in all): refused only
# after every robot was placed, so this row also bounds the time loading takes (it was quadratic).
CHAIN = (
    "".join(f'[[robot]]\nid="R{i}"\nparent="R{i - 1}"\ndx=-1.0\n' for i in range(998, 0, -1))
    + '[[robot]]\nid="R0"\n[[robot]]\nid="X"\nparent="R0"\n'
)
CROWD = '[[robot]]\nid="R0"\n' + "".join(
    f'[[robot]]\nid="R{i}"\nparent="R0"\ndx=-1.0\ndy={0.5 * i}\n' for i in range(1, 1001)
)
FAULTS = "".join(
    f'[[fault]]\nrobot = "L"\nkind = "loe"\ngamma = 0.1\nat_s = {i}.0\n\n' for i in range(257)
)
NESTED = "invalid TOML: nested too deeply"
# Nothing listens here: a free port, chosen when the case runs, so that the cases' ids stay the
# same in every process that collects them (pytest-xdist's workers must agree on them).
DEAD = "tcp/127.0.0.1:{dead}"
ALONE = ["--listen", "tcp/127.0.0.1:0", "--fleet", "edges"]  # a session that reaches no one

# (program, arguments, files, exit code, text stderr must contain)
CASES: list[tuple[str, list[str], dict[str, str], int, str]] = [
    # Deeply nested TOML, wherever a TOML file is read.
    ("ftc-plant", ["run", "--scene", "{tmp}/d.toml"], {"d.toml": DEEP}, 2, NESTED),
    ("ftc-plant", ["run", "--fault-schedule", "{tmp}/d.toml"], {"d.toml": DEEP}, 2, NESTED),
    ("ftc-controller", ["run", "--formation", "{tmp}/d.toml"], {"d.toml": DEEP}, 2, NESTED),
    ("ftc-controller", ["run", "--table", "{tmp}/d.toml"], {"d.toml": DEEP}, 2, NESTED),
    ("ftc-controller", ["route", "{tmp}/d.toml"], {"d.toml": DEEP}, 2, NESTED),
    ("ftc-controller", ["calibrate", "--formation", "{tmp}/d.toml"], {"d.toml": DEEP}, 2, NESTED),
    ("ftc-controller", ["study", "loss", "--scene", "{tmp}/d.toml"], {"d.toml": DEEP}, 2, NESTED),
    # Numbers that are not numbers, or no bound at all.
    ("ftc-controller", ["run", "--duration", "nan"], {}, 2, "--duration must be a number in"),
    ("ftc-controller", ["run", "--duration", "inf"], {}, 2, "--duration must be a number in"),
    ("ftc-controller", ["run", "--rate", "5000"], {}, 2, "--rate must be a number in [1, 1000]"),
    ("ftc-plant", ["run", "--rate", "5000"], {}, 2, "--rate must be a number in [1, 1000] Hz"),
    ("ftc-plant", ["fault", "set", "--robot", "L", "--kind", "loe", "--gamma", "0.5",
                   "--timeout", "inf"], {}, 2, "--timeout must be a number in [0.1, 3600]"),
    ("ftc-plant", ["fault", "list", "--timeout", "1e300"], {}, 2, "--timeout must be a number"),
    ("ftc-controller", ["gains", "--gamma", "0.2", "--target", "inf"], {}, 2,
     "--target must be a number in (0, 3600]"),
    ("ftc-controller", ["gains", "--gamma", "0.2", "--x-max", "inf"], {}, 2,
     "--x-max must be a number in"),
    ("ftc-plant", ["run", "--cmd-timeout", "1e300"], {}, 2, "--cmd-timeout must be a number in"),
    ("ftc-plant", ["run", "--physics-dt", "1e-7"], {}, 2, "at most 1000"),
    ("ftc-controller", ["run", "--rt-priority", "100"], {}, 2, "--rt-priority must be in [1, 99]"),
    ("ftc-controller", ["run", "--cpu", "4096"], {}, 2, "--cpu 4096: not a CPU"),
    # Recordings: never a directory, a missing folder, or a full disk.
    ("ftc-controller", ["run", "--record", "{tmp}"], {}, 2, "is a directory"),
    ("ftc-controller", ["run", "--record", "{tmp}/no/such/x.rec"], {}, 2, "no such directory"),
    ("ftc-controller", ["run", "--record", "/dev/full", *ALONE], {}, 2,
     "--record /dev/full: No space left on device"),
    # Files that parse but say something impossible.
    ("ftc-plant", ["run", "--fault-schedule", "{tmp}/f.toml"], {"f.toml": FAULTS}, 2,
     "257 faults, the plant holds at most 256"),
    ("ftc-controller", ["route", "{tmp}/r.toml"], {"r.toml": "waypoint = [1, 2]\n"}, 2,
     "waypoint 1: must be a [[waypoint]] table, got 1"),
    ("ftc-controller", ["route", "{tmp}/r.toml"], {"r.toml": 'waypoint = ["xy"]\n'}, 2,
     "must be a [[waypoint]] table, got 'xy'"),
    ("ftc-controller", ["route", "{tmp}/r.toml"], {"r.toml": WAYPOINTS.format(x='"1"')}, 2,
     "x must be a number, got '1'"),
    ("ftc-controller", ["route", "{tmp}/r.toml"], {"r.toml": WAYPOINTS.format(x="true")}, 2,
     "x must be a number, got True"),
    ("ftc-controller", ["gains", "--gamma", "0.2", "--table", "{tmp}/t.toml"],
     {"t.toml": TABLE.format(a="1e308", b="1.0")}, 2, "a must be in [1e-06, 10000]"),
    ("ftc-controller", ["gains", "--gamma", "0.2", "--table", "{tmp}/t.toml"],
     {"t.toml": TABLE.format(a="16.0", b="5e-324")}, 2, "b must be in [1e-06, 1000]"),
    ("ftc-controller", ["run", "--formation", "{tmp}/f.toml"], {"f.toml": TWINS}, 2,
     "robots 'A' and 'B' have the same place"),
    ("ftc-controller", ["run", "--formation", "{tmp}/f.toml"], {"f.toml": CHAIN}, 2,
     "robots 'R0' and 'X' have the same place"),
    ("ftc-controller", ["run", "--formation", "{tmp}/f.toml"], {"f.toml": CROWD}, 2,
     "at most 1000 robots, got 1001"),
    ("ftc-controller", ["replay", "{tmp}/f.toml"], {"f.toml": "x = 1\n"}, 2,
     "not an ftc recording"),
    # One mapping of errors to exit codes for both programs.
    ("ftc-controller", ["study", "compensation", "--table", "{tmp}/none.toml"], {}, 2,
     "no such file"),
    ("ftc-controller", ["study", "compensation", "--scene", "{tmp}/none.toml"], {}, 2,
     "no such file"),
    ("ftc-controller", ["run", "--zenoh-config", "{tmp}"], {}, 2, "is a directory"),
    ("ftc-plant", ["run", "--zenoh-config", "{tmp}"], {}, 2, "is a directory"),
    ("ftc-plant", ["fault", "list", "--timeout", "0.2", "-e", DEAD, "-l", "tcp/127.0.0.1:0"],
     {}, 3, "no plant answered"),
    ("ftc-controller", ["target", "2", "-e", DEAD, "-l", "tcp/127.0.0.1:0"], {}, 3,
     "no controller answered"),
    ("ftc-plant", ["run", "--seed", "-1"], {}, 2, "Invalid value for '--seed'"),  # usage too
    # Control quality: the law, the strategy, a table of another law, an unmeetable target.
    ("ftc-controller", ["run", "--law", "pid"], {}, 2, "Invalid value for '--law'"),
    ("ftc-controller", ["run", "--strategy", "more"], {}, 2, "Invalid value for '--strategy'"),
    ("ftc-controller", ["run", "--law", "paper", "--table", "{tmp}/t.toml"],
     {"t.toml": 'law = "tracking"\n[[level]]\ngamma = 0.2\na = 1.0\nb = 1.0\nc = 1.0\n'}, 2,
     "calibrated with the tracking law, not paper"),
    ("ftc-controller", ["run", "--table", "{tmp}/t.toml"],
     {"t.toml": 'law = "pd"\n[[level]]\ngamma = 0.2\na = 1.0\nb = 1.0\nc = 1.0\n'}, 2,
     "law must be one of paper, tracking"),
    ("ftc-controller", ["run", "--target-settling", "2"], {}, 2,
     "y_target 2 s: no level of the coefficient table can meet it"),
    ("ftc-controller", ["run", "--table", "paper", "--target-settling", "1"], {}, 2,
     "its lowest floor c is 1.51 s"),
    ("ftc-controller", ["study", "compensation", "--laws", "tracking", "--table", "{tmp}/t.toml"],
     {"t.toml": 'law = "paper"\n[[level]]\ngamma = 0.2\na = 1.0\nb = 1.0\nc = 1.0\n'}, 2,
     "calibrated with the paper law, which --laws (tracking) does not compare"),
    ("ftc-controller", ["study", "compensation", "--laws", "pid"], {}, 2,
     "--laws: each of paper, tracking"),
    ("ftc-controller", ["route", "--help"], {}, 0, ""),
    # The ROS 2 adapter ends the same way (ftccli.exits.main): a usage error is one line too.
    ("ftc-ros2", ["run", "--bogus"], {}, 2, "No such option: --bogus"),
    ("ftc-ros2", ["run", "--robots", "{tmp}/none.toml"], {}, 2, "none.toml"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("program", "args", "files", "code", "message"),
    CASES,
    ids=[f"{p.removeprefix('ftc-')} {' '.join(a)[:50]}" for p, a, *_ in CASES],
)
def test_every_edge_is_one_line_and_its_exit_code(
    tmp_path: Path, program: str, args: list[str], files: dict[str, str], code: int, message: str
) -> None:
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    dead = str(free_port())
    argv = [
        str(BIN / program),
        *(a.replace("{tmp}", str(tmp_path)).replace("{dead}", dead) for a in args),
    ]
    env = {k: v for k, v in os.environ.items() if k != "FTC_TRACEBACK"}
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=50, env=env)
    assert proc.returncode == code, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and "╭" not in proc.stderr, proc.stderr
    if code == 0:
        assert "[[waypoint]]" in proc.stdout  # rich markup must not eat it
        return
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("error: ") and message in lines[-1], proc.stderr
    assert proc.stderr.count("coefficient table") <= 1  # the file is named once
