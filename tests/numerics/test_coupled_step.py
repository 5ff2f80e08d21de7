"""porefluid.numerics.coupled_step: one implicit step of pressure, packing and sphere motion."""

import dataclasses

import numpy as np
import pytest

from porefluid.numerics import Simulation
from porefluid.numerics.coupled_step import (
    LINE_SEARCH_HALVINGS,
    ConvergenceError,
    History,
    SimulationError,
    SolverMemory,
    backtracking_step,
    check_finite,
    contact_state,
    coupled_step,
)
from porefluid.numerics.problem import DiscreteProblem
from porefluid.numerics.timestepping import bdf_coefficients
from porefluid.scenario import load_scenario, resolve
from tests.numerics.coarse_scenes import COARSE
from tests.paths import SCENARIOS

V = 2.35


def problem_of(*overrides):
    return DiscreteProblem(resolve(load_scenario(SCENARIOS / "dense_water.toml", COARSE + list(overrides))))


@pytest.fixture(scope="module")
def default():
    return problem_of()


def start(problem):
    zero = np.zeros(problem.grid.n_cells)
    log_phi = np.full(problem.grid.n_cells, problem.log_initial_packing) if problem.model.packing_evolution else None
    return History(zero, zero, log_phi, log_phi)


def mid_impact_step(problem, dt=4e-6, memory=None):
    """From delta = 1 mm, U = 2 m/s (the dense case 0.4 ms after contact), one BDF2 step."""
    coefficients = bdf_coefficients(2, 1.0)
    previous = (1e-3 - dt * 2.01, 2.01)
    step = coupled_step(problem, 1e-3, 2.0, -1000.0, previous, dt, coefficients, start(problem),
                        memory if memory is not None else SolverMemory())
    return step, previous, coefficients


def test_a_coupled_step_satisfies_newtons_law_in_bdf_form(default):
    """c1 delta - c2 delta^n + c3 delta^{n-1} = dt U and c1 U - ... = dt a(U, fields) at the converged step."""
    dt = 4e-6
    step, previous, (c1, c2, c3) = mid_impact_step(default, dt)
    np.testing.assert_allclose(c1 * step.penetration - c2 * 1e-3 + c3 * previous[0], dt * step.speed, rtol=1e-12)
    residual = c1 * step.speed - c2 * 2.0 + c3 * previous[1] - dt * step.acceleration
    assert abs(residual) < 1e-9 * V  # well inside the coupling tolerance (1e-6 V)
    # The acceleration is Newton's law on the returned fields: recomputed from them, it agrees.
    geometry = default.geometry(step.penetration)
    contact, force, effective, share = contact_state(default, geometry, step.solution.pressure)
    law = default.contact_law
    expected = default.gravity - law.force(step.penetration, step.speed, geometry.contact_radius, contact, force,
                                           default.scene.diameter, effective, share) / default.scene.mass
    np.testing.assert_allclose(step.acceleration, expected, rtol=1e-12)
    np.testing.assert_allclose(step.solution.contact_pressure, contact, rtol=1e-12)
    # Dense bed: the dilatancy sucks (P_c < 0), the grains carry more than their weight, the sphere brakes.
    assert step.acceleration < 0 and contact < 0 and share >= 1.0
    assert 1 <= step.evaluations <= 20


def test_the_step_converges_to_its_tolerance(default):
    """Tightening the closure tolerance by 100 moves the step by less than the looser tolerance."""
    loose, _, _ = mid_impact_step(default)
    tight_problem = problem_of("numerics.closure_tolerance=1e-9", "numerics.coupling_tolerance=1e-9")
    tight, _, _ = mid_impact_step(tight_problem)
    np.testing.assert_allclose(loose.speed, tight.speed, rtol=1e-6)
    scale = np.abs(tight.solution.pressure).max()
    assert np.abs(loose.solution.pressure - tight.solution.pressure).max() < 1e-5 * scale


def test_the_packing_dilates_where_the_grains_are_sheared(default):
    """Dense bed: ln(phi) falls in the sheared zone (dilation), stays ln(phi0) elsewhere."""
    step, _, _ = mid_impact_step(default)
    log_phi = step.solution.log_packing
    initial = default.log_initial_packing
    zone = default.geometry(step.penetration).zone > 0
    assert np.all(log_phi[zone] <= initial + 1e-15) and np.any(log_phi[zone] < initial)
    np.testing.assert_array_equal(log_phi[~zone], initial)


