"""What a coupled step costs, in counts (iterations, solves, factorisations, cached bytes), never in seconds.

And that the cheaper step is the same step: the results agree with a run at a
far tighter tolerance, and the incremental Anderson mixing with its plain
definition (the cut operator's cheaper algebra: tests/numerics/test_cut_operator.py).
"""

import math

import numpy as np
import pytest

from porefluid.numerics import Simulation
from porefluid.numerics import coupled_step as cs
from porefluid.numerics import cut_operator
from porefluid.reports import iteration
from porefluid.scenario import load_scenario
from tests.numerics.coarse_scenes import COARSE
from tests.paths import SCENARIOS

QUIET = ["output.snapshots=0", "output.probes=[]"]
#: dense_water at D/32 for 2 ms (from 0.7 ms on the contact spans 8 cells, and the lattice runs).
DENSE = QUIET + ["numerics.cell_size=0.0007875", "output.end_time=0.002"]
#: loose_water at D/32 for 40 ms: the stiff 'nearest' mode almost throughout.
LOOSE = QUIET + ["numerics.cell_size=0.0007875", "output.end_time=0.04"]
SUMMARY_KEYS = ("max_penetration", "max_deceleration", "peak_pressure", "peak_contact_pressure", "final_speed")


def run(name, sets):
    return Simulation(load_scenario(SCENARIOS / name, sets)).run()


def assert_same_summary(a, b, rtol):
    for key in SUMMARY_KEYS:
        np.testing.assert_allclose(getattr(a.summary, key), getattr(b.summary, key), rtol=rtol, err_msg=key)
    if math.isfinite(a.summary.stop_time):
        np.testing.assert_allclose(a.summary.stop_time, b.summary.stop_time, rtol=rtol)


def assert_cheaper_at_the_same_result(cheap, costly, fraction, rtol=1e-6):
    """The same steps and summary in fewer iterations and solves (below ``fraction`` of the costly run's)."""
    c, d = cheap.diagnostics, costly.diagnostics
    assert c["n_steps"] == d["n_steps"]
    assert c["coupling_evaluations"] < fraction * d["coupling_evaluations"]
    assert c["n_triangular_solves"] < fraction * d["n_triangular_solves"]
    assert_same_summary(cheap, costly, rtol=rtol)


# --------------------------------------------------------------------------- the convergence test
def test_the_remaining_error_of_a_geometric_iteration_is_exact():
    # x_k = x* + e0 theta^k: the change of iteration k is e0 theta^(k-1) (1 - theta), the distance left e0 theta^k.
    e0, theta = 3.0, 0.2
    changes = [e0 * theta ** (k - 1) * (1 - theta) for k in (1, 2, 3)]
    assert cs.remaining_error(changes[1], changes[0]) == pytest.approx(e0 * theta ** 2, rel=1e-12)
    assert cs.remaining_error(changes[2], changes[1]) == pytest.approx(e0 * theta ** 3, rel=1e-12)
    # Too slow to tell, or no previous change: no estimate, the plain test decides.
    assert cs.remaining_error(0.6, 1.0) == math.inf
    assert cs.remaining_error(0.1, math.inf) == math.inf
    assert cs.remaining_error(0.0, 1.0) == 0.0


@pytest.fixture(scope="module")
def dense_runs():
    # With the tolerances alone: the estimate's saving at the tolerances' error (the default's share of the time
    # error stops both runs far above the tolerances, each at its own).
    alone = DENSE + ["numerics.iteration_error_share=0"]
    default = run("dense_water.toml", alone)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cs, "ESTIMATE_CONTRACTION", 0.0)  # the last change itself below the tolerance, as before
        plain = run("dense_water.toml", alone)
    return default, plain


@pytest.mark.slow
def test_the_error_estimate_stops_earlier_at_the_tolerances_error(dense_runs):
    default, plain = dense_runs
    # Measured: 1.89 iterations (2.89 solves) a step against 2.79 (4.21) with the plain test; the same motion as
    # with the plain test, which stops a contraction later (measured: 1e-8 relative).
    assert_cheaper_at_the_same_result(default, plain, 0.9)


@pytest.mark.slow
def test_the_first_iteration_stop_saves_iterations_at_the_same_result():
    """A step stopped after one correction, judged on the contraction an earlier step measured, is the step
    that would have iterated once more (Hairer & Wanner's first-iteration test)."""
    default = run("dense_water.toml", DENSE)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cs, "FIRST_ITERATION_STOPS", 0)  # every step iterates at least twice, as before
        twice = run("dense_water.toml", DENSE)
    # Measured at this D/32 (with the default share of the time error): 1 033 iterations against 1 238, 1 554
    # solves against 1 964 (with the tolerances alone, 1 080 against 1 241); the summaries 1e-8 apart.
    assert_cheaper_at_the_same_result(default, twice, 0.98)


