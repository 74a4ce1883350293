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
from lab.cli.calibrate import setup_from_source

pytestmark = pytest.mark.timeout(240)
GAINS = (1.0, 2.0, 4.0)  # across the falling part of every curve
BAND_RMSE = 3.0  # the fit's error band: within 3 RMSE of the curve (measured: within 2)


@pytest.mark.parametrize("law", list(Law))
def test_the_shipped_table_of_each_law_still_describes_the_plant(law: Law) -> None:
    table = choose_table(None, law)
    assert table.law is law and shipped_table_file(law).is_file()
    setup, metric = setup_from_source(table.source)
    assert setup.base.law is law and setup.start is Start.SETTLED
    for level in table.levels:
        if level.gamma > 0.6:  # 0.8 runs the whole horizon at low gains: long, and fitted
            continue
        assert level.rmse is not None and level.points is not None and level.points >= 20
        for gain in GAINS:
            measured = metric.of(run_trial(setup, Trial(level.gamma, gain, 0)).leg)
            predicted = level.settling_s(gain)
            assert math.isfinite(measured), (level.gamma, gain)
            assert abs(measured - predicted) <= BAND_RMSE * level.rmse, (
                f"γ {level.gamma}, x {gain}: measured {measured:.2f} s, the table says "
                f"{predicted:.2f} s ± {BAND_RMSE * level.rmse:.2f}"
            )


def test_the_default_target_is_feasible_where_the_tracking_table_says_it_is() -> None:
    table = choose_table(None, Law.TRACKING)
    target = CoreConfig().target_settling_s
    x_max = CoreConfig().x_max
    for level in table.levels:
        if level.gamma <= 0.6:
            assert level.c < target, level
            # met within the gain limit, and worth compensating: x_nom alone is too slow
            assert level.settling_s(x_max) < target < level.settling_s(CoreConfig().x_nom)
        else:
            assert level.c > target  # at 0.8 the robot saturates, and says so
    assert table.refusal(Law.TRACKING, target) is None


def test_table_paper_is_the_papers_table_4_and_fits_either_law() -> None:
    table = choose_table(PAPER_TABLE, Law.TRACKING)
    assert "Table 4" in table.source and table.law is None
    assert table.refusal(Law.TRACKING, 2.0) is None and table.refusal(Law.PAPER, 2.0) is None
