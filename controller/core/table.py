"""The coefficient table of the paper's settling-time model y(x) = a·e^(−b·x) + c (§9.2, Table 4).

One row per fault level γ; between levels each coefficient is interpolated linearly in γ (§9.4);
outside the table an explicit `OutOfRangePolicy` decides. A table may hold one curve family per
*tier* of the formation (the root 0, its children 1, theirs 2, ...): a robot's settling time
depends on where it sits, because a follower cannot arrive before the robots it follows. A robot
reads the levels of its own tier, the deepest tier the table has when it sits deeper, and the
untiered levels of a table that has no tiers (the paper's Table 4). Tables load from and dump to
TOML:

    source = "where the numbers come from"
    law = "tracking"  # optional: the control law it was calibrated with
    [[level]]
    tier = 1          # optional: the formation tier the row describes (absent: every robot)
    gamma = 0.2
    a = 16.0635
    b = 1.1144
    c = 1.5081
    sse = 2.3525      # optional: fit quality, reported only
    rmse = 0.372      # optional
    points = 12       # optional: number of (x, y) points fitted

This module knows nothing of robots, modes or gains, and reads no file: controller.files
reads tables from TOML.
"""

from __future__ import annotations

import bisect
import enum
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass

from controller.core.laws import Law
from protocol.errors import ConfigError


class OutOfRangePolicy(enum.StrEnum):
    """What a γ outside [first level, last level] gets.

    CLAMP (default): the coefficients of the nearest level. Table 4 has no row below 0.2, so a
    10 % loss is compensated like a 20 % one: a little more gain than needed, never an invented
    curve. EXTRAPOLATE: continue the straight line through the two nearest levels; a coefficient
    that would become ≤ 0 (a, b) or < 0 (c) keeps the nearest level's value instead.
    """

    CLAMP = "clamp"
    EXTRAPOLATE = "extrapolate"


A_MIN_S, A_MAX_S = 1.0e-6, 1.0e4  # s
B_MIN, B_MAX = 1.0e-6, 1.0e3  # 1/gain
C_MAX_S = 3600.0  # s: as y_target's own bound


@dataclass(frozen=True, slots=True)
class Level:
    """One fault level of the table: y(x) = a·e^(−b·x) + c, y in s, x the scalar gain."""

    gamma: float  # fault level, loss in [0, 1]
    a: float  # s, > 0
    b: float  # 1/gain, > 0
    c: float  # s, ≥ 0: the settling-time floor no gain can beat
    sse: float | None = None  # s², sum of squared errors of the fit
    rmse: float | None = None  # s
    points: int | None = None  # number of (x, y) points fitted
    tier: int | None = None  # formation tier (0: the root); None: every robot

    def __post_init__(self) -> None:
        where = f"level gamma={self.gamma!r}" + ("" if self.tier is None else f" tier={self.tier}")
        if self.tier is not None and (
            isinstance(self.tier, bool) or not isinstance(self.tier, int) or not 0 <= self.tier
        ):
            raise ConfigError(f"{where}: tier must be an integer >= 0, got {self.tier!r}")
        _number(self.gamma, f"{where}: gamma", 0.0, 1.0)
        # Bounds no fit of a real plant comes near; beyond them the model's arithmetic
        # overflows or underflows (a = 1e308, b = 5e-324) and gains become inf or NaN.
        _number(self.a, f"{where}: a", A_MIN_S, A_MAX_S)
        _number(self.b, f"{where}: b", B_MIN, B_MAX)
        _number(self.c, f"{where}: c", 0.0, C_MAX_S)
        if self.sse is not None:
            _number(self.sse, f"{where}: sse", 0.0, math.inf)
        if self.rmse is not None:
            _number(self.rmse, f"{where}: rmse", 0.0, math.inf)
        if self.points is not None and (
            isinstance(self.points, bool) or not isinstance(self.points, int) or self.points < 0
        ):
            raise ConfigError(f"{where}: points must be an integer >= 0, got {self.points!r}")

    def settling_s(self, gain: float) -> float:
        """The model's settling time at gain x."""
        return self.a * math.exp(-self.b * gain) + self.c


@dataclass(frozen=True, slots=True)
class Coefficients:
    """Interpolated (a, b, c) for one γ, and how they were obtained."""

    gamma: float  # the γ asked for
    a: float
    b: float
    c: float
    in_range: bool  # γ within [first level, last level]
    policy: OutOfRangePolicy  # the policy applied when not in range

    def settling_s(self, gain: float) -> float:
        return self.a * math.exp(-self.b * gain) + self.c


