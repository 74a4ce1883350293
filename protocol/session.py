"""Zenoh session setup shared by every ftc program.

Flags follow zenoh-python's examples (`--mode`, `--connect/-e`, `--listen/-l`, `--zenoh-config`,
`--cfg KEY:JSON5`), applied in a fixed order: the config file (or Zenoh's defaults), then ftc's
embedded defaults for whatever the file leaves unset, then the explicit flags, then `--cfg`.

Embedded defaults need no configuration on one host: peer mode, multicast scouting off, the plant
listening on tcp/127.0.0.1:7447 and every other program connecting there. Peers do not forward
for each other, so a CLI connected only to the plant could not reach the controller: every other
program therefore also listens on an ephemeral loopback port, and gossip scouting (which travels
only over links already open, never by multicast) tells the peers of one plant about each other,
so they form a direct mesh on loopback. In client mode a program does not listen at all.

Relative file names in a config file (certificates, keys, the user/password dictionary) are taken
relative to the file's folder, so `--zenoh-config deploy/plant-mtls.json5` works from any
directory. Some mistakes Zenoh only notices later or not at all (a missing certificate for a
connecting peer, an ACL policy naming a rule that does not exist): they are checked here, before
opening, and refused with a ConfigError naming the key. This module knows nothing of messages or
of what a program does with its session.
"""

from __future__ import annotations

import contextlib
import enum
import json
import os
import re
import sys
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from protocol.errors import ConfigError
from protocol.ids import DEFAULT_FLEET, check_name
from protocol.keys import Keys

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
EPHEMERAL_LOOPBACK = "tcp/127.0.0.1:0"
MODES = ("peer", "client", "router")
# Config keys that name files: resolved relative to the config file, checked before opening.
TLS_FILE_KEYS = (
    "transport/link/tls/root_ca_certificate",
    "transport/link/tls/listen_private_key",
    "transport/link/tls/listen_certificate",
    "transport/link/tls/connect_private_key",
    "transport/link/tls/connect_certificate",
)
FILE_KEYS = (*TLS_FILE_KEYS, "transport/auth/usrpwd/dictionary_file")
SECURE_PROTOCOLS = ("tls/", "quic/")
# Zenoh appends the Rust source location to its errors: " at /path/to/file.rs:123."
_RUST_LOCATION = re.compile(r"\s+at\s+\S+\.rs:\d+\.?")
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


def _takes_string(conf: zenoh.Config, key: str, value: str) -> bool:
    """Whether `value`, refused as JSON5, would be accepted quoted (the shell ate the quotes)."""
    try:
        conf.insert_json5(key, json.dumps(value))  # conf is being refused anyway
    except zenoh.ZError:
        return False
    return True


def _insert(conf: zenoh.Config, key: str, value_json5: str, origin: str) -> None:
    try:
        conf.insert_json5(key, value_json5)
    except zenoh.ZError as exc:
        hint = ""
        if origin.startswith("--cfg") and _takes_string(conf, key, value_json5):
            hint = f" (a string needs JSON5 quotes: --cfg '{key}:\"{value_json5}\"')"
        raise ConfigError(
            f"{origin}: cannot set {key} to {value_json5}: {clean(exc)}{hint}"
        ) from None


def _get(conf: zenoh.Config, key: str) -> object:
    value: object = json.loads(conf.get_json(key))
    return value


def _load_file(path: Path) -> zenoh.Config:
    if path.is_dir():
        raise ConfigError(f"--zenoh-config {path}: is a directory, not a Zenoh JSON5 file")
    if not path.is_file():
        raise ConfigError(f"--zenoh-config {path}: no such file")
    if not os.access(path, os.R_OK):
        raise ConfigError(f"--zenoh-config {path}: not readable")
    try:
        conf = zenoh.Config.from_file(str(path))
    except (zenoh.ZError, OSError) as exc:
        raise ConfigError(f"--zenoh-config {path}: invalid Zenoh config: {clean(exc)}") from None
    folder = path.resolve().parent
    for key in FILE_KEYS:
        value = _get(conf, key)
        if isinstance(value, str) and value and not Path(value).is_absolute():
            _insert(conf, key, json.dumps(str(folder / value)), f"--zenoh-config {path}")
    return conf


