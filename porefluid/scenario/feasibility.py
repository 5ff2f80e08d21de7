"""Can a scene be run?  Estimates that cost milliseconds, judged before any grid is built.

:func:`check_feasible` raises :class:`InfeasibleScenarioError` (a
:class:`~porefluid.scenario.ScenarioError`: one line, exit code 2) naming the
key to change when the run would need more than ``numerics.max_steps`` steps,
more memory than the limit (half the machine by default: the FiPy mesh, the LU
factors of the step ladder and their contact responses), leave the contact
radius D/2 unresolved or outside the uniform core, or (transient equation)
have C outside :data:`COMPRESSIBILITY_NUMBER_RANGE`, where one of its terms is
below double-precision round-off relative to the other.

It also refuses what the model cannot describe or the steps cannot resolve:
an impact faster than :data:`MAX_IMPACT_SPEED` (past the grains' sound speed)
and a ``numerics.time_step`` longer than the scene's time scale over
:data:`MIN_STEPS_PER_TIME_SCALE`.  What is doubtful but may be wanted is a
warning (:func:`validity_warnings`, in :attr:`FeasibilityEstimate.warnings`),
which the run logs and records in its result (``diagnostics_validity_warnings``):
Darcy's law past its range (Forchheimer number above
:data:`MAX_FORCHHEIMER_NUMBER`), a contact radius the cells do not resolve, an
end time shorter than the time scale of a sphere that moves by Newton's law.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from .resolve import Scene, resolve
from .schema import Scenario, ScenarioError
from .spacing import graded_spacing

#: The contact radius D/2 must span at least this many cells.
MIN_CELLS_PER_CONTACT_RADIUS = 4
#: C range within which the transient equation keeps both its terms above round-off.
COMPRESSIBILITY_NUMBER_RANGE = (1e-12, 1e12)
#: Memory per cell of the FiPy mesh and the solver's work arrays, bytes (measured: ~4 kB at 1.2e5 cells).
BYTES_PER_CELL = 4096
#: Memory of the Python process before the grid (interpreter, NumPy, SciPy, FiPy), bytes.
BASE_MEMORY = 256 * 2 ** 20
#: Bytes per stored LU entry (value and index).
BYTES_PER_FACTOR_ENTRY = 12
#: Default memory limit when the machine's memory cannot be read, bytes.
FALLBACK_MEMORY_LIMIT = 8 * 2 ** 30
#: Fewest steps of numerics.time_step per scene time scale (min(D/V, t_m)); the default
#: step gives 200, the coarsest rung of the accuracy report 50.  A step of the whole time
#: scale returns one step and a deceleration off by a factor 4 (issue 10: 37 g for 150 g).
MIN_STEPS_PER_TIME_SCALE = 20
#: Fastest impact speed accepted, m/s.  The longitudinal sound speed of grain materials
#: is 2.3-2.7 km/s for polymers and 5.6-6.0 km/s for glass, quartz and steel; faster, the
#: impact drives a shock into the grains, which shatter, and no continuum model of a
#: granular bed (this one neither: its stresses are quasi-static) applies.  The bound is
#: below the slowest of them, since the scenario does not give the grains' elasticity.
MAX_IMPACT_SPEED = 2000.0
#: Forchheimer number (Ergun's inertial over viscous drag at the impact's Darcy flux)
#: above which the run is flagged: inertia dominates the pore flow and Darcy's law fails.
MAX_FORCHHEIMER_NUMBER = 1.0


class InfeasibleScenarioError(ScenarioError):
    """A valid scenario that cannot be run as asked (too many steps, too much memory, unresolved...)."""


@dataclass(frozen=True)
class FeasibilityEstimate:
    """What :func:`check_feasible` estimated (SI units)."""

    n_cells: int
    n_r: int
    n_z: int
    estimated_steps: int
    end_time: float
    max_time_step: float
    estimated_factors: int
    estimated_memory: float          # bytes
    memory_limit: float              # bytes
    cells_per_contact_radius: float
    compressibility_number: float
    pressure_model: str
    warnings: tuple = ()             # :func:`validity_warnings`: doubtful but runnable


def default_memory_limit() -> float:
    """Half the machine's physical memory, bytes (the other half for the OS and other work)."""
    try:
        return 0.5 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return float(FALLBACK_MEMORY_LIMIT)


def _factor_entries(n_cells: int) -> float:
    """Fill of splu (COLAMD) on the 5-point axisymmetric operator, entries of L + U.

    Measured on porefluid grids: 55, 70, 86 and 108 entries per cell at 4.6e3,
    1.3e4, 3.7e4 and 1.2e5 cells, i.e. about 11.3 log2(n) - 83 per cell; the
    estimate adds 10 % for safety.
    """
    per_cell = max(10.0, 11.3 * math.log2(max(n_cells, 2)) - 83.0)
    return 1.1 * per_cell * n_cells


