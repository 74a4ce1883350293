"""The coefficient tables shipped with the controller still describe the plant we ship: a handful
of calibration trials, run again from each table's own `source`, land within the fit's error
band. A change to the plant, the laws or the limits that moves the settling times fails here,
and the tables are made again with the command their source names (docs/CALIBRATION.md)."""

from __future__ import annotations

import math

import pytest

from controller.core.config import CoreConfig
from controller.core.laws import Law
from controller.files import PAPER_TABLE, choose_table
from controller.tables import shipped_table_file
from lab.calibration.experiment import Start, Trial, run_trial
from lab.calibration.sweep import Metric
from lab.cli.calibrate import setups_from_source

pytestmark = pytest.mark.timeout(240)
# (γ, gain) per tier: a small loss at x_nom and a larger one at a raised gain, the two ends of
# the falling part of every curve (each trial is two legs of a few seconds: the suite's time)
POINTS = ((0.2, 1.0), (0.6, 3.0))
BAND_RMSE = 3.0  # the fit's error band: within 3 RMSE of the curve


@pytest.mark.parametrize("law", list(Law))
def test_the_shipped_table_of_each_law_still_describes_the_plant(law: Law) -> None:
    table = choose_table(None, law)
    assert table.law is law and shipped_table_file(law).is_file()
    setups, metric = setups_from_source(table.source)
    assert metric is Metric.ARRIVAL and tuple(setups) == table.tiers == (0, 1, 2)
    for tier, setup in setups.items():
        assert setup.base.law is law and setup.start is Start.SETTLED and setup.robot
        for level in table.of_tier(tier):
            assert level.rmse is not None and level.points is not None and level.points >= 20
            for gain in (x for g, x in POINTS if g == level.gamma):
                measured = metric.of(run_trial(setup, Trial(level.gamma, gain, 0)))
                predicted = level.settling_s(gain)
                assert math.isfinite(measured), (tier, level.gamma, gain)
                # an RMSE of a few hundredths is tighter than a tick's rounding
                band = max(BAND_RMSE * level.rmse, 0.05)
                assert abs(measured - predicted) <= band, (
                    f"tier {tier}, γ {level.gamma}, x {gain}: measured {measured:.2f} s, the "
                    f"table says {predicted:.2f} s ± {band:.2f}"
                )


def test_the_default_target_is_feasible_at_every_level_of_the_tracking_table() -> None:
    table = choose_table(None, Law.TRACKING)
    config = CoreConfig()
    target = config.target_settling_s
    for tier in table.tiers:
        for level in table.of_tier(tier):
            # met within the gain limit, for every tier at every level
            assert level.c < target and level.settling_s(config.x_max) < target, level
    # and the leader needs more than x_nom for it from 0.6 on
    assert table.coefficients(0.6, tier=0).settling_s(config.x_nom) > target
    assert table.refusal(Law.TRACKING, target) is None


def test_table_paper_is_the_papers_table_4_and_fits_either_law() -> None:
    table = choose_table(PAPER_TABLE, Law.TRACKING)
    assert "Table 4" in table.source and table.law is None
    assert table.refusal(Law.TRACKING, 2.0) is None and table.refusal(Law.PAPER, 2.0) is None