def build_config(settings: ZenohSettings, role: Role) -> zenoh.Config:
    """The Zenoh configuration for `settings`. Raises ConfigError naming the bad file or flag,
    also for a file the config names that is missing and for the mistakes `check` finds."""
    conf = zenoh.Config() if settings.config_file is None else _load_file(settings.config_file)
    file_listen = not _is_unset(conf, "listen/endpoints")
    file_connect = _get(conf, "connect/endpoints") not in (None, [], {})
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
    client = _get(conf, "mode") == "client"
    if settings.listen:
        _insert(conf, "listen/endpoints", json.dumps(list(settings.listen)), "--listen")
    elif not file_listen and not client:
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
    check(conf)
    return conf


def _endpoints(conf: zenoh.Config, key: str) -> list[str]:
    value = _get(conf, key)
    return [str(e) for e in value] if isinstance(value, list) else []


def _check_files(conf: zenoh.Config) -> None:
    for key in FILE_KEYS:
        value = _get(conf, key)
        if not isinstance(value, str):
            continue
        hint = (
            " (trial certificates: `make certs`, see docs/DEPLOY.md)"
            if key in TLS_FILE_KEYS
            else ""
        )
        path = Path(value)
        if not path.is_file():
            raise ConfigError(f"{key}: {value}: no such file{hint}")
        if not os.access(path, os.R_OK):
            raise ConfigError(f"{key}: {value}: not readable")


def _check_tls(conf: zenoh.Config) -> None:
    tls = "transport/link/tls/"
    listen = [e for e in _endpoints(conf, "listen/endpoints") if e.startswith(SECURE_PROTOCOLS)]
    connect = [e for e in _endpoints(conf, "connect/endpoints") if e.startswith(SECURE_PROTOCOLS)]
    if listen and _get(conf, "mode") != "client":
        for key in ("listen_private_key", "listen_certificate"):
            if _get(conf, tls + key) is None:
                raise ConfigError(f"listening on {listen[0]} needs {tls}{key}")
    mutual = _get(conf, tls + "enable_mtls") is True
    if (connect or listen) and mutual:
        if _get(conf, tls + "root_ca_certificate") is None:
            raise ConfigError(f"{tls}enable_mtls is on: it needs {tls}root_ca_certificate")
        for key in ("connect_private_key", "connect_certificate"):
            if _get(conf, tls + key) is None:
                raise ConfigError(f"{tls}enable_mtls is on: connecting needs {tls}{key}")


def _ids(items: object) -> set[str]:
    if not isinstance(items, list):
        return set()
    return {str(item.get("id")) for item in items if isinstance(item, dict)}


def _check_acl(conf: zenoh.Config) -> None:
    acl = _get(conf, "access_control")
    if not isinstance(acl, dict) or acl.get("enabled") is not True:
        return
    rules, subjects = _ids(acl.get("rules")), _ids(acl.get("subjects"))
    for n, policy in enumerate(acl.get("policies") or []):
        if not isinstance(policy, dict):
            continue
        for rule in policy.get("rules") or []:
            if rule not in rules:  # Zenoh ignores it silently: the policy would grant nothing
                raise ConfigError(f"access_control: policy #{n} names rule {rule!r}, not in rules")
        for subject in policy.get("subjects") or []:
            if subject not in subjects:
                raise ConfigError(
                    f"access_control: policy #{n} names subject {subject!r}, not in subjects"
                )


def check(conf: zenoh.Config) -> None:
    """Refuse (ConfigError) what Zenoh would accept and then quietly not do: a missing or
    unreadable certificate, key or dictionary file; a TLS listener without its certificate; mutual
    TLS without a client certificate; an ACL policy naming an unknown rule or subject."""
    _check_files(conf)
    _check_tls(conf)
    _check_acl(conf)


def clean(exc: BaseException) -> str:
    """Zenoh's error text without the Rust source locations it appends."""
    return " ".join(_RUST_LOCATION.sub("", str(exc)).replace("\\n", " ").split())


