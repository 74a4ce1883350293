"""Coefficient table: interpolation, out-of-range policies, TOML round trip and errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from controller.core.table import (
    CoefficientTable,
    Level,
    OutOfRangePolicy,
    builtin_table,
    dump_table,
)
from controller.files import load_table
from protocol.errors import ConfigError

T4 = builtin_table()


def test_builtin_is_table_4() -> None:
    assert T4.gammas == (0.2, 0.4, 0.6, 0.8)
    lv = T4.levels[0]
    assert (lv.a, lv.b, lv.c, lv.sse, lv.rmse) == (16.0635, 1.1144, 1.5081, 2.3525, 0.3720)
    assert "Table 4" in T4.source


def test_at_levels_exact() -> None:
    for lv in T4.levels:
        co = T4.coefficients(lv.gamma)
        assert (co.a, co.b, co.c) == pytest.approx((lv.a, lv.b, lv.c), rel=1e-15)
        assert co.in_range


def test_midpoint_is_linear() -> None:
    co = T4.coefficients(0.5)
    assert (co.a, co.b, co.c) == pytest.approx((26.495, 1.1406, 1.8678), rel=1e-12)
    co = T4.coefficients(0.25)
    assert co.a == pytest.approx(16.0635 + 0.25 * (21.2821 - 16.0635))


def test_clamp_below_and_above() -> None:
    assert T4.coefficients(0.1).a == 16.0635
    assert not T4.coefficients(0.1).in_range
    assert T4.coefficients(0.95).b == 0.6521
    assert T4.coefficients(0.0, OutOfRangePolicy.CLAMP).c == 1.5081


def test_extrapolate_below_and_above() -> None:
    lo = T4.coefficients(0.1, OutOfRangePolicy.EXTRAPOLATE)
    assert (lo.a, lo.b, lo.c) == pytest.approx((13.4542, 1.1058, 1.4139), rel=1e-12)
    hi = T4.coefficients(0.9, OutOfRangePolicy.EXTRAPOLATE)
    assert (hi.a, hi.b, hi.c) == pytest.approx((32.0622, 0.40335, 2.24205), rel=1e-12)
    assert not hi.in_range and hi.policy is OutOfRangePolicy.EXTRAPOLATE


def test_extrapolation_never_makes_b_non_positive() -> None:
    co = T4.coefficients(1.5, OutOfRangePolicy.EXTRAPOLATE)  # b's line crosses 0 near 1.06
    assert co.b == 0.6521
    assert co.a > 0 and co.c >= 0


def test_single_level_table_is_constant() -> None:
    t = CoefficientTable((Level(0.5, 10.0, 1.0, 1.0),))
    for g in (0.0, 0.5, 1.0):
        for p in OutOfRangePolicy:
            assert t.coefficients(g, p).a == 10.0


def test_levels_are_sorted_and_unique() -> None:
    t = CoefficientTable((Level(0.6, 3, 1, 1), Level(0.2, 1, 1, 1)))
    assert t.gammas == (0.2, 0.6)
    with pytest.raises(ConfigError, match="two levels"):
        CoefficientTable((Level(0.2, 1, 1, 1), Level(0.2, 2, 1, 1)))
    with pytest.raises(ConfigError, match="at least one"):
        CoefficientTable(())


def test_toml_round_trip(tmp_path: Path) -> None:
    t = CoefficientTable(
        (*T4.levels, Level(0.9, 40.5, 0.5, 2.5, points=17)), source='fit "sweep" 2026\nnight'
    )
    path = tmp_path / "t.toml"
    path.write_text(dump_table(t), encoding="utf-8")
    assert load_table(path) == t
    assert load_table(str(path)) == t


def test_dump_format() -> None:
    text = dump_table(CoefficientTable((Level(0.2, 16.0, 1e-5, 0.0),), source="x"))
    assert text == 'source = "x"\n\n[[level]]\ngamma = 0.2\na = 16.0\nb = 1e-05\nc = 0.0\n'


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[[level]\n", "invalid TOML"),
        ("source = 1\n[[level]]\ngamma=0.2\na=1\nb=1\nc=1\n", "source must be a string"),
        ("source = 'x'\n", r"at least one \[\[level\]\]"),
        ("[[level]]\ngamma=0.2\na=1\nb=1\n", "level 1: missing c"),
        ("[[level]]\ngamma=0.2\na=1\nb=1\nc=1\nd=2\n", "level 1: unknown key"),
        ("[[level]]\ngamma=0.2\na=1\nb=0\nc=1\n", r"b must be in \[1e-06, 1000\]"),
        ("[[level]]\ngamma=1.2\na=1\nb=1\nc=1\n", r"gamma must be in \[0, 1\]"),
        ("[[level]]\ngamma=0.2\na='x'\nb=1\nc=1\n", "a must be a number"),
        ("[[level]]\ngamma=0.2\na=1\nb=1\nc=-1\n", r"c must be in \[0, 3600\]"),
        ("[[level]]\ngamma=0.2\na=1\nb=1\nc=1\npoints=1.5\n", "points must be an integer"),
        ("[[level]]\ngamma=0.2\na=1\nb=1\nc=1\n[[level]]\ngamma=0.2\na=2\nb=1\nc=1\n", "two"),
        ("extra = 1\n[[level]]\ngamma=0.2\na=1\nb=1\nc=1\n", "unknown key"),
        ("[[level]]\ngamma=0.2\na=inf\nb=1\nc=1\n", "finite"),
        ("[[level]]\ntier=-1\ngamma=0.2\na=1\nb=1\nc=1\n", "tier must be an integer >= 0"),
        ("[[level]]\ntier=true\ngamma=0.2\na=1\nb=1\nc=1\n", "tier must be an integer"),
        (
            "[[level]]\ntier=0\ngamma=0.2\na=1\nb=1\nc=1\n[[level]]\ngamma=0.4\na=1\nb=1\nc=1\n",
            "either every level has a tier or none has",
        ),
        (
            "[[level]]\ntier=1\ngamma=0.2\na=1\nb=1\nc=1\n[[level]]\ntier=1\ngamma=0.2\na=2\nb=1\nc=1\n",
            "two levels with gamma = 0.2 in tier 1",
        ),
    ],
)
def test_load_errors_are_clear(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=message) as info:
        load_table(path)
    assert str(path) in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="nope.toml: no such file"):
        load_table(tmp_path / "nope.toml")


TIERED = CoefficientTable(
    (
        Level(0.2, 8.0, 1.0, 2.0, tier=0),
        Level(0.6, 20.0, 1.0, 3.0, tier=0),
        Level(0.2, 2.0, 0.8, 4.5, tier=1),
        Level(0.6, 4.0, 0.8, 5.5, tier=1),
        Level(0.2, 2.5, 0.8, 5.5, tier=2),
    ),
    "tiered",
)


def test_a_robot_reads_its_own_tier_and_the_deepest_one_below_it() -> None:
    assert TIERED.tiers == (0, 1, 2) and TIERED.gammas == (0.2, 0.6)
    assert TIERED.coefficients(0.4, tier=0).c == pytest.approx(2.5)  # between its own levels
    assert TIERED.coefficients(0.4, tier=1).c == pytest.approx(5.0)
    assert TIERED.coefficients(0.4, tier=2).c == 5.5  # one level: constant
    assert TIERED.coefficients(0.4, tier=7).c == 5.5  # deeper than the table: its deepest tier
    assert TIERED.coefficients(0.4).c == pytest.approx(2.5)  # no tier asked: the first
    assert T4.of_tier(3) == T4.levels  # a table without tiers answers every robot alike
    assert TIERED.lowest_floor_s == 2.0


def test_a_tiered_table_round_trips_through_toml(tmp_path: Path) -> None:
    path = tmp_path / "tiered.toml"
    text = dump_table(TIERED)
    assert "[[level]]\ntier = 1\ngamma = 0.2" in text
    path.write_text(text, encoding="utf-8")
    assert load_table(path) == TIERED
