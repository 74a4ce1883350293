"""`ftc-controller export`: recordings of real lockstep runs read back with the `mcap` reader.

The expected values come from the recording itself, read with msgpack here (not through the
exporter's code): the channel set and schemas, one message per tick with a state on every
per-tick channel, and at sampled ticks the poses, modes, γ̂ and gains the recording holds.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import msgpack
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from typer.testing import CliRunner

from controller.cli import app
from tests.hil.scenario import ROBOTS
from tests.viz.conftest import Runs

pytestmark = [pytest.mark.hil, pytest.mark.timeout(180)]
PER_TICK = ["/tf", "/fleet/scene", *(f"/robots/{r}/pose" for r in ROBOTS), "/controller/status"]
SCHEMAS = {
    "/tf": "foxglove.FrameTransforms",
    "/fleet/scene": "foxglove.SceneUpdate",
    "/controller/status": "ftc.ControllerStatus",
    "/controller/events": "foxglove.Log",
    "/plant/faults": "ftc.PlantFaults",
    **{f"/robots/{r}/pose": "foxglove.PoseInFrame" for r in ROBOTS},
}


def _export(recording: Path, out: Path, *extra: str) -> str:
    result = CliRunner().invoke(app, ["export", str(recording), "--out", str(out), *extra])
    assert result.exit_code == 0, result.output
    return result.output


def _ticks(recording: Path) -> list[dict[str, Any]]:
    with recording.open("rb") as f:
        records = list(msgpack.Unpacker(f, raw=False, strict_map_key=False))
    return [r for r in records if r.get("kind") == "tick"]


def _messages(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """topic -> [(log time ns, decoded message)] in file order."""
    out: dict[str, list[tuple[int, Any]]] = {}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.message_encoding == "json":
                decoded: Any = json.loads(message.data)
            else:
                decoded = DecoderFactory().decoder_for("protobuf", schema)(message.data)  # type: ignore[misc]
            out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


@pytest.fixture(scope="module")
def exported(runs: Runs, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    out = tmp_path_factory.mktemp("mcap")
    a, b = out / "a.mcap", out / "b.mcap"
    _export(runs.a, a, "--faults", str(runs.faults))
    _export(runs.b, b, "--faults", str(runs.faults))
    return a, b


def test_two_lockstep_runs_with_one_seed_give_byte_identical_files(
    exported: tuple[Path, Path],
) -> None:
    a, b = exported
    assert a.read_bytes() == b.read_bytes()
    assert a.stat().st_size > 10_000


def test_channels_schemas_and_one_message_per_tick(runs: Runs, exported: tuple[Path, Path]) -> None:
    ticks = _ticks(runs.a)
    with_states = [t for t in ticks if t["in"]["states"]]
    events = [e for t in ticks for e in t["out"]["events"]]
    assert len(with_states) > 250 and events
    with exported[0].open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    topics = {c.topic: c for c in summary.channels.values()}
    assert set(topics) == set(SCHEMAS)
    for topic, name in SCHEMAS.items():
        schema = summary.schemas[topics[topic].schema_id]
        assert schema.name == name, topic
        expected = "jsonschema" if name.startswith("ftc.") else "protobuf"
        assert schema.encoding == expected, topic
    counts = {c.topic: summary.statistics.channel_message_counts[c.id] for c in topics.values()}
    for topic in PER_TICK:
        assert counts[topic] == len(with_states), topic
    assert counts["/controller/events"] == len(events)
    assert counts["/plant/faults"] == 2  # none in force, then F1's loss from t = 1 s
    status_schema = json.loads(summary.schemas[topics["/controller/status"].schema_id].data)
    assert set(status_schema["properties"]["robots"]["properties"]) == set(ROBOTS)


def test_decoded_values_equal_the_recording_at_sampled_ticks(
    runs: Runs, exported: tuple[Path, Path]
) -> None:
    ticks = [t for t in _ticks(runs.a) if t["in"]["states"]]
    messages = _messages(exported[0])
    sampled = sorted({0, 1, len(ticks) // 3, len(ticks) // 2, len(ticks) - 2, len(ticks) - 1})
    sampled += list(range(0, len(ticks), 37))
    for k in sampled:
        tick = ticks[k]
        states = {s["robot"]: s for s in tick["in"]["states"]}
        plant_t = max(s["t"] for s in states.values())
        rows = {r["robot"]: r for r in tick["out"]["robots"]}
        for rid, state in states.items():
            log_time, pose = messages[f"/robots/{rid}/pose"][k]
            assert log_time == round(plant_t * 1e9)
            assert pose.frame_id == "world"
            assert pose.pose.position.x == state["pose"]["x"]
            assert pose.pose.position.y == state["pose"]["y"]
            q = pose.pose.orientation
            theta = 2.0 * math.atan2(q.z, q.w)
            assert math.remainder(theta - state["pose"]["theta"], math.tau) == pytest.approx(
                0.0, abs=1e-12
            )
        log_time, status = messages["/controller/status"][k]
        assert log_time == round(plant_t * 1e9)
        assert status["tick"] == tick["out"]["tick"]
        for rid, row in rows.items():
            doc = status["robots"][rid]
            assert doc["mode"] == row["mode"]
            assert doc["gamma_est"] == row["gamma_est"]
            assert doc["gain"] == row["gain"]
            assert doc["error_m"] == row["error_m"]
            assert doc["ref"] == row["ref"]
        _, scene = messages["/fleet/scene"][k]
        meta = {
            e.id: {kv.key: kv.value for kv in e.metadata}
            for e in scene.entities
            if e.id.startswith("robot/")
        }
        assert {m["robot"]: m["mode"] for m in meta.values()} == {
            r: row["mode"] for r, row in rows.items()
        }


def test_the_ghost_is_where_the_controller_wants_each_robot(
    runs: Runs, exported: tuple[Path, Path]
) -> None:
    """The desired poses are rebuilt from what the wire carries (refs, offsets, poses, route);
    the distance to them is the controller's own error_m, to the last bit."""
    ticks = [t for t in _ticks(runs.a) if t["in"]["states"]]
    messages = _messages(exported[0])
    compared = 0
    for k in range(0, len(ticks), 7):
        _, tf = messages["/tf"][k]
        frames = {t.child_frame_id: t.translation for t in tf.transforms}
        for row in ticks[k]["out"]["robots"]:
            desired = frames.get(f"{row['robot']}/desired")
            measured = frames.get(row["robot"])
            if desired is None or measured is None or row["mode"] in ("failed", "stale"):
                continue
            assert math.hypot(desired.x - measured.x, desired.y - measured.y) == row["error_m"]
            compared += 1
    assert compared > 200


def test_events_are_log_messages_at_their_plant_time(
    runs: Runs, exported: tuple[Path, Path]
) -> None:
    events = [e for t in _ticks(runs.a) for e in t["out"]["events"]]
    logs = _messages(exported[0])["/controller/events"]
    assert len(logs) == len(events)
    for (log_time, log), event in zip(logs, events, strict=True):
        assert log_time == round(event["t"] * 1e9)
        assert log.name == f"ftc-controller/{event['robot']}"
        assert log.message.startswith(
            f"{event['robot']}: {event['from_mode']} -> {event['to_mode']}"
        )
    detected = [e for e in events if e["robot"] == "F1" and e["to_mode"] == "detected"]
    assert detected and detected[0]["t"] >= 1.0


def test_the_faults_in_force_are_shown_from_their_start(exported: tuple[Path, Path]) -> None:
    faults = _messages(exported[0])["/plant/faults"]
    (t0, first), (t1, second) = faults
    assert first["faults"] == [] and t0 < 1.0e9
    assert t1 == 1_000_000_000  # the first tick at or after the fault's start
    assert second["robots"] == {"F1": "loe"}
    assert second["faults"][0]["gamma"] == 0.3