def describe(conf: zenoh.Config) -> str:
    """One line for the start-up log: mode, endpoints, and whether TLS, authentication and access
    control are on. `tls=on` means every endpoint is TLS (or QUIC); `tls=partial` that some are
    not, which leaves a plain-text way in."""
    mode = _get(conf, "mode")
    listen = [] if mode == "client" else _endpoints(conf, "listen/endpoints")
    connect = _endpoints(conf, "connect/endpoints")
    endpoints = listen + connect
    secure = [e for e in endpoints if e.startswith(SECURE_PROTOCOLS)]
    if not secure:
        tls = "off"
    else:
        tls = "on" if len(secure) == len(endpoints) else "partial"
        if _get(conf, "transport/link/tls/enable_mtls") is True:
            tls += " (mutual)"
    user = _get(conf, "transport/auth/usrpwd/user")
    checks = _get(conf, "transport/auth/usrpwd/dictionary_file") is not None
    auth = "off"
    if user is not None or checks:
        auth = f"usrpwd (user {user})" if user is not None else "usrpwd (checking only)"
    acl = "off"
    if _get(conf, "access_control/enabled") is True:
        acl = f"on (default {_get(conf, 'access_control/default_permission')})"
    shown_listen = "none (client mode)" if mode == "client" else str(listen)
    return (
        f"zenoh mode={mode} listen={shown_listen} connect={connect} tls={tls} auth={auth} acl={acl}"
    )


def open_session(settings: ZenohSettings, role: Role) -> zenoh.Session:
    """Open a session; use it as a context manager so it is always closed.

    Raises ConfigError for a bad configuration and when Zenoh refuses to open (e.g. the listen
    port is taken), with Zenoh's reason. With RUST_LOG set (e.g. `RUST_LOG=zenoh=debug`), Zenoh
    logs to stderr, including why a link could not be opened.
    """
    conf = build_config(settings, role)
    zenoh.try_init_log_from_env()  # type: ignore[no-untyped-call]  # RUST_LOG: Zenoh's log
    try:
        return zenoh.open(conf)
    except zenoh.ZError as exc:
        raise ConfigError(
            f"cannot open the Zenoh session ({describe(conf)}): {clean(exc)}"
        ) from None


CLOSE_BOUND_S = 3.0  # how long a stopping program waits for Zenoh's close (a lease is 1 s)
_ABANDONED = threading.Event()  # set once a close was given up: see `close_abandoned`


def close_abandoned() -> bool:
    """Whether a session's close was given up in this process (it may still be running on its
    own thread): the program must then end without waiting for Zenoh at the interpreter's exit
    (ftccli.exits ends it with `os._exit`)."""
    return _ABANDONED.is_set()


@contextlib.contextmanager
def closing(
    session: zenoh.Session, program: str | None = None, bound_s: float = CLOSE_BOUND_S
) -> Iterator[zenoh.Session]:
    """Use an open session and close it at the end, waiting at most `bound_s` for the close,
    and without letting Zenoh's close raise. `program` names who warns (default: argv[0]).

    Closing within a lease of a peer host vanishing stalls for the lease and then raises
    "close operation timed out" (eclipse-zenoh/zenoh#2675), and has been seen to stall past
    15 s with a peer host cut off: the program is stopping anyway, its work done and its
    declarations gone, so that is a warning on stderr, not a traceback, a failed exit or a
    program that will not stop. The close runs on its own thread (Zenoh releases the GIL while
    it waits); past `bound_s` it is left there (`close_abandoned`).
    """
    try:
        yield session
    finally:
        name = program or Path(sys.argv[0]).name
        failed: list[BaseException] = []

        def close() -> None:
            try:
                session.close()  # type: ignore[no-untyped-call]
            except BaseException as exc:  # handed to the caller's thread below
                failed.append(exc)

        closer = threading.Thread(target=close, name="zenoh-close", daemon=True)
        closer.start()
        closer.join(bound_s)
        if closer.is_alive():
            _ABANDONED.set()
            sys.stderr.write(
                f"{name}: warning: the Zenoh session did not close within {bound_s:g} s (a "
                "peer's host probably vanished); stopping without waiting for it\n"
            )
        elif failed and isinstance(failed[0], zenoh.ZError):
            sys.stderr.write(
                f"{name}: warning: the Zenoh session did not close cleanly "
                f"({clean(failed[0])}); a peer's host probably vanished less than a lease ago\n"
            )
        elif failed:
            raise failed[0]  # anything else is not Zenoh's close timing out: not ours to hide
