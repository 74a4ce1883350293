"""The formation: a tree of robots, each placed at an offset (dx, dy, dθ) in its parent's frame.

TOML format (robots listed in formation order; the root has no `parent`):

    [[robot]]
    id = "L"

    [[robot]]
    id = "F1"
    parent = "L"
    dx = -1.0      # m, along the parent's heading (negative: behind)
    dy = 1.0       # m, to the parent's left
    dtheta = 0.0   # rad, heading relative to the parent's

This module knows nothing of modes, gains or messages, and reads no file: controller.files
reads formations from TOML.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping
from dataclasses import dataclass

from controller.core.kinematics import Pose2, compose, inverse
from controller.core.reference import Reference
from protocol.errors import ConfigError
from protocol.ids import name_problem


@dataclass(frozen=True, slots=True)
class FormationNode:
    """One robot of the formation. `parent` None marks the root (the leader)."""

    id: str
    parent: str | None = None
    dx: float = 0.0  # m, in the parent's frame
    dy: float = 0.0  # m
    dtheta: float = 0.0  # rad

    @property
    def offset(self) -> Pose2:
        return Pose2(self.dx, self.dy, self.dtheta)


@dataclass(frozen=True, slots=True)
class Formation:
    """A validated tree: unique valid ids, exactly one root, known parents, no cycles."""

    nodes: tuple[FormationNode, ...]

    def __post_init__(self) -> None:
        nodes = self.nodes
        if not nodes:
            raise ConfigError("formation: needs at least one robot")
        ids = [n.id for n in nodes]
        for n in nodes:
            problem = name_problem(n.id)
            if problem is not None:
                raise ConfigError(f"formation: robot id {problem}")
            for name in ("dx", "dy", "dtheta"):
                value = getattr(n, name)
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise ConfigError(f"formation: robot {n.id}: {name} must be a number")
                if not math.isfinite(value) or abs(value) > 1.0e6:
                    raise ConfigError(
                        f"formation: robot {n.id}: {name} must be finite and within ±1e6"
                    )
        if len(nodes) > MAX_ROBOTS:
            raise ConfigError(f"formation: at most {MAX_ROBOTS} robots, got {len(nodes)}")
        seen: set[str] = set()
        for i in ids:
            if i in seen:
                raise ConfigError(f"formation: robot {i!r} is listed twice")
            seen.add(i)
        roots = [n.id for n in nodes if n.parent is None]
        if len(roots) != 1:
            what = "none" if not roots else ", ".join(roots)
            raise ConfigError(
                f"formation: needs exactly one robot without a parent (root), got {what}"
            )
        by_id = {n.id: n for n in nodes}
        for n in nodes:
            if n.parent is not None and n.parent not in by_id:
                raise ConfigError(f"formation: robot {n.id!r} has unknown parent {n.parent!r}")
            if n.parent == n.id:
                raise ConfigError(f"formation: robot {n.id!r} is its own parent")
        _check_acyclic(nodes, by_id)
        _check_distinct_places(self)

    @property
    def robots(self) -> tuple[str, ...]:
        """Robot ids in formation order."""
        return tuple(n.id for n in self.nodes)

    @property
    def root(self) -> str:
        return next(n.id for n in self.nodes if n.parent is None)

    def node(self, robot: str) -> FormationNode:
        """The node of `robot`; KeyError when unknown."""
        for n in self.nodes:
            if n.id == robot:
                return n
        raise KeyError(robot)

    def _by_id(self) -> dict[str, FormationNode]:
        return {n.id: n for n in self.nodes}

    def children(self, robot: str) -> tuple[str, ...]:
        """Direct children of `robot`, in formation order."""
        return tuple(n.id for n in self.nodes if n.parent == robot)

    def ancestors(self, robot: str) -> tuple[str, ...]:
        """Parent, grandparent, ... up to the root."""
        return _ancestors(self._by_id(), robot)

    def descendants(self, robot: str) -> tuple[str, ...]:
        """Every robot below `robot`, in formation order."""
        by_id = self._by_id()
        return tuple(n.id for n in self.nodes if robot in _ancestors(by_id, n.id))

    def placement(self, robot: str) -> Pose2:
        """The robot's nominal pose in the root's frame (offsets composed down the tree)."""
        return _placements(self.nodes)[robot]

    def placements(self) -> dict[str, Pose2]:
        """Every robot's `placement`, computed in one pass (one robot's costs as much)."""
        return _placements(self.nodes)

    def references(self, failed: Collection[str]) -> dict[str, Reference]:
        """Each working robot's reference when the robots in `failed` are out.

        A robot references its nearest working ancestor, with the offsets composed so the
        geometry is kept. Robots with no working ancestor (the subtrees of a failed root) follow
        the goal holder: the first of them in formation order (so a failed leader hands the goal
        to its first child). Failed robots are not in the result; an empty result means no robot
        can move.
        """
        by_id = self._by_id()
        places = _placements(self.nodes)
        working = [n.id for n in self.nodes if n.id not in failed]
        out: dict[str, Reference] = {}
        orphans: list[str] = []
        anchors: dict[str, str | None] = {}  # memo: nearest working ancestor (linear overall)

        def anchor_of(rid: str) -> str | None:
            path: list[str] = []
            cur: str | None = by_id[rid].parent
            while cur is not None and cur in failed and cur not in anchors:
                path.append(cur)
                cur = by_id[cur].parent
            found = anchors[cur] if cur is not None and cur in anchors else cur
            for p in path:
                anchors[p] = found
            return found

        for rid in working:
            anchor = anchor_of(rid)
            if anchor is None:
                orphans.append(rid)
            else:
                out[rid] = Reference(anchor, compose(inverse(places[anchor]), places[rid]))
        if orphans:
            holder = orphans[0]
            out[holder] = Reference(None, Pose2(0.0, 0.0, 0.0))
            for rid in orphans[1:]:
                out[rid] = Reference(holder, compose(inverse(places[holder]), places[rid]))
        return {rid: out[rid] for rid in working}

    def relative(self, anchor: str, robot: str) -> Pose2:
        """Nominal pose of `robot` in the frame of `anchor`."""
        places = _placements(self.nodes)
        return compose(inverse(places[anchor]), places[robot])


MAX_ROBOTS = 1000  # as the plant's scenes (plant.scene.MAX_ROBOTS)
# Two robots whose nominal places are closer than this would be told to stand on each other.
MIN_SPACING_M = 0.05


def _ancestors(by_id: Mapping[str, FormationNode], robot: str) -> tuple[str, ...]:
    out: list[str] = []
    cur = by_id[robot]
    while cur.parent is not None:
        out.append(cur.parent)
        cur = by_id[cur.parent]
    return tuple(out)


def _check_acyclic(nodes: tuple[FormationNode, ...], by_id: Mapping[str, FormationNode]) -> None:
    """ConfigError naming a cycle; each robot is walked once (linear in the number of robots)."""
    done: set[str] = set()
    for n in nodes:
        path: list[str] = []
        on_path: set[str] = set()
        cur: FormationNode | None = n
        while cur is not None and cur.id not in done:
            if cur.id in on_path:
                cycle = " -> ".join([*path[path.index(cur.id) :], cur.id])
                raise ConfigError(f"formation: cycle {cycle}")
            path.append(cur.id)
            on_path.add(cur.id)
            cur = None if cur.parent is None else by_id[cur.parent]
        done.update(path)


def _placements(nodes: tuple[FormationNode, ...]) -> dict[str, Pose2]:
    """Every robot's nominal pose in the root's frame, each computed once (parents first)."""
    by_id = {n.id: n for n in nodes}
    out: dict[str, Pose2] = {}
    for n in nodes:
        path: list[FormationNode] = []
        cur: FormationNode | None = n
        while cur is not None and cur.id not in out:
            path.append(cur)
            cur = None if cur.parent is None else by_id[cur.parent]
        base = Pose2(0.0, 0.0, 0.0) if cur is None else out[cur.id]
        for node in reversed(path):
            base = base if node.parent is None else compose(base, node.offset)
            out[node.id] = base
    return out


def _check_distinct_places(formation: Formation) -> None:
    """ConfigError when two robots would be placed on (nearly) the same spot."""
    places = _placements(formation.nodes)
    cell: dict[tuple[int, int], list[str]] = {}
    for rid, p in places.items():  # a grid of MIN_SPACING_M: neighbours only, linear overall
        key = (math.floor(p.x / MIN_SPACING_M), math.floor(p.y / MIN_SPACING_M))
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for other in cell.get((key[0] + dx, key[1] + dy), ()):
                    q = places[other]
                    if math.hypot(p.x - q.x, p.y - q.y) < MIN_SPACING_M:
                        raise ConfigError(
                            f"formation: robots {other!r} and {rid!r} have the same place "
                            f"({q.x:g}, {q.y:g}) m from the root: they would collide"
                        )
        cell.setdefault(key, []).append(rid)


def default_formation() -> Formation:
    """L → F1, F2; F1 → F3; F2 → F4. F1, F2 at (−1, ±1) m from L; F3 at (−1, +1) m from F1;
    F4 at (−1, −1) m from F2: a V opening backwards."""
    return Formation(
        (
            FormationNode("L"),
            FormationNode("F1", "L", -1.0, 1.0),
            FormationNode("F2", "L", -1.0, -1.0),
            FormationNode("F3", "F1", -1.0, 1.0),
            FormationNode("F4", "F2", -1.0, -1.0),
        )
    )


def formation_from_mapping(data: Mapping[str, object], where: str = "formation") -> Formation:
    """Build a formation from parsed TOML. Raises ConfigError naming `where` and the entry."""
    extra = sorted(set(data) - {"robot"})
    if extra:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(extra)} (expected [[robot]])")
    raw = data.get("robot")
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"{where}: needs at least one [[robot]] table")
    nodes = []
    for n, entry in enumerate(raw, start=1):
        if not isinstance(entry, dict):
            raise ConfigError(f"{where}: robot {n} is not a table")
        unknown = sorted(set(entry) - {"id", "parent", "dx", "dy", "dtheta"})
        if unknown:
            raise ConfigError(f"{where}: robot {n}: unknown key(s) {', '.join(unknown)}")
        rid = entry.get("id")
        if not isinstance(rid, str):
            raise ConfigError(f"{where}: robot {n}: id must be a string")
        parent = entry.get("parent")
        if parent is not None and not isinstance(parent, str):
            raise ConfigError(f"{where}: robot {rid}: parent must be a string")
        values: dict[str, float] = {}
        for key in ("dx", "dy", "dtheta"):
            value = entry.get(key, 0.0)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"{where}: robot {rid}: {key} must be a number, got {value!r}")
            values[key] = float(value)
        if parent is None and any(values.values()):
            raise ConfigError(f"{where}: robot {rid}: the root takes no offset")
        nodes.append(FormationNode(rid, parent, values["dx"], values["dy"], values["dtheta"]))
    try:
        return Formation(tuple(nodes))
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}".replace(": formation:", ":")) from None


def dump_formation(formation: Formation) -> str:
    """The formation as TOML text that `controller.files.load_formation` reads back, equal."""
    lines: list[str] = []
    for n in formation.nodes:
        lines += ["[[robot]]", f'id = "{n.id}"']
        if n.parent is not None:
            lines += [
                f'parent = "{n.parent}"',
                f"dx = {float(n.dx)!r}",
                f"dy = {float(n.dy)!r}",
                f"dtheta = {float(n.dtheta)!r}",
            ]
        lines.append("")
    return "\n".join(lines)
