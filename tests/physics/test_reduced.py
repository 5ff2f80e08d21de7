"""Checks of the paper's reduced impact models (porefluid.physics.reduced)."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq, minimize_scalar

from porefluid.physics import reduced
from porefluid.physics.constants import STANDARD_GRAVITY
from porefluid.physics.contact import (
    bearing_capacity_factor,
    contact_function,
    dilatant_friction_angle,
)

# The paper's dense case (Fig. 1): 25.2 mm glass sphere at 2.35 m/s on 170 um
# beads in water, phi0 = 0.604, phi_c = 0.585.
DENSE_CASE = dict(diameter=25.2e-3, speed=2.35, impactor_density=2520.0,
                  permeability=3.0e-11, viscosity=1.0e-3)
DENSE_PACKING_EXCESS = 0.604 - 0.585
FITTED_BEARING_DILATANCY_PRODUCT = 30.0  # A alpha, main text


# --------------------------------------------------------------------------
# Exact constants of the main-text model
# --------------------------------------------------------------------------

def test_constants_match_the_paper_values():
    np.testing.assert_allclose(reduced.MAX_PENETRATION, 1.442700, rtol=1e-6)
    np.testing.assert_allclose(reduced.STOP_TIME, 2.85613, rtol=1e-5)
    np.testing.assert_allclose(reduced.MAX_DECELERATION, 0.601261, rtol=1e-5)


def test_the_written_stop_time_is_the_modules_quadrature():
    np.testing.assert_allclose(reduced.STOP_TIME, reduced._compute_stop_time(), rtol=1e-15)


def test_constants_against_brute_force():
    # Fixed point of 1 - (2/5) x^(5/2), found by root finding.
    fixed_point = brentq(lambda x: 1.0 - 0.4 * x ** 2.5, 0.5, 2.0, xtol=1e-15)
    np.testing.assert_allclose(reduced.MAX_PENETRATION, fixed_point, rtol=1e-13)
    # Deceleration x^(3/2)(1 - (2/5) x^(5/2)) maximised numerically over x.
    result = minimize_scalar(lambda x: -(x ** 1.5) * (1.0 - 0.4 * x ** 2.5),
                             bounds=(0.1, 1.4), method="bounded", options={"xatol": 1e-12})
    np.testing.assert_allclose(reduced.MAX_DECELERATION, -result.fun, rtol=1e-12)
    np.testing.assert_allclose(reduced.MAX_DECELERATION_PENETRATION, result.x, rtol=1e-7)
    # Stop time by the substitution x = x_stop * w^2, which moves the quadrature
    # to different nodes than the module's.
    x_stop = reduced.STOP_PENETRATION
    np.testing.assert_allclose(1.0 - 0.4 * x_stop ** 2.5, 0.05, rtol=1e-14)
    value, _ = quad(lambda w: 2.0 * x_stop * w / (1.0 - 0.4 * (x_stop * w * w) ** 2.5),
                    0.0, 1.0, epsabs=0.0, epsrel=1e-13)
    np.testing.assert_allclose(reduced.STOP_TIME, value, rtol=1e-12)


# --------------------------------------------------------------------------
# Main-text ODE solution
# --------------------------------------------------------------------------

def test_main_text_ode_reproduces_the_constants():
    trajectory = reduced.solve_main_text_model()
    np.testing.assert_allclose(trajectory.max_penetration, reduced.MAX_PENETRATION, rtol=1e-9)
    np.testing.assert_allclose(trajectory.stop_time, reduced.STOP_TIME, rtol=1e-8)
    np.testing.assert_allclose(trajectory.max_deceleration, reduced.MAX_DECELERATION, rtol=1e-9)
    np.testing.assert_allclose(-trajectory.acceleration.min(), reduced.MAX_DECELERATION,
                               rtol=1e-4)


def test_main_text_trajectory_is_consistent():
    trajectory = reduced.solve_main_text_model(end_time=10.0, n_points=20001)
    assert trajectory.time[0] == 0.0 and trajectory.penetration[0] == 0.0
    np.testing.assert_allclose(trajectory.velocity[0], 1.0, rtol=1e-14)
    # Velocity and acceleration are the time derivatives of the samples.
    step = trajectory.time[1] - trajectory.time[0]
    np.testing.assert_allclose(np.gradient(trajectory.penetration, step, edge_order=2),
                               trajectory.velocity, atol=1e-6)
    # U~ = 1 - (2/5) t~^(5/2) + ... is not smooth at t~ = 0, so finite
    # differences of it are only checked away from the first samples.
    np.testing.assert_allclose(np.gradient(trajectory.velocity, step, edge_order=2)[5:],
                               trajectory.acceleration[5:], atol=1e-6)
    # Newton's law (not integrated once): U~'' = -delta~^(3/2) U~.
    np.testing.assert_allclose(trajectory.acceleration,
                               -trajectory.penetration ** 1.5 * trajectory.velocity, atol=1e-14)
    # The time to reach half the maximum penetration, by quadrature.
    half = 0.5 * reduced.MAX_PENETRATION
    expected, _ = quad(lambda x: 1.0 / (1.0 - 0.4 * x ** 2.5), 0.0, half, epsrel=1e-13)
    np.testing.assert_allclose(np.interp(half, trajectory.penetration, trajectory.time),
                               expected, atol=1e-6)


def test_main_text_stop_time_is_nan_when_not_reached():
    trajectory = reduced.solve_main_text_model(end_time=2.0, n_points=101)
    assert math.isnan(trajectory.stop_time)


def test_trajectory_is_frozen():
    trajectory = reduced.solve_main_text_model(end_time=1.0, n_points=11)
    with pytest.raises(AttributeError):
        trajectory.max_penetration = 0.0


# --------------------------------------------------------------------------
# Dimensional predictions
# --------------------------------------------------------------------------

def test_dense_case_predictions():
    predictions = reduced.main_text_predictions(
        **DENSE_CASE, bearing_dilatancy_product=FITTED_BEARING_DILATANCY_PRODUCT,
        packing_excess=DENSE_PACKING_EXCESS)
    # By hand: lambda = 6*30*1e-3*0.0252 / (2520*3e-11*2.35) = 25531.9,
    # lambda dphi = 485.106, t_m = (0.0252/2.35) * 485.106^(-0.4).
    lam = 6.0 * 30.0 * 1e-3 * 0.0252 / (2520.0 * 3.0e-11 * 2.35)
    time_scale = 0.0252 / 2.35 * (lam * 0.019) ** -0.4
    np.testing.assert_allclose(predictions.impact_parameter, 25531.91489, rtol=1e-9)
    np.testing.assert_allclose(predictions.impact_parameter, lam, rtol=1e-14)
    np.testing.assert_allclose(predictions.collision_time, time_scale, rtol=1e-14)
    np.testing.assert_allclose(predictions.collision_time, 0.9036e-3, rtol=1e-4)
    np.testing.assert_allclose(predictions.max_penetration, 3.0637e-3, rtol=1e-4)
    np.testing.assert_allclose(predictions.stop_time, 2.5809e-3, rtol=1e-4)
    np.testing.assert_allclose(predictions.max_deceleration / STANDARD_GRAVITY, 159.39,
                               rtol=1e-4)
    # The paper's statement: about 150 g within a few milliseconds.
    assert 150.0 < predictions.max_deceleration / STANDARD_GRAVITY < 165.0


def test_scaling_exponents_versus_lambda_dphi():
    # Vary lambda dphi at fixed D and V (through dphi and kappa), so that the
    # prefactors D and D/V are fixed and only the power law remains.
    scaled, penetrations, stop_times, decelerations = [], [], [], []
    for packing_excess in (0.002, 0.005, 0.01, 0.02, 0.04):
        for permeability in (3e-12, 3e-11, 3e-10):
            case = dict(DENSE_CASE, permeability=permeability)
            p = reduced.main_text_predictions(**case, bearing_dilatancy_product=30.0,
                                              packing_excess=packing_excess)
            scaled.append(p.impact_parameter * packing_excess)
            penetrations.append(p.max_penetration)
            stop_times.append(p.stop_time)
            decelerations.append(p.max_deceleration)
    log_scaled = np.log(scaled)
    slopes = [np.polyfit(log_scaled, np.log(values), 1)[0]
              for values in (penetrations, stop_times, decelerations)]
    np.testing.assert_allclose(slopes, [-0.4, -0.4, 0.4], atol=1e-10)


@pytest.mark.parametrize("bad", [dict(packing_excess=0.0), dict(packing_excess=-0.02),
                                 dict(viscosity=-1e-3), dict(permeability=0.0)])
def test_invalid_inputs_are_rejected(bad):
    arguments = dict(DENSE_CASE, bearing_dilatancy_product=30.0,
                     packing_excess=DENSE_PACKING_EXCESS)
    arguments.update(bad)
    with pytest.raises(ValueError):
        reduced.main_text_predictions(**arguments)


# --------------------------------------------------------------------------
# Refined model
# --------------------------------------------------------------------------

def _cubed_contact_integral(x: float) -> float:
    """G(x) = integral_0^x f(y)^3 dy, f(y) = 1/2 beyond y = 1/2."""
    if x <= 0.5:
        return quad(lambda y: (y - y * y) ** 1.5, 0.0, x, epsabs=0.0, epsrel=1e-13)[0]
    return _cubed_contact_integral(0.5) + (x - 0.5) / 8.0


@pytest.mark.parametrize("scaled_impact_parameter, bearing_ratio",
                         [(10.0, 1.0), (485.1, 1.264), (1e4, 1.0)])
def test_refined_model_matches_its_first_integral(scaled_impact_parameter, bearing_ratio):
    # Newton's law integrates once: U~ = 1 - (A/A0) (lambda dphi) G(s delta~),
    # s = (lambda dphi)^(-2/5).  (lambda dphi = 10 takes the sphere past
    # delta = D/2, where f saturates.)
    s = scaled_impact_parameter ** -0.4
    coefficient = bearing_ratio * scaled_impact_parameter

    def velocity_of_penetration(x):
        return 1.0 - coefficient * _cubed_contact_integral(s * x)

    trajectory = reduced.solve_refined_model_dimensionless(scaled_impact_parameter,
                                                           bearing_ratio, n_points=401)
    expected = [velocity_of_penetration(x) for x in trajectory.penetration[::10]]
    np.testing.assert_allclose(trajectory.velocity[::10], expected, atol=1e-8)

    rest = brentq(velocity_of_penetration, 0.0, 20.0 / s, xtol=1e-14)
    np.testing.assert_allclose(trajectory.max_penetration, rest, rtol=1e-8)
    stop = brentq(lambda x: velocity_of_penetration(x) - 0.05, 0.0, rest, xtol=1e-14)
    stop_time, _ = quad(lambda x: 1.0 / velocity_of_penetration(x), 0.0, stop,
                        epsabs=0.0, epsrel=1e-11, limit=200)
    np.testing.assert_allclose(trajectory.stop_time, stop_time, rtol=1e-7)
    if scaled_impact_parameter == 10.0:
        assert trajectory.max_penetration * s > 0.5


def test_refined_model_against_direct_newton_law_in_si():
    # Integrate rho_s (pi D^3/6) delta'' = -pi a^2 A (eta/kappa) alpha dphi delta' a
    # in SI, without any of the paper's scalings, and compare.
    alpha = reduced.PAPER_DILATANCY_CONSTANT
    beta0 = reduced.PAPER_CRITICAL_FRICTION_ANGLE
    dphi = DENSE_PACKING_EXCESS
    D, V, rho, kappa, eta = (DENSE_CASE[k] for k in
                             ("diameter", "speed", "impactor_density", "permeability",
                              "viscosity"))
    A = bearing_capacity_factor(dilatant_friction_angle(beta0, alpha, dphi))
    mass = rho * math.pi * D ** 3 / 6.0

    def newton(t, y):
        a = D * contact_function(y[0] / D)
        return [y[1], -math.pi * a * a * A * (eta / kappa) * alpha * dphi * y[1] * a / mass]

    end = 8e-3
    direct = solve_ivp(newton, (0.0, end), [0.0, V], method="DOP853", rtol=1e-11,
                       atol=1e-15, dense_output=True)
    refined = reduced.solve_refined_model(**DENSE_CASE, dilatancy_constant=alpha,
                                          critical_friction_angle=beta0,
                                          packing_excess=dphi, end_time=end, n_points=801)
    penetration, velocity = direct.sol(refined.time)
    np.testing.assert_allclose(refined.penetration, penetration, rtol=1e-8, atol=1e-13)
    np.testing.assert_allclose(refined.velocity, velocity, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(refined.bearing_factor, A, rtol=1e-14)
    np.testing.assert_allclose(refined.critical_bearing_factor,
                               bearing_capacity_factor(beta0), rtol=1e-14)
    # lambda is built on A0 (Methods), t_m on that lambda.
    np.testing.assert_allclose(
        refined.impact_parameter,
        6.0 * refined.critical_bearing_factor * alpha * eta * D / (rho * kappa * V), rtol=1e-14)


def _prandtl_bearing_factor(beta: float) -> float:
    """A(beta) = (1 + sin b)/(1 - sin b) exp(pi tan b) (Methods), written out independently of the package."""
    return (1.0 + math.sin(beta)) / (1.0 - math.sin(beta)) * math.exp(math.pi * math.tan(beta))


def _refined_figures_from_the_first_integral(diameter, speed, impactor_density, permeability, viscosity,
                                             alpha, beta0, dphi):
    """delta_max, t_end and gamma_max of the refined model without integrating an ODE.

    Newton's law integrates once (see test_refined_model_matches_its_first_integral):
    U~(x) = 1 - (A/A0)(lambda dphi) G(s x), s = (lambda dphi)^(-2/5), with lambda on A0.  Then
    delta_max solves U~ = 0, t_end = t_m * integral of dx / U~ up to U~ = 0.05, and the
    deceleration (A/A0)(lambda dphi)^(3/5) U~(x) f(s x)^3 is maximised over x."""
    a0, a = _prandtl_bearing_factor(beta0), _prandtl_bearing_factor(math.atan(math.tan(beta0) + alpha * dphi))
    lam = 6.0 * a0 * alpha * viscosity * diameter / (impactor_density * permeability * speed)
    t_m = diameter / speed * (lam * dphi) ** -0.4
    s, ratio = (lam * dphi) ** -0.4, a / a0

    def velocity(x):
        return 1.0 - ratio * lam * dphi * _cubed_contact_integral(s * x)

    rest = brentq(velocity, 0.0, 20.0 / s, xtol=1e-14)
    assert s * rest < 0.5  # f(y) = sqrt(y - y^2) throughout (the equator stays above the surface)
    stop = brentq(lambda x: velocity(x) - 0.05, 0.0, rest, xtol=1e-14)
    stop_time, _ = quad(lambda x: 1.0 / velocity(x), 0.0, stop, epsabs=0.0, epsrel=1e-11, limit=200)
    peak = minimize_scalar(lambda x: -ratio * (lam * dphi) ** 0.6 * velocity(x) * (s * x - (s * x) ** 2) ** 1.5,
                           bounds=(0.0, rest), method="bounded", options={"xatol": 1e-12})
    return {"alpha_A": alpha * a, "max_penetration": rest * speed * t_m, "stop_time": stop_time * t_m,
            "max_deceleration": -peak.fun * speed / t_m}


def test_refined_dense_case_is_close_to_main_text():
    # With the paper's beta0 = 25 deg and alpha = 2.5, A alpha = 33.7 at dphi = 0.019, close to the
    # fitted 30; the refined model stops the ball at ~155 g within ~3 mm, as the main text does.
    refined = reduced.solve_refined_model(
        **DENSE_CASE, dilatancy_constant=reduced.PAPER_DILATANCY_CONSTANT,
        critical_friction_angle=reduced.PAPER_CRITICAL_FRICTION_ANGLE,
        packing_excess=DENSE_PACKING_EXCESS)
    figures = _refined_figures_from_the_first_integral(
        *(DENSE_CASE[k] for k in ("diameter", "speed", "impactor_density", "permeability", "viscosity")),
        reduced.PAPER_DILATANCY_CONSTANT, reduced.PAPER_CRITICAL_FRICTION_ANGLE, DENSE_PACKING_EXCESS)
    np.testing.assert_allclose(refined.bearing_factor * reduced.PAPER_DILATANCY_CONSTANT, figures["alpha_A"],
                               rtol=1e-12)
    np.testing.assert_allclose(refined.max_penetration, figures["max_penetration"], rtol=1e-8)
    np.testing.assert_allclose(refined.stop_time, figures["stop_time"], rtol=1e-7)
    np.testing.assert_allclose(refined.max_deceleration, figures["max_deceleration"], rtol=1e-7)
    # The figures quoted in the README and the docstrings are these, rounded.
    np.testing.assert_allclose(figures["alpha_A"], 33.70, rtol=1e-3)
    np.testing.assert_allclose(figures["max_penetration"], 3.0893e-3, rtol=1e-4)
    np.testing.assert_allclose(figures["max_deceleration"] / STANDARD_GRAVITY, 155.25, rtol=1e-4)
    np.testing.assert_allclose(figures["stop_time"], 2.6583e-3, rtol=1e-4)
    assert refined.velocity[-1] / DENSE_CASE["speed"] < 1e-9


@pytest.mark.parametrize("scaled_impact_parameter", [1e6, 1e7, 1e8])
def test_refined_model_tends_to_main_text_model(scaled_impact_parameter):
    trajectory = reduced.solve_refined_model_dimensionless(scaled_impact_parameter, 1.0)
    relative_depth = trajectory.max_penetration * scaled_impact_parameter ** -0.4
    assert relative_depth < 0.01
    difference = trajectory.max_penetration / reduced.MAX_PENETRATION - 1.0
    assert 0.0 < difference < 0.01
    # First correction: f^3 = x^(3/2)(1 - 3x/2 + ...) gives delta_max larger by (3/7) x.
    np.testing.assert_allclose(difference, 3.0 / 7.0 * relative_depth, rtol=0.05)
    np.testing.assert_allclose(trajectory.stop_time, reduced.STOP_TIME, rtol=0.01)
    np.testing.assert_allclose(trajectory.max_deceleration, reduced.MAX_DECELERATION, rtol=0.01)


def test_refined_si_tends_to_main_text_predictions():
    # A viscous fluid in a fine bed with a tiny dphi: lambda dphi ~ 7e6, so
    # delta_max/D ~ 0.003, and alpha dphi = 2.5e-5 makes A = A0 to 1e-4.
    case = dict(DENSE_CASE, viscosity=1.0, permeability=1.0e-15)
    alpha = reduced.PAPER_DILATANCY_CONSTANT
    beta0 = reduced.PAPER_CRITICAL_FRICTION_ANGLE
    dphi = 1.0e-5
    refined = reduced.solve_refined_model(**case, dilatancy_constant=alpha,
                                          critical_friction_angle=beta0, packing_excess=dphi)
    np.testing.assert_allclose(refined.bearing_factor / refined.critical_bearing_factor, 1.0,
                               atol=2e-4)
    main = reduced.main_text_predictions(**case,
                                         bearing_dilatancy_product=refined.bearing_factor * alpha,
                                         packing_excess=dphi)
    assert refined.max_penetration / case["diameter"] < 0.01
    np.testing.assert_allclose(refined.max_penetration, main.max_penetration, rtol=0.01)
    np.testing.assert_allclose(refined.stop_time, main.stop_time, rtol=0.01)
    np.testing.assert_allclose(refined.max_deceleration, main.max_deceleration, rtol=0.01)


def test_refined_si_small_penetration_uses_the_packing_dependent_bearing_factor():
    # With the paper's alpha dphi = 0.0475 (A/A0 = 1.264) but a small
    # penetration, the refined model equals the main text with lambda built on
    # A(beta), not on A0: the A/A0 factor carries exactly that.
    case = dict(DENSE_CASE, viscosity=1.0, permeability=1.0e-16)
    alpha = reduced.PAPER_DILATANCY_CONSTANT
    refined = reduced.solve_refined_model(
        **case, dilatancy_constant=alpha,
        critical_friction_angle=reduced.PAPER_CRITICAL_FRICTION_ANGLE,
        packing_excess=DENSE_PACKING_EXCESS)
    assert refined.max_penetration / case["diameter"] < 0.01
    with_a = reduced.main_text_predictions(
        **case, bearing_dilatancy_product=refined.bearing_factor * alpha,
        packing_excess=DENSE_PACKING_EXCESS)
    with_a0 = reduced.main_text_predictions(
        **case, bearing_dilatancy_product=refined.critical_bearing_factor * alpha,
        packing_excess=DENSE_PACKING_EXCESS)
    np.testing.assert_allclose(refined.max_penetration, with_a.max_penetration, rtol=0.005)
    np.testing.assert_allclose(refined.max_deceleration, with_a.max_deceleration, rtol=0.005)
    assert abs(refined.max_penetration / with_a0.max_penetration - 1.0) > 0.05


def test_printed_refined_equation_misses_the_main_text_limit():
    # The Methods print f to the first power. In the limit where the cubed
    # equation converges to the main text (above), the printed one does not:
    # its rest depth keeps shrinking like (3/2)^(2/3) (lambda dphi)^(-4/15).
    differences = []
    for scaled_impact_parameter in (1e6, 1e7, 1e8):
        printed = reduced.solve_refined_model_dimensionless(scaled_impact_parameter, 1.0,
                                                            contact_function_power=1.0)
        cubed = reduced.solve_refined_model_dimensionless(scaled_impact_parameter, 1.0)
        printed_difference = abs(printed.max_penetration / reduced.MAX_PENETRATION - 1.0)
        cubed_difference = abs(cubed.max_penetration / reduced.MAX_PENETRATION - 1.0)
        assert cubed_difference < 0.01 < 0.9 < printed_difference
        np.testing.assert_allclose(printed.max_penetration,
                                   1.5 ** (2.0 / 3.0) * scaled_impact_parameter ** (-4.0 / 15.0),
                                   rtol=0.01)
        differences.append(printed_difference)
    # Growing lambda dphi makes it worse, not better.
    assert differences[0] < differences[1] < differences[2]


def test_docstring_figures_are_computed():
    """The figures quoted in the module's docstrings are doctests: each is recomputed here."""
    failures, tried = doctest.testmod(reduced, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert tried >= 8 and failures == 0
