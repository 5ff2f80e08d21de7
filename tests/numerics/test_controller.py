"""porefluid.numerics.controller: the time loop's stop rules, cancellation and what it reports."""

import dataclasses
import logging
import math

import numpy as np
import pytest

from porefluid.numerics import Cancelled, Simulation, run_scenario
from porefluid.numerics.controller import stop_crossing
from porefluid.scenario import load_scenario
from tests.paths import SCENARIOS

# D/12.6 in the core: the dense case in about 0.3 s (624 steps), coarse but with the same physics.
COARSE = ["numerics.cell_size=0.002", "numerics.growth_factor=1.2", "output.snapshots=0", "output.probes=[]"]


def test_stop_crossing_interpolates_linearly_in_the_step():
    # U falls from 2 to 0.5 m/s over [1.0, 1.1] s: it crosses 1 m/s two thirds of the way.
    np.testing.assert_allclose(stop_crossing(1.0, 2.0, 0.5, 0.1, 1.0), 1.0 + 0.1 * 2 / 3, rtol=1e-15)
    assert stop_crossing(1.0, 2.0, 0.5, 0.1, 2.0) == 1.0 and stop_crossing(1.0, 2.0, 0.5, 0.1, 0.5) == 1.1


@pytest.fixture(scope="module")
def dense():
    return run_scenario(load_scenario(SCENARIOS / "dense_water.toml", COARSE))


def test_the_stop_rule_ends_the_run_between_the_last_two_steps(dense):
    tr, s, d = dense.trajectory, dense.summary, dense.diagnostics
    stop_speed = 0.05 * 2.35
    assert d["stop_reason"] == "stopped"
    # Only the last step is below the stop speed, and the stop time lies inside it.
    assert tr["velocity"][-1] < stop_speed <= tr["velocity"][-2]
    assert np.all(tr["velocity"][:-1] >= stop_speed)
    np.testing.assert_allclose(s["stop_time"], stop_crossing(tr["time"][-2], tr["velocity"][-2], tr["velocity"][-1],
                                                             tr["time"][-1] - tr["time"][-2], stop_speed),
                               rtol=1e-14)
    assert tr["time"][-2] < s["stop_time"] <= tr["time"][-1]
    # The penetration is read at the stop time, not at the overshooting last step.
    np.testing.assert_allclose(s["max_penetration"], np.interp(s["stop_time"], tr["time"], tr["penetration"]),
                               rtol=1e-14)
    assert s["max_penetration"] < tr["penetration"][-1]
    assert s["final_time"] == tr["time"][-1] and s["final_speed"] == tr["velocity"][-1]
    assert d["n_steps"] == len(tr["time"]) - 1


def test_a_sphere_already_below_the_stop_speed_stops_at_the_step_end():
    # It crept below 1 m/s earlier and the braking rule fires now: the stop is this step's end.
    assert stop_crossing(1.0, 0.8, 0.5, 0.1, 1.0) == 1.1


@pytest.fixture(scope="module")
def dense_paper():
    return run_scenario(load_scenario(SCENARIOS / "dense_water.toml", COARSE + ['model.preset="paper"']))


def test_the_run_reports_its_ladder_and_costs(dense_paper):
    """The paper's law (flat punch): one LU factor per distinct BDF coefficient."""
    d = dense_paper.diagnostics
    assert d["n_distinct_time_steps"] == 7  # dt_max / 2^k, k = 0..6
    np.testing.assert_allclose(d["min_time_step_used"], d["max_time_step"] / 64, rtol=1e-12)
    # Per rung, c1/dt takes two values, BDF2 with step ratio 2 (the doubling step) and 1 (after it), and the
    # factors one, BDF2's at a constant step (the doubling step's residual keeps its own c1); the first step
    # adds backward Euler.  That is the (k + 1) + 1 of the feasibility estimate.
    assert d["n_factorizations"] == d["n_distinct_time_steps"] + 1
    # All but one of them serve the ramp: the longest steps, at one size, share one c1/dt.
    assert d["n_ramp_factorizations"] == d["n_factorizations"] - 1
    assert d["coupling_evaluations"] >= d["n_steps"] and d["max_coupling_evaluations"] >= 2
    assert d["wall_time"] > 0 and d["pressure_model"] == "transient"


def test_the_moving_sphere_factorises_once_per_lattice_position_at_its_longest_step(dense):
    """After the ramp, a factor per lattice position the sphere's interval [k s, (k + 1) s] touches, no more.

    The ramp's step sizes each take one factor weight, BDF2's c1/dt at a constant step (also on the step after a
    change of size), and the first step backward Euler's, bar the longest's: that weight is the run's smallest,
    shared by every lattice position.
    """
    d = dense.diagnostics
    spacing = 0.5 * 0.002  # numerics.sphere_lattice = 0.5 core cells of COARSE's 2 mm
    deepest_interval = math.floor(dense.trajectory["penetration"].max() / spacing)
    assert d["closure_refreshes"] == 0 and d["n_exact_factorizations"] == 0
    assert d["n_ramp_factorizations"] == d["n_distinct_time_steps"]
    assert d["n_factorizations"] - d["n_ramp_factorizations"] == deepest_interval + 2  # positions 0 ... k + 1