def test_a_cell_the_zones_edge_cuts_relaxes_towards_the_sheared_grains_equilibrium(default):
    """phi_eq(I_v) and the least stress s are the sheared grains' (the zone's shear rate) in every cell of the zone,
    however little of it the zone covers; only the rate of the cell's mean packing scales with its sheared share.
    At the cell's mean rate (as before), a sliver of sheared bed had s ~ eta gammadot f and phi_eq far lower (here
    up to 35 % lower, at sigma' = 0)."""
    from porefluid.numerics.coupled_step import Source
    from porefluid.physics.dilatancy import equilibrium_packing, grain_stress

    dt, speed, coefficients = 4e-6, 2.0, bdf_coefficients(2, 1.0)
    geometry = default.geometry(1e-3)
    source = Source(default, geometry, speed, dt, coefficients, start(default))
    share = source.shear_rate / source.zone_shear_rate
    assert share.min() < 0.05 and share.max() == 1.0  # the zone's edge cuts cells
    # Every cell at the centre of the contact-loss transition, sigma' = 0 (its grains carry s (1 + ln 2)).
    rate, _, _, log_packing = source.evaluate_active(default.geostatic_stress[source.active] + source.sphere_load)
    # The discrete law is the rate -alpha gammadot_cell (phi - phi_eq) of the cell's mean packing, exactly.
    relaxed_to = np.exp(log_packing) + rate / (default.model.dilatancy_constant * source.shear_rate)
    least_stress = (default.collisional_density * source.zone_shear_rate + default.scene.medium.viscosity) \
        * source.zone_shear_rate
    expected = equilibrium_packing(default.scene.medium.critical_packing_fraction, default.scene.medium.viscosity,
                                   source.zone_shear_rate, grain_stress(0.0, least_stress)[0])
    judged = share >= 1e-3  # (below, the packing's own tolerance, 1e-14 in ln(phi), over k = dt alpha gammadot)
    assert 0.5 < expected < 0.55
    np.testing.assert_allclose(relaxed_to[judged], expected, rtol=1e-8)


def test_prescribed_motion_keeps_the_speed(default):
    prescribed = problem_of("impactor.motion=constant_speed")
    step = coupled_step(prescribed, 1e-3, V, 0.0, None, 1e-5, bdf_coefficients(2, None), start(prescribed),
                        SolverMemory())
    assert step.speed == V and step.acceleration == 0.0
    np.testing.assert_allclose(step.penetration, 1e-3 + 1e-5 * V, rtol=1e-14)


def test_paper_preset_step_needs_no_closure():
    """The paper's law: frozen packing, flat punch; the step carries no packing field."""
    paper = problem_of('model.preset="paper"')
    assert paper.cut is None and not paper.pressure_dependent_source
    step, _, _ = mid_impact_step(paper)
    assert step.solution.log_packing is None and step.evaluations <= 4


def test_a_step_that_does_not_converge_says_so(default):
    starved = problem_of("numerics.max_closure_iterations=1")
    with pytest.raises(ConvergenceError, match="did not converge in 1 iterations"):
        mid_impact_step(starved)


@pytest.mark.slow
def test_the_controller_halves_a_step_that_does_not_converge():
    """With one iteration fewer than the hardest step needs, some steps fail; halved, they pass, and the run is
    the same to ~1e-3."""
    base = load_scenario(SCENARIOS / "dense_water.toml", COARSE + ["numerics.cell_size=0.002"])
    reference = Simulation(base).run()
    starved = Simulation(dataclasses.replace(base, numerics=dataclasses.replace(
        base.numerics, max_closure_iterations=reference.diagnostics["max_coupling_evaluations"] - 1))).run()
    assert reference.diagnostics["rejected_steps"] == 0
    assert starved.diagnostics["rejected_steps"] > 0
    for key in ("max_penetration", "max_deceleration"):
        np.testing.assert_allclose(starved.summary[key], reference.summary[key], rtol=3e-3)


def test_non_finite_results_are_refused(default):
    step, _, _ = mid_impact_step(default)
    check_finite(step, "dense", 0.0, 4e-6)
    step.solution.pressure[0] = np.nan
    with pytest.raises(SimulationError, match="non-finite pressure or speed at t = 4e-06 s"):
        check_finite(step, "dense", 0.0, 4e-6)


def test_the_line_search_returns_the_state_it_evaluated_at_the_step_it_takes():
    """The first step of 1, 1/2, ... that lowers the residual (Armijo's test); where none does, the last one tried,
    with the state evaluated there (it once returned half that step with the last trial's state)."""
    def search(norm_at):
        tried = []

        def evaluate_at(length):
            tried.append(length)
            return {"length": length, "norm": norm_at(length)}

        length, state = backtracking_step(evaluate_at, lambda state: state["norm"], 1.0)
        assert state["length"] == length == tried[-1]
        return length, tried

    assert search(lambda h: 0.5) == (1.0, [1.0])
    # lowered only from a quarter on; a half lowers it by less than Armijo's 1e-4 x length asks
    assert search(lambda h: 1.0 - 1e-5 if h > 0.25 else 0.9) == (0.25, [1.0, 0.5, 0.25])
    smallest = 0.5 ** (LINE_SEARCH_HALVINGS - 1)
    length, tried = search(lambda h: 2.0)  # never lowered: the last step tried, and no more than the halvings
    assert length == smallest and len(tried) == LINE_SEARCH_HALVINGS
    assert search(lambda h: 0.0 if h < 0.1 else 3.0)[0] == 0.0625  # a zero residual is always taken
