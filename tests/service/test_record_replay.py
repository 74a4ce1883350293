"""Record a real run against ftc-plant, replay it bit for bit; a tampered or torn recording."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import msgpack
import pytest

from protocol.messages import Mode
from tests.hil.harness import BIN, Rig

pytestmark = [pytest.mark.zenoh, pytest.mark.timeout(120)]


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    with Rig(tmp_path, fleet="rec") as rig:
        yield rig


def _run(rig: Rig, record: Path, seconds: float) -> None:
    rig.start_plant("--seed", "3")
    rig.start_controller("--record", str(record))
    rig.wait_alive("plant")
    rig.wait_alive("controller")
    assert rig.controller_cli("goal", "3", "0").returncode == 0
    assert (
        rig.plant_cli(
            "fault", "set", "--robot", "F2", "--kind", "loe", "--gamma", "0.3", "--after", "1.0"
        ).returncode
        == 0
    )
    time.sleep(seconds)


def _replay(record: Path) -> tuple[int, str]:
    argv = [str(BIN / "ftc-controller"), "replay", str(record)]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=60)
    return proc.returncode, proc.stdout + proc.stderr


def test_a_recorded_run_replays_identically(rig: Rig, tmp_path: Path) -> None:
    record = tmp_path / "run.ftcrec"
    _run(rig, record, 4.0)
    rig.observer.wait_mode("F2", Mode.COMPENSATED, 10.0)
    codes = rig.stop_all()
    assert all(code == 0 for code in codes.values()), codes
    code, out = _replay(record)
    assert code == 0, out
    ticks = int(out.split()[1])
    assert ticks > 300  # ~4 s at 100 Hz, with states, a goal and a detected fault in it


def test_a_changed_output_is_reported_with_its_tick(rig: Rig, tmp_path: Path) -> None:
    record = tmp_path / "run.ftcrec"
    _run(rig, record, 1.5)
    rig.stop_all()
    with record.open("rb") as f:
        records = list(msgpack.Unpacker(f, raw=False, strict_map_key=False))
    victim = records[100]
    victim["out"]["commands"][2]["twist"]["v"] += 1e-12  # one ulp-ish: bit for bit means bit
    tampered = tmp_path / "tampered.ftcrec"
    tampered.write_bytes(b"".join(msgpack.packb(r, use_bin_type=True) for r in records))
    code, out = _replay(tampered)
    assert code == 4
    assert f"tick {victim['in']['tick']}: output differs" in out
    assert "commands[2].twist.v" in out


def test_a_killed_run_is_readable_up_to_its_last_flush(rig: Rig, tmp_path: Path) -> None:
    record = tmp_path / "run.ftcrec"
    _run(rig, record, 2.5)
    controller = next(p for p in rig.programs if p.name == "controller")
    controller.kill()  # SIGKILL: no chance to flush or close
    size = record.stat().st_size
    assert size > 0
    torn = tmp_path / "torn.ftcrec"
    torn.write_bytes(record.read_bytes()[: size - 7])  # and a record cut in the middle
    for path in (record, torn):
        code, out = _replay(path)
        assert code == 0, out
        assert int(out.split()[1]) > 100
