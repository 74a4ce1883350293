"""The `ftc-ros2` command line: `run` the adapter, print the `keys` it uses, and `fault`
(the same commands as `ftc-plant fault`, pointed at the adapter the same way).

`run` checks the robots file and every option before opening Zenoh (exit 2 with the reason,
naming the file and the entry at fault), prints one start-up line on stderr, serves until
SIGINT, SIGTERM or `--duration`, sends every robot a zero command, closes the session and exits
0. This module does not know ROS messages or the protocol beyond handing them to the node.
"""

# No `from __future__ import annotations` here: typer reads the options from the evaluated
# `Annotated[...]` hints of the signature that `zenoh_options` rebuilds.

import logging
import math
import os
import signal
import sys
from pathlib import Path
from types import FrameType
from typing import Annotated

import typer

from ftccli.exits import fail
from ftccli.exits import main as run_app
from ftccli.zenoh_flags import zenoh_options
from plant.cli import fault
from protocol.errors import ConfigError
from protocol.session import Role, ZenohSettings, build_config, closing, describe, open_session
from ros2.names import DOMAIN_MAX, Distro, KeyForm, MsgType, Node, Qos
from ros2.robots import RobotEntry, load_robots

app = typer.Typer(
    name="ftc-ros2",
    help="The plant side of the ftc protocol for ROS 2 robots reached over Zenoh.",
    no_args_is_help=True,
    add_completion=False,
)
app.add_typer(
    fault.app, name="fault", help="Inject, list and clear faults through a running ftc-ros2."
)
log = logging.getLogger("ftc-ros2")

Robots = Annotated[
    Path, typer.Option("--robots", metavar="FILE", help="Robots TOML (docs/ROS2.md).")
]
Keys_ = Annotated[
    KeyForm,
    typer.Option("--keys", help="rmw_zenoh (ROS 2 on Zenoh) or ros2dds (zenoh-bridge-ros2dds)."),
]
Domain = Annotated[
    int | None,
    typer.Option("--domain", help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else 0)."),
]
Distro_ = Annotated[
    Distro | None,
    typer.Option("--distro", help="The robots' ROS 2 (default: $ROS_DISTRO, else jazzy)."),
]


def _domain(value: int | None) -> int:
    if value is None:
        text = os.environ.get("ROS_DOMAIN_ID", "0") or "0"
        try:
            value = int(text)
        except ValueError:
            raise ConfigError(f"ROS_DOMAIN_ID={text!r} is not a number") from None
    if not 0 <= value <= DOMAIN_MAX:
        raise ConfigError(f"--domain must be in [0, {DOMAIN_MAX}], got {value}")
    return value


def _distro(value: Distro | None) -> Distro:
    if value is not None:
        return value
    env = os.environ.get("ROS_DISTRO", "")
    return Distro(env) if env in {d.value for d in Distro} else Distro.JAZZY


def _positive(name: str, value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0.0):
        raise ConfigError(f"{name} must be a number > 0, got {value!r}")


@app.command()
@zenoh_options
def run(
    link: ZenohSettings,
    robots: Robots,
    keys: Keys_ = KeyForm.RMW_ZENOH,
    domain: Domain = None,
    distro: Distro_ = None,
    rate: Annotated[
        float,
        typer.Option(
            metavar="HZ",
            help="Odometry rate = the controller's --rate (one command per odometry sample).",
        ),
    ] = 20.0,
    cmd_timeout: Annotated[
        float | None,
        typer.Option(metavar="S", help="Send zeros after this long without a command."),
    ] = None,
    silence: Annotated[
        float | None,
        typer.Option(metavar="S", help="A robot without odometry for this long is not heard."),
    ] = None,
    faults: Annotated[
        bool, typer.Option(help="Answer fault injection requests (plant/fault).")
    ] = True,
    rounds: Annotated[
        bool,
        typer.Option(help="Announce odometry rounds (TickDone) for ftc-controller --lockstep."),
    ] = True,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the noise and drop faults.")] = 0,
    duration: Annotated[float | None, typer.Option(metavar="S", help="Stop after S s.")] = None,
    core_config: Annotated[
        Path | None,
        typer.Option(
            "--core-config",
            metavar="FILE",
            help="The controller's --core-config: its [limits] shape every command sent.",
        ),
    ] = None,
) -> None:
    """Bridge the robots of FILE to the controller until SIGINT/SIGTERM (or --duration)."""
    from ros2 import cdr
    from ros2.drive import load_limits
    from ros2.node import Ros2Node, Ros2Options

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    try:
        cdr.available()
        _positive("--rate", rate)
        if not rate <= 1000.0:
            raise ConfigError(f"--rate must be at most 1000 Hz, got {rate:g}")
        _positive("--cmd-timeout", cmd_timeout)
        _positive("--silence", silence)
        _positive("--duration", duration)
        entries = load_robots(robots)
        options = Ros2Options(
            form=keys,
            domain=_domain(domain),
            distro=_distro(distro),
            rate_hz=rate,
            cmd_timeout_s=cmd_timeout,
            silence_s=silence,
            faults=faults,
            seed=seed,
            duration_s=duration,
            limits=None if core_config is None else load_limits(core_config),
            rounds=rounds,
        )
        conf_line = describe(build_config(link, Role.LISTENER))
    except ConfigError as exc:
        raise fail(str(exc), 2) from None
    stopping: list[int] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stopping.append(signum)  # only note it: the loop sees it within one period

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            session = open_session(link, Role.LISTENER)
        except ConfigError as exc:
            raise fail(str(exc), 1) from None
        with closing(session, "ftc-ros2"):
            node = Ros2Node(session, link.keys, entries, options)
            t = node.timing
            log.info(
                "%d robots (%s), %s keys, domain %d, %s, %g Hz, cmd timeout %g s, silence %g s, "
                "faults %s, fleet %s, session %016x; %s",
                len(entries),
                ", ".join(e.id for e in entries),
                options.form.value,
                options.domain,
                options.distro.value,
                rate,
                t.cmd_timeout_s,
                t.silence_s,
                "on" if faults else "off",
                link.fleet,
                node.session_id,
                conf_line,
            )
            try:
                node.run(lambda: bool(stopping))
            finally:
                node.close()
            log.info(
                "stopped at t=%.3f s; odometry dropped: %s; messages rejected: %s",
                node.now_s(),
                node.drop_summary(),
                ", ".join(f"{r.reason.value} {r.count}" for r in node.counters()) or "none",
            )
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    sys.stderr.flush()