#: dense_water at D/48 for 2 ms (the sphere stops near 2.8 ms): the iteration's error against the time step's.
TIME_ERROR_SCENE = QUIET + ["numerics.cell_size=0.000525", "output.end_time=0.002"]
#: The same iteration converged far below both (tolerances alone).
CONVERGED = ["numerics.iteration_error_share=0", "numerics.closure_tolerance=1e-10",
             "numerics.coupling_tolerance=1e-13"]


def test_the_iteration_leaves_a_tenth_of_the_time_error_in_fewer_iterations():
    """numerics.iteration_error_share (0.1): a step stops once the error it leaves is below a tenth of its own
    local time error, estimated from the predictors' distances (Milne's device).  Its trajectory is then within
    a tenth of the time error of the converged one, where the tolerances alone take more iterations."""
    shared = run("dense_water.toml", TIME_ERROR_SCENE)
    converged = run("dense_water.toml", TIME_ERROR_SCENE + CONVERGED)
    alone = run("dense_water.toml", TIME_ERROR_SCENE + ["numerics.iteration_error_share=0"])
    dt = converged.diagnostics["max_time_step"]
    half = run("dense_water.toml", TIME_ERROR_SCENE + CONVERGED + [f"numerics.time_step={dt / 2!r}"])
    time = converged.trajectory["time"]

    def on_time(result, key):
        return np.interp(time, result.trajectory["time"], result.trajectory[key])

    for key in ("velocity", "penetration"):
        exact = converged.trajectory[key]
        # BDF2: the error at dt is 4/3 of the difference to dt/2.
        time_error = 4.0 / 3.0 * np.max(np.abs(on_time(half, key) - exact))
        iteration_error = np.max(np.abs(on_time(shared, key) - exact))
        assert 0.0 < iteration_error < 0.1 * time_error, f"{key}: {iteration_error / time_error:.3g} of the time error"
    # Measured: 4e-4 of the time error in the speed and 2e-4 in the penetration (1e-2 in the contact pressure, not
    # asserted: its kinks at the cell faces make its time error uneven); 1.63 iterations a step against 1.91 with
    # the tolerances alone, 2.89 solves against 3.44 (the first contact's steps converge to the tolerances).
    # (1.56 and 2.76 before first-iteration stops were refused where the first changes grow,
    # coupled_step.FIRST_CHANGE_GROWTH.)
    assert shared.diagnostics["n_steps"] == alone.diagnostics["n_steps"]
    assert shared.diagnostics["coupling_evaluations"] < 0.9 * alone.diagnostics["coupling_evaluations"]
    assert shared.diagnostics["n_triangular_solves"] < 0.9 * alone.diagnostics["n_triangular_solves"]


#: dense_water at D/48 for 1 ms, with tolerances below what its arithmetic resolves (corrections stall at ~1e-12).
#: (with the tolerances alone: a share of the time error would stop most steps first)
BELOW_ROUND_OFF = ["numerics.closure_tolerance=1e-14", "numerics.coupling_tolerance=1e-15",
                   "numerics.iteration_error_share=0"]
ROUND_OFF_SCENE = QUIET + ["numerics.cell_size=0.000525", "output.end_time=0.001"]


def test_a_tolerance_below_the_round_off_floor_keeps_the_discretisation():
    """A tolerance the arithmetic cannot reach stops each step at its floor, and the run's warnings say so; the
    lattice is not given up for the stiff mode's nearest-position factor, another discretisation (before, 187 of
    this scene's 298 steps ran on it, and its max deceleration came out 5.6 % higher: 1539.6 against 1458.5 m/s^2)."""
    default = run("dense_water.toml", ROUND_OFF_SCENE)
    tight = run("dense_water.toml", ROUND_OFF_SCENE + BELOW_ROUND_OFF)
    d = tight.diagnostics
    assert d["stiff_steps"] == 0 and d["round_off_stops"] > 10
    assert 0.0 < d["round_off_correction"] <= cs.ROUND_OFF_FLOOR
    assert "round-off floor" in d["validity_warnings"]
    assert default.diagnostics["round_off_stops"] == 0 and "round-off" not in default.diagnostics["validity_warnings"]
    assert_same_summary(tight, default, rtol=1e-6)


