"""Calibrate the default model's constants once, for glass beads (``porefluid calibrate``).

Two fits, each of one constant, against data the model is not then tested on
in any other way:

* the inertial drag coefficient C_d, from the dry-impact law of Uehara et al.
  (PRL 90, 194301, 2003; Ambroso et al., PRE 71, 051305, 2005):
  d = (0.14/mu) (rho_b/rho_g)^(1/2) D^(2/3) H^(1/3), H = V^2/(2g) + d, with
  mu = tan(beta0), the glass beads' repose angle, over a set of spheres
  dropped on a dry bed (dphi = 0: no dilatancy, no pore pressure);
* the dilatancy constant alpha, from the paper's dense data: its Fig. 3
  conditions, the data being represented by the Methods' refined model with
  the paper's fit (beta0 = 25 degrees, alpha = 2.5), on which the measured
  trajectories collapse.

beta0 itself is not fitted: it is the beads' friction angle (25 degrees,
:data:`porefluid.physics.presets.GLASS_BEAD_FRICTION_ANGLE`), and neither is
the sheared zone (the depth and the surface reach of Terzaghi's failure zone
at beta0).  Each fit runs the full solver; the residuals are log ratios of
simulated to reference values.
"""

from __future__ import annotations

import functools
import logging
import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from ..physics.constants import STANDARD_GRAVITY
from ..physics.presets import GLASS_BEAD_FRICTION_ANGLE, PRESET_VALUES
from ..physics.reduced import STOP_VELOCITY_FRACTION, solve_refined_model
from ..scenario.loading import build_scenario
from ..scenario.schema import Scenario

logger = logging.getLogger(__name__)

UEHARA_PREFACTOR = 0.14


@dataclass(frozen=True)
class DryImpact:
    """A sphere dropped on a dry bed of glass beads (SI units)."""

    label: str
    diameter: float
    density: float
    speed: float


@dataclass(frozen=True)
class DenseImpact:
    """One of the paper's Fig. 3 conditions: a glass sphere on a dense suspension (SI units)."""

    label: str
    diameter: float
    speed: float
    permeability: float
    viscosity: float
    fluid_density: float
    critical_packing_fraction: float
    packing_excess: float


#: Spheres on dry glass beads within Uehara et al.'s ranges (D 1-5 cm, rho_b 0.7-8 g/cm^3, H to ~1 m).
DRY_IMPACTS = (
    DryImpact("steel 25.4 mm at 4.4 m/s", 0.0254, 7800.0, 4.4),
    DryImpact("steel 25.4 mm at 1 m/s", 0.0254, 7800.0, 1.0),
    DryImpact("glass 16.5 mm at 3 m/s", 0.0165, 2520.0, 3.0),
    DryImpact("glass 12.7 mm at 2 m/s", 0.0127, 2520.0, 2.0),
    DryImpact("wood 50.8 mm at 2 m/s", 0.0508, 700.0, 2.0),
)

#: Other spheres in those ranges, not used by the fit: the law's predictions (``porefluid calibrate --predictions``).
DRY_PREDICTIONS = (
    DryImpact("steel 12.7 mm at 3 m/s", 0.0127, 7800.0, 3.0),
    DryImpact("glass 25.4 mm at 1.5 m/s", 0.0254, 2520.0, 1.5),
    DryImpact("nylon 38.1 mm at 2.5 m/s", 0.0381, 1140.0, 2.5),
)

