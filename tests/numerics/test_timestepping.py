"""porefluid.numerics.timestepping: the BDF coefficients and the step ladder of the controller."""

import math

import numpy as np
import pytest

from porefluid.numerics.timestepping import StepLadder, bdf_coefficients


def test_backward_euler_without_history_or_at_first_order():
    assert bdf_coefficients(1, 0.5) == (1.0, 1.0, 0.0)
    assert bdf_coefficients(2, None) == (1.0, 1.0, 0.0)


def test_constant_step_bdf2_is_the_textbook_formula():
    # y' ~ (3 y^{n+1} - 4 y^n + y^{n-1}) / (2 dt)
    np.testing.assert_allclose(bdf_coefficients(2, 1.0), (1.5, 2.0, 0.5), rtol=1e-15)


@pytest.mark.parametrize("ratio", [0.5, 1.0, 2.0, 2.4])
def test_variable_step_bdf2_is_exact_for_quadratics(ratio):
    """(c1 y(t_n + dt) - c2 y(t_n) + c3 y(t_n - dt/w)) / dt = y'(t_n + dt) for any quadratic y."""
    c1, c2, c3 = bdf_coefficients(2, ratio)
    assert abs(c1 - c2 + c3) < 1e-15  # a constant has no derivative
    t_n, dt = 0.3, 0.01

    def y(t):
        return 2.0 - 3.0 * t + 7.0 * t * t

    derivative = (c1 * y(t_n + dt) - c2 * y(t_n) + c3 * y(t_n - dt / ratio)) / dt
    np.testing.assert_allclose(derivative, -3.0 + 14.0 * (t_n + dt), rtol=1e-10)


def march(ladder):
    """The steps the ladder gives from t = 0 to the end, as the controller takes them."""
    t, previous, steps, starts = 0.0, None, [], []
    while t < ladder.end_time * (1 - 1e-12):
        dt = ladder.next(t, previous)
        starts.append(t)
        steps.append(dt)
        t += dt
        previous = dt
    return np.array(starts), np.array(steps), t


LADDER = StepLadder(max_time_step=1e-5, initial_fraction=1.0 / 64.0, ramp_fraction=0.25, end_time=1.0037e-3)


def test_first_step_is_the_initial_fraction():
    assert LADDER.rungs == 6
    assert LADDER.next(0.0, None) == 1e-5 / 64


def test_the_ladder_climbs_by_doubling_within_the_ramp_to_the_largest_step():
    starts, steps, end = march(LADDER)
    body = steps[:-1]  # the last step is clipped to the end time
    # Every step is dt_max / 2^k: a handful of distinct steps, so of LU factors.
    k = np.log2(1e-5 / body)
    np.testing.assert_allclose(k, np.round(k), atol=1e-12)
    assert set(np.round(k).astype(int)) == set(range(7))
    # Never more than doubling (BDF2 is zero-stable up to 1 + sqrt 2).
    assert np.all(steps[1:] <= 2.0 * steps[:-1] * (1 + 1e-15))
    assert np.all(np.diff(body) >= 0.0)  # and never shrinking before the end
    # At most ramp_fraction t once past the first rung (a ~ sqrt(t): early steps follow the elapsed time).
    assert np.all(body <= np.maximum(0.25 * starts[:-1], 1e-5 / 64) * (1 + 1e-12))
    # And the largest such step: below dt_max, doubling it would break the ramp or the doubling rule.
    for k in np.flatnonzero(body < 1e-5)[1:]:
        assert 2 * body[k] > 0.25 * starts[k] or body[k] == 2 * body[k - 1], (k, starts[k], body[k])
    assert body.max() == 1e-5
    np.testing.assert_allclose(end, 1.0037e-3, rtol=1e-14)


def test_the_last_step_lands_on_the_end_time():
    ladder = StepLadder(1e-5, 1.0, 0.25, end_time=1.0e-3)
    # Well inside: the full step; 0.3 dt_max before the end: exactly the rest.
    assert ladder.next(0.5e-3, 1e-5) == 1e-5
    np.testing.assert_allclose(ladder.next(1.0e-3 - 3e-6, 1e-5), 3e-6, rtol=1e-9)
    # A hair more than one step left: take it all rather than leave a 1e-8 dt sliver (a tiny step
    # would need its own LU factor and a BDF2 step ratio near 1e8).
    remaining = 1e-5 * (1 + 1e-8)
    assert ladder.next(1.0e-3 - remaining, 1e-5) == pytest.approx(remaining, rel=1e-12)


def test_no_ramp_without_an_initial_fraction():
    _, steps, _ = march(StepLadder(2e-4, 1.0, 0.25, end_time=1e-3))
    assert StepLadder(2e-4, 1.0, 0.25, 1e-3).rungs == 0
    np.testing.assert_allclose(steps, 2e-4, rtol=1e-12)
    assert len(steps) == 5 and math.isclose(sum(steps), 1e-3)
