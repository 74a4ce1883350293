"""A minimal Foxglove WebSocket client for the tests: what Foxglove itself does on connecting.

It asks for the `foxglove.sdk.v1` subprotocol, reads `serverInfo` and the `advertise` messages,
subscribes to topics by name, and decodes the binary Message Data frames (opcode 1, u32
subscription id, u64 log time in ns, payload) with the schema each channel advertised:
protobuf through mcap-protobuf-support's descriptor-set decoder, JSON with `json`.
"""

from __future__ import annotations

import base64
import contextlib
import json
import struct
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01


@dataclass(frozen=True)
class Received:
    topic: str
    log_time_ns: int
    message: Any  # a protobuf message, or the decoded JSON
    arrived: float  # time.monotonic()


class FoxgloveClient:
    def __init__(self, url: str, open_timeout_s: float = 10.0) -> None:
        # websockets 17 wants connect() entered as a context manager; the stack exits it.
        self._stack = contextlib.ExitStack()
        self.ws: ClientConnection = self._stack.enter_context(
            connect(
                url,
                subprotocols=[SUBPROTOCOL],
                open_timeout=open_timeout_s,
                close_timeout=1.0,  # a viewer that stopped reading cannot finish the handshake
                compression=None,
            )
        )
        assert self.ws.subprotocol == SUBPROTOCOL
        self.server_info: dict[str, Any] = {}
        self.channels: dict[str, dict[str, Any]] = {}  # topic -> advertised channel
        self._subs: dict[int, dict[str, Any]] = {}  # subscription id -> channel
        self._decoders: dict[int, Callable[[bytes], Any]] = {}
        self._next_sub = 1

    def close(self) -> None:
        self._stack.close()

    def __enter__(self) -> FoxgloveClient:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def _handle_text(self, text: str) -> None:
        msg = json.loads(text)
        if msg["op"] == "serverInfo":
            self.server_info = msg
        elif msg["op"] == "advertise":
            for channel in msg["channels"]:
                self.channels[channel["topic"]] = channel

    def wait_advertised(self, topics: Iterable[str], timeout_s: float) -> None:
        wanted = set(topics)
        deadline = time.monotonic() + timeout_s
        while not wanted <= set(self.channels):
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"not advertised: {sorted(wanted - set(self.channels))}")
            frame = self.ws.recv(timeout=left)
            if isinstance(frame, str):
                self._handle_text(frame)

    def subscribe(self, topics: Iterable[str]) -> None:
        subs = []
        for topic in topics:
            channel = self.channels[topic]
            sid = self._next_sub
            self._next_sub += 1
            self._subs[sid] = channel
            self._decoders[sid] = self._decoder(channel)
            subs.append({"id": sid, "channelId": channel["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    @staticmethod
    def _decoder(channel: dict[str, Any]) -> Callable[[bytes], Any]:
        if channel["encoding"] == "json":
            return json.loads
        assert channel["encoding"] == "protobuf", channel
        schema = Schema(
            id=channel["id"],
            name=channel["schemaName"],
            encoding="protobuf",
            data=base64.b64decode(channel["schema"]),
        )
        decode = DecoderFactory().decoder_for("protobuf", schema)
        assert decode is not None
        return decode

    def receive(self, timeout_s: float) -> Received | None:
        """The next decoded message on a subscribed topic; None if none came in time."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                return None
            if isinstance(frame, str):
                self._handle_text(frame)
                continue
            if frame[0] != MESSAGE_DATA:
                continue
            sid, log_time = struct.unpack_from("<IQ", frame, 1)
            channel = self._subs[sid]
            message = self._decoders[sid](bytes(frame[13:]))
            return Received(channel["topic"], log_time, message, time.monotonic())
        return None

    def until(self, match: Callable[[Received], bool], timeout_s: float, what: str) -> Received:
        """Read until a message matches; fail the test after timeout_s."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            got = self.receive(left)
            if got is not None and match(got):
                return got
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def scene_modes(scene: Any) -> dict[str, str]:
    """robot id -> mode, from the robot entities' metadata of a decoded SceneUpdate."""
    out = {}
    for entity in scene.entities:
        if entity.id.startswith("robot/"):
            meta = {kv.key: kv.value for kv in entity.metadata}
            out[meta["robot"]] = meta["mode"]
    return out


def connect_when_up(url: str, timeout_s: float) -> FoxgloveClient:
    """A client, once the server accepts connections (it starts a little after the process)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return FoxgloveClient(url, open_timeout_s=5.0)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)