#: The paper's Fig. 3: 170 um beads in water (D = 25.2 mm at 1, 2.5, 5.3 m/s; D = 16.5 mm at 3.5 m/s)
#: and 500 um beads in the UCON mixture, over its range of dphi.
DENSE_IMPACTS = (
    DenseImpact("25.2 mm, 1 m/s, dphi 0.02", 0.0252, 1.0, 3.0e-11, 1.0e-3, 1000.0, 0.585, 0.020),
    DenseImpact("25.2 mm, 2.5 m/s, dphi 0.005", 0.0252, 2.5, 3.0e-11, 1.0e-3, 1000.0, 0.585, 0.005),
    DenseImpact("25.2 mm, 2.5 m/s, dphi 0.019", 0.0252, 2.5, 3.0e-11, 1.0e-3, 1000.0, 0.585, 0.019),
    DenseImpact("25.2 mm, 5.3 m/s, dphi 0.01", 0.0252, 5.3, 3.0e-11, 1.0e-3, 1000.0, 0.585, 0.010),
    DenseImpact("16.5 mm, 3.5 m/s, dphi 0.02", 0.0165, 3.5, 3.0e-11, 1.0e-3, 1000.0, 0.585, 0.020),
    DenseImpact("500 um UCON, 2.5 m/s, dphi 0.016", 0.0252, 2.5, 1.8e-10, 10.5e-3, 1010.0, 0.594, 0.016),
)

#: The dry bed: glass beads as Uehara's (0.25-0.35 mm), poured at their critical packing, in air.
DRY_BED = {"diameter": 300e-6, "density": 2500.0, "packing_fraction": 0.59, "critical_packing_fraction": 0.59}
#: The paper's fit of its dense data (Methods): the refined model with these constants.
PAPER_FIT = {"dilatancy_constant": 2.5, "friction_angle": 25.0}
#: The sphere of the dense conditions: glass (Methods).
DENSE_SPHERE_DENSITY = 2520.0
#: The grains of the dense conditions: glass beads.
DENSE_GRAIN_DENSITY = 2500.0


def uehara_depth(diameter: float, impactor_density: float, speed: float, bulk_density: float,
                 friction_coefficient: float) -> float:
    """Final depth d of the Uehara law, solved for H = V^2/(2g) + d (fixed point), m."""
    depth = 0.0
    for _ in range(200):
        drop = speed * speed / (2.0 * STANDARD_GRAVITY) + depth
        new = (UEHARA_PREFACTOR / friction_coefficient) * math.sqrt(impactor_density / bulk_density) \
            * diameter ** (2.0 / 3.0) * drop ** (1.0 / 3.0)
        if abs(new - depth) < 1e-12:
            break
        depth = new
    return depth


def dry_scenario(impact: DryImpact, drag_coefficient: float, cells_per_diameter: int,
                 dilatancy_constant: float | None = None) -> Scenario:
    """The default model for a sphere dropped on dry glass beads in air at one atmosphere."""
    return build_scenario({
        "name": "dry_" + "".join(c if c.isalnum() else "_" for c in impact.label),
        "impactor": {"diameter": impact.diameter, "density": impact.density, "speed": impact.speed},
        "grains": dict(DRY_BED),
        "fluid": {"viscosity": 1.8e-5, "density": 1.2, "heat_capacity_ratio": 1.4},
        "model": {"drag_coefficient": drag_coefficient,
                  **({"dilatancy_constant": dilatancy_constant} if dilatancy_constant else {})},
        "domain": {"radius": max(0.09, 2.0 * impact.diameter), "depth": max(0.095, 4.0 * impact.diameter)},
        "numerics": {"cell_size": impact.diameter / cells_per_diameter},
        "output": {"snapshots": 0, "end_time": 0.5},
    }, f"calibration: {impact.label}")


def dense_scenario(impact: DenseImpact, dilatancy_constant: float, cells_per_diameter: int,
                   drag_coefficient: float | None = None) -> Scenario:
    """The default model for one of the paper's Fig. 3 conditions, run to 4 times the paper's t_end."""
    end_time = 4.0 * dense_reference(impact)["stop_time"]
    return build_scenario({
        "name": "dense_" + "".join(c if c.isalnum() else "_" for c in impact.label),
        "impactor": {"diameter": impact.diameter, "density": DENSE_SPHERE_DENSITY, "speed": impact.speed},
        "grains": {"diameter": 170e-6, "density": DENSE_GRAIN_DENSITY, "permeability": impact.permeability,
                   "critical_packing_fraction": impact.critical_packing_fraction,
                   "packing_fraction": impact.critical_packing_fraction + impact.packing_excess},
        "fluid": {"viscosity": impact.viscosity, "density": impact.fluid_density, "compressibility": 4.5e-10},
        "model": {"dilatancy_constant": dilatancy_constant,
                  **({"drag_coefficient": drag_coefficient} if drag_coefficient else {})},
        "numerics": {"cell_size": impact.diameter / cells_per_diameter},
        "output": {"snapshots": 0, "end_time": end_time},
    }, f"calibration: {impact.label}")