@dataclass(frozen=True, slots=True)
class CoefficientTable:
    """Fault levels sorted by tier, then γ (construction sorts them and refuses duplicates).

    Either every level has a tier or none has: a table that mixed them would leave it unsaid
    which curve a robot of a tier without rows reads."""

    levels: tuple[Level, ...]
    source: str = ""
    # The control law the table was calibrated with: it describes the plant under that law
    # only. None: not said (a table written by hand), taken to fit any law.
    law: Law | None = None

    def __post_init__(self) -> None:
        if not self.levels:
            raise ConfigError("coefficient table: needs at least one [[level]]")
        if len({lv.tier is None for lv in self.levels}) > 1:
            raise ConfigError("coefficient table: either every level has a tier or none has")
        ordered = tuple(sorted(self.levels, key=lambda lv: (lv.tier or 0, lv.gamma)))
        for lo, hi in zip(ordered, ordered[1:], strict=False):
            if lo.gamma == hi.gamma and lo.tier == hi.tier:
                tier = "" if lo.tier is None else f" in tier {lo.tier}"
                raise ConfigError(f"coefficient table: two levels with gamma = {lo.gamma!r}{tier}")
        object.__setattr__(self, "levels", ordered)

    @property
    def tiers(self) -> tuple[int, ...]:
        """The tiers the table has rows for; () for a table without tiers."""
        return tuple(sorted({lv.tier for lv in self.levels if lv.tier is not None}))

    def of_tier(self, tier: int | None) -> tuple[Level, ...]:
        """The levels a robot of `tier` reads (module docstring); every level for None or a
        table without tiers."""
        tiers = self.tiers
        if not tiers:
            return self.levels
        wanted = tiers[0] if tier is None else tier
        chosen = max((t for t in tiers if t <= wanted), default=tiers[0])
        return tuple(lv for lv in self.levels if lv.tier == chosen)

    @property
    def gammas(self) -> tuple[float, ...]:
        """The fault levels, each once (over every tier)."""
        return tuple(sorted({lv.gamma for lv in self.levels}))

    def fits(self, law: Law) -> bool:
        """Whether the table may be used with `law`."""
        return self.law is None or self.law is law

    def refusal(self, law: Law, target_s: float) -> str | None:
        """Why the table cannot resolve gains for `law` and the target settling time
        `target_s` (None: it can). A target at or below every level's floor is no target."""
        if not self.fits(law):
            assert self.law is not None
            return (
                f"the coefficient table was calibrated with the {self.law.value} law, not "
                f"{law.value}: use a table made by `ftc-controller calibrate --law {law.value}` "
                f"(the default table of each law is), or --law {self.law.value}"
            )
        if target_s <= self.lowest_floor_s:
            return (
                f"y_target {target_s:g} s: no level of the coefficient table can meet it (its "
                f"lowest floor c is {self.lowest_floor_s:.2f} s); choose a target above that"
            )
        return None

    @property
    def lowest_floor_s(self) -> float:
        """The smallest c of any level: a target at or below it no level can meet."""
        return min(lv.c for lv in self.levels)

    def coefficients(
        self,
        gamma: float,
        policy: OutOfRangePolicy = OutOfRangePolicy.CLAMP,
        tier: int | None = None,
    ) -> Coefficients:
        """(a, b, c) at `gamma` for a robot of `tier`: linear interpolation of each coefficient
        between the levels of its tier."""
        levels = self.of_tier(tier)
        lo_g, hi_g = levels[0].gamma, levels[-1].gamma
        in_range = lo_g <= gamma <= hi_g
        if len(levels) == 1:
            lv = levels[0]
            return Coefficients(gamma, lv.a, lv.b, lv.c, in_range, policy)
        if in_range:
            gammas = [lv.gamma for lv in levels]
            i = min(max(bisect.bisect_right(gammas, gamma) - 1, 0), len(levels) - 2)
            p, q = levels[i], levels[i + 1]
            f = (gamma - p.gamma) / (q.gamma - p.gamma)
            return Coefficients(
                gamma,
                p.a + f * (q.a - p.a),
                p.b + f * (q.b - p.b),
                p.c + f * (q.c - p.c),
                True,
                policy,
            )
        near, other = (levels[0], levels[1]) if gamma < lo_g else (levels[-1], levels[-2])
        if policy is OutOfRangePolicy.CLAMP:
            return Coefficients(gamma, near.a, near.b, near.c, False, policy)
        f = (gamma - near.gamma) / (other.gamma - near.gamma)
        a = near.a + f * (other.a - near.a)
        b = near.b + f * (other.b - near.b)
        c = near.c + f * (other.c - near.c)
        return Coefficients(
            gamma,
            a if a > 0.0 else near.a,
            b if b > 0.0 else near.b,
            c if c >= 0.0 else near.c,
            False,
            policy,
        )


