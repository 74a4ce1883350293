"""Zenoh session setup shared by every ftc program.

Flags follow zenoh-python's examples (`--mode`, `--connect/-e`, `--listen/-l`, `--zenoh-config`,
`--cfg KEY:JSON5`), applied in a fixed order: the config file (or Zenoh's defaults), then ftc's
embedded defaults for whatever the file leaves unset, then the explicit flags, then `--cfg`.

Embedded defaults need no configuration on one host: peer mode, multicast scouting off, the plant
listening on tcp/127.0.0.1:7447 and every other program connecting there. Peers do not forward
for each other, so a CLI connected only to the plant could not reach the controller: every other
program therefore also listens on an ephemeral loopback port, and gossip scouting (which travels
only over links already open, never by multicast) tells the peers of one plant about each other,
so they form a direct mesh on loopback. This module knows nothing of messages or of what a
program does with its session.
"""

from __future__ import annotations

import enum
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from protocol.errors import ConfigError
from protocol.ids import DEFAULT_FLEET, check_name
from protocol.keys import Keys

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
EPHEMERAL_LOOPBACK = "tcp/127.0.0.1:0"
MODES = ("peer", "client", "router")
# Reconnect quickly when a peer restarts (Zenoh's own default starts at 1 s and backs off to 4 s).
_RETRY = '{"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}'


class Role(enum.Enum):
    """Who opens the session decides the embedded defaults."""

    LISTENER = "listener"  # the plant (or a robot driver): others connect to it
    CONNECTOR = "connector"  # controller and every CLI command


@dataclass(frozen=True, slots=True)
class ZenohSettings:
    """The shared command-line flags, parsed. Build the session with `open_session`."""

    mode: str | None = None
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: Path | None = None
    cfg: tuple[str, ...] = ()
    fleet: str = DEFAULT_FLEET
    keys: Keys = field(init=False)

    def __post_init__(self) -> None:
        if self.mode is not None and self.mode not in MODES:
            raise ConfigError(f"--mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        try:
            check_name(self.fleet, "fleet")
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        object.__setattr__(self, "keys", Keys(self.fleet))

    def with_endpoints(
        self, *, connect: Sequence[str] | None = None, listen: Sequence[str] | None = None
    ) -> ZenohSettings:
        """A copy with other endpoints (used by tests and the demo to pick free ports)."""
        return ZenohSettings(
            mode=self.mode,
            connect=tuple(self.connect if connect is None else connect),
            listen=tuple(self.listen if listen is None else listen),
            config_file=self.config_file,
            cfg=self.cfg,
            fleet=self.fleet,
        )


def _is_unset(conf: zenoh.Config, key: str) -> bool:
    """True when `key` still holds Zenoh's built-in default (null, or the per-mode table)."""
    value = json.loads(conf.get_json(key))
    return value is None or isinstance(value, dict)


def _insert(conf: zenoh.Config, key: str, value_json5: str, origin: str) -> None:
    try:
        conf.insert_json5(key, value_json5)
    except zenoh.ZError as exc:
        raise ConfigError(f"{origin}: cannot set {key} to {value_json5}: {exc}") from None


def build_config(settings: ZenohSettings, role: Role) -> zenoh.Config:
    """The Zenoh configuration for `settings`. Raises ConfigError naming the bad file or flag."""
    if settings.config_file is not None:
        path = settings.config_file
        if not path.is_file():
            raise ConfigError(f"--zenoh-config {path}: no such file")
        try:
            conf = zenoh.Config.from_file(str(path))
        except (zenoh.ZError, OSError) as exc:
            raise ConfigError(f"--zenoh-config {path}: invalid Zenoh config: {exc}") from None
    else:
        conf = zenoh.Config()
    file_listen = not _is_unset(conf, "listen/endpoints")
    file_connect = json.loads(conf.get_json("connect/endpoints")) not in (None, [], {})
    if _is_unset(conf, "mode"):
        _insert(conf, "mode", '"peer"', "default")
    if _is_unset(conf, "scouting/multicast/enabled"):
        _insert(conf, "scouting/multicast/enabled", "false", "default")
    if _is_unset(conf, "scouting/gossip/enabled"):
        _insert(conf, "scouting/gossip/enabled", "true", "default")
    if _is_unset(conf, "connect/retry"):
        _insert(conf, "connect/retry", _RETRY, "default")
    if settings.mode is not None:
        _insert(conf, "mode", json.dumps(settings.mode), "--mode")
    if settings.listen:
        _insert(conf, "listen/endpoints", json.dumps(list(settings.listen)), "--listen")
    elif not file_listen:
        default_listen = [DEFAULT_ENDPOINT if role is Role.LISTENER else EPHEMERAL_LOOPBACK]
        _insert(conf, "listen/endpoints", json.dumps(default_listen), "default")
    if settings.connect:
        _insert(conf, "connect/endpoints", json.dumps(list(settings.connect)), "--connect")
    elif not file_connect and role is Role.CONNECTOR and not settings.listen:
        _insert(conf, "connect/endpoints", json.dumps([DEFAULT_ENDPOINT]), "default")
    for item in settings.cfg:
        key, sep, value = item.partition(":")
        if not sep or not key or not value:
            raise ConfigError(
                f"--cfg {item!r}: expected KEY:JSON5, e.g. 'transport/link/tx/lease:1000'"
            )
        _insert(conf, key, value, f"--cfg {item!r}")
    return conf


def describe(conf: zenoh.Config) -> str:
    """One line for the start-up log: mode, endpoints, and whether TLS or access control is on."""
    mode = json.loads(conf.get_json("mode"))
    listen = json.loads(conf.get_json("listen/endpoints"))
    connect = json.loads(conf.get_json("connect/endpoints"))
    endpoints = [e for e in (listen if isinstance(listen, list) else []) + (connect or [])]
    tls = any(str(e).startswith(("tls/", "quic/")) for e in endpoints)
    acl = bool(json.loads(conf.get_json("access_control/enabled")) or False)
    auth = json.loads(conf.get_json("transport/auth/usrpwd/user")) is not None
    return (
        f"zenoh mode={mode} listen={listen} connect={connect} "
        f"tls={'on' if tls else 'off'} auth={'on' if auth else 'off'} acl={'on' if acl else 'off'}"
    )


def open_session(settings: ZenohSettings, role: Role) -> zenoh.Session:
    """Open a session; use it as a context manager so it is always closed.

    Raises ConfigError for a bad configuration and when Zenoh refuses to open (e.g. the listen
    port is taken), with Zenoh's reason.
    """
    conf = build_config(settings, role)
    try:
        return zenoh.open(conf)
    except zenoh.ZError as exc:
        raise ConfigError(f"cannot open the Zenoh session ({describe(conf)}): {exc}") from None