def estimate(scenario: Scenario | Scene, memory_limit: float | None = None) -> FeasibilityEstimate:
    """The numbers :func:`check_feasible` judges, without building anything."""
    scene = scenario if isinstance(scenario, Scene) else resolve(scenario)
    scenario = scene.scenario
    numbers, resolved = scene.numbers, scene.numerics
    imp, num, dom = scenario.impactor, scenario.numerics, scenario.domain
    cell, core = resolved.cell_size, resolved.core_size
    # (the grid's own spacing rule, on arrays of a few hundred sizes: as build_grid makes them)
    n_r = len(graded_spacing(dom.radius, cell, min(core, dom.radius), num.growth_factor))
    n_z = len(graded_spacing(dom.depth, cell, min(core, dom.depth), num.growth_factor, resolved.path_cell_size,
                             resolved.path_depth))
    n_cells = n_r * n_z
    end_time = resolved.end_time
    dt_max = resolved.max_time_step
    # The ramp from dt_max * initial_fraction, dt <= ramp_fraction * t, adds about
    # ln(t_end_of_ramp / t_first) / ramp_fraction steps.
    ramp = math.log(max(1.0 / (num.initial_time_step_fraction * num.ramp_fraction), 1.0)) / num.ramp_fraction
    steps = int(math.ceil(end_time / dt_max + ramp))
    model = resolved.pressure_model
    if model == "undrained":
        factors = 0
    elif model == "quasi_static":
        factors = 1
    else:
        # One per step size of the ladder (its factors are at BDF2's constant-step c1, the step after a change
        # of size included), and the first step's backward Euler.
        k = max(0, int(round(math.log2(1.0 / num.initial_time_step_fraction))))
        factors = (k + 1) + 1
    contact_cells = int(math.ceil(0.5 * imp.diameter / cell)) + 1
    per_factor = _factor_entries(n_cells) * BYTES_PER_FACTOR_ENTRY + contact_cells * n_cells * 8.0
    memory = BASE_MEMORY + n_cells * BYTES_PER_CELL + factors * per_factor
    return FeasibilityEstimate(
        n_cells=n_cells, n_r=n_r, n_z=n_z, estimated_steps=steps, end_time=end_time, max_time_step=dt_max,
        estimated_factors=factors, estimated_memory=memory,
        memory_limit=default_memory_limit() if memory_limit is None else float(memory_limit),
        cells_per_contact_radius=0.5 * imp.diameter / cell,
        compressibility_number=numbers.compressibility_number, pressure_model=model,
        warnings=validity_warnings(scene))


def _time_scale_text(scene: Scene) -> str:
    numbers = scene.numbers
    if numbers.time_scale < numbers.impact_time:
        return f"the collision time t_m = {numbers.time_scale:.4g} s"
    return f"D/V = {numbers.time_scale:.4g} s"


def validity_warnings(scenario: Scenario | Scene) -> tuple[str, ...]:
    """What makes a runnable scene's result doubtful, one line each (empty when nothing does)."""
    scene = scenario if isinstance(scenario, Scene) else resolve(scenario)
    numbers, scenario = scene.numbers, scene.scenario
    warnings = []
    if numbers.forchheimer_number > MAX_FORCHHEIMER_NUMBER:
        warnings.append(
            f"Darcy's law fails: the pore flow the impact drives, q = alpha |dphi| V = {numbers.darcy_flux:.3g} m/s "
            f"through grains of {scenario.grains.diameter:.3g} m, has particle Reynolds number "
            f"Re_p = {numbers.particle_reynolds_number:.3g} and Forchheimer number {numbers.forchheimer_number:.3g} "
            f"> {MAX_FORCHHEIMER_NUMBER:g}: inertial drag exceeds the viscous drag the model integrates")
    cell = scene.numerics.cell_size
    a_max = numbers.predicted_max_contact_radius
    if scene.coupled and numbers.packing_excess > 0 and a_max / cell < MIN_CELLS_PER_CONTACT_RADIUS:
        warnings.append(
            f"numerics.cell_size = {cell:.4g} m: the contact radius the reduced model predicts at the stop, "
            f"a_max = {a_max:.4g} m, spans {a_max / cell:.2g} cells (fewer than {MIN_CELLS_PER_CONTACT_RADIUS}): "
            f"the pressure under the sphere is under-resolved; cell_size <= {a_max / MIN_CELLS_PER_CONTACT_RADIUS:.4g} m "
            f"resolves it")
    end_time = scene.numerics.end_time
    # Only for the sphere's own motion: a prescribed-speed run may well look at the start alone.
    if scene.coupled and end_time < numbers.time_scale:
        warnings.append(
            f"output.end_time = {end_time:.4g} s is shorter than the scene's time scale, {_time_scale_text(scene)}: "
            f"the result covers only the start of the impact")
    return tuple(warnings)


