"""porefluid.numerics.coupled_step: the root finder of the implicit coupling and one coupled step."""

import math

import numpy as np
import pytest

from porefluid.numerics.coupled_step import (
    History,
    SimulationError,
    acceleration,
    check_finite,
    coupled_step,
    solve_speed,
)
from porefluid.numerics.problem import DiscreteProblem
from porefluid.numerics.timestepping import bdf_coefficients
from porefluid.scenario import load_scenario, resolve
from tests.paths import SCENARIOS


class Recorded:
    """A residual that remembers where it was evaluated."""

    def __init__(self, function):
        self.function = function
        self.calls = []

    def __call__(self, u):
        self.calls.append(u)
        return self.function(u)


def test_secant_converges_on_a_smooth_residual_and_returns_its_slope():
    residual = Recorded(lambda u: u ** 3 + 4.0 * u - 5.0)  # root 1, slope 7 there
    root, evaluations, slope = solve_speed(residual, guess=0.8, slope=None, tolerance=1e-12, max_iterations=30,
                                           span=2.0)
    np.testing.assert_allclose(root, 1.0, atol=1e-12)
    assert evaluations == len(residual.calls) < 12  # superlinear: a handful of pressure solves
    assert residual.calls[-1] == root  # the caller's fields are those of the returned speed
    np.testing.assert_allclose(slope, 7.0, rtol=1e-6)


def test_a_good_slope_from_the_previous_step_saves_evaluations():
    residual = Recorded(lambda u: 3.0 * (u - 1.7))
    cold = solve_speed(residual, 1.0, None, 1e-12, 30, 2.0)
    warm = solve_speed(Recorded(lambda u: 3.0 * (u - 1.7)), 1.0, 3.0, 1e-12, 30, 2.0)
    np.testing.assert_allclose([cold[0], warm[0]], 1.7, atol=1e-12)
    assert warm[1] < cold[1]


def test_brent_fallback_on_the_dead_zone_of_the_contact_law():
    """max(., 0) in the contact stress makes the residual flat where the bed carries no load.

    The secant sees two equal residuals and gives up; the bracket is widened
    from guess +- span until the residual changes sign, and Brent finds the root."""
    residual = Recorded(lambda u: -1.0 if u < 5.0 else u - 6.0)
    root, evaluations, slope = solve_speed(residual, guess=0.0, slope=None, tolerance=1e-10, max_iterations=30,
                                           span=1.0)
    np.testing.assert_allclose(root, 6.0, atol=1e-10)
    assert slope is None  # no secant slope to hand on
    assert residual.calls[-1] == root
    assert evaluations >= 200  # counted as the fallback's budget


def test_brent_fallback_when_the_secant_does_not_converge():
    # A kink with infinite slope at the root: the secant needs more than 3 iterations.
    residual = Recorded(lambda u: math.copysign(abs(u - 1.0) ** 0.5, u - 1.0))
    root, _, slope = solve_speed(residual, guess=0.2, slope=None, tolerance=1e-9, max_iterations=3, span=1.0)
    np.testing.assert_allclose(root, 1.0, atol=1e-9)
    assert slope is None and residual.calls[-1] == root


def test_no_bracket_is_an_error():
    with pytest.raises(SimulationError, match="found no bracket for the speed"):
        solve_speed(lambda u: -1.0, guess=0.0, slope=None, tolerance=1e-10, max_iterations=5, span=1.0)


# --------------------------------------------------------------------------- one step of a real scene
COARSE = ["numerics.cell_size=0.002", "numerics.growth_factor=1.2", "output.snapshots=0", "output.probes=[]"]


@pytest.fixture(scope="module")
def problem():
    return DiscreteProblem(resolve(load_scenario(SCENARIOS / "dense_water.toml", COARSE)))


def start(problem):
    zero = np.zeros(problem.grid.n_cells)
    return History(zero, zero, None, None)


def test_a_coupled_step_satisfies_newtons_law_in_bdf_form(problem):
    """From mid-impact (delta = 1 mm, U = 2 m/s): c1 U - c2 U^n + c3 U^{n-1} = dt a(U, delta(U)) at the root."""
    dt, coefficients = 4e-6, bdf_coefficients(2, 1.0)
    c1, c2, c3 = coefficients
    previous = (0.99e-3, 2.01)
    step = coupled_step(problem, 1e-3, 2.0, -1000.0, previous, dt, coefficients, start(problem), slope=None)
    np.testing.assert_allclose(c1 * step.penetration - c2 * 1e-3 + c3 * previous[0], dt * step.speed, rtol=1e-12)
    residual = c1 * step.speed - c2 * 2.0 + c3 * previous[1] - dt * step.acceleration
    assert abs(residual) < 1e-9 * 2.35  # the coupling tolerance is relative to V
    # The acceleration is Newton's law evaluated on the returned fields (no stale iterate).
    np.testing.assert_allclose(step.acceleration, acceleration(problem, step.penetration, step.speed, step.solution),
                               rtol=1e-14)
    assert step.acceleration < 0 and step.solution.contact_pressure < 0  # suction brakes the sphere
    assert step.evaluations >= 2 and step.slope is not None and step.slope > 0


def test_prescribed_motion_takes_one_pressure_solve(problem):
    scene = resolve(load_scenario(SCENARIOS / "dense_water.toml", COARSE + ["impactor.motion=constant_speed"]))
    prescribed = DiscreteProblem(scene)
    step = coupled_step(prescribed, 1e-3, 2.35, 0.0, None, 1e-5, bdf_coefficients(2, None), start(prescribed), None)
    assert step.speed == 2.35 and step.evaluations == 1 and step.acceleration == 0.0
    np.testing.assert_allclose(step.penetration, 1e-3 + 1e-5 * 2.35, rtol=1e-14)


def test_non_finite_results_are_refused(problem):
    step = coupled_step(problem, 1e-3, 2.0, -1000.0, None, 4e-6, bdf_coefficients(1, None), start(problem), None)
    check_finite(step, "dense", 0.0, 4e-6)
    step.solution.pressure[0] = np.nan
    with pytest.raises(SimulationError, match="non-finite pressure or speed at t = 4e-06 s"):
        check_finite(step, "dense", 0.0, 4e-6)
