"""`ftc-plant fault ...` against a running `ftc-plant run`: set, list, clear, refusals."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.netutil import STOP_ALLOWED_S, endpoint, free_port
from tests.plant.plantproc import PlantProcess, cli, running_plant

pytestmark = [pytest.mark.zenoh, pytest.mark.timeout(120)]

KNOWN = "(known: L, F1, F2, F3, F4)"


@pytest.fixture(scope="module")
def plant(tmp_path_factory: pytest.TempPathFactory) -> Iterator[PlantProcess]:
    with running_plant(tmp_path_factory.mktemp("plant")) as proc:
        yield proc
        code, took_s = proc.interrupt()
        assert code == 0, proc.stderr()
        assert took_s < STOP_ALLOWED_S


def fault(plant: PlantProcess, *args: str) -> tuple[int, str, str]:
    out = cli("fault", *args, "--connect", plant.endpoint)
    return out.returncode, out.stdout, out.stderr


def test_set_list_clear(plant: PlantProcess) -> None:
    code, out, err = fault(plant, "set", "--robot", "F4", "--kind", "loe", "--gamma", "0.5")
    assert code == 0, err
    assert out.startswith("fault 1: loe on F4 (gamma=0.5), from t=")
    code, out, err = fault(
        plant, "set", "--robot", "F1", "--kind", "wheel", "--gamma", "0.2", "--side", "left",
        "--after", "100", "--duration", "5", "--json",
    )  # fmt: skip
    assert code == 0, err
    reply = json.loads(out)
    assert reply["ok"] is True and reply["fault"]["id"] == 2
    assert reply["fault"]["end_t"] == pytest.approx(reply["fault"]["start_t"] + 5.0)
    assert reply["fault"]["start_t"] == pytest.approx(reply["t"] + 100.0)

    code, out, _ = fault(plant, "list")
    assert code == 0
    assert [line.split(":")[0] for line in out.splitlines()] == ["fault 1", "fault 2"]
    code, out, _ = fault(plant, "list", "--json")
    assert [f["spec"]["robot"] for f in json.loads(out)["faults"]] == ["F4", "F1"]

    code, out, _ = fault(plant, "clear", "--robot", "F4")
    assert code == 0 and out.startswith("cleared fault 1: loe on F4")
    code, out, _ = fault(plant, "clear", "--id", "2")
    assert code == 0 and out.startswith("cleared fault 2: wheel on F1")
    code, out, _ = fault(plant, "list")
    assert code == 0 and out.startswith("no faults held")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--robot", "F4", "--kind", "loe", "--gamma", "1.5"), "gamma: must be in [0, 1], got 1.5"),
        (("--robot", "F9", "--kind", "loe", "--gamma", "0.5"), f"unknown robot 'F9' {KNOWN}"),
        (("--robot", "F4", "--kind", "melt"), "unknown fault kind 'melt' (known: loe, wheel,"),
        (("--robot", "F4", "--kind", "wheel", "--gamma", "0.5"), "side (left or right)"),
        (("--robot", "F4", "--kind", "wheel", "--gamma", "0.5", "--side", "left", "--axis", "w"),
         "axis is for loe, ramp and intermittent only"),
        (("--robot", "F4", "--kind", "loe", "--gamma", "0.5", "--axis", "z"),
         "axis must be v, w or both, got 'z'"),
        (("--robot", "F4", "--kind", "loe", "--gamma", "0.5", "--at", "1", "--after", "1"),
         "give at_s or after_s, not both"),
    ],
)  # fmt: skip
def test_refused_set_exits_2_with_the_reason(
    plant: PlantProcess, args: tuple[str, ...], message: str
) -> None:
    code, out, err = fault(plant, "set", *args)
    assert code == 2, (out, err)
    assert err.startswith("error: refused: ")
    assert message in err


def test_refused_clear_exits_2(plant: PlantProcess) -> None:
    code, _, err = fault(plant, "clear", "--robot", "F9")
    assert code == 2 and f"unknown robot 'F9' {KNOWN}" in err
    code, _, err = fault(plant, "clear", "--id", "99")
    assert code == 2 and "no fault with id 99" in err


def test_no_plant_exits_3(tmp_path: Path) -> None:
    nobody = endpoint(free_port())
    for args in (("list",), ("set", "--robot", "F4", "--kind", "loe", "--gamma", "0.5")):
        out = cli("fault", *args, "--connect", nobody)
        assert out.returncode == 3, out.stderr
        assert "no plant answered on ftc/default/plant/fault within 2 s" in out.stderr
