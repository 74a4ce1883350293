"""ROS 2 names as they appear on Zenoh: data keys, type names and hashes, liveliness tokens.

Two key forms (docs/ROS2.md):

- rmw_zenoh: `<domain>/<fully qualified topic without leading or trailing "/">/<DDS type
  name>/<type hash>`, e.g. `0/F1/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45...`;
  a sample without the exact key reaches no ROS subscriber;
- zenoh-bridge-ros2dds: `<bridge namespace>/<topic>` with the leading "/" removed, e.g.
  `F1/cmd_vel`: no domain, no type, no hash.

Graph tokens, as rmw_zenoh declares them (its docs/design.md, "Graph Cache"):

    @ros2_lv/<domain>/<zid>/<node id>/<node id>/NN/<enclave>/<namespace>/<node name>
    @ros2_lv/<domain>/<zid>/<node id>/<entity id>/MP|MS/<enclave>/<namespace>/<node name>/
        <topic>/<type name>/<type hash>/<qos>

where a mangled name has each "/" replaced by "%" (an empty namespace or enclave is "%").
The type hashes are REP-2011's RIHS01 (Jazzy and later); Humble's rmw_zenoh puts the literal
`TypeHashNotSupported` in their place. The three hashes below are checked against rosbags'
`hash_rihs01` by tests/ros2/test_golden.py.

This module knows nothing of Zenoh sessions, CDR or the robots file's syntax.
"""

from __future__ import annotations

import enum
import re
from dataclasses import dataclass

from protocol.errors import ConfigError


class KeyForm(enum.StrEnum):
    """How a robot's topics are spelled on Zenoh."""

    RMW_ZENOH = "rmw_zenoh"
    ROS2DDS = "ros2dds"


class Distro(enum.StrEnum):
    """The ROS 2 distribution of the robots: it decides the type hash in rmw_zenoh keys."""

    HUMBLE = "humble"
    JAZZY = "jazzy"
    KILTED = "kilted"
    ROLLING = "rolling"


class MsgType(enum.StrEnum):
    """The message types the adapter speaks, by their ROS name."""

    TWIST = "geometry_msgs/msg/Twist"
    TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
    ODOMETRY = "nav_msgs/msg/Odometry"

    @property
    def dds_name(self) -> str:
        """The DDS type name rmw_zenoh puts in keys: `pkg::msg::dds_::Name_`."""
        package, kind, name = self.value.split("/")
        return f"{package}::{kind}::dds_::{name}_"


# REP-2011 type hashes (identical in Jazzy, Kilted and Rolling for these three types).
RIHS01: dict[MsgType, str] = {
    MsgType.TWIST: "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    MsgType.TWIST_STAMPED: (
        "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64"
    ),
    MsgType.ODOMETRY: "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
}
HUMBLE_HASH = "TypeHashNotSupported"
LIVELINESS_PREFIX = "@ros2_lv"
DOMAIN_MAX = 232  # ROS_DOMAIN_ID range of every RMW (0-232)

# A ROS name token: letters, digits and underscores, not starting with a digit; "~" and
# substitutions are not allowed in a fully qualified name (design.ros2.org, topic names).
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def type_hash(msg: MsgType, distro: Distro) -> str:
    return HUMBLE_HASH if distro is Distro.HUMBLE else RIHS01[msg]


def check_namespace(namespace: str) -> str:
    """`namespace` normalised to "/a/b" ("/" for none). Raises ConfigError saying why not."""
    if not isinstance(namespace, str):
        raise ConfigError(f"namespace must be a string, got {namespace!r}")
    if namespace in ("", "/"):
        return "/"
    if not namespace.startswith("/"):
        raise ConfigError(f"namespace {namespace!r} must start with '/' (e.g. '/tb1')")
    if namespace.endswith("/"):
        raise ConfigError(f"namespace {namespace!r} must not end with '/'")
    for token in namespace[1:].split("/"):
        if not _TOKEN.fullmatch(token) or "__" in token:
            raise ConfigError(
                f"namespace {namespace!r}: {token!r} is not a ROS name token "
                "(letters, digits and '_', not starting with a digit, no '__')"
            )
    return namespace


def check_topic(topic: str) -> str:
    """A relative topic name such as `odom` or `diff_drive/cmd_vel`. Raises ConfigError."""
    if not isinstance(topic, str) or not topic:
        raise ConfigError(f"topic must be a non-empty string, got {topic!r}")
    if topic.startswith(("/", "~")) or topic.endswith("/"):
        raise ConfigError(
            f"topic {topic!r} must be relative to the robot's namespace (no leading '/' or '~')"
        )
    for token in topic.split("/"):
        if not _TOKEN.fullmatch(token) or "__" in token:
            raise ConfigError(f"topic {topic!r}: {token!r} is not a ROS name token")
    return topic


