"""The iteration's share of the time error (numerics.iteration_error_share) against the time error itself, on the
scenes where its estimate of that error was once wrong: the stability report's, each run three ways by
``porefluid report iteration`` (porefluid.reports.iteration: default, converged, converged at half the step).

The share's own check on dense_water, and its cost in iterations, are in tests/numerics/test_step_cost.py; the
report's measures on synthetic histories in tests/reports/test_iteration.py.
"""

import numpy as np
import pytest

from porefluid.numerics import Simulation
from porefluid.reports import iteration
from porefluid.reports.stability import design
from porefluid.scenario import load_scenario
from tests.numerics.coarse_scenes import COARSE
from tests.paths import SCENARIOS


#: (cells per diameter, scene): where the estimate was wrong, and why (each fails on the commit before its fix).
#: * dphi=+0 (D/32): the first contact's mode (its operator moves with the sphere, so the extrapolation of its
#:   past fields, other operators', measures the cover's change; stopped on it, the contact-pressure history
#:   moved by 1.02 of its time error); and where the contact ends the chord iteration stops contracting within
#:   three steps, and first-iteration stops judged on the contraction measured before that left the contact
#:   pressure 5 local time errors off (refused now once the first changes have grown: FIRST_CHANGE_GROWTH).
#: * const C~1e-9 dense (D/32): a step into a new lattice interval (its first correction carries the
#:   neighbour's field's error, and the contraction it measured looked far faster than it was: 0.37 of the time
#:   error).
#: * dphi=-0.005 (D/32): the converged run ran out of the lattice's patience on steps the default run had
#:   finished and took the stiff mode there (another discretisation): 387 stiff steps against 385, the contact
#:   pressure 50 time errors apart (the patience is judged at the defaults' tolerances: PATIENCE_TOLERANCES).
#: * const C~1e-9 dense (D/16): the contraction moves within a lattice interval, and first-iteration stops judged
#:   on the one a step measured at 0.006 (the next three steps' were 0.034, 0.066 and 0.097) left the contact
#:   pressure 2 local time errors off; a stop is now judged on the larger of the last two measured contractions.
#:   (Since the closure takes the least stress and I_v of a cell the zone's edge cuts at the zone's shear rate, no
#:   scene of the grid needs that rule: judged on one contraction, a scratch patch, every scene passes at D/16 and
#:   D/32, the largest local ratio 0.57 and 0.86; this case holds the rule's margin, no longer its need, and
#:   d=500um below, bounded at 0.8 where the rule gives 0.67, tells the two apart.)
#: * air P0=101325 dphi=-0.05 (D/16): with a stiff step's fresh factors capped at 8, a stiff step's iteration
#:   cycled on its stale factor to its 60 iterations and was halved, in the converged run at t = 13.5 ms and in the
#:   default one at 17.7 ms: the two runs parted in time (0.15 of the largest time error in the contact pressure,
#:   2.2 local time errors); uncapped, neither halves a step.
SCENES = [(32, "dphi=+0"), (32, "const C~1e-9 dense"), (32, "dphi=-0.005"), (16, "const C~1e-9 dense"),
          (16, "air P0=101325 dphi=-0.05")]


@pytest.mark.parametrize("cells, label", SCENES)
def test_the_share_of_the_time_error_holds_where_its_estimate_was_wrong(cells, label):
    """The iteration report's criteria on the scene: the iteration's largest error over the run at most a tenth
    of the largest time error (speed, penetration, contact pressure), and at every step at most the largest time
    error of the 11 steps around it; the converged run on the default run's time steps and stiff steps."""
    outcome = iteration.run_scene(next(s for s in design(cells) if s.label == label))
    # (the reason gives the shares, so that a run of this file on an older commit says how far it was)
    assert outcome.passed, outcome.reason
    assert outcome.diagnostics["stiff_steps"] == outcome.diagnostics["converged_stiff_steps"]
    assert outcome.diagnostics["rejected_steps"] == 0
    # Measured (this commit): dphi=+0 4.0e-3 of the time error in the speed and 5.6e-2 in the contact pressure
    # (local 0.044 and 0.15); const C~1e-9 dense 2.0e-2 at D/32 (local 0.28) and 2.2e-2 at D/16 (local 0.29);
    # dphi=-0.005 6.3e-5 and 5.1e-6; air P0=101325 dphi=-0.05 7.4e-3 and 2.4e-4 (local 0.053).
    assert outcome.checks["contact_pressure_global"][1] < iteration.PROMISED_SHARE


@pytest.mark.slow
def test_on_every_scene_of_the_stability_grid_the_iteration_leaves_at_most_a_tenth_of_the_time_error():
    """``porefluid report iteration`` (47 scenes at D/32, three runs each): every scene meets every criterion."""
    report = iteration.iteration_report(32, workers=2)
    failures = {o.scene.label: o.reason for o in report.outcomes if not o.passed}
    assert failures == {}, failures
    rows = report.rows()
    # Measured: at most 5.6e-3 of the time error in the speed (air P0=101325 dphi=-0.05), 5.9e-3 in the penetration
    # and 5.6e-2 in the contact pressure (dphi=+0); locally 0.92 at most (C~1e-9: chi min, d 1.3 mm, V 0.6, its
    # contact pressure).
    assert max(r["contact_pressure_global"] for r in rows) < iteration.PROMISED_SHARE
    assert sum(not np.isnan(r["speed_global"]) for r in rows) >= 40


