"""Order of convergence in time of the coupled sphere-pressure solve (the dense case).

The spatial grid is fixed and coarse; the whole step ladder is scaled with
numerics.time_step.  The error of the penetration at a fixed time (t = 2.5 ms,
past the 150 g peak, with the stop rule off) against a BDF2 run at 0.25 us is
fitted against dt.
"""

import numpy as np
import pytest

from porefluid.numerics import run_scenario
from porefluid.scenario import load_scenario
from tests.paths import SCENARIOS

COARSE = ["numerics.cell_size=0.0008", "numerics.growth_factor=1.2", "output.snapshots=0", "output.probes=[]",
          "output.end_time=0.0025", "output.stop_speed_fraction=0.0",
          'model.preset="paper"']
#: Step ladders in the asymptotic range of each scheme (BDF2's first halving
#: from 16 us gains only a factor 2: the early contact is not yet resolved).
STEPS = {1: (16e-6, 8e-6, 4e-6, 2e-6), 2: (8e-6, 4e-6, 2e-6, 1e-6)}


def final_penetration(time_step, order):
    scenario = load_scenario(SCENARIOS / "dense_water.toml",
                             COARSE + [f"numerics.time_step={time_step}", f"numerics.time_order={order}"])
    result = run_scenario(scenario)
    assert result.trajectory["time"][-1] == pytest.approx(0.0025, rel=1e-12)
    return result.trajectory["penetration"][-1]


@pytest.fixture(scope="module")
def reference():
    return final_penetration(0.25e-6, 2)


@pytest.mark.slow
@pytest.mark.parametrize("order, expected, ceiling", [(1, 1.0, 3e-5), (2, 2.0, 1e-7)])
def test_observed_order_in_time(reference, order, expected, ceiling):
    steps = STEPS[order]
    errors = np.array([abs(final_penetration(dt, order) - reference) for dt in steps])
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert abs(slope - expected) < 0.3, (slope, errors)
    # Absolute ceiling at the coarsest step (delta ~ 3.07 mm): BE 1.5e-5 m at 16 us, BDF2 3.6e-8 m at 8 us.
    assert errors[0] < ceiling
    assert np.all(np.diff(errors) < 0)


DEFAULT_MODEL = ["numerics.cell_size=0.00105", "numerics.growth_factor=1.2", "output.snapshots=0", "output.probes=[]",
                 "output.end_time=0.0025", "output.stop_speed_fraction=0.0",
                 "numerics.closure_tolerance=1e-11", "numerics.coupling_tolerance=1e-11"]


@pytest.mark.slow
def test_the_default_models_coupled_step_is_second_order_in_time():
    """The moving sphere and the closure, BDF2, D/24, tolerances tightened to 1e-11.

    Measured against 0.5 us (the failure-zone kernel, alpha = 4.76): errors 1.27e-7, 6.66e-8,
    1.79e-8 and 4.3e-9 m at 8, 4, 2 and 1 us, ratios 1.9, 3.7 and 4.2: second order from 4 us
    down, 8 us outside the asymptotic range.  (With the half ball and alpha = 7.4: 5.0e-8,
    2.4e-9, 2.2e-9 at 8, 4, 2 us, then a floor of ~2e-9 m.)  Backward Euler is first order
    (1.1e-5, 5.3e-6, 2.6e-6 then).  Against 1 us here: the halving from 4 to 2 us must gain at
    least 3.5 of second order's factor 4 (first order would give 2), 2 us within 3e-8 m.
    """
    def penetration(time_step):
        scenario = load_scenario(SCENARIOS / "dense_water.toml", DEFAULT_MODEL + [f"numerics.time_step={time_step}"])
        return run_scenario(scenario).trajectory["penetration"][-1]

    reference = penetration(1e-6)
    coarse, fine = (abs(penetration(dt) - reference) for dt in (4e-6, 2e-6))
    assert coarse / fine > 3.5, (coarse, fine)
    assert fine < 3e-8 and coarse < 1e-7