@app.command("keys")
def keys_(
    robots: Robots,
    keys: Keys_ = KeyForm.RMW_ZENOH,
    domain: Domain = None,
    distro: Distro_ = None,
) -> None:
    """Print the Zenoh keys (and rmw_zenoh tokens) ftc-ros2 uses for the robots of FILE."""
    try:
        entries = load_robots(robots)
        dom, dist = _domain(domain), _distro(distro)
    except ConfigError as exc:
        raise fail(str(exc), 2) from None
    node = Node(dom, "<zid>")
    if keys is KeyForm.RMW_ZENOH:
        typer.echo(f"node token   {node.token()}")
    for index, entry in enumerate(entries):
        typer.echo(_describe(entry, index, node, keys, dom, dist))


def _describe(
    entry: RobotEntry, index: int, node: Node, form: KeyForm, domain: int, distro: Distro
) -> str:
    lines = [
        f"robot {entry.id}:",
        f"  odometry   {entry.odom.key(form, domain, distro)}",
        f"  cmd_vel    {entry.cmd.key(form, domain, distro)} ({entry.cmd_type.value})",
    ]
    if form is KeyForm.RMW_ZENOH:
        sub = node.entity_token(2 * index + 1, False, entry.odom, distro, Qos(1, True))
        pub = node.entity_token(2 * index + 2, True, entry.cmd, distro, Qos())
        lines += [f"  MS token   {sub}", f"  MP token   {pub}"]
    return "\n".join(lines)


_DDS_TYPES = {m.dds_name: m.value for m in MsgType}


@app.command()
@zenoh_options
def capture(
    link: ZenohSettings,
    key: Annotated[str, typer.Argument(help="Key expression, e.g. '0/tb1/odom/**'.")],
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="Folder for the files.")],
    count: Annotated[int, typer.Option(min=1, help="Samples to keep.")] = 5,
    type_: Annotated[
        str | None,
        typer.Option("--type", help="ROS type, for plain (ros2dds) keys: nav_msgs/msg/Odometry."),
    ] = None,
    timeout: Annotated[float, typer.Option(metavar="S", help="Give up after S s.")] = 10.0,
) -> None:
    """Save real samples (key, attachment, payload) for tests/ros2/samples (docs/ROS2.md)."""
    import json
    import queue

    import zenoh

    samples: queue.Queue[zenoh.Sample] = queue.Queue()
    out.mkdir(parents=True, exist_ok=True)
    try:
        session = open_session(link, Role.CONNECTOR)
    except ConfigError as exc:
        raise fail(str(exc), 1) from None
    saved = 0
    with closing(session, "ftc-ros2"):
        sub = session.declare_subscriber(key, samples.put)
        try:
            while saved < count:
                try:
                    sample = samples.get(timeout=timeout)
                except queue.Empty:
                    raise fail(f"no sample on {key} within {timeout:g} s", 3) from None
                name = str(sample.key_expr)
                chunks = name.split("/")
                ros_type = type_ or (_DDS_TYPES.get(chunks[-2]) if len(chunks) > 2 else None)
                attachment = sample.attachment
                record = {
                    "key": name,
                    "type": ros_type,
                    "attachment": None if attachment is None else attachment.to_bytes().hex(),
                    "payload": sample.payload.to_bytes().hex(),
                    "source": "",
                }
                path = out / f"{chunks[1] if len(chunks) > 1 else 'sample'}-{saved}.json"
                path.write_text(json.dumps(record, indent=1) + "\n")
                typer.echo(f"saved {path} ({name})")
                saved += 1
        finally:
            sub.undeclare()  # type: ignore[no-untyped-call]


def main() -> None:
    run_app(app)