@pytest.mark.slow
def test_a_first_iteration_stop_is_judged_on_the_larger_of_two_contractions():
    """The stability report's d=500um at D/32: five first-iteration stops in a row, judged on one step's
    contraction, left the contact pressure 1.12 local time errors off (its error alternating in sign and growing
    1.5-2 times a step); judged on the larger of the last two measured contractions, 0.19.  Since the closure takes
    the least stress and I_v of a cell the zone's edge cuts at the zone's rate, 0.67, and 0.86 judged on one
    contraction (a scratch patch): below the report's criterion, 1, but above this test's bound."""
    outcome = iteration.run_scene(next(s for s in design(32) if s.label == "d=500um"))
    assert outcome.passed, outcome.reason
    assert outcome.checks["contact_pressure_local"][1] < 0.8


@pytest.mark.slow
@pytest.mark.parametrize("cells, label", [(48, "dphi=-0.05"), (16, "air P0=101325 dphi=-0.05")])
def test_a_converged_run_keeps_the_default_runs_time_steps(cells, label):
    """The converged run (the iteration report's) takes the default run's steps and stiff steps: halving a step that
    met the default tolerances but not a run's tighter ones changed the time grid where the default run's did not
    (the stability report's dphi=-0.05 at D/48: 11 halvings and 430 steps against 9 and 429, the contact pressure
    2.2 time errors from the default run's), and a stiff step's factor refreshed at most 8 times let air P0=101325
    dphi=-0.05 at D/16 cycle on it and halve a step.  (That scene had a step whose converged iteration stalled at
    relative corrections of 3.6e-5 until the closure took the least stress of a cell the zone's edge cuts at the
    zone's rate; since, it has none: the stop at the defaults' tolerances is tested below.)"""
    scenario = next(s for s in design(cells) if s.label == label).scenario
    default = Simulation(scenario).run()
    converged = Simulation(scenario.with_values(numerics=iteration.CONVERGED_NUMERICS)).run()
    for key in ("n_steps", "rejected_steps", "stiff_steps"):
        assert converged.diagnostics[key] == default.diagnostics[key], key
    assert np.allclose(converged.trajectory["time"], default.trajectory["time"], rtol=0, atol=1e-15)
    assert default.diagnostics["tolerance_stops"] == 0


def test_a_step_that_meets_only_the_default_tolerances_in_its_iterations_is_taken_and_said():
    """A step whose iteration meets the default tolerances, but not the run's tighter ones, within
    numerics.max_closure_iterations is taken as it is (counted, and said in the warnings), not halved: the run
    keeps the default run's time steps.  Forced on the dense scene by 4 iterations a step at the converged
    tolerances: measured 92 such steps of 785 (3 with 5 iterations, none with 6; with 3, the default tolerances
    themselves are missed and 4 steps are halved)."""
    scenario = load_scenario(SCENARIOS / "dense_water.toml", COARSE)
    default = Simulation(scenario).run()
    tight = Simulation(scenario.with_values(numerics=dict(iteration.CONVERGED_NUMERICS,
                                                          max_closure_iterations=4))).run()
    assert tight.diagnostics["tolerance_stops"] > 10
    assert 0.0 < tight.diagnostics["tolerance_stop_correction"] < 1e-6  # within the defaults', not the run's 1e-10
    assert "met the default tolerances" in tight.diagnostics["validity_warnings"]
    assert tight.diagnostics["rejected_steps"] == default.diagnostics["rejected_steps"] == 0
    assert np.allclose(tight.trajectory["time"], default.trajectory["time"], rtol=0, atol=1e-15)


@pytest.mark.slow
def test_the_stiff_air_scenes_steps_do_not_hang_on_the_round_off_of_its_speed():
    """air P0=101325 dphi=-0.05 at D/16, its impact speed moved by -10 ... +10 units in the last place: every run
    takes the same steps and chord iterations, none halved.  With the least stress of a cell the zone's edge cuts
    at the cell's mean rate (before commit ab95b54), its contact-loss kink was 1e-8 of the pressure wide: the run
    took 209 stiff steps, and at -7 units one of them cycled to its 60 iterations and was halved."""
    scenario = next(s for s in design(16) if s.label == "air P0=101325 dphi=-0.05").scenario
    counts = set()
    for units in range(-10, 11):
        speed = scenario.impactor.speed * (1.0 + units * np.finfo(float).eps)
        d = Simulation(scenario.with_values(impactor={"speed": speed})).run().diagnostics
        counts.add((d["n_steps"], d["coupling_evaluations"], d["stiff_steps"], d["rejected_steps"]))
    assert len(counts) == 1, counts
    assert next(iter(counts))[2:] == (0, 0)