@pytest.mark.slow
def test_the_default_model_factorises_per_lattice_position():
    """The moving sphere: factors for sphere positions on the lattice (half a core cell) and BDF coefficients.

    The sphere crosses delta_max / (lattice spacing) positions; each is factorised for the few
    step ratios it meets, plus the rebuilds that put the closure's diagonal into a factor
    (``closure_refreshes``).  Measured at D/32: 309 factors, 304 of them rebuilds, 7.3 positions.
    """
    D = 0.0252
    result = run_scenario(load_scenario(SCENARIOS / "dense_water.toml",
                                        [f"numerics.cell_size={D / 32!r}", "output.snapshots=0", "output.probes=[]"]))
    d, s = result.diagnostics, result.summary
    positions = s["max_penetration"] / (0.5 * D / 32)
    assert 0 < d["n_factorizations"] - d["closure_refreshes"] <= 4 * (positions + 1)
    assert d["rejected_steps"] == 0


def test_dense_scenes_refine_the_path_only_as_deep_as_the_sphere_can_go(dense):
    """The path cells reach the tip's free-fall bound V t + g t^2/2 plus the core; the tip stays above the bound."""
    scene, D = dense.scene, 0.0252
    t_end = scene.numerics.end_time
    bound = 2.35 * t_end + 0.5 * 9.81 * t_end ** 2
    assert scene.numerics.path_depth == pytest.approx(bound + 0.75 * D, rel=1e-12)
    assert dense.trajectory["penetration"].max() < bound
    assert "path" not in dense.diagnostics["validity_warnings"]  # (the coarse grid's own warning is there)


def test_a_tip_below_its_planned_path_is_warned_of(caplog):
    """A path depth too shallow for the run (set by hand here) is recorded with the result and logged."""
    core = 0.75 * 0.0252
    with caplog.at_level(logging.WARNING, logger="porefluid.numerics.controller"):
        result = run_scenario(load_scenario(SCENARIOS / "dense_water.toml",
                                            COARSE + [f"numerics.path_depth={core + 0.001!r}"]))
    assert result.summary["max_penetration"] > 0.002
    warning = result.diagnostics["validity_warnings"].split(" | ")[-1]
    deepest = result.trajectory["penetration"].max()
    assert warning == (f"the sphere's tip reached {deepest:.4g} m, below the 0.001 m its path cells were planned "
                       f"for (numerics.path_depth = {core + 0.001:.4g} m less the core): set numerics.path_depth to "
                       f"at least {deepest + core:.4g} m")
    assert warning in caplog.text


def test_a_prescribed_speed_ends_on_its_bound_without_a_warning():
    """At constant speed the tip reaches V t_end exactly (to round-off): the path's bound, not past it."""
    result = run_scenario(load_scenario(SCENARIOS / "dense_water.toml", COARSE + [
        'impactor.motion="constant_speed"', "output.end_time=0.0005"]))
    num = result.scene.numerics
    np.testing.assert_allclose(result.trajectory["penetration"][-1], num.path_depth - num.core_size, rtol=1e-12)
    assert "path" not in result.diagnostics["validity_warnings"]


def test_max_steps_stops_the_loop(caplog):
    """numerics.max_steps is a hard cap even when the feasibility estimate under-counted the steps."""
    simulation = Simulation(load_scenario(SCENARIOS / "dense_water.toml", COARSE))
    # Past the pre-flight check (which refuses a cap below its estimate): the loop must still stop.
    simulation.scene = dataclasses.replace(
        simulation.scene, numerics=dataclasses.replace(simulation.scene.numerics, max_steps=5))
    with caplog.at_level(logging.WARNING, logger="porefluid.numerics.controller"):
        result = simulation.run()
    assert result.diagnostics["stop_reason"] == "max_steps"
    assert result.diagnostics["n_steps"] == 5 and len(result.trajectory["time"]) == 6
    assert math.isnan(result.summary["stop_time"])
    assert "numerics.max_steps = 5" in caplog.text


def test_end_time_stops_a_run_that_does_not_stop():
    result = run_scenario(load_scenario(SCENARIOS / "dense_water.toml", COARSE + ["output.end_time=0.0005"]))
    assert result.diagnostics["stop_reason"] == "end_time"
    assert result.trajectory["time"][-1] == pytest.approx(0.0005, rel=1e-12)
    assert math.isnan(result.summary["stop_time"])


def test_cancel_is_asked_before_every_step_and_progress_runs_from_0_to_1():
    calls, fractions = [], []
    simulation = Simulation(load_scenario(SCENARIOS / "dense_water.toml", COARSE))
    with pytest.raises(Cancelled, match="cancelled at t = "):
        simulation.run(cancel=lambda: calls.append(1) or len(calls) == 4, progress=fractions.append)
    assert len(calls) == 4  # three steps ran, the fourth was refused
    assert fractions[0] == 0.0
    done = run_scenario(load_scenario(SCENARIOS / "dense_water.toml", COARSE + ["output.end_time=0.0002"]),
                        progress=fractions.append)
    assert fractions[-1] == 1.0 and done.diagnostics["stop_reason"] == "end_time"
