"""The iteration's share of the time error (numerics.iteration_error_share) against the time error itself, on the
scenes where its estimate of that error was once wrong (the stability report's, at D/32).

The share's own check on dense_water, and its cost in iterations, are in tests/numerics/test_step_cost.py.
"""

import numpy as np
import pytest

from porefluid.numerics import Simulation


@pytest.mark.parametrize("label, keys", [("dphi=+0", ("velocity", "contact_pressure")),
                                         ("const C~1e-9 dense", ("contact_pressure",)),
                                         ("dphi=-0.005", ("velocity", "contact_pressure"))])
def test_the_share_of_the_time_error_holds_where_its_estimate_was_wrong(label, keys):
    """Two scenes of the stability report (D/32) where the share's estimate of the time error was not one: in
    dphi=+0 the first contact's mode (its operator moves with the sphere, so the extrapolation of its past
    fields, other operators', measures the cover's change; stopped on it, the contact-pressure history moved by
    1.02 of its time error); in const C~1e-9 dense a step into a new lattice interval (its first correction
    carries the neighbour's field's error, and the contraction it measured looked far faster than it was: 0.37
    of the time error).  Both now converge to the tolerances there.

    Locally too: at every step, the iteration's error is below the largest time error of the 11 steps around it.
    In dphi=+0 the chord iteration stops contracting within three steps (t = 9.4 ms and 14.9 ms), and first-
    iteration stops judged on the contraction measured before that left the contact pressure 5 (at stop 32) and
    13 (with the new lattice positions' better starts) local time errors off, while its largest error over the
    run stayed below a tenth of the largest time error: the stop is now refused once the first changes have
    grown (coupled_step.FIRST_CHANGE_GROWTH).

    And the converged run takes the same discretisation: in dphi=-0.005 the lattice's patience (12 iterations)
    ran out in the converged run, at its tighter tolerances, on steps the default run had finished, which then
    went to the stiff mode (the nearest position's factor with the closure in it, another discretisation): 387
    stiff steps against 385, and the contact pressure 50 time errors apart.  The patience is now judged at the
    defaults' tolerances (coupled_step.PATIENCE_TOLERANCES)."""
    from porefluid.reports.stability import design

    scenario = next(s for s in design(32) if s.label == label).scenario
    shared = Simulation(scenario).run()
    converged_numerics = {"iteration_error_share": 0.0, "closure_tolerance": 1e-10, "coupling_tolerance": 1e-13}
    converged = Simulation(scenario.with_values(numerics=converged_numerics)).run()
    dt = converged.diagnostics["max_time_step"]
    half = Simulation(scenario.with_values(numerics={**converged_numerics, "time_step": dt / 2})).run()
    time = converged.trajectory["time"]
    assert shared.diagnostics["stiff_steps"] == converged.diagnostics["stiff_steps"]
    for key in keys:
        exact = converged.trajectory[key]
        time_errors = 4.0 / 3.0 * np.abs(np.interp(time, half.trajectory["time"], half.trajectory[key]) - exact)
        iteration_errors = np.abs(np.interp(time, shared.trajectory["time"], shared.trajectory[key]) - exact)
        time_error, iteration_error = np.max(time_errors), np.max(iteration_errors)
        # Measured: dphi=+0 4.0e-3 of the time error in the speed and 5.6e-2 in the contact pressure; const C~1e-9
        # dense 2.0e-2 in the contact pressure (its speed is the impactor's, without time error); dphi=-0.005
        # 6.3e-5 and 5.1e-6 (0.24 and 50 before the patience's tolerances).
        # (the messages give the share, so that a run of this file on an older commit says how far it was)
        assert iteration_error < 0.1 * time_error, f"{key}: {iteration_error / time_error:.3g} of the time error"
        local_time_errors = np.array([time_errors[max(i - 5, 0):i + 6].max() for i in range(len(time))])
        local = iteration_errors / np.maximum(local_time_errors, 1e-300 * time_error)
        # Measured: dphi=+0 0.044 (speed) and 0.32 (contact pressure), const C~1e-9 dense 0.28, dphi=-0.005
        # 4.7e-4 and 3.6e-3.
        worst = int(np.argmax(local))
        assert local[worst] < 1.0, (f"{key}: {local[worst]:.3g} local time errors at t = {time[worst]:.4g} s "
                                    f"(step {worst})")


@pytest.mark.slow
def test_a_converged_run_keeps_the_default_runs_time_steps():
    """A step whose iteration meets the default tolerances but not a run's tighter ones in
    numerics.max_closure_iterations is taken as it is, counted and said, not halved: halving it changed the time
    grid where the default run's did not (the stability report's dphi=-0.05 at D/48: 11 halvings and 430 steps
    against 9 and 429, the contact pressure 2.2 time errors from the default run's)."""
    from porefluid.reports.stability import design

    scenario = next(s for s in design(48) if s.label == "dphi=-0.05").scenario
    default = Simulation(scenario).run()
    converged = Simulation(scenario.with_values(numerics={
        "iteration_error_share": 0.0, "closure_tolerance": 1e-10, "coupling_tolerance": 1e-13})).run()
    for key in ("n_steps", "rejected_steps", "stiff_steps"):
        assert converged.diagnostics[key] == default.diagnostics[key], key
    # Measured: one such step, its last relative correction 1.5e-8; the contact pressure 2e-5 of its time error
    # from the default run's.
    assert default.diagnostics["tolerance_stops"] == 0
    assert converged.diagnostics["tolerance_stops"] >= 1
    assert converged.diagnostics["tolerance_stop_correction"] < 1e-7
    assert "met the default tolerances" in converged.diagnostics["validity_warnings"]
    assert np.allclose(converged.trajectory["time"], default.trajectory["time"], rtol=0, atol=1e-15)