def builtin_table() -> CoefficientTable:
    """The paper's Table 4 (fitted on the authors' MATLAB kinematic plant)."""
    return CoefficientTable(
        (
            Level(0.2, 16.0635, 1.1144, 1.5081, sse=2.3525, rmse=0.3720),
            Level(0.4, 21.2821, 1.1316, 1.6965, sse=4.0741, rmse=0.4895),
            Level(0.6, 31.7079, 1.1496, 2.0391, sse=8.3241, rmse=0.6992),
            Level(0.8, 31.9441, 0.6521, 2.1744, sse=5.1503, rmse=0.5504),
        ),
        source="Shahab, Nasir, Alyazidi, Robotics 14(5):59, 2025, Table 4",
        # law not said: it describes the authors' kinematic plant, not ours under either law,
        # and stays one flag away (`--table paper`) whichever law runs
    )


def table_from_mapping(data: Mapping[str, object], where: str = "table") -> CoefficientTable:
    """Build a table from parsed TOML. Raises ConfigError naming `where` and the bad entry."""
    known = {"source", "law", "level"}
    extra = sorted(set(data) - known)
    if extra:
        raise ConfigError(
            f"{where}: unknown key(s) {', '.join(extra)} (expected source, law, level)"
        )
    source = data.get("source", "")
    if not isinstance(source, str):
        raise ConfigError(f"{where}: source must be a string")
    raw_law = data.get("law")
    names = tuple(x.value for x in Law)
    if raw_law is not None and raw_law not in names:
        raise ConfigError(f"{where}: law must be one of {', '.join(names)}, got {raw_law!r}")
    law = None if raw_law is None else Law(str(raw_law))
    raw_levels = data.get("level")
    if not isinstance(raw_levels, list) or not raw_levels:
        raise ConfigError(f"{where}: needs at least one [[level]] table")
    levels = []
    fields = {"tier", "gamma", "a", "b", "c", "sse", "rmse", "points"}
    for n, entry in enumerate(raw_levels, start=1):
        if not isinstance(entry, dict):
            raise ConfigError(f"{where}: level {n} is not a table")
        extra = sorted(set(entry) - fields)
        if extra:
            raise ConfigError(f"{where}: level {n}: unknown key(s) {', '.join(extra)}")
        missing = [k for k in ("gamma", "a", "b", "c") if k not in entry]
        if missing:
            raise ConfigError(f"{where}: level {n}: missing {', '.join(missing)}")
        try:
            levels.append(
                Level(
                    gamma=_as_float(entry["gamma"], f"{where}: level {n}: gamma"),
                    a=_as_float(entry["a"], f"{where}: level {n}: a"),
                    b=_as_float(entry["b"], f"{where}: level {n}: b"),
                    c=_as_float(entry["c"], f"{where}: level {n}: c"),
                    sse=_opt_float(entry.get("sse"), f"{where}: level {n}: sse"),
                    rmse=_opt_float(entry.get("rmse"), f"{where}: level {n}: rmse"),
                    points=entry.get("points"),  # checked by Level
                    tier=entry.get("tier"),  # checked by Level
                )
            )
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    try:
        return CoefficientTable(tuple(levels), source, law)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}".replace(": coefficient table:", ":")) from None


def dump_table(table: CoefficientTable) -> str:
    """The table as TOML text that `controller.files.load_table` reads back to an equal table."""
    lines = [f"source = {json.dumps(table.source, ensure_ascii=False)}"]
    if table.law is not None:
        lines.append(f"law = {json.dumps(table.law.value)}")
    for lv in table.levels:
        lines += ["", "[[level]]"]
        if lv.tier is not None:
            lines.append(f"tier = {lv.tier}")
        lines += [f"{k} = {_toml_float(getattr(lv, k))}" for k in ("gamma", "a", "b", "c")]
        for k in ("sse", "rmse"):
            value = getattr(lv, k)
            if value is not None:
                lines.append(f"{k} = {_toml_float(value)}")
        if lv.points is not None:
            lines.append(f"points = {lv.points}")
    return "\n".join(lines) + "\n"


def _toml_float(value: float) -> str:
    text = repr(float(value))
    return text if any(ch in text for ch in ".en") else text + ".0"


def _as_float(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where} must be a number, got {value!r}")
    return float(value)


def _opt_float(value: object, where: str) -> float | None:
    return None if value is None else _as_float(value, where)


def _number(value: float, where: str, lo: float, hi: float, *, open_lo: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{where} must be a finite number, got {value!r}")
    if value < lo or value > hi or (open_lo and value == lo):
        bound = f"> {lo:g}" if open_lo else f">= {lo:g}"
        rng = bound if math.isinf(hi) else f"in {'(' if open_lo else '['}{lo:g}, {hi:g}]"
        raise ConfigError(f"{where} must be {rng}, got {value!r}")