def fully_qualified(namespace: str, topic: str) -> str:
    """`/ns/topic` (or `/topic` in the root namespace)."""
    ns = check_namespace(namespace)
    return f"{'' if ns == '/' else ns}/{check_topic(topic)}"


def mangle(name: str) -> str:
    """rmw_zenoh's mangling for token chunks: every "/" becomes "%"."""
    return name.replace("/", "%")


@dataclass(frozen=True, slots=True)
class Qos:
    """The QoS of an entity as far as its token shows it (reliable, volatile, keep last N)."""

    depth: int = 1
    best_effort: bool = False

    def token(self) -> str:
        """rmw_zenoh's `qos_to_keyexpr`: empty fields are its defaults (reliable, volatile,
        keep last 42, infinite deadline, lifespan and lease, automatic liveliness)."""
        reliability = "2" if self.best_effort else ""
        depth = "" if self.depth == 42 else str(self.depth)
        return f"{reliability}::,{depth}:,:,:,,"


@dataclass(frozen=True, slots=True)
class Topic:
    """One ROS topic of one robot, with its type: knows its Zenoh key in either form."""

    namespace: str
    name: str  # relative to the namespace
    msg: MsgType

    @property
    def fully_qualified(self) -> str:
        return fully_qualified(self.namespace, self.name)

    def key(self, form: KeyForm, domain: int, distro: Distro) -> str:
        """The data key of this topic. rmw_zenoh: exact, with the type and its hash."""
        if form is KeyForm.ROS2DDS:
            return self.fully_qualified.strip("/")
        return data_key(
            domain, self.fully_qualified, self.msg.dds_name, type_hash(self.msg, distro)
        )

    def any_type_key(self, form: KeyForm, domain: int) -> str:
        """A subscription key that also matches this topic with another type or hash, so that
        a robot of another distro is counted as such instead of staying silent."""
        path = self.fully_qualified.strip("/")
        return path if form is KeyForm.ROS2DDS else f"{domain}/{path}/*/*"


@dataclass(frozen=True, slots=True)
class Node:
    """The ROS node the adapter appears as in the graph (`ros2 node list`)."""

    domain: int
    zid: str  # the Zenoh session id, as zenoh formats it
    name: str = "ftc_ros2"
    namespace: str = "/"
    node_id: int = 0
    enclave: str = "/"

    def _head(self, entity_id: int, kind: str) -> str:
        return (
            f"{LIVELINESS_PREFIX}/{self.domain}/{self.zid}/{self.node_id}/{entity_id}/{kind}/"
            f"{mangle(self.enclave)}/{mangle(self.namespace)}/{self.name}"
        )

    def token(self) -> str:
        """The node's token (`NN`): its entity id is its node id."""
        return self._head(self.node_id, "NN")

    def entity_token(
        self, entity_id: int, publisher: bool, topic: Topic, distro: Distro, qos: Qos
    ) -> str:
        """The token of a publisher (`MP`) or subscription (`MS`) of this node."""
        return self.raw_entity_token(
            entity_id,
            "MP" if publisher else "MS",
            topic.fully_qualified,
            topic.msg.dds_name,
            type_hash(topic.msg, distro),
            qos.token(),
        )

    def raw_entity_token(
        self, entity_id: int, kind: str, topic: str, dds_type: str, hash_: str, qos: str
    ) -> str:
        """Any entity's token from its parts (topic fully qualified, qos as a token chunk)."""
        return f"{self._head(entity_id, kind)}/{mangle(topic)}/{dds_type}/{hash_}/{qos}"


def data_key(domain: int, topic: str, dds_type: str, hash_: str) -> str:
    """rmw_zenoh's data key of a fully qualified topic name."""
    return f"{domain}/{topic.strip('/')}/{dds_type}/{hash_}"


def split_type(key: str, topic_key_prefix: str) -> tuple[str, str] | None:
    """(type name, type hash) of an rmw_zenoh data key under `prefix/`, or None."""
    if not key.startswith(topic_key_prefix + "/"):
        return None
    rest = key[len(topic_key_prefix) + 1 :].split("/")
    return (rest[0], rest[1]) if len(rest) == 2 else None
