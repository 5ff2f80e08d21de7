"""The paper's reduced impact models of the dense case (no FiPy): the numbers the field solver must meet.

* The main-text model, d(delta~)/dt~ = 1 - (2/5) delta~^(5/2) with delta~ = delta / (V t_m) and
  t~ = t / t_m, and its exact constants (:data:`MAX_PENETRATION`, :data:`STOP_TIME`, :data:`MAX_DECELERATION`).
* The Methods' refined model: the full contact radius a = D f(delta/D) and A(beta), integrated with the
  contact function cubed, as Newton's law gives it; the Methods print it to the first power, which
  misses the main-text limit (README, "The reduced models", and the examples below).

SI units (radians for angles) unless a function's name says ``dimensionless``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .contact import (
    bearing_capacity_factor,
    contact_function,
    dilatant_friction_angle,
)

logger = logging.getLogger(__name__)

#: U/V at which the paper defines the stopping time t_end (Fig. 3 caption).
STOP_VELOCITY_FRACTION = 0.05

#: Critical-state friction angle beta0 used for the Methods' curves (25 degrees), rad.
PAPER_CRITICAL_FRICTION_ANGLE = math.radians(25.0)
#: Dilatancy constant alpha used for the Methods' curves.
PAPER_DILATANCY_CONSTANT = 2.5

# Tolerances for solve_ivp: the constants are checked to 1e-6 and better, so the
# integration error must sit well below that.
_RELATIVE_TOLERANCE = 1e-10
_ABSOLUTE_TOLERANCE = 1e-12
# Velocity fraction at which an open-ended integration is stopped: the remaining
# penetration is then ~1e-10 of the total (the velocity decays exponentially).
_REST_VELOCITY_FRACTION = 1e-10


# --------------------------------------------------------------------------
# Exact constants of the main-text model d(delta~)/dt~ = 1 - (2/5) delta~^(5/2)
# --------------------------------------------------------------------------

def _main_text_velocity(scaled_penetration: float) -> float:
    """U/V as a function of delta~ for the main-text model (its first integral)."""
    return 1.0 - 0.4 * max(scaled_penetration, 0.0) ** 2.5


def _compute_stop_time() -> float:
    """t_end / t_m by quadrature (what :data:`STOP_TIME` holds; the tests recompute it)."""
    from scipy.integrate import quad  # here, not at the top: importing scipy.integrate costs a run 0.3 s

    stop_penetration = (2.5 * (1.0 - STOP_VELOCITY_FRACTION)) ** 0.4
    # dt~ = d(delta~) / (d delta~/dt~): the integrand stays bounded (<= 20) on
    # the interval, so plain adaptive quadrature converges to round-off.
    value, error = quad(lambda x: 1.0 / _main_text_velocity(x), 0.0, stop_penetration,
                        epsabs=0.0, epsrel=1e-13, limit=200)
    return value


#: delta_max / (V t_m) = (5/2)^(2/5), the fixed point of the main-text ODE.
MAX_PENETRATION = 2.5 ** 0.4
#: delta~ where U/V = 0.05: 1 - (2/5) delta~^(5/2) = 0.05.
STOP_PENETRATION = (2.5 * (1.0 - STOP_VELOCITY_FRACTION)) ** 0.4
#: t_end / t_m, the time at which U/V = 0.05: the quadrature of dt~ = d delta~ / U~ (:func:`_compute_stop_time`),
#: written out so that importing the module needs no quadrature (a test holds the two equal to 1e-15).
STOP_TIME = 2.8561321699949187
#: delta~ at the deceleration maximum: u = delta~^(5/2) = 15/16.
MAX_DECELERATION_PENETRATION = (15.0 / 16.0) ** 0.4
#: gamma_max t_m / V = max of delta~^(3/2)(1 - (2/5) delta~^(5/2)) = (5/8)(15/16)^(3/5).
MAX_DECELERATION = (15.0 / 16.0) ** 0.6 * (1.0 - 0.4 * 15.0 / 16.0)


# --------------------------------------------------------------------------
# Data containers
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class ReducedTrajectory:
    """Trajectory of the impactor from a reduced model.

    Units are those of the function that made it: dimensionless (``t/t_m``,
    ``delta/(V t_m)``, ``U/V``, ``(d2 delta/dt2) t_m / V``) for the
    ``dimensionless`` / main-text solvers, SI otherwise.

    Attributes
    ----------
    time, penetration, velocity, acceleration:
        Samples on a uniform time grid; ``acceleration`` is negative while
        the sphere brakes.
    max_penetration:
        Largest penetration reached (the asymptotic rest depth when the
        integration ran until the sphere stopped).
    stop_time:
        Time at which ``U/V = 0.05`` (the paper's ``t_end``); NaN if that
        was not reached within the integrated interval.
    max_deceleration:
        Maximum of ``-acceleration``, located on the dense ODE output (not
        just on the sample grid).
    """

    time: np.ndarray
    penetration: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    max_penetration: float
    stop_time: float
    max_deceleration: float


@dataclass(frozen=True)
class RefinedTrajectory(ReducedTrajectory):
    """SI trajectory of the refined model plus the parameters it was built on.

    Attributes
    ----------
    impact_parameter:
        lambda built on the critical-state bearing factor ``A0`` (Methods).
    bearing_factor:
        ``A(beta)`` with ``tan(beta) = tan(beta0) + alpha dphi``.
    critical_bearing_factor:
        ``A0 = A(beta0)``.
    collision_time:
        ``t_m = (D/V)(lambda dphi)^(-2/5)`` with that lambda, s.
    """

    impact_parameter: float
    bearing_factor: float
    critical_bearing_factor: float
    collision_time: float


@dataclass(frozen=True)
class MainTextPredictions:
    """Dimensional predictions of the main-text model (SI units).

    Attributes
    ----------
    max_penetration:
        ``delta_max = (5/2)^(2/5) V t_m``, m.
    stop_time:
        ``t_end = STOP_TIME * t_m`` (U/V = 0.05), s.
    max_deceleration:
        ``gamma_max = MAX_DECELERATION * V / t_m``, m/s^2.
    collision_time:
        ``t_m``, s.
    impact_parameter:
        ``lambda``, dimensionless.
    """

    max_penetration: float
    stop_time: float
    max_deceleration: float
    collision_time: float
    impact_parameter: float


# --------------------------------------------------------------------------
# Scales
# --------------------------------------------------------------------------

def _require_positive(**values: float) -> None:
    for name, value in values.items():
        if not (value > 0.0 and math.isfinite(value)):
            raise ValueError(f"{name} must be positive and finite, got {value!r}")


def impact_parameter(diameter: float, speed: float, impactor_density: float,
                     permeability: float, viscosity: float,
                     bearing_dilatancy_product: float) -> float:
    """The paper's impact parameter lambda = 6 A alpha eta D / (rho_s kappa V).

    Parameters
    ----------
    diameter:
        Sphere diameter D, m.
    speed:
        Impact speed V, m/s.
    impactor_density:
        Sphere density rho_s, kg/m^3.
    permeability:
        Bed permeability kappa, m^2.
    viscosity:
        Fluid viscosity eta, Pa s.
    bearing_dilatancy_product:
        ``A * alpha`` (the paper fits ~30 for glass beads in water).

    Returns
    -------
    float
        lambda, dimensionless; ``lambda * dphi`` is the ratio of the
        pore-pressure force to the sphere's inertia that sets ``t_m``.
    """
    _require_positive(diameter=diameter, speed=speed, impactor_density=impactor_density,
                      permeability=permeability, viscosity=viscosity,
                      bearing_dilatancy_product=bearing_dilatancy_product)
    return (6.0 * bearing_dilatancy_product * viscosity * diameter
            / (impactor_density * permeability * speed))


def collision_time(diameter: float, speed: float, lam: float, packing_excess: float) -> float:
    """Collision time t_m = (D/V) (lambda dphi)^(-2/5), s.

    Parameters
    ----------
    diameter:
        Sphere diameter D, m.
    speed:
        Impact speed V, m/s.
    lam:
        Impact parameter lambda (see :func:`impact_parameter`).
    packing_excess:
        ``dphi = phi0 - phi_c``; must be positive (dense bed), the only case
        where the pore pressure brakes the sphere.
    """
    _require_positive(diameter=diameter, speed=speed, lam=lam, packing_excess=packing_excess)
    return diameter / speed * (lam * packing_excess) ** -0.4


def main_text_predictions(diameter: float, speed: float, impactor_density: float,
                          permeability: float, viscosity: float,
                          bearing_dilatancy_product: float,
                          packing_excess: float) -> MainTextPredictions:
    """Maximum penetration, stop time and peak deceleration of the main-text model.

    Parameters are those of :func:`impact_parameter` plus ``packing_excess``
    (``dphi = phi0 - phi_c > 0``).

    Returns
    -------
    MainTextPredictions
        ``delta_max = 1.442700 V t_m``, ``t_end = 2.856132 t_m``,
        ``gamma_max = 0.601261 V / t_m`` (SI), with ``t_m`` and ``lambda``.

    Examples
    --------
    The paper's dense case with the fitted A alpha = 30 (``porefluid info scenarios/dense_water.toml``):

    >>> p = main_text_predictions(0.0252, 2.35, 2520.0, 3.0e-11, 1.0e-3, 30.0, 0.604 - 0.585)
    >>> print(f"lambda dphi = {p.impact_parameter * 0.019:.1f}: {p.max_penetration * 1e3:.4f} mm, "
    ...       f"{p.stop_time * 1e3:.4f} ms, {p.max_deceleration / 9.81:.2f} g")
    lambda dphi = 485.1: 3.0637 mm, 2.5809 ms, 159.39 g
    """
    lam = impact_parameter(diameter, speed, impactor_density, permeability, viscosity,
                           bearing_dilatancy_product)
    time_scale = collision_time(diameter, speed, lam, packing_excess)
    return MainTextPredictions(
        max_penetration=MAX_PENETRATION * speed * time_scale,
        stop_time=STOP_TIME * time_scale,
        max_deceleration=MAX_DECELERATION * speed / time_scale,
        collision_time=time_scale,
        impact_parameter=lam,
    )


# --------------------------------------------------------------------------
# Integration helpers
# --------------------------------------------------------------------------

def _locate_max_deceleration(solution, times: np.ndarray,
                             deceleration_of_time: Callable[[float], float]) -> float:
    """Maximise the deceleration on the dense output around the best sample.

    The sample grid alone would bias the maximum by O(dt^2); a bounded scalar
    search between the neighbouring samples removes that.
    """
    sampled = np.array([deceleration_of_time(t) for t in times])
    index = int(np.argmax(sampled))
    lower = times[max(index - 1, 0)]
    upper = times[min(index + 1, len(times) - 1)]
    if upper <= lower:
        return float(sampled[index])
    from scipy.optimize import minimize_scalar

    result = minimize_scalar(lambda t: -deceleration_of_time(t), bounds=(lower, upper),
                             method="bounded",
                             options={"xatol": 1e-12 * max(upper, 1.0), "maxiter": 500})
    return float(max(-result.fun, sampled[index]))


def _event_time(solution, index: int) -> float:
    events = solution.t_events[index]
    return float(events[0]) if len(events) else float("nan")


# --------------------------------------------------------------------------
# Main-text model
# --------------------------------------------------------------------------

def solve_main_text_model(end_time: float = 20.0, n_points: int = 2001) -> ReducedTrajectory:
    """Integrate the main-text ODE d(delta~)/dt~ = 1 - (2/5) delta~^(5/2), delta~(0) = 0.

    Parameters
    ----------
    end_time:
        Final dimensionless time ``t/t_m``. The penetration approaches its
        fixed point exponentially at rate ``(5/2)^(3/5) = 1.73``, so the
        default 20 is at rest to round-off.
    n_points:
        Number of uniform output samples on ``[0, end_time]``.

    Returns
    -------
    ReducedTrajectory
        Dimensionless: ``t/t_m``, ``delta/(V t_m)``, ``U/V``,
        ``(d2 delta/dt2) t_m / V``, with the maximum penetration, the time at
        which ``U/V = 0.05`` (NaN if after ``end_time``) and the peak
        deceleration located on the dense output.

    Examples
    --------
    The exact constants, (5/2)^(2/5), the quadrature of d(delta~) / U~ up to U~ = 0.05 and
    (5/8)(15/16)^(3/5), and the integration agree:

    >>> print(f"{MAX_PENETRATION:.6f} {STOP_TIME:.6f} {MAX_DECELERATION:.6f}")
    1.442700 2.856132 0.601261
    >>> t = solve_main_text_model()
    >>> print(f"{t.max_penetration:.6f} {t.stop_time:.6f} {t.max_deceleration:.6f}")
    1.442700 2.856132 0.601261
    """
    _require_positive(end_time=end_time)
    if n_points < 2:
        raise ValueError(f"n_points must be at least 2, got {n_points!r}")

    def right_hand_side(time, state):
        return [_main_text_velocity(state[0])]

    def stop_event(time, state):
        return _main_text_velocity(state[0]) - STOP_VELOCITY_FRACTION

    stop_event.direction = -1.0

    from scipy.integrate import solve_ivp

    solution = solve_ivp(right_hand_side, (0.0, end_time), [0.0], method="DOP853",
                         rtol=_RELATIVE_TOLERANCE, atol=_ABSOLUTE_TOLERANCE,
                         dense_output=True, events=[stop_event])
    if not solution.success:
        raise RuntimeError(f"main-text ODE integration failed: {solution.message}")
    logger.debug("main-text model: %d right-hand-side evaluations", solution.nfev)

    time = np.linspace(0.0, end_time, n_points)
    penetration = solution.sol(time)[0]
    velocity = 1.0 - 0.4 * np.clip(penetration, 0.0, None) ** 2.5
    # Differentiating the first integral: d2 delta~/dt~2 = -delta~^(3/2) U~ (Newton's law).
    acceleration = -np.clip(penetration, 0.0, None) ** 1.5 * velocity

    def deceleration_of_time(t: float) -> float:
        x = max(float(solution.sol(t)[0]), 0.0)
        return x ** 1.5 * _main_text_velocity(x)

    return ReducedTrajectory(
        time=time,
        penetration=penetration,
        velocity=velocity,
        acceleration=acceleration,
        max_penetration=float(np.max(penetration)),
        stop_time=_event_time(solution, 0),
        max_deceleration=_locate_max_deceleration(solution, time, deceleration_of_time),
    )


# --------------------------------------------------------------------------
# Refined model (Methods)
# --------------------------------------------------------------------------

def _default_refined_horizon(scaled_impact_parameter: float, bearing_ratio: float) -> float:
    """A time t~ by which the refined model has certainly come to rest.

    The velocity decays exponentially at the rate
    ``(A/A0) (lambda dphi)^(3/5) f^3`` (in t~), bounded below by its
    deep-penetration value with ``f = 1/2`` and, at small penetration, by the
    main-text rate; the horizon covers ~50 e-foldings of the slower one. The
    integration itself stops at a terminal event long before.
    """
    deep_rate = bearing_ratio * scaled_impact_parameter ** 0.6 / 8.0
    shallow_rate = bearing_ratio ** 0.4 * 2.5 ** 0.6
    return 10.0 + 50.0 / min(deep_rate, shallow_rate)


def solve_refined_model_dimensionless(scaled_impact_parameter: float,
                                      bearing_ratio: float = 1.0,
                                      end_time: float | None = None,
                                      n_points: int = 2001,
                                      contact_function_power: float = 3.0
                                      ) -> ReducedTrajectory:
    """Integrate the refined model in the paper's scaled variables.

    Solves Newton's law
    ``d2(delta~)/dt~2 = -(A/A0) (lambda dphi)^(3/5) (d delta~/dt~) f[(lambda dphi)^(-2/5) delta~]^p``
    with ``delta~(0) = 0``, ``d(delta~)/dt~(0) = 1``, where
    ``delta~ = delta (lambda dphi)^(2/5) / D`` and ``t~ = V t (lambda dphi)^(2/5) / D``.

    Parameters
    ----------
    scaled_impact_parameter:
        ``lambda dphi`` with lambda built on ``A0``.
    bearing_ratio:
        ``A / A0``.
    end_time:
        Final scaled time; ``None`` integrates until the sphere is at rest
        (``U/V`` below 1e-10), so that ``max_penetration`` is the rest depth.
    n_points:
        Number of uniform output samples.
    contact_function_power:
        Exponent ``p`` of ``f``. ``3`` (default) is what Newton's law with
        ``a = D f`` gives (area ``a^2`` times the pressure's length ``a``).
        ``1`` reproduces the equation as printed in the Methods; it exists only
        so that the tests can show it misses the main-text limit.

    Returns
    -------
    ReducedTrajectory
        Scaled time, penetration, velocity ``U/V`` and acceleration
        ``(d2 delta/dt2) D / (V^2 (lambda dphi)^(2/5))``.

    Examples
    --------
    Towards small penetration (lambda dphi large) the cubed equation tends to the main text's
    1.442700, by the expected (3/7) delta_max/D (0.25 % at lambda dphi = 1e6, where
    delta_max/D = 0.0058); the printed one does not, its rest depth falling as
    (3/2)^(2/3) (lambda dphi)^(-4/15).  At the paper's dense case (485.1) they differ six-fold:

    >>> for scaled in (1e6, 1e8, 485.1):
    ...     cubed = solve_refined_model_dimensionless(scaled).max_penetration
    ...     printed = solve_refined_model_dimensionless(scaled, contact_function_power=1.0).max_penetration
    ...     print(f"{scaled:g}: cubed {cubed:.6f}, printed {printed:.6f}")
    1e+06: cubed 1.446271, printed 0.032916
    1e+08: cubed 1.443263, printed 0.009640
    485.1: cubed 1.528503, printed 0.252951
    """
    _require_positive(scaled_impact_parameter=scaled_impact_parameter,
                      bearing_ratio=bearing_ratio)
    if n_points < 2:
        raise ValueError(f"n_points must be at least 2, got {n_points!r}")
    # s = (lambda dphi)^(-2/5) converts delta~ into delta/D, the argument of f.
    length_ratio = scaled_impact_parameter ** -0.4
    # Prefactor (A/A0)(lambda dphi)^(3/5) of the braking term.
    braking = bearing_ratio * scaled_impact_parameter ** 0.6

    def acceleration_of_state(penetration: float, velocity: float) -> float:
        contact = contact_function(penetration * length_ratio)
        return -braking * velocity * contact ** contact_function_power

    def right_hand_side(time, state):
        return [state[1], acceleration_of_state(state[0], state[1])]

    def stop_event(time, state):
        return state[1] - STOP_VELOCITY_FRACTION

    stop_event.direction = -1.0

    def rest_event(time, state):
        return state[1] - _REST_VELOCITY_FRACTION

    rest_event.terminal = True
    rest_event.direction = -1.0

    if end_time is None:
        horizon = _default_refined_horizon(scaled_impact_parameter, bearing_ratio)
        events = [stop_event, rest_event]
    else:
        _require_positive(end_time=end_time)
        horizon = end_time
        events = [stop_event]

    from scipy.integrate import solve_ivp

    solution = solve_ivp(right_hand_side, (0.0, horizon), [0.0, 1.0], method="DOP853",
                         rtol=_RELATIVE_TOLERANCE, atol=_ABSOLUTE_TOLERANCE,
                         dense_output=True, events=events)
    if not solution.success:
        raise RuntimeError(f"refined-model integration failed: {solution.message}")
    final_time = float(solution.t[-1])
    if end_time is None and solution.status != 1:
        logger.warning("refined model not at rest by t~ = %g (U/V = %g)",
                       final_time, solution.y[1, -1])
    logger.debug("refined model (lambda dphi = %g, A/A0 = %g, p = %g): %d evaluations, t~ end %g",
                 scaled_impact_parameter, bearing_ratio, contact_function_power,
                 solution.nfev, final_time)

    time = np.linspace(0.0, final_time, n_points)
    penetration, velocity = solution.sol(time)
    contact = contact_function(penetration * length_ratio)
    acceleration = -braking * velocity * contact ** contact_function_power

    def deceleration_of_time(t: float) -> float:
        x, u = solution.sol(t)
        return -acceleration_of_state(float(x), float(u))

    return ReducedTrajectory(
        time=time,
        penetration=penetration,
        velocity=velocity,
        acceleration=acceleration,
        # The penetration grows monotonically while U > 0, so its maximum is
        # the last state (the rest depth when the integration ran to rest).
        max_penetration=float(max(np.max(penetration), solution.y[0, -1])),
        stop_time=_event_time(solution, 0),
        max_deceleration=_locate_max_deceleration(solution, time, deceleration_of_time),
    )


def solve_refined_model(diameter: float, speed: float, impactor_density: float,
                        permeability: float, viscosity: float,
                        dilatancy_constant: float, critical_friction_angle: float,
                        packing_excess: float,
                        end_time: float | None = None,
                        n_points: int = 2001) -> RefinedTrajectory:
    """The Methods' refined impact model, in SI units.

    Integrates ``rho_s (pi D^3/6) d2(delta)/dt2 = -pi a^2 A (eta/kappa) alpha dphi U a``
    with ``a = D f(delta/D)`` and ``A = A(beta)``,
    ``tan(beta) = tan(beta0) + alpha dphi``, in the scaled, cubed form of
    :func:`solve_refined_model_dimensionless` (README, "The reduced models").

    Parameters
    ----------
    diameter:
        Sphere diameter D, m.
    speed:
        Impact speed V, m/s.
    impactor_density:
        Sphere density rho_s, kg/m^3.
    permeability:
        Bed permeability kappa, m^2.
    viscosity:
        Fluid viscosity eta, Pa s.
    dilatancy_constant:
        alpha (paper: 2.5).
    critical_friction_angle:
        beta0 in radians (paper: 25 degrees).
    packing_excess:
        ``dphi = phi0 - phi_c > 0``.
    end_time:
        Final time in s; ``None`` integrates until the sphere is at rest.
    n_points:
        Number of uniform output samples.

    Returns
    -------
    RefinedTrajectory
        Time (s), penetration (m), velocity (m/s), acceleration (m/s^2),
        ``max_penetration`` (m), ``stop_time`` (s, U/V = 0.05),
        ``max_deceleration`` (m/s^2), plus lambda, ``A``, ``A0`` and ``t_m``.

    Examples
    --------
    The paper's dense case (Fig. 1) with beta0 = 25 degrees and alpha = 2.5: A alpha = 33.7
    at dphi = 0.019, close to the fitted 30, and a stop at ~155 g within ~3 mm:

    >>> r = solve_refined_model(0.0252, 2.35, 2520.0, 3.0e-11, 1.0e-3, PAPER_DILATANCY_CONSTANT,
    ...                         PAPER_CRITICAL_FRICTION_ANGLE, 0.604 - 0.585)
    >>> print(f"A alpha = {r.bearing_factor * PAPER_DILATANCY_CONSTANT:.2f}: {r.max_penetration * 1e3:.4f} mm, "
    ...       f"{r.stop_time * 1e3:.4f} ms, {r.max_deceleration / 9.81:.2f} g")
    A alpha = 33.70: 3.0893 mm, 2.6583 ms, 155.25 g
    """
    _require_positive(dilatancy_constant=dilatancy_constant,
                      critical_friction_angle=critical_friction_angle,
                      packing_excess=packing_excess)
    critical_bearing_factor = bearing_capacity_factor(critical_friction_angle)
    bearing_factor = bearing_capacity_factor(
        dilatant_friction_angle(critical_friction_angle, dilatancy_constant, packing_excess))
    # lambda is built on A0, as in the Methods; the packing dependence of A
    # enters only through A/A0.
    lam = impact_parameter(diameter, speed, impactor_density, permeability, viscosity,
                           critical_bearing_factor * dilatancy_constant)
    time_scale = collision_time(diameter, speed, lam, packing_excess)
    length_scale = speed * time_scale
    scaled_end_time = None if end_time is None else end_time / time_scale

    scaled = solve_refined_model_dimensionless(lam * packing_excess,
                                               bearing_factor / critical_bearing_factor,
                                               end_time=scaled_end_time, n_points=n_points)
    acceleration_scale = speed / time_scale
    return RefinedTrajectory(
        time=scaled.time * time_scale,
        penetration=scaled.penetration * length_scale,
        velocity=scaled.velocity * speed,
        acceleration=scaled.acceleration * acceleration_scale,
        max_penetration=scaled.max_penetration * length_scale,
        stop_time=scaled.stop_time * time_scale,
        max_deceleration=scaled.max_deceleration * acceleration_scale,
        impact_parameter=lam,
        bearing_factor=bearing_factor,
        critical_bearing_factor=critical_bearing_factor,
        collision_time=time_scale,
    )