def test_the_first_iteration_error_is_the_contraction_s_estimate_with_its_margin():
    # theta / (1 - theta) raised to 0.8 (RADAU5's margin), times the change.
    assert cs.first_iteration_error(1e-6, 0.2) == pytest.approx(1e-6 * 0.25 ** 0.8, rel=1e-12)
    assert cs.first_iteration_error(1e-6, 0.01) > 1e-6 * 0.01  # the margin: above the plain estimate
    assert cs.first_iteration_error(1e-6, 0.6) == math.inf     # too slow to tell
    assert cs.first_iteration_error(0.0, 0.6) == 0.0


@pytest.mark.slow
def test_a_lattice_step_takes_few_iterations_and_solves(dense_runs):
    d = dense_runs[0].diagnostics
    # Each iteration solves both lattice members; the speed's response is a second column of the first solve.
    assert d["coupling_evaluations"] / d["n_steps"] < 3.0
    assert d["n_triangular_solves"] / d["n_steps"] < 8.0


# --------------------------------------------------------------------------- the stiff mode
@pytest.fixture(scope="module")
def loose_run():
    return run("loose_water.toml", LOOSE)


@pytest.mark.slow
def test_the_stiff_mode_refactorises_rarely(loose_run):
    d = loose_run.diagnostics
    assert d["stiff_steps"] > 0.8 * d["n_steps"]  # the scene the rule is for
    # A stiff step's factor carries the closure's diagonal at the step's start: measured 1.05 factorisations
    # a step (809 in 771) and 6.1 iterations.  With the diagonal kept from step to step until the iteration
    # slowed (commit d377d05): 1.15 and 10.0, almost every step refreshing later in its iteration.  Anderson
    # mixing taken unconditionally in the stiff mode (0.40 factorisations a step) stalled in the 300 ms loose
    # run (coupled_step); taken as a proposal the residual must accept, it is on: measured 2026-12-21, 896
    # factorisations in 771 steps and 5.2 iterations a step (6.4 without it).  With the closure's least stress at the
    # zone's rate in the cells its edge cuts (whose contact-loss kinks the iteration could not resolve): 794 and 2.7
    # (3.0 without the mixing), measured 2026-12-24.
    assert d["n_factorizations"] < 1.2 * d["n_steps"]
    assert d["coupling_evaluations"] < 4.0 * d["n_steps"]
    assert d["closure_refreshes"] <= d["n_factorizations"]


@pytest.mark.slow
def test_the_stiff_mode_mixing_saves_iterations_at_the_same_result(loose_run):
    """The stiff steps' Anderson mixing of their full chord steps is a proposal judged by the residual: the
    same steps and result as the plain chord with its line search, in fewer iterations and solves."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cs, "STIFF_MIXING", False)
        plain = run("loose_water.toml", LOOSE)
    # Measured 2026-12-24 (the closure's least stress at the zone's rate in the cells its edge cuts): 2 081 iterations
    # against 2 295, 2 923 solves against 3 154; the summaries 2e-8 apart.  (Before it, 3 982 against 4 934: the
    # mixing saved more of the iterations its cells' kinks cost.)
    assert_cheaper_at_the_same_result(loose_run, plain, 0.95)


@pytest.mark.slow
def test_the_stiff_mode_result_is_the_converged_one(loose_run):
    # Measured 6e-11 (the max penetration).  With 1e-11 and 1e-13 one step of the 771 cannot meet the
    # tolerance above round-off and is halved: another path of steps, 6e-6 away.
    tight = run("loose_water.toml", LOOSE + ["numerics.closure_tolerance=1e-10", "numerics.coupling_tolerance=1e-12"])
    assert_same_summary(loose_run, tight, rtol=1e-6)


# --------------------------------------------------------------------------- the algebra
def test_the_largest_value_on_the_bed_is_the_gathered_one():
    rng = np.random.default_rng(3)
    values = rng.normal(size=200)
    values[17] = -50.0                              # the largest of all, inside the sphere below
    for bed in (np.arange(200), np.setdiff1d(np.arange(200), [17]), np.setdiff1d(np.arange(200), [17, 18, 90])):
        assert cs.largest_on_bed(values, bed) == np.max(np.abs(values[bed]))
    assert cs.largest_on_bed(values, np.array([], dtype=int)) == 0.0


def reference_anderson(images, updates):
    """Anderson's mix from its definition: the whole history as arrays, the least squares by lstsq."""
    g, x = np.array(updates), np.array(images)
    gamma = np.linalg.lstsq((g[1:] - g[:-1]).T, g[-1], rcond=None)[0]
    return x[-1] - (x[1:] - x[:-1]).T @ gamma