def dense_reference(impact: DenseImpact) -> dict:
    """The paper's fit (refined model, beta0 = 25 degrees, alpha = 2.5): delta_max, t_end, gamma_max."""
    return dict(_dense_reference(impact))


@functools.lru_cache(maxsize=None)
def _dense_reference(impact: DenseImpact) -> dict:
    # Solved once per condition (0.15 s of ODE): every trial of a fit builds its scenes' end times from it.
    trajectory = solve_refined_model(impact.diameter, impact.speed, DENSE_SPHERE_DENSITY, impact.permeability,
                                     impact.viscosity, PAPER_FIT["dilatancy_constant"],
                                     math.radians(PAPER_FIT["friction_angle"]), impact.packing_excess)
    return {"max_penetration": trajectory.max_penetration, "stop_time": trajectory.stop_time,
            "max_deceleration": trajectory.max_deceleration}


def first_slow_time(time, velocity, impact_speed: float, fraction: float = STOP_VELOCITY_FRACTION) -> float:
    """The paper's t_end: the first time the speed falls to ``fraction`` x V, interpolated (nan if never), s.

    The paper's Fig. 3 defines t_end as "the time at which d(delta)/dt / V = 0.05", and the refined model's
    stop time is that crossing.  The run's own stop rule asks more (a sphere braking hard enough to come to
    rest soon), so a sphere that creeps on below 0.05 V, as one does once its bed has dilated to the
    critical state and it sinks towards its static bearing depth, has no run stop time but a t_end.
    """
    from ..numerics.controller import stop_crossing

    time, velocity = np.asarray(time, dtype=float), np.asarray(velocity, dtype=float)
    threshold = fraction * impact_speed
    below = np.flatnonzero(velocity <= threshold)
    if below.size == 0:
        return math.nan
    k = int(below[0])
    if k == 0:
        return float(time[0])
    return float(stop_crossing(time[k - 1], velocity[k - 1], velocity[k], time[k] - time[k - 1], threshold))


def static_sinking_depth(impact: DenseImpact) -> float:
    """How deep the sphere of a Fig. 3 condition would sink with no impact speed (Uehara law at V = 0), m.

    The Uehara law with H = d gives d = (0.14/mu)^(3/2) (rho_b/rho_g)^(3/4) D; in a liquid the weights
    are the immersed ones (rho_b - rho_f for the sphere, phi_c (rho_p - rho_f) for the bed).  The
    paper's refined model has no gravity: where its rest depth comes near this one, the sphere's
    weight and the bed's static bearing, which it leaves out, govern the last part of the stop.
    """
    sphere = DENSE_SPHERE_DENSITY - impact.fluid_density
    bed = impact.critical_packing_fraction * (DENSE_GRAIN_DENSITY - impact.fluid_density)
    mu = math.tan(math.radians(GLASS_BEAD_FRICTION_ANGLE))
    return (UEHARA_PREFACTOR / mu) ** 1.5 * (sphere / bed) ** 0.75 * impact.diameter


def _summary(scenario: Scenario) -> dict:
    from ..numerics import run_scenario

    result = run_scenario(scenario)
    summary = dict(result.summary.as_dict())
    trajectory = result.trajectory
    # The quantity compared with the paper's t_end is the paper's own: the first crossing of 0.05 V.
    summary["stop_time"] = first_slow_time(trajectory["time"], trajectory["velocity"], scenario.impactor.speed)
    return summary