def check_feasible(scenario: Scenario | Scene, memory_limit: float | None = None) -> FeasibilityEstimate:
    """Raise :class:`InfeasibleScenarioError` if the scene cannot be run as asked.

    Parameters
    ----------
    scenario:
        A validated scenario (or its resolved :class:`~porefluid.scenario.resolve.Scene`).
    memory_limit:
        Bytes the run may use; default :func:`default_memory_limit`.

    Returns
    -------
    The :class:`FeasibilityEstimate` it judged (callers may log it).
    """
    scene = scenario if isinstance(scenario, Scene) else resolve(scenario)
    scenario = scene.scenario
    src = scenario.source_path
    e = estimate(scene, memory_limit)
    D = scenario.impactor.diameter
    num = scenario.numerics
    cell, core = scene.numerics.cell_size, scene.numerics.core_size
    speed = scenario.impactor.speed
    if speed > MAX_IMPACT_SPEED:
        raise InfeasibleScenarioError(
            src, "impactor.speed",
            f"= {speed:.4g} m/s is past the grains' sound speed (2.3-2.7 km/s for polymers, 5.6-6 km/s for glass "
            f"and quartz): the impact would shock and shatter the grains, outside the model; allowed "
            f"(0, {MAX_IMPACT_SPEED:g}] m/s")
    time_scale = scene.numbers.time_scale
    if num.time_step is not None and num.time_step > time_scale / MIN_STEPS_PER_TIME_SCALE:
        raise InfeasibleScenarioError(
            src, "numerics.time_step",
            f"= {num.time_step:.4g} s cannot resolve the scene's time scale, {_time_scale_text(scene)}; allowed "
            f"(0, {time_scale / MIN_STEPS_PER_TIME_SCALE:.4g}] s (at least {MIN_STEPS_PER_TIME_SCALE} steps per "
            f"time scale; absent, the step is the time scale / 200)")
    if e.cells_per_contact_radius < MIN_CELLS_PER_CONTACT_RADIUS:
        raise InfeasibleScenarioError(
            src, "numerics.cell_size",
            f"= {cell:.4g} m leaves the largest contact radius D/2 = {0.5 * D:.4g} m unresolved "
            f"({e.cells_per_contact_radius:.2g} cells, at least {MIN_CELLS_PER_CONTACT_RADIUS} needed: "
            f"cell_size <= {0.5 * D / MIN_CELLS_PER_CONTACT_RADIUS:.4g} m)")
    if core < 0.5 * D * (1.0 - 1e-12):
        raise InfeasibleScenarioError(
            src, "numerics.core_size",
            f"= {core:.4g} m is smaller than the largest contact radius D/2 = {0.5 * D:.4g} m: the contact "
            f"edge would run into the stretched cells (core_size >= D/2 needed)")
    if e.estimated_steps > num.max_steps:
        raise InfeasibleScenarioError(
            src, "numerics.max_steps",
            f"= {num.max_steps} is below the estimated {e.estimated_steps} steps (end time {e.end_time:.4g} s "
            f"/ time step {e.max_time_step:.4g} s, plus the start-up ramp): raise numerics.max_steps or "
            f"numerics.time_step, or shorten output.end_time")
    if e.estimated_memory > e.memory_limit:
        raise InfeasibleScenarioError(
            src, "numerics.cell_size",
            f"= {cell:.4g} m gives {e.n_cells} cells ({e.n_r} x {e.n_z}) and an estimated "
            f"{e.estimated_memory / 2 ** 30:.3g} GiB ({e.estimated_factors} LU factors with their contact "
            f"responses) over the limit of {e.memory_limit / 2 ** 30:.3g} GiB: coarsen numerics.cell_size or "
            f"raise numerics.growth_factor")
    low, high = COMPRESSIBILITY_NUMBER_RANGE
    C = e.compressibility_number
    if e.pressure_model == "transient" and not low <= C <= high:
        key = "fluid.ambient_pressure" if scenario.fluid.is_gas else "fluid.compressibility"
        if C < low:
            reason = (f"gives C = {C:.3g} < {low:g}: the storage term chi (1 - phi0) dP/dt is below round-off "
                      f"relative to the Darcy stiffness; use numerics.pressure_model = \"quasi_static\" (or \"auto\")")
        else:
            reason = (f"gives C = {C:.3g} > {high:g}: the Darcy stiffness is below round-off relative to the "
                      f"storage term; use numerics.pressure_model = \"undrained\" (or \"auto\")")
        value = scenario.fluid.ambient_pressure if scenario.fluid.is_gas else scenario.fluid.compressibility
        raise InfeasibleScenarioError(src, key, f"= {value!r} {reason}")
    return e