def test_incremental_anderson_mixing_is_the_least_squares_mix():
    rng = np.random.default_rng(7)
    depth, n = 3, 40
    mixer = cs.AndersonMixer(depth)
    fields, u = [rng.standard_normal(n), rng.standard_normal(n)], 0.5
    images, updates = [], []
    for k in range(8):
        corrections = [0.4 ** k * rng.standard_normal(n) for _ in fields]
        moved = [f + c for f, c in zip(fields, corrections)]
        images.append(np.concatenate([*moved, [u]]))
        updates.append(np.concatenate([*corrections, [0.0]]))
        images, updates = images[-(depth + 1):], updates[-(depth + 1):]
        u_mixed, mixed = mixer.mix(u, moved, corrections, 0.0)
        expected = images[-1] if k == 0 else reference_anderson(images, updates)
        # (the mixer solves lightly regularised normal equations: 1e-10 of the diagonal)
        np.testing.assert_allclose(np.concatenate([*mixed, [u_mixed]]), expected, rtol=1e-8, atol=1e-9)
        fields, u = mixed, u_mixed


def test_newtons_law_reads_the_same_contact_from_the_surface_cells_alone():
    from porefluid.numerics.problem import DiscreteProblem
    from porefluid.scenario import resolve

    problem = DiscreteProblem(resolve(load_scenario(SCENARIOS / "dense_water.toml", DENSE)))
    pressure = np.random.default_rng(3).standard_normal(problem.grid.n_cells) * 1e4
    for penetration in (0.0, 0.001, 0.004):
        geometry = problem.geometry(penetration)
        cells = cs.surface_cells(problem, geometry)
        assert len(cells) < 0.1 * problem.grid.n_cells
        full = cs.contact_state(problem, geometry, pressure)
        surface = cs.contact_state(problem, geometry, pressure[cells], on_surface=True)
        np.testing.assert_allclose(surface, full, rtol=1e-12)
    # No contact: the axis' top cell stands in, as before.
    assert cs.contact_state(problem, problem.geometry(0.0), pressure)[0] == pressure[problem.grid.top_cells[0]]


# --------------------------------------------------------------------------- the factors
def test_a_step_size_takes_one_set_of_factors_at_the_same_result():
    """The step after a change of step size solves its corrections with the constant step's factors (its own
    c1 = 5/3 after the ladder doubles, the factors' 3/2): one factorisation a step size and lattice position
    where there were two, and the same run, its residual keeping the step's own c1."""
    shared = run("dense_water.toml", DENSE)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cs, "SHARED_STEP_FACTORS", False)
        own = run("dense_water.toml", DENSE)
    s, o = shared.diagnostics, own.diagnostics
    assert s["n_steps"] == o["n_steps"]
    # One factorisation less for each of the ladder's six doublings (dt_max / 64 to dt_max, the last one's shared
    # with the longest steps' weight).  Measured: 17 factorisations against 23 (9 and 15 of them the ramp's),
    # 1 012 iterations against 1 010, 1 512 solves against 1 522; the summaries within 2.8e-7 (the peak contact
    # pressure; the first contact's steps converge to the tolerance, 1e-7, each run at its own iterate).
    assert o["n_ramp_factorizations"] - s["n_ramp_factorizations"] == 6
    assert o["n_factorizations"] - s["n_factorizations"] == 6
    assert_same_summary(shared, own, rtol=1e-6)


def test_a_run_with_rejected_steps_makes_no_factorisation_more_than_one_that_keeps_every_factor():
    """numerics.cut_operator.FACTOR_CACHE_SIZE drops no factor the run asks for again.  Held to 3 chord iterations
    at converged tolerances, dense_water on 1.5 mm cells rejects and halves 4 steps; it makes its 13
    factorisations, as many as with every factor kept, and the same steps to the last bit (a factor made again
    is the same factor).  With one factor kept: 20."""
    scenario = load_scenario(SCENARIOS / "dense_water.toml", COARSE)
    scenario = scenario.with_values(numerics=dict(iteration.CONVERGED_NUMERICS, max_closure_iterations=3))
    kept = Simulation(scenario).run()
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cut_operator, "FACTOR_CACHE_SIZE", 10 ** 6)
        every = Simulation(scenario).run()
    assert kept.diagnostics["rejected_steps"] == 4
    assert kept.diagnostics["n_factorizations"] == every.diagnostics["n_factorizations"]
    for name in ("time", "penetration", "velocity"):
        np.testing.assert_array_equal(kept.trajectory[name], every.trajectory[name])