def run_all(scenarios, workers: int | None = None) -> list[dict]:
    """Run scenes (in parallel, one per core by default); their summaries in order."""
    scenarios = list(scenarios)
    workers = min(workers or os.cpu_count() or 1, len(scenarios))
    if workers <= 1:
        return [_summary(s) for s in scenarios]
    import multiprocessing

    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        return list(pool.map(_summary, scenarios))


@dataclass
class Fit:
    """One fitted constant, its residuals and where its data came from."""

    name: str
    value: float
    labels: list
    residuals: dict            # quantity -> log(simulated / reference), per condition
    source: str
    trials: list = field(default_factory=list)   # (value, rms log residual)

    @property
    def rms(self) -> float:
        values = np.concatenate([np.asarray(v, dtype=float) for v in self.residuals.values()])
        return float(np.sqrt(np.mean(values ** 2)))


#: What the dense fit compares, per condition: the paper's delta_max, t_end and gamma_max.
DENSE_KEYS = ("max_penetration", "stop_time", "max_deceleration")
DENSE_SOURCE = ("Jerome, Vandenberghe & Forterre (2016), Fig. 3 and Methods: the refined model with "
                "beta0 = 25 deg, alpha = 2.5, on which the measured trajectories collapse")

#: The log residual given to a quantity the simulation did not reach (a sphere that did not stop).
MISSING_RESIDUAL = math.log(4.0)


def _log_residuals(summaries, references, keys) -> dict:
    def residual(simulated, reference):
        ratio = simulated / reference
        return math.log(ratio) if math.isfinite(ratio) and ratio > 0 else MISSING_RESIDUAL

    return {key: [residual(s[key], r[key]) for s, r in zip(summaries, references)] for key in keys}


def _fit_log_linear(trials: list[tuple[float, dict]], keys) -> float:
    """The value minimising the squared log residuals, each residual linear in log(value) between trials."""
    (x0, r0), (x1, r1) = trials[-2], trials[-1]
    u0, u1 = math.log(x0), math.log(x1)
    residual0 = np.concatenate([r0[k] for k in keys])
    residual1 = np.concatenate([r1[k] for k in keys])
    slope = (residual1 - residual0) / (u1 - u0)
    # residual(u) = residual1 + slope (u - u1); least squares in u.
    if not float(slope @ slope) > 0.0:
        return x1
    u = u1 - float(slope @ residual1) / float(slope @ slope)
    # One decade at most from the last trial: the residuals are only locally linear in log(value).
    return math.exp(min(max(u, u1 - math.log(10.0)), u1 + math.log(10.0)))


def uehara_reference(impact: DryImpact) -> float:
    """The Uehara depth of a sphere on :data:`DRY_BED` (mu = tan beta0), m."""
    return uehara_depth(impact.diameter, impact.density, impact.speed,
                        DRY_BED["packing_fraction"] * DRY_BED["density"],
                        math.tan(math.radians(GLASS_BEAD_FRICTION_ANGLE)))


def dry_predictions(cells_per_diameter: int = 32, impacts=DRY_PREDICTIONS, workers=None) -> list[dict]:
    """The default model's final depths against the Uehara law for spheres the fit did not see."""
    drag = PRESET_VALUES["default"]["drag_coefficient"]
    summaries = run_all((dry_scenario(i, drag, cells_per_diameter) for i in impacts), workers)
    return [{"label": i.label, "depth": s["max_penetration"], "uehara_depth": uehara_reference(i),
             "stop_reason": s["stop_reason"]} for i, s in zip(impacts, summaries)]


#: The fits stop when the next secant step would move the constant by less than this (relative): the
#: residuals of runs on a grid are not smoother than that.
FIT_TOLERANCE = 0.01


def _secant_fit(evaluate, start: float, first_step: float, keys, rounds: int, name: str) -> list:
    """Trials (value, residuals) of a 1-D least-squares fit in log(value), at most ``rounds`` of them.

    Two trials at ``start`` and ``first_step * start``, then Gauss--Newton steps on the secant of the last two
    (:func:`_fit_log_linear`), until a step would move the value by less than :data:`FIT_TOLERANCE`: from far
    off (alpha = 7.4 against an optimum near 4.8) the first secant step falls short, and three rounds did not
    reach the optimum.
    """
    trials = []
    guesses = [start, first_step * start]
    while len(trials) < rounds:
        x = guesses.pop(0) if guesses else _fit_log_linear(trials, keys)
        if len(trials) >= 2 and min(abs(math.log(x / t[0])) for t in trials) < FIT_TOLERANCE:
            break
        residuals = evaluate(x)
        trials.append((x, residuals))
        logger.info("%s = %.4g: rms log residual %.3g", name, x, _rms(residuals, keys))
    return trials


def _rms(residuals: dict, keys) -> float:
    return float(np.sqrt(np.mean(np.square(np.concatenate([residuals[k] for k in keys])))))


def fit_drag_coefficient(cells_per_diameter: int = 48, impacts=DRY_IMPACTS, workers=None,
                         start: float | None = None, rounds: int = 6) -> Fit:
    """C_d minimising the log residuals of the final depths against the Uehara law."""
    references = [{"max_penetration": uehara_reference(i)} for i in impacts]
    keys = ("max_penetration",)

    def evaluate(x):
        summaries = run_all((dry_scenario(i, x, cells_per_diameter) for i in impacts), workers)
        return _log_residuals(summaries, references, keys)

    trials = _secant_fit(evaluate, start or PRESET_VALUES["default"]["drag_coefficient"], 1.5, keys, rounds, "C_d")
    best = min(trials, key=lambda t: _rms(t[1], keys))
    return Fit("drag_coefficient", best[0], [i.label for i in impacts], best[1],
               "Uehara et al., PRL 90, 194301 (2003): d = (0.14/mu)(rho_b/rho_g)^(1/2) D^(2/3) H^(1/3), "
               f"mu = tan {GLASS_BEAD_FRICTION_ANGLE:g} deg",
               [(x, _rms(r, keys)) for x, r in trials])


def fit_dilatancy_constant(cells_per_diameter: int = 48, impacts=DENSE_IMPACTS, workers=None,
                           drag_coefficient: float | None = None, start: float | None = None,
                           rounds: int = 6) -> Fit:
    """alpha minimising the log residuals of delta_max, t_end and gamma_max against the paper's fit."""
    references = [dense_reference(i) for i in impacts]
    keys = DENSE_KEYS

    def evaluate(x):
        return _dense_residuals(x, cells_per_diameter, impacts, references, workers, drag_coefficient)

    trials = _secant_fit(evaluate, start or PRESET_VALUES["default"]["dilatancy_constant"], 1.3, keys, rounds,
                         "alpha")
    best = min(trials, key=lambda t: _rms(t[1], keys))
    return Fit("dilatancy_constant", best[0], [i.label for i in impacts], best[1], DENSE_SOURCE,
               [(x, _rms(r, keys)) for x, r in trials])


def _dense_residuals(dilatancy_constant, cells_per_diameter, impacts, references, workers, drag_coefficient):
    summaries = run_all((dense_scenario(i, dilatancy_constant, cells_per_diameter, drag_coefficient)
                         for i in impacts), workers)
    return _log_residuals(summaries, references, DENSE_KEYS)


def evaluate_dilatancy_constant(dilatancy_constant: float, cells_per_diameter: int = 32, impacts=DENSE_IMPACTS,
                                workers=None, drag_coefficient: float | None = None) -> Fit:
    """No fit: the default model at one alpha on the Fig. 3 conditions, with its log residuals."""
    residuals = _dense_residuals(dilatancy_constant, cells_per_diameter, impacts,
                                 [dense_reference(i) for i in impacts], workers, drag_coefficient)
    fit = Fit("dilatancy_constant", dilatancy_constant, [i.label for i in impacts], residuals, DENSE_SOURCE)
    fit.trials.append((dilatancy_constant, fit.rms))
    return fit
