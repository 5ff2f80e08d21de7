"""One implicit step of the coupled pore pressure, packing and sphere motion.

From t_n to t_{n+1} with BDF coefficients (c1, c2, c3) the unknowns are the
new speed U (the penetration follows from the same BDF formula) and the pore
pressure; the packing is eliminated cell by cell.  The residuals are the
pressure equation of each operator in use and Newton's law in BDF form::

    R_P = (c2 P^n - c3 P^{n-1}) M / dt + V S(P, U) - ((c1/dt) M + K) P
    R_U = c1 U - (c2 U^n - c3 U^{n-1}) - dt a(delta(U), U, P)

A chord--Newton iteration drives both to zero: the pressure block with a
factor of (c1/dt) M + K [+ diag(-V dS/dP) in the stiff modes, made at the
step's start and again when the iteration contracts slower than 0.5], Newton's law through
the pressure's linear response to U (a second right-hand side, solved only
when the factors change, and kept from step to step), Anderson mixing of the
last iterates, so the coupling is fully implicit at a few solves a step.

What keeps a step cheap: the iteration starts from a quadratic extrapolation
in time of the speed and of each operator's field; it stops once the error
left, estimated from the last contraction, is below the tolerances (usually
after the second iteration, or after the first where an earlier step measured
a fast contraction); and a factor that must be made anyway (a new lattice
position) takes the closure's current diagonal.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import logging

import numpy as np

from ..physics.contact import submerged_volume
from ..physics.dilatancy import equilibrium_packing_and_slope, grain_stress, sphere_bearing_stress
from ..scenario.schema import SCHEMA
from .problem import DiscreteProblem, Geometry
from .timestepping import bdf_coefficients

logger = logging.getLogger(__name__)

#: Newton iterations of the per-cell packing update, and their tolerance on ln(phi).
PACKING_ITERATIONS = 50
PACKING_TOLERANCE = 1e-14
#: A chord iteration whose correction shrinks by less than this factor asks for fresh factors.  A
#: factorisation costs some 30-60 triangular solves (6k-20k cells), a contraction of 0.5 with Anderson mixing
#: about one solve a decade more than fresh factors: refreshing any sooner costs more than it saves.
SLOW_CONTRACTION = 0.5
#: Halvings of a Newton step the backtracking tries.
LINE_SEARCH_HALVINGS = 8
#: Iterates the Anderson mixing remembers.
ANDERSON_DEPTH = 3
#: Whether the stiff modes try Anderson mixing of their full chord steps before the line search.
STIFF_MIXING = True
#: A contraction above this is too slow to estimate the remaining error from (the last correction must then
#: itself be below the tolerance).
ESTIMATE_CONTRACTION = 0.5
#: Iterations the lattice (factors without the closure) gets before the closure goes into the factors.
LATTICE_PATIENCE = 12
#: The tolerances the lattice's patience is judged at, whatever a run asks for: the defaults' (and their share of
#: the time error).  A run with tighter tolerances keeps the lattice past its patience once its iteration has
#: come within these (where the default run would have stopped), and gives it up (for the stiff mode, another
#: discretisation) only where the default run would: tightening the tolerances then converges the same
#: discretisation.  (Judged at each run's own, the converged runs of the stability report's dphi=-0.005 scene
#: took the stiff mode on 2 more steps, and the contact pressure came out 50 time errors off.)
PATIENCE_TOLERANCES = {key: SCHEMA["numerics"][key].default
                       for key in ("closure_tolerance", "coupling_tolerance", "iteration_error_share")}
#: Past its patience, the lattice's iteration (within the defaults' tolerances) gets at most this many times the
#: patience in all before the stiff mode takes the step all the same.
PATIENCE_EXTENSION = 3
#: Relative corrections (of the fields, and of U to V) below which a chord iteration that stops contracting has
#: reached its round-off floor (the operators' conditioning times the machine epsilon: the corrections of
#: dense_water at D/96 stall at 1.0e-12 to 1.3e-12).  It stops there: a tolerance below that floor would otherwise
#: exhaust the lattice's patience and switch the step to the nearest position's factor, another discretisation
#: (at D/48 with closure_tolerance = 1e-14, 683 of 794 steps, and the max deceleration 5.6 % higher).
ROUND_OFF_FLOOR = 1e-10
#: Steps in a row the lattice's iteration may stop after its first correction, judged on the larger of the last
#: two measured contractions, before a step iterates twice again to measure it afresh.
FIRST_ITERATION_STOPS = 8
#: A first-iteration stop is refused once the step's first change (of U, or of the fields) has grown to more than
#: this many times the first change of the step that measured the contraction: the iteration has slowed since, and
#: the error each stop leaves comes back amplified in the next step's extrapolated start.
FIRST_CHANGE_GROWTH = 2.0
#: Steps in the stiff mode before the lattice is tried again.
LATTICE_RETRY = 25
#: A contact radius below this many core cells is solved with the exact operator, not the lattice.
EXACT_CONTACT_CELLS = 8
#: A cell held at the cavitation bound gets this many times its own diagonal added in the factor: its
#: correction is then the residual over 1e10 of the diagonal, a Dirichlet condition to round-off.
PIN_STIFFNESS = 1e10
#: Passes of the active-set iteration (which cells are held at the bound) before a step gives up on it and
#: clips what is left (logged); a moving cavity settles in two or three.
MAX_ACTIVE_SET_PASSES = 12
#: The band around the cavitation bound, in units of the closure tolerance times the pressure scale, inside
#: which a cell neither joins nor leaves the held set (the iteration cannot tell which side it is on).
DEGENERATE_BAND = 10.0
#: The modes whose factors leave the closure out (its feedback is left to the chord iteration and the mixing).
CHORD_MODES = ("lattice", "contact")
#: BDF2's c1 at a constant step (3/2), the factors' storage weight times dt.
CONSTANT_STEP_C1 = bdf_coefficients(2, 1.0)[0]
#: Whether the lattice's factors on the step after a change of step size are the constant step's (one set of
#: factors a step size), the step's own c1 left to the residual.
SHARED_STEP_FACTORS = True
#: The local time error of a BDF2 step as a share of the distance from its quadratic predictor to its solution
#: (Milne's device): the local error is (2/9) dt^3 y''' and the predictor's, through three values, dt^3 y'''
#: (equal steps, non-stiff), so the distance is 11/9 and the local error 2/11 of it.  The speed's predictor
#: (through two values and a slope, dt^3 y'''/3) gives 2/5; the smaller of the two is taken for both, and a
#: stiff component's local error is smaller still.
MILNE_SHARE = 2.0 / 11.0


class SimulationError(RuntimeError):
    """A run that cannot go on: non-finite values, no convergence, a physical bound crossed."""


class ConvergenceError(SimulationError):
    """One step's pressure-sphere-packing iteration did not converge (the controller retries a shorter step)."""


class PhysicalBoundsError(SimulationError):
    """The absolute pressure fell below the vapour pressure (liquid) or zero (gas)."""


@dataclass(frozen=True)
class History:
    """The state a BDF step reads: pressure and ln(phi) at t_n and t_{n-1}, the pores' vapour volume at t_n.

    The vapour volume (per cell, m^3; None until a cell first cavitates) is the pore volume the liquid (or
    gas) no longer fills where its absolute pressure sits at the bound: it is conserved like the fluid, so a
    cavity made at one step must be refilled by Darcy flow before the cell's pressure can rise again.
    """

    pressure: np.ndarray
    previous_pressure: np.ndarray
    log_packing: np.ndarray | None
    previous_log_packing: np.ndarray | None
    vapour_volume: np.ndarray | None = None

    def advanced(self, pressure: np.ndarray, log_packing: np.ndarray | None,
                 vapour_volume: np.ndarray | None = None) -> "History":
        return History(pressure, self.pressure, log_packing, self.log_packing, vapour_volume)


@dataclass
class SolverMemory:
    """What one step hands the next: the closure diagonal in the factors, the last fields (warm start)."""

    closure_diagonal: np.ndarray | None = None
    closure_tag: int = 0
    members: tuple = ()
    fields: list = field(default_factory=list)
    older_members: tuple = ()
    older_fields: list = field(default_factory=list)
    oldest_members: tuple = ()
    oldest_fields: list = field(default_factory=list)
    last_step: float = 0.0
    older_step: float = 0.0
    response: list = field(default_factory=list)   # the fields' response to U, and the factors it is of
    response_key: tuple = ()
    refreshes: int = 0             # factors made with the closure's diagonal, over the run
    stiff_steps: int = 0           # steps whose closure needed its diagonal in the factors
    steps_since_stiff: int = 0
    contraction: tuple | None = None  # (speed, fields): the larger of the last two measured contractions
    first_iteration_stops: int = 0    # steps in a row stopped on it since it was measured
    measured_first_changes: tuple | None = None  # (speed, fields): the first changes of the step that measured it
    last_measured_contraction: tuple | None = None  # (speed, fields): as measured, the last time
    stiff_contact: bool = False       # a first contact's closure was too stiff for factors without it
    round_off_stops: int = 0          # steps whose chord iteration stopped at its round-off floor
    round_off_correction: float = 0.0  # the largest relative field correction such a stop left
    tolerance_stops: int = 0          # steps that met the default tolerances, not the run's, in its iterations
    tolerance_stop_correction: float = 0.0  # the largest relative field correction such a stop left


@dataclass(frozen=True)
class PressureSolution:
    """The fields at t_{n+1} and what the sphere feels from them."""

    pressure: np.ndarray           # excess pore pressure per cell, Pa
    log_packing: np.ndarray | None  # ln(phi) per cell, when the packing evolves
    contact_radius: float          # m
    contact_pressure: float        # P averaged over the sphere's leading surface, Pa
    pressure_force: float          # the pore pressure's force on the wetted surface, N (up positive)
    cavitating_cells: int          # cells held at the fluid's lowest pressure
    vapour_volume: np.ndarray | None = None  # vapour (or vacuum) volume in each cell's pores, m^3
    contact_packing_fraction: float = math.nan  # phi averaged over the sphere's leading surface


@dataclass(frozen=True)
class StepResult:
    """An accepted step's new state and what it cost."""

    speed: float
    penetration: float
    acceleration: float
    solution: PressureSolution
    evaluations: int               # chord iterations of the step
    active_set_passes: int = 1     # solves of the step with a new set of cells held at the cavitation bound


class Source:
    """The pore-pressure source V S of one trial state (per cell) and its derivatives."""

    def __init__(self, problem: DiscreteProblem, geometry: Geometry, speed: float, dt: float, coefficients,
                 history: History, remainder: np.ndarray | None = None, guess: np.ndarray | None = None):
        medium, model = problem.scene.medium, problem.model
        self.problem = problem
        parts = geometry.derived.get("source")
        if parts is None:
            # The active cells and their share of sheared bed depend on the geometry alone.
            grid = problem.grid
            volumes = grid.cell_volumes
            # (the zone is a volume fraction, >= 0: its nonzero cells are those with zone > 0)
            idx = geometry.nonzero_cells(geometry.zone.reshape(grid.n_z, grid.n_r), geometry.zone_first_row)
            open_fraction = (1.0 - geometry.cover.cells.ravel()[idx] if problem.moving_sphere
                             else np.ones(len(idx)))
            parts = (idx, volumes[idx] * open_fraction,
                     np.minimum(geometry.zone[idx] / np.maximum(open_fraction, 1e-300), 1.0))
            geometry.derived["source"] = parts
        self.active, self.bed_volume, sheared_share = parts
        idx = self.active
        a = geometry.contact_radius
        # The sheared grains' shear rate, N |U| / a, uniform over the zone.
        rate = problem.shape_factor * abs(speed) / a if a > 0.0 else 0.0
        self.zone_shear_rate = rate
        # gammadot averaged over each cell's bed (sheared volume / bed volume of it at the zone's rate): what
        # the cell's mean packing relaxes at.
        self.shear_rate = rate * sheared_share
        self.speed = speed
        self.alpha = model.dilatancy_constant
        self.evolving = model.packing_evolution
        self.closure = problem.pressure_dependent_source
        self.phi_c = medium.critical_packing_fraction
        self.viscosity = medium.viscosity
        self.packing_excess = medium.packing_excess
        # The least stress sheared grains carry, collisional and viscous: rho_p d^2 gammadot^2 + eta gammadot.
        # It and I_v (phi_eq) are the sheared grains' own, at the zone's rate, also in a cell the zone's edge
        # cuts: at that cell's mean rate (a rate no grain in it shears at) the least stress fell to eta gammadot
        # of a sliver, 3e-6 Pa, so where its grains lose contact phi_eq jumped over 1e-8 of the pressure, a
        # kink no iteration resolves (the stability report's air P0=101325 dphi=-0.05 at D/16 halved a step
        # on one of 21 round-off perturbations of its speed; powder50_air took 908 stiff steps, now none).
        self.collisional_stress = (problem.collisional_density * rate + medium.viscosity) * rate
        # The total stress on the sheared grains: their weight and the sphere's bearing stress (the grains of
        # the failure zone carry the sphere's load; without it a loose bed took the load again as soon as the
        # sphere slowed, and the sphere came to rest at 2.5 D).
        self.sphere_load = 0.0
        if self.closure and problem.moving_sphere and problem.gravity:
            immersed = problem.gravity * (problem.scene.mass - medium.fluid_density
                                          * submerged_volume(geometry.penetration, problem.scene.diameter))
            self.sphere_load = sphere_bearing_stress(immersed, a)
        self.dt, (self.c1, c2, c3) = dt, coefficients
        if self.evolving:
            # ``remainder`` and ``guess`` may be handed in: the first is the same for every trial state of a
            # step, and the last trial state's ln(phi) is a closer start than the last step's.
            self.remainder = (remainder if remainder is not None else
                              c2 * history.log_packing - (c3 * history.previous_log_packing if c3 else 0.0))
            self._guess = guess if guess is not None and len(guess) == len(idx) else history.log_packing[idx].copy()

    def evaluate(self, pressure: np.ndarray):
        """(S, -dS/dP, dS/dU, ln(phi)) on the active cells, per unit volume of bed (ln(phi) None if frozen)."""
        return self.evaluate_active(pressure[self.active])

    def evaluate_active(self, pressure_active: np.ndarray):
        """:meth:`evaluate` from the pressure on the active cells alone (the source reads no other)."""
        start = time.perf_counter()
        try:
            return self._evaluate_active(pressure_active)
        finally:
            self.problem.closure_time += time.perf_counter() - start

    def _evaluate_active(self, pressure_active: np.ndarray):
        if not self.evolving:
            rate = -self.alpha * self.shear_rate * self.packing_excess
            return rate, np.zeros_like(rate), (rate / self.speed if self.speed else rate * 0.0), None
        idx, dt, c1, alpha = self.active, self.dt, self.c1, self.alpha
        remainder = self.remainder[idx]
        k = dt * alpha * self.shear_rate
        if self.closure:
            stress, stress_slope = grain_stress(self.problem.geostatic_stress[idx] + self.sphere_load - pressure_active,
                                                self.collisional_stress)
            phi_eq, phi_eq_slope = equilibrium_packing_and_slope(self.phi_c, self.viscosity, self.zone_shear_rate,
                                                                 stress)
        else:
            phi_eq = self.phi_c
        x = self._guess
        target = remainder + k * phi_eq
        for _ in range(PACKING_ITERATIONS):
            k_phi = k * np.exp(x)
            update = (c1 * x - target + k_phi) / (c1 + k_phi)
            x = x - update
            largest = np.max(np.abs(update), initial=0.0)
            # Newton on c1 x + k e^x = target: the error after an update u is (k phi / 2 (c1 + k phi)) u^2 < u^2 / 2,
            # so the iteration has met the tolerance once u^2 / 2 is below it (an iteration less than a test on u).
            if 0.5 * largest * largest < PACKING_TOLERANCE:
                break
        self._guess = x
        phi = np.exp(x)
        # The source is exactly the discrete rate of ln(phi), so that without
        # drainage chi (1 - phi0) P = ln(phi / phi0) holds to round-off (the gas-state law).
        rate = (c1 * x - remainder) / dt
        denominator = c1 + k * phi
        d_rate_d_shear = -c1 * alpha * (phi - phi_eq) / denominator
        by_speed = d_rate_d_shear * self.shear_rate / self.speed if self.speed else 0.0 * rate
        if self.closure:
            slope = phi_eq_slope * stress_slope
            # -d rate/dP = c1 alpha gammadot (d phi_eq / d sigma') / (c1 + k phi) >= 0.
            stiffness = c1 * alpha * self.shear_rate * slope / denominator
        else:
            stiffness = np.zeros_like(rate)
        return rate, stiffness, by_speed, x

    def scatter(self, values, bed_volume: np.ndarray | None = None) -> np.ndarray:
        """Per-unit-bed quantities of the active cells times a bed volume per cell (default: at this state)."""
        full = np.zeros(self.problem.grid.n_cells)
        full[self.active] = values * (self.bed_volume if bed_volume is None else bed_volume[self.active])
        return full

    def log_packing(self, active_values) -> np.ndarray | None:
        if not self.evolving:
            return None
        full = self.remainder / self.c1  # cells outside the zone: d ln(phi)/dt = 0
        full[self.active] = active_values
        return full


def _surface(problem: DiscreteProblem, geometry: Geometry):
    """The cells the sphere's surface crosses (a few hundred of the grid's), their projected areas, kept."""
    surface = geometry.derived.get("surface")
    if surface is None:
        cells = geometry.nonzero_cells(geometry.cover.projected, geometry.cover_first_row)
        projected = geometry.cover.projected.ravel()[cells]
        leading = np.maximum(projected, 0.0)
        if not leading.sum() > 0.0:
            # No contact: the pressure of the axis' top cell stands in for the contact pressure.
            cells, projected, leading = problem.grid.top_cells[:1], np.zeros(1), np.zeros(1)
        surface = (cells, projected, leading, leading.sum(), problem.geostatic_stress[cells])
        geometry.derived["surface"] = surface
    return surface


def surface_cells(problem: DiscreteProblem, geometry: Geometry) -> np.ndarray:
    """The cells whose pressure :func:`contact_state` reads."""
    return _surface(problem, geometry)[0]


def contact_packing_fraction(problem: DiscreteProblem, geometry: Geometry, log_packing: np.ndarray | None) -> float:
    """phi averaged over the sphere's leading surface, as :func:`contact_state` averages the pressure.

    What the grains in contact with the sphere have left of their dilatancy (phi - phi_c), which the
    bearing law's peak friction reads from the initial packing; phi0 when the packing is frozen.
    """
    if log_packing is None:
        return math.exp(problem.log_initial_packing)
    cells, _, leading, total, _ = _surface(problem, geometry)
    if total <= 0.0:
        return float(np.exp(log_packing[cells[0]]))
    return float(leading @ np.exp(log_packing[cells]) / total)


def contact_state(problem: DiscreteProblem, geometry: Geometry, pressure: np.ndarray, on_surface: bool = False):
    """(P_c, F_P, sigma'_c, s) on the sphere's leading surface.

    The pressure's average, its force on the wetted surface (up positive), the
    grains' effective stress averaged there (None with the flat punch), and the
    share of their geostatic stress the grains still carry there (1 when they
    carry it all or more, 0 when the pore pressure carries it).  ``pressure``
    is per cell, or with ``on_surface`` only at :func:`surface_cells`.
    """
    cells, projected, leading, total, geostatic_cells = _surface(problem, geometry)
    p = pressure if on_surface else pressure[cells]
    if total <= 0.0:
        return float(p[0]), 0.0, (0.0 if problem.moving_sphere else None), 1.0
    contact = float(leading @ p / total)
    force = 2.0 * math.pi * float(projected @ p)
    effective, share = None, 1.0
    if problem.moving_sphere:
        # The overburden where the surface is, less the pore pressure there (the grains cannot pull).
        geostatic = float(leading @ geostatic_cells / total)
        stress = geostatic_cells - p if problem.model.lithostatic_stress else -p
        effective = float(leading @ np.maximum(stress, 0.0) / total)
        share = effective / geostatic if geostatic > 0.0 else 1.0
    return contact, force, effective, share


def clip_to_bound(problem: DiscreteProblem, pressure: np.ndarray) -> tuple[np.ndarray, int]:
    """The pressure held at the fluid's lowest value where it falls below it (cavitation, vacuum)."""
    below = pressure < problem.minimum_pressure
    count = int(np.count_nonzero(below))
    if not count:
        return pressure, 0
    if problem.model.cavitation == "error":
        medium = problem.scene.medium
        worst = int(np.argmin(pressure - problem.minimum_pressure))
        bound = "zero absolute pressure of the gas" if medium.is_gas else "vapour pressure"
        raise PhysicalBoundsError(
            f"absolute pore pressure fell below the {bound} in {count} cells; worst at depth "
            f"{problem.cell_depth[worst]:.3g} m: excess pressure {pressure[worst]:.4g} Pa < "
            f"{problem.minimum_pressure[worst]:.4g} Pa (set model.cavitation = \"clip\" to hold it there)")
    # The fluid cannot sustain more suction: the pressure is held at its bound
    # and the missing volume is taken as desaturation of the pores.
    return np.where(below, problem.minimum_pressure, pressure), count


class Operators:
    """The one or two operators of a step behind one interface: products, storage, solves.

    ``"lattice"``: with the cut operator, the two lattice positions around the
    predicted penetration (their solutions interpolated), factors without the
    closure's diagonal; with the paper's disc, the one exact operator at each
    iterate's contact radius.  ``"nearest"``: the nearest lattice position
    alone, its factor carrying the closure's diagonal: a stiff closure (the
    pore pressure pinned by the grains' effective stress) needs it, since an
    interpolation of two solutions only pins their mean.  ``"contact"``: the cut
    operator at the predicted penetration itself (a first contact a few cells
    wide changes too much between lattice positions to interpolate), without
    the closure's diagonal, so that it can be a low-rank correction of a
    lattice factor (:class:`porefluid.numerics.cut_operator.LowRankFactor`,
    where the two differ in few cells) and cost no factorisation of its own.
    ``"exact"``: that operator with the closure's diagonal
    in its factor (where the first contact's closure is too stiff for
    ``"contact"``) or the cavitation's pinned rows.
    """

    def __init__(self, problem: DiscreteProblem, penetration: float, weight: float, form: str,
                 memory: SolverMemory, mode: str, factor_weight: float | None = None):
        self.problem, self.form, self.weight, self.memory, self.mode = problem, form, weight, memory, mode
        #: The storage weight of the factors the corrections are solved with (the operator's own by default).
        self.factor_weight = weight if factor_weight is None else factor_weight
        cut = problem.cut
        if cut is None:
            self.members = (None,)
        elif mode in ("exact", "contact"):
            self.members = (cut.exact(penetration),)
        elif mode == "nearest":
            self.members = (cut.member(int(round(max(penetration, 0.0) / cut.lattice_spacing))),)
        else:
            k, _ = cut.bracket(penetration)
            self.members = (cut.member(k), cut.member(k + 1))

    def weights(self, penetration: float) -> tuple[float, ...]:
        cut = self.problem.cut
        if cut is None or self.mode != "lattice":
            self._weights = (1.0,)
        else:
            w = max(penetration, 0.0) / cut.lattice_spacing - self.members[0][1]
            self._weights = (1.0 - w, w)
        return self._weights

    def storage(self, member) -> np.ndarray:
        cut = self.problem.cut
        return cut.storage_diagonal(member) if cut is not None else self.problem.disc.storage_diagonal

    def bed_volume(self, member) -> np.ndarray | None:
        """The bed volume of each cell in this operator's geometry (None: the state's own)."""
        cut = self.problem.cut
        return cut.bed_volume(member) if cut is not None else None

    def diagonal(self, member) -> np.ndarray:
        """The diagonal of this operator's matrix (what a cell held at the cavitation bound is pinned against)."""
        if self.form == "undrained":
            return self.weight * self.storage(member)
        return self.problem.cut.diagonal(member, self.weight)

    def apply(self, member, pressure: np.ndarray, closed) -> np.ndarray:
        if self.form == "undrained":
            return self.weight * self.storage(member) * pressure
        cut = self.problem.cut
        if cut is not None:
            return cut.apply(member, self.weight, pressure)
        return self.problem.disc.apply(pressure, self.weight, closed)

    def solve(self, member, rhs: np.ndarray, closed, stiffness: np.ndarray | None) -> np.ndarray:
        if self.form == "undrained":
            # No flux: the pressure equation is local, and its Newton step exact.
            diagonal = self.weight * self.storage(member) + (stiffness if stiffness is not None else 0.0)
            return rhs / (diagonal[:, None] if rhs.ndim > 1 else diagonal)
        cut = self.problem.cut
        if cut is not None:
            carries = self.mode not in CHORD_MODES
            if carries and not cut.has_factor(member, self.factor_weight, self.memory.closure_tag):
                self.memory.refreshes += 1
            extra = self.memory.closure_diagonal if carries else None
            lu = cut.factor(member, self.factor_weight, extra, self.memory.closure_tag if carries else 0)
            return cut.solve(lu, rhs)
        return self.problem.disc.solve(rhs, self.factor_weight, closed)

    def correct(self, residuals, closed, stiffness):
        """Chord corrections of the members' fields for residuals (each (n,) or (n, m))."""
        return [self.solve(m, r, closed, stiffness) for m, r in zip(self.members, residuals)]

    def refresh(self, stiffness: np.ndarray) -> None:
        """Make the closure's factor carry its current diagonal."""
        self.memory.closure_diagonal = stiffness.copy()
        self.memory.closure_tag += 1
        if self.problem.cut is not None:
            # Factors with an older diagonal are never asked for again: free them now (bounded memory).
            self.problem.cut.drop_factors(before_tag=self.memory.closure_tag)


class AndersonMixer:
    """Anderson acceleration of a fixed-point iteration x -> G(x) (here: the fields and the speed).

    Keeps the last ``depth`` iterates' updates g_k = G(x_k) - x_k and returns
    the combination of the G(x_k) whose combined update is smallest in the
    least-squares sense (Walker & Ni, SIAM J. Numer. Anal. 49, 1715, 2011).
    Only the differences of successive images and updates are kept, and the
    Gram matrix of the update differences grows by one row a call: a mix costs
    a few passes over the fields, not a copy of the whole history.
    """

    def __init__(self, depth: int):
        self.depth = depth
        self.last_image: np.ndarray | None = None
        self.last_update: np.ndarray | None = None
        self._first: tuple | None = None
        self.image_differences: list[np.ndarray] = []
        self.update_differences: list[np.ndarray] = []
        self.gram = np.zeros((0, 0))

    def mix(self, u: float, fields, corrections, step_u: float):
        if self.last_image is None:
            # The first iterate is only kept (as its arrays: most lattice steps stop after it, unmixed).
            if self._first is None:
                self._first = u, list(fields), list(corrections)
                return u, fields
            first_u, first_fields, first_corrections = self._first
            self.last_image = np.concatenate([*first_fields, [first_u]])
            self.last_update = np.concatenate([*first_corrections, [0.0]])
        image = np.concatenate([*fields, [u]])               # G(x_k)
        update = np.concatenate([*corrections, [0.0]])        # g_k (the speed's is in the fields' response)
        self.image_differences.append(image - self.last_image)
        difference = update - self.last_update
        self.update_differences.append(difference)
        self.last_image, self.last_update = image, update
        row = np.array([difference @ d for d in self.update_differences])
        gram = np.zeros((len(row), len(row)))
        gram[:-1, :-1] = self.gram
        gram[-1], gram[:, -1] = row, row
        if len(self.update_differences) > self.depth:
            self.image_differences.pop(0)
            self.update_differences.pop(0)
            gram = gram[1:, 1:]
        self.gram = gram
        # The normal equations of the small least-squares problem (a few columns), lightly regularised.
        normal = gram.copy()
        normal[np.diag_indices_from(normal)] *= 1.0 + 1e-10
        try:
            gamma = np.linalg.solve(normal, np.array([d @ update for d in self.update_differences]))
        except np.linalg.LinAlgError:
            return u, fields
        mixed = image.copy()
        for g, d in zip(gamma, self.image_differences):
            mixed -= g * d
        n = len(fields[0])
        return float(mixed[-1]), [mixed[k * n:(k + 1) * n] for k in range(len(fields))]


def largest_on_bed(values: np.ndarray, bed: np.ndarray) -> float:
    """max |values| over the bed cells (indices, increasing): the largest of all, unless it lies inside the sphere.

    The bed is almost every cell; the largest value is looked up over all of them first, which costs one pass
    instead of a gather of the bed's ~20 000 indices.
    """
    magnitude = np.abs(values)
    where = int(np.argmax(magnitude))
    position = int(np.searchsorted(bed, where))
    if position < len(bed) and bed[position] == where:
        return float(magnitude[where])
    return float(np.max(magnitude[bed], initial=0.0))


def backtracking_step(evaluate_at, norm_of, state_norm: float, halvings: int = LINE_SEARCH_HALVINGS):
    """(length, state) of the first of the steps 1, 1/2, 1/4, ... (``halvings`` of them) whose state lowers the
    residual's norm below ``state_norm`` (Armijo's test, with a slope of 1e-4), or where none does, the last one
    tried: the state returned is always the one evaluated at the length returned.

    ``evaluate_at(length)`` evaluates the state a step of that length reaches; ``norm_of(state)`` its residual's
    norm.  (The step was once halved after its trial instead of before: where no trial lowered the residual, the
    fields moved by half the step their residual and source had been evaluated at, and the next correction solved
    for another point's residual, in cornstarch's cavitating steps and the stability report's stiff gas scenes.)
    """
    length = 1.0
    for halving in range(halvings):
        if halving:
            length *= 0.5
        trial = evaluate_at(length)
        trial_norm = norm_of(trial)
        if trial_norm <= state_norm * (1.0 - 1e-4 * length) or trial_norm == 0.0:
            break
    return length, trial


def remaining_error(change: float, previous: float) -> float:
    """The distance still to go to a fixed point after a change of this size, from the last contraction.

    A linearly converging iteration whose changes shrink by theta = change / previous is
    still about theta / (1 - theta) x change away (Hairer & Wanner, Solving ODEs II, IV.8):
    a test on this, rather than on the last change itself, stops one iteration earlier once
    the iteration contracts fast, at the same error.  Infinite when it does not contract
    fast enough to tell (above :data:`ESTIMATE_CONTRACTION`).
    """
    if change == 0.0:
        return 0.0
    if not previous > 0.0 or not math.isfinite(previous):
        return math.inf
    theta = change / previous
    return change * theta / (1.0 - theta) if theta <= ESTIMATE_CONTRACTION else math.inf


def grown_since_measured(first_changes: tuple, measured: tuple | None, fields_judged: bool) -> bool:
    """Whether a step's first changes (U's, the fields') have grown past :data:`FIRST_CHANGE_GROWTH` times those
    of the step that measured the contraction (no such step: True).

    From a quadratic start the first changes measure the local time error, which moves smoothly from step to step.
    Where they grow geometrically the iteration has slowed since its contraction was measured, and each stop's
    error returns in the next start: the stability report's ``dphi=+0`` scene at D/32, where the chord iteration
    stopped contracting within three steps (its second correction as large as its first) and eight first-iteration
    stops in a row let the first correction grow 3.3 times a step, the contact pressure 13 local time errors off.
    """
    if measured is None:
        return True
    return first_changes[0] > FIRST_CHANGE_GROWTH * measured[0] or (
        fields_judged and first_changes[1] > FIRST_CHANGE_GROWTH * measured[1])


def first_iteration_error(change: float, contraction: float) -> float:
    """The error left after a first change of this size, judged on a contraction measured at an earlier step.

    Hairer & Wanner's first-iteration estimate (Solving ODEs II, IV.8, as in RADAU5): (theta / (1 - theta))^0.8
    times the change, the exponent a margin for a contraction that has grown since it was measured.  Infinite
    when that contraction was too slow to tell (above :data:`ESTIMATE_CONTRACTION`).
    """
    if change == 0.0:
        return 0.0
    if not 0.0 <= contraction <= ESTIMATE_CONTRACTION:
        return math.inf
    return change * max(contraction / (1.0 - contraction), 1e-16) ** 0.8


def coupled_step(problem: DiscreteProblem, penetration: float, speed: float, acceleration_now: float,
                 previous: tuple[float, float] | None, dt: float, coefficients, history: History,
                 memory: SolverMemory) -> StepResult:
    """Advance the sphere and the fields by dt (Newton's law solved implicitly, or U = V prescribed)."""
    scene, num, law = problem.scene, problem.scene.numerics, problem.contact_law
    c1, c2, c3 = coefficients
    pen_old = c2 * penetration - (c3 * previous[0] if c3 else 0.0)
    speed_old = c2 * speed - (c3 * previous[1] if c3 else 0.0)
    coupled = scene.coupled
    form = num.pressure_model
    weight = 0.0 if form == "quasi_static" else c1 / dt
    # The lattice's factors' storage weight: BDF2's at a constant step, also on the step after a change of step
    # (c1 = 5/3 after the ladder doubles, against 3/2), so that each step of the ladder needs one set of factors,
    # not two.  The residual keeps the step's own c1: the chord iteration converges to the same step, contracting
    # by at most (5/3 - 3/2) / (5/3) = 0.1 an iteration (where the storage dominates the flux; in a liquid, by
    # about C times that).  (The stiff modes make their factors at every step anyway: the step's own c1.)
    chord_factor_weight = CONSTANT_STEP_C1 / dt if SHARED_STEP_FACTORS and weight and c3 else weight
    closure = problem.pressure_dependent_source
    cut_in_use = problem.cut is not None and form != "undrained"
    mode = "lattice"
    if closure and memory.stiff_steps and memory.steps_since_stiff < LATTICE_RETRY:
        # The last steps needed the closure in the factors: start there, try the lattice now and then.
        mode = "nearest"
    predicted = (pen_old + dt * (speed + dt * acceleration_now if coupled else scene.impact_speed)) / c1
    if cut_in_use and problem.contact_radius_at(predicted) < EXACT_CONTACT_CELLS * num.cell_size:
        # A contact a few cells wide changes too much between lattice positions to interpolate: the exact
        # operator, without the closure in its factor (a correction of a lattice factor) unless an earlier
        # step of the first contact found the closure too stiff for that.
        mode = "exact" if memory.stiff_contact else "contact"
    old = c2 * history.pressure - (c3 * history.previous_pressure if c3 else 0.0)
    remainder = (c2 * history.log_packing - (c3 * history.previous_log_packing if c3 else 0.0)
                 if problem.model.packing_evolution else None)
    tolerance_u = num.coupling_tolerance * scene.impact_speed
    lowest = problem.minimum_pressure
    # Cavitation as a complementarity condition, inside the implicit step: P >= P_min, vapour volume
    # theta >= 0, one of the two at its bound in every cell.  The vapour volume is conserved with the fluid:
    # its rate (theta^{n+1} - theta^n) / dt is a source of the pressure equation, whose known part sits with
    # the stored term.  Backward Euler for theta alone: theta is not smooth (it starts and ends with a kink
    # where a cell joins or leaves the cavity), BDF2's negative weight on theta^{n-1} then rang after each
    # release (the stability report's V=10 scene, 4 reversals of the probe changed by 1.9 of themselves at
    # half the step; 0.10 with backward Euler), and no second order is to be had across a kink anyway.
    # (The paper's flat punch has no factor to pin a row in: it keeps the clip of the converged field.)
    pinning = problem.model.cavitation == "clip" and problem.cut is not None
    vapour_before, uncovered = history.vapour_volume, None
    if vapour_before is not None and problem.cut is not None:
        # The vapour of a cell the sphere has swallowed goes with its bed: the sphere fills that void first.
        uncovered = problem.geometry(predicted).cover.cells.ravel() < 1.0
        vapour_before = np.where(uncovered, vapour_before, 0.0)
    vapour_source = 0.0 if vapour_before is None else -vapour_before / dt

    def attempt(mode: str, pinned: np.ndarray | None = None, start: tuple | None = None,
                own_factors: bool = False):
        """The chord--Newton iteration with the operators of one mode; None if the lattice is too soft.

        ``pinned``: the cells held at the cavitation bound (their rows pinned in the factor, their residual
        left to the vapour volume); ``start``: (U, field) to start from (the last active-set pass);
        ``own_factors``: factors at the step's own c1 (not the constant step's).
        """
        factor_weight = chord_factor_weight if mode in CHORD_MODES and not own_factors else weight
        ops = Operators(problem, (pen_old + dt * u_explicit) / c1, weight, form, memory, mode, factor_weight)
        # Warm start: a member's own last field where it was in use, else its nearest neighbour's
        # (the lattice moved on by one position), else the last pressure.
        previous_fields = dict(zip(memory.members, memory.fields))
        older_fields = dict(zip(memory.older_members, memory.older_fields))
        oldest_fields = dict(zip(memory.oldest_members, memory.oldest_fields))
        if ops.members[0] is not None and ops.members[0][0] == "exact":
            # The exact operator moves with the sphere: the last steps' exact operators are its past (their
            # fields are continuous in the penetration), so it is extrapolated in time as a lattice position's
            # field is.  (From the last pressure alone, a first contact's first correction was 10-100 % of the
            # field, and its steps took 4.3 iterations: beads500_ucon at D/32.)
            for fields_of in (previous_fields, older_fields, oldest_fields):
                past = [m for m in fields_of if m is not None and m[0] == "exact"]
                if len(past) == 1:
                    fields_of[ops.members[0]] = fields_of[past[0]]

        def quadratic(key) -> bool:
            """Whether operator ``key``'s field starts from the quadratic through its last three."""
            return (mode in CHORD_MODES and key in older_fields and key in oldest_fields
                    and bool(memory.last_step and memory.older_step))

        moved = {}  # each operator's extrapolated field, made once (a new position's start reads its neighbours')

        def extrapolated(key):
            """The field of operator ``key`` extrapolated in time through its last three, two or one fields."""
            if key not in moved:
                moved[key] = _extrapolated(key)
            return moved[key]

        def _extrapolated(key):
            if mode == "lattice" and not quadratic(key):
                # A lattice position one or two steps into the iteration: its own past is too short for the
                # quadratic, but the other position's is not.  Neighbouring positions' fields move alike in time
                # (the same source, operators a lattice interval apart), so it moves as that one does, and their
                # difference, where it has two past fields, is moved on linearly.  (From its own past alone, the
                # step after a change of interval took 3.5 iterations, 2.1 this way; a step well inside an
                # interval takes 1.2: dense_water.)
                guide = next((m for m in ops.members if m != key and quadratic(m)), None)
                if guide is not None:
                    field = previous_fields[key] + (extrapolated(guide) - previous_fields[guide])
                    if key in older_fields and memory.last_step:
                        field += (dt / memory.last_step) * ((previous_fields[key] - older_fields[key])
                                                            - (previous_fields[guide] - older_fields[guide]))
                    return field
            if quadratic(key):
                # Quadratic (Lagrange through the last three fields): the field moves smoothly while the
                # sphere stays in the lattice interval, and a closer start is an iteration less.
                h1, h2 = memory.last_step, memory.older_step
                w0 = (dt + h1) * (dt + h1 + h2) / (h1 * (h1 + h2))
                w1 = -dt * (dt + h1 + h2) / (h1 * h2)
                w2 = dt * (dt + h1) / ((h1 + h2) * h2)
                return w0 * previous_fields[key] + w1 * older_fields[key] + w2 * oldest_fields[key]
            if key in older_fields and memory.last_step:
                # (the stiff modes: linear, as a quadratic overshoots where the closure bends)
                ratio = dt / memory.last_step
                return previous_fields[key] + ratio * (previous_fields[key] - older_fields[key])
            return previous_fields[key].copy()

        fields = []
        # Whether every field starts from its quadratic extrapolation in time, whose distance to the step's
        # solution measures the step's local time error (a neighbour's or the last pressure's does not).  (A
        # step into a new lattice interval, whose new position starts from its neighbour's field, was let take
        # its time error from the other position's distance: the first correction, which then carries the
        # neighbour's error, made the contraction look a hundred times faster than it was, and a constant-speed
        # scene's contact pressure moved by 0.37 of its time error; the stability report's const C~1e-9 dense.)
        predicted = start is None and pinned is None and speed_predicted
        for member in ops.members:
            if member in previous_fields:
                predicted = predicted and quadratic(member)
                fields.append(extrapolated(member))
            elif previous_fields and member is not None and member[0] == "lattice":
                # A lattice position new to the iteration: its nearest neighbour's last field, or, where the
                # neighbour's other neighbour was in use too (the sphere moved on by one interval), the line
                # through those two positions' fields at this step, each moved on in time: the field is smooth
                # in the sphere's position as well.  (The neighbour's last field alone, moved on in time or not,
                # cost the step 3.3 iterations, the line 2.05: dense_water.)
                nearest = min(previous_fields, key=lambda m: abs(m[1] - member[1]) if m and m[0] == "lattice"
                              else math.inf)
                beyond = ("lattice", 2 * nearest[1] - member[1]) if nearest and nearest[0] == "lattice" else None
                if mode == "lattice" and beyond in previous_fields and quadratic(nearest) and quadratic(beyond):
                    fields.append(2.0 * extrapolated(nearest) - extrapolated(beyond))
                else:
                    fields.append(previous_fields[nearest].copy())
                predicted = False
            else:
                fields.append(history.pressure.copy())
                predicted = False
        u = u_start
        if start is not None:
            u, fields = start[0], [start[1].copy() for _ in ops.members]
        pin = free = None
        if pinned is not None:
            # Pinned rows: a diagonal far above the row's own, so the chord correction there is nil and the
            # cell stays at the bound; the rest of the bed sees it as a Dirichlet value.
            pin = np.zeros(problem.grid.n_cells)
            pin[pinned] = PIN_STIFFNESS * np.abs(ops.diagonal(ops.members[0])[pinned])
            free = np.ones(problem.grid.n_cells, dtype=bool)
            free[pinned] = False
            for f in fields:
                f[pinned] = lowest[pinned]

        def with_pin(stiffness):
            if pin is None:
                return stiffness
            return pin if stiffness is None else stiffness + pin

        def newton_residual(u_trial: float, surface_fields, geometry: Geometry, whole_fields):
            # Newton's law reads the pressure on the sphere's surface only: it is formed there alone, at
            # the trial penetration's weights, and held at the fluid's cavitation bound (which cells the
            # bound holds is settled between the passes of the active-set iteration, below).
            # ``surface_fields``: the members' fields on surface_cells(geometry); ``whole_fields()`` gives
            # them on the grid, for the error that names the worst cell.
            pen = (pen_old + dt * u_trial) / c1
            cells = surface_cells(problem, geometry)
            p = sum(w * f for w, f in zip(ops.weights(pen), surface_fields))
            bound = problem.minimum_pressure[cells]
            if np.any(p < bound):
                if problem.model.cavitation == "error":
                    full = sum(w * f for w, f in zip(ops.weights(pen), whole_fields()))
                    clip_to_bound(problem, full)  # raises, with the worst cell (unless only off the surface)
                p = np.maximum(p, bound)
            contact, force, effective, share = contact_state(problem, geometry, p, on_surface=True)
            acc = problem.gravity - law.force(pen, u_trial, geometry.contact_radius, contact, force,
                                              scene.diameter, effective, share) / scene.mass
            return c1 * u_trial - speed_old - dt * acc

        # What every trial state of the step shares: each operator's storage term and bed.
        stored = [(ops.storage(m) * old / dt if weight else 0.0) for m in ops.members]
        if vapour_before is not None:
            stored = [s + vapour_source for s in stored]
        beds = [ops.bed_volume(m) for m in ops.members]
        last_packing = [None]

        def evaluate(u_trial: float, fields_trial):
            """Everything at a trial state: its geometry, source and the operators' residuals."""
            pen = (pen_old + dt * u_trial) / c1
            geometry = problem.geometry(pen)
            source = Source(problem, geometry, u_trial, dt, coefficients, history, remainder, last_packing[0])
            # The source reads the (interpolated) pressure on its active cells only.
            active = source.active
            pressure_active = sum(w * f[active] for w, f in zip(ops.weights(pen), fields_trial))
            rate, stiffness_active, by_speed_active, log_active = source.evaluate_active(pressure_active)
            last_packing[0] = log_active
            # Each operator takes the source in its own bed (a cell its sphere covers gets none):
            # stored + V S - (c M + K) P, formed in the product's array.
            residuals = []
            for m, f, s, b in zip(ops.members, fields_trial, stored, beds):
                r = ops.apply(m, f, closed_of(geometry))
                np.subtract(s, r, out=r)
                r[active] += rate * (source.bed_volume if b is None else b[active])
                residuals.append(r)
            return dict(pen=pen, geometry=geometry, source=source, stiffness_active=stiffness_active,
                        by_speed_active=by_speed_active, residuals=residuals, bed=bed_of(geometry))

        def norm_of(state) -> float:
            """The largest operator residual's norm on the bed (a pinned cell's residual is its vapour's rate)."""
            bed = state["bed"]
            judged = bed if free is None else bed[free[bed]]
            return max(float(np.linalg.norm(r[judged])) for r in state["residuals"])

        def bed_of(geometry: Geometry) -> np.ndarray:
            """The cells with bed in them (the sphere does not cover them whole)."""
            bed = geometry.derived.get("bed")
            if bed is None:
                bed = geometry.derived["bed"] = np.flatnonzero(geometry.cover.cells.ravel() < 1.0)
            return bed

        def closed_of(geometry: Geometry):
            return geometry.cover.axial[-1] if problem.cut is None else None

        state = evaluate(u, fields)
        # The lattice's chord iteration: full steps, alike in every cell (the undrained form's per-cell Newton
        # is not one).
        lattice_chord = mode in CHORD_MODES and form != "undrained"
        # (a step whose factors are of another c1 contracts by their difference: its contraction is not the
        # next steps', and an earlier step's is not its own)
        exact_factors = factor_weight == weight
        # Whether the fields' corrections are judged: with the closure, or with factors of another c1; a linear
        # source with its own factors is solved by the first correction.
        fields_iterate = closure or not exact_factors
        # What the iteration may leave: the tolerances, or a share of the step's local time error where that
        # is larger (the Newton test of CVODE and RADAU5 is set by the error test's tolerance the same way).
        # The local error is estimated from the predictors' distances: |U - U_start| for the speed and the
        # first correction for the fields (1 - theta of their whole distance, theta the contraction).  A
        # converged step is then within a share of its own time error of the exact step, at every time step:
        # a study of the time step converges at its own order (measured in the README).  Only where the
        # iteration's changes measure its error: the lattice's chord iteration (the undrained form's per-cell
        # Newton converges unevenly, and the stiff modes' line search shortens its changes).
        # Not on a step whose factors are of another c1 (the first correction is then the factors' error as much
        # as the step's), nor in the first contact's mode: its operator moves with the sphere, so its past
        # fields are other operators' and their extrapolation's distance is the cover's change, not a time
        # error (the stability report's dphi=+0 scene: the first correction 8-13 % of the field a step where the
        # contact pressure's time error is 0.13 %; stopped on its share, that history moved by its whole time
        # error).  Both converge to the tolerances.
        shared = predicted and mode == "lattice" and lattice_chord and exact_factors
        time_error_share = MILNE_SHARE * num.iteration_error_share if shared else 0.0
        patience_share = MILNE_SHARE * PATIENCE_TOLERANCES["iteration_error_share"] if shared else 0.0
        patience_u = max(tolerance_u, PATIENCE_TOLERANCES["coupling_tolerance"] * scene.impact_speed)
        patience_fields = max(num.closure_tolerance, PATIENCE_TOLERANCES["closure_tolerance"])
        limit_u, limit_fields = tolerance_u, num.closure_tolerance
        first_changes = None  # (speed, fields): this iteration's first changes
        within_defaults = False  # whether the iteration has met the defaults' tolerances (PATIENCE_TOLERANCES)
        response, previous_correction, previous_step_u = None, math.inf, math.inf
        previous_length = 1.0
        def response_key():
            # (the contact mode's operator moves with the sphere, continuously: its last response is its own)
            members = ("contact",) if mode == "contact" else ops.members
            return members, factor_weight, memory.closure_tag if mode not in CHORD_MODES else 0

        if mode in CHORD_MODES and memory.response_key == response_key():
            # The last step's response to U through the same factors: the speed's Newton step needs only
            # its direction, which changes little from one step to the next (measured: the same iterations,
            # a second right-hand side less a step).  Not in the stiff modes: there the line search needs a
            # descent direction, and an old response stalls it (loose_water at D/24, t = 0.21 s: no step
            # of 1/256 lowered the residual, with the step halved six times).
            response = memory.response
        mixer = AndersonMixer(ANDERSON_DEPTH)
        carries_closure = (closure or pin is not None) and mode not in CHORD_MODES

        def meets(limit_u: float, limit_fields: float) -> bool:
            """The stop's two tests at these limits, on the current iteration's changes (U's and, where they are
            judged, the fields'): the changes themselves below them, or the error they leave.

            The second, contracting fast (the error left below the limit already: one solve saved), only where
            the changes measure the contraction: the lattice's chord iteration, and a stiff step whose last two
            steps were full.  A backtracked step's change is small because it was shortened (taken as
            contraction, it let loose_water's 5 cm probe ring for 25 steps at t = 0.2 s, 7 % above the converged
            value), and the undrained form's per-cell Newton converges unevenly (the gas-state law was met to
            4e-5 of its scale instead of 2e-9).
            """
            if change_u <= limit_u and (not fields_iterate or correction <= limit_fields):
                return True
            return (iteration > 1 and chord and remaining_error(change_u, previous_step_u) <= limit_u
                    and (not fields_iterate or remaining_error(correction, previous_correction) <= limit_fields))

        def finished():
            # (a converged lattice iteration leaves its last state unevaluated: only its bed is read)
            return ops, u, fields, iteration, state if state is not None else {"bed": bed}

        for iteration in range(1, num.max_closure_iterations + 1):
            geometry, source = state["geometry"], state["source"]
            # -d(V S)/dP in the operator's own bed (the mean's, with two operators).
            # (only the stiff modes' factors and the undrained form's local solve read it)
            stiffness = with_pin(source.scatter(state["stiffness_active"], beds[0])
                                 if closure and (carries_closure or form == "undrained") else None)
            if carries_closure and iteration == 1:
                # The factor of a stiff step carries the closure's diagonal at the step's start.  The exact
                # operator is new every step anyway.  The nearest position's factor used to be kept from step
                # to step until the iteration slowed, but its diagonal was then a step old: the chord contracted
                # by 0.2-0.4 an iteration and asked for fresh factors at almost every step all the same
                # (loose_water at D/32 to 0.1 s: 1 223 refreshes in 1 256 steps, 9.4 iterations a step; with
                # the diagonal of the step's start, 1 292 and 5.1).  A stiff step now costs one factorisation,
                # and its iteration then contracts by about 0.1 an iteration.
                ops.refresh(stiffness)
                response = None
            closed = closed_of(geometry)
            residuals = state["residuals"]
            if coupled and response is None:
                # The pressure's linear response to U, solved beside the correction (once a set of factors).
                both = ops.correct([np.column_stack([r, source.scatter(state["by_speed_active"], b)])
                                    for b, r in zip(beds, residuals)], closed, stiffness)
                corrections, response = [b[:, 0] for b in both], [b[:, 1] for b in both]
                memory.response, memory.response_key = response, response_key()
            else:
                corrections = ops.correct(residuals, closed, stiffness)
            if pinned is not None:
                # Exactly nil on the pinned rows (the factor's pin leaves residual / 1e10 of the diagonal, which a
                # stiff row, a liquid's small storage, turns into a correction that never goes).
                for c in corrections + (response if coupled else []):
                    c[pinned] = 0.0
            step_u = 0.0
            if coupled:
                # Newton's law along the pressure's response, R_U(u + s, P + s dP/dU) = 0; its slope by a
                # difference (the cover is taken at u: it moves by dt epsilon / c1, far below a cell).
                # On the surface cells alone (what the law reads): the same sums, element by element, as on
                # the whole grid, without two passes over it an iteration.
                cells = surface_cells(problem, geometry)
                moved = [f[cells] + c[cells] for f, c in zip(fields, corrections)]
                r0 = newton_residual(u, moved, geometry, lambda: [f + c for f, c in zip(fields, corrections)])
                epsilon = max(1e-7 * scene.impact_speed, 1e-12)
                perturbed = [m + epsilon * g[cells] for m, g in zip(moved, response)]
                slope = (newton_residual(u + epsilon, perturbed, geometry, lambda: [
                    f + c + epsilon * g for f, c, g in zip(fields, corrections, response)]) - r0) / epsilon
                step_u = -r0 / slope if slope != 0.0 else 0.0
            steps = [c + step_u * g for c, g in zip(corrections, response)] if coupled else corrections
            length = 1.0
            if carries_closure:
                # Backtracking: the closure is steep where the grains lose contact, and a full
                # Newton step can overshoot across it; accept the first step that lowers the residual.
                # The stiff modes keep a linear predictor and refresh the factor at the first iteration: with
                # the lattice mode's quadratic predictor and its mixing taken unconditionally, the iteration
                # stalled where the grains lose contact (loose_water at D/24, t = 0.21 s, before the
                # sphere's load was in the closure).  Their mixing is only a proposal, judged by the
                # residual like any step.
                state_norm = norm_of(state)
                mixed = None
                if closure and STIFF_MIXING:
                    # Anderson mixing of the full chord steps, tried first: the chord contracts linearly here
                    # (by about 0.08 an iteration on loose_water; mixed, about twice as fast).  Kept only if it
                    # lowers the residual as a full step must; otherwise the plain step and the line search,
                    # and the mixing starts afresh.
                    mixed_u, mixed_fields = mixer.mix(u + step_u, [f + d for f, d in zip(fields, steps)],
                                                      corrections, step_u)
                    if mixer.image_differences:
                        trial = evaluate(mixed_u, mixed_fields)
                        trial_norm = norm_of(trial)
                        if trial_norm <= state_norm * (1.0 - 1e-4) or trial_norm == 0.0:
                            mixed = mixed_u, mixed_fields
                        else:
                            mixer = AndersonMixer(ANDERSON_DEPTH)
                if mixed is not None:
                    u, fields = mixed
                    state = trial
                else:
                    length, trial = backtracking_step(
                        lambda h: evaluate(u + h * step_u, [f + h * d for f, d in zip(fields, steps)]), norm_of,
                        state_norm)
                    u += length * step_u
                    fields = [f + length * d for f, d in zip(fields, steps)]
                    state = trial
                    if length < 1.0:
                        mixer = AndersonMixer(ANDERSON_DEPTH)  # a shortened step is not the map's image
            else:
                u += step_u
                fields = [f + d for f, d in zip(fields, steps)]
                if fields_iterate:
                    # Anderson mixing of the last few iterates: the closure's weak feedback (or the other c1),
                    # which the factors leave out, otherwise costs a linear iteration.
                    u, fields = mixer.mix(u, fields, corrections, step_u)
                # The new state is evaluated only if the iteration goes on (below): the convergence test
                # reads the corrections, and the step's result is evaluated once more after it anyway.
                state = None
            # Judged on the bed: inside the sphere the field is only an extension of it.
            bed = state["bed"] if state is not None else bed_of(problem.geometry((pen_old + dt * u) / c1))
            scale = max(max(largest_on_bed(f, bed) for f in fields), 1e-300)
            correction = length * max(largest_on_bed(c, bed) for c in corrections) / scale
            logger.debug("%s iteration %d: correction %.3g, U step %.3g, step length %g, residual %.3g",
                         mode, iteration, correction, step_u, length,
                         norm_of(state) if state is not None and logger.isEnabledFor(logging.DEBUG) else math.nan)
            change_u = abs(length * step_u)
            if iteration == 1:
                # (from a quadratic start, the fields' first change is their time error's estimate)
                first_changes = (change_u, correction)
            if time_error_share:
                limit_u = max(tolerance_u, time_error_share * abs(u - u_start))
                limit_fields = max(num.closure_tolerance, time_error_share * first_changes[1])
            if lattice_chord and iteration == 2 and exact_factors:
                # How much the second correction leaves of the first: the contraction a first-iteration stop
                # of the next steps is judged on, the larger of this step's and the last measured one's.  The
                # contraction moves within a lattice interval (the interpolation weight moves), and one step's
                # can be the smallest of its interval: the stability report's const C~1e-9 dense at D/16
                # measured 0.006 and then, had its three stops iterated, 0.034, 0.066 and 0.097; those stops left
                # the contact pressure twice its local time error off (porefluid report iteration).
                measured = (change_u / previous_step_u if previous_step_u > 0.0 else 0.0,
                            correction / previous_correction if previous_correction > 0.0 else 0.0)
                last = memory.last_measured_contraction or measured
                memory.contraction = (max(measured[0], last[0]), max(measured[1], last[1]))
                memory.last_measured_contraction = measured
                memory.first_iteration_stops = 0
                memory.measured_first_changes = first_changes
            # (the lattice takes full steps: no line search there)
            chord = lattice_chord or (form != "undrained" and length == 1.0 and previous_length == 1.0)
            if meets(limit_u, limit_fields):
                return finished()
            if (iteration == 1 and lattice_chord and exact_factors and memory.contraction is not None
                    and ops.members == memory.members and memory.first_iteration_stops < FIRST_ITERATION_STOPS
                    and not grown_since_measured(first_changes, memory.measured_first_changes, fields_iterate)
                    and first_iteration_error(change_u, memory.contraction[0]) <= limit_u
                    and (not fields_iterate
                         or first_iteration_error(correction, memory.contraction[1]) <= limit_fields)):
                # The error left after one correction, from the larger of the last two measured contractions (the
                # first iteration's stopping test of Radau IIA codes; Hairer & Wanner, Solving ODEs II, IV.8):
                # where the closure's feedback is weak (a gas at low pressure: the second correction is 1e-6
                # of the first) the second iteration only confirms the first, at the cost of two solves.
                # The contraction is measured afresh every FIRST_ITERATION_STOPS steps and at every change
                # of lattice interval (whose start is a neighbour's field, not an extrapolation).
                memory.first_iteration_stops += 1
                return finished()
            if (lattice_chord and iteration > 2 and correction <= ROUND_OFF_FLOOR
                    and correction > SLOW_CONTRACTION * previous_correction
                    and change_u <= ROUND_OFF_FLOOR * scene.impact_speed):
                # The fields' corrections stopped shrinking far below any stiff closure's stall: they are as
                # converged as the arithmetic allows (U follows them; its own changes shrink unevenly, so they
                # are not judged on), and the tolerance asked for is below that (numerics.closure_tolerance or
                # coupling_tolerance): the step is taken as it is, and the run says so (Simulation's warnings).
                memory.round_off_stops += 1
                memory.round_off_correction = max(memory.round_off_correction, correction)
                return finished()
            if not within_defaults:
                # Whether the iteration has come within the defaults' tolerances (PATIENCE_TOLERANCES) yet, by
                # either of the stop's tests above: where the default run would have stopped.  (With the defaults'
                # own tolerances those tests are the stop's, and this never holds: the step has returned.)
                within_defaults = meets(max(patience_u, patience_share * abs(u - u_start), limit_u),
                                        max(patience_fields, patience_share * first_changes[1], limit_fields))
            if closure and mode in CHORD_MODES and iteration >= LATTICE_PATIENCE and (
                    not within_defaults or iteration >= PATIENCE_EXTENSION * LATTICE_PATIENCE):
                # Too stiff for the lattice's factors: the closure must be in them.  Unless the iteration has come
                # within the defaults' tolerances: a run asking for tighter ones then iterates on where the
                # default run would have stopped, rather than change the discretisation.
                return None
            slow = iteration > 1 and correction > SLOW_CONTRACTION * previous_correction
            if slow and carries_closure:
                # The closure has moved on since the factor was made: rebuild it with its current diagonal, as
                # often as the iteration slows (numerics.max_closure_iterations bounds the factorisations).  Capped
                # at 8 a step, the stability report's air P0=101325 dphi=-0.05 at D/16 cycled on its stale factor
                # for the rest of its 60 iterations (its line search shortening every step to 1/256) and halved the
                # step, at t = 13.5 ms in the converged run and 17.7 ms in the default one, so the two runs parted
                # in time (porefluid report iteration --quick); uncapped, every step of both converges.
                ops.refresh(stiffness)
                response = None
                mixer = AndersonMixer(ANDERSON_DEPTH)  # a new map: its old iterates say nothing of it
            previous_correction, previous_step_u, previous_length = correction, change_u, length
            if state is None:
                state = evaluate(u, fields)
        if within_defaults:
            # Met the defaults' tolerances but not the run's tighter ones in all its iterations (a stiff closure
            # stalls a few 1e-9 short of 1e-10): taken as it is, counted, and said (Simulation's warnings), as at
            # the round-off floor.  Halving the step instead changed the time grid where the default run's did
            # not: the stability report's dphi=-0.05 at D/48, 11 halvings against 9.
            memory.tolerance_stops += 1
            memory.tolerance_stop_correction = max(memory.tolerance_stop_correction, correction)
            return finished()
        raise ConvergenceError(f"{scene.name}: the pressure-sphere-packing iteration did not converge in "
                              f"{num.max_closure_iterations} iterations (numerics.max_closure_iterations; "
                              f"last relative correction {correction:.2g})")

    # The operators are chosen at the explicit predictor (so the discretisation does not depend on how the
    # iteration starts); the iteration starts from the quadratic through U^{n-1}, U^n with slope a^n at t_n,
    # whose error is O(dt^3) where the explicit one's is O(dt^2).
    u_explicit = speed + dt * acceleration_now if coupled else scene.impact_speed
    u_start = u_explicit
    # (the explicit predictor of a first step is a first-order one: its distance is not the local error)
    speed_predicted = not coupled or (previous is not None and memory.last_step > 0.0)
    if coupled and previous is not None and memory.last_step > 0.0:
        h1 = memory.last_step
        u_start += dt * dt * (previous[1] - speed + acceleration_now * h1) / (h1 * h1)

    def free_attempt(start=None):
        nonlocal mode
        outcome = attempt(mode, start=start)
        if outcome is None and mode in CHORD_MODES and chord_factor_weight != weight:
            # The factors of the constant step's c1 slowed the chord past its patience: the step's own first,
            # before the lattice is given up for the stiff mode's (another discretisation).
            outcome = attempt(mode, start=start, own_factors=True)
        if outcome is None:
            memory.stiff_contact |= mode == "contact"
            mode = "exact" if mode == "contact" else "nearest"
            outcome = attempt(mode, start=start)
        return outcome

    # The active set (the cells held at the bound) starts as the cells that hold vapour; a primal-dual
    # active-set iteration (Hintermueller, Ito & Kunisch, SIAM J. Optim. 13, 865, 2002) then adds the cells
    # that fall below the bound and releases those whose vapour would go negative, each pass a solve with
    # those rows pinned.  Without cavitation this is the one free attempt of before, and costs nothing.
    pinned = None
    if pinning and history.vapour_volume is not None:
        held = vapour_before > 0.0
        if held.any():
            # (and the cells the linear extrapolation of the pressure takes below the bound: a cavity grows
            # at its rim, and each cell guessed right is a pass saved)
            ratio = dt / memory.last_step if memory.last_step else 0.0
            extrapolated_pressure = history.pressure + ratio * (history.pressure - history.previous_pressure)
            held |= (extrapolated_pressure < lowest) & uncovered
        pinned = np.flatnonzero(held)
        pinned = pinned if len(pinned) else None
    outcome = free_attempt() if pinned is None else attempt("exact", pinned)
    if mode == "nearest":
        memory.stiff_steps += 1
        memory.steps_since_stiff = 0
    else:
        memory.steps_since_stiff += 1
    iterations, passes, vapour = 0, 1, None
    none_below = False  # whether the step ended with no cell held and none below the bound (nothing to clip)
    while True:
        ops, u, fields, pass_iterations, state = outcome
        iterations += pass_iterations
        pen = (pen_old + dt * u) / c1
        pressure = sum(w * f for w, f in zip(ops.weights(pen), fields))
        if not pinning:
            break
        if pinned is None and not np.any(pressure < lowest):
            none_below = True
            break  # (no cell held, and none below the bound: none can join, the step's set is settled)
        bed = state["bed"]
        # A cell within the iteration's tolerance of the bound is degenerate (held or free, the fields differ
        # by that tolerance): it keeps its state, or the set cycles (a gas pushed into vacuum at constant
        # speed ran 90 of its 424 steps to the pass limit).  Joining asks for P below the bound by the band,
        # leaving for the vapour's rate to be negative by the band's worth of residual.
        band = DEGENERATE_BAND * num.closure_tolerance * max(float(np.max(np.abs(pressure[bed]))), 1e-300)
        joining = bed[pressure[bed] < lowest[bed] - band]
        vapour = None
        if pinned is not None:
            pressure[pinned] = lowest[pinned]
            rate = -state["residuals"][0][pinned]  # (theta^{n+1} - theta^n) / dt + theta^n / dt
            vapour = np.zeros(problem.grid.n_cells)
            vapour[pinned] = np.maximum(rate * dt, 0.0)
            in_bed = np.zeros(problem.grid.n_cells, dtype=bool)
            in_bed[bed] = True
            vapour[~in_bed] = 0.0
            leaving = rate < -band * np.abs(ops.diagonal(ops.members[0])[pinned])
            kept = pinned[~leaving & in_bed[pinned]]
            update = np.union1d(kept, joining)
        else:
            update = joining
        if (pinned is None and not len(update)) or (pinned is not None and np.array_equal(update, pinned)):
            break
        if passes == MAX_ACTIVE_SET_PASSES:
            logger.info("%s: the cavitating cells did not settle in %d passes (a step of %.3g s; %d cells still "
                        "change): the rest is clipped", scene.name, passes, dt,
                        len(np.setxor1d(update, pinned if pinned is not None else [])))
            break
        passes += 1
        pinned = update if len(update) else None
        start = (u, pressure)
        outcome = free_attempt(start) if pinned is None else attempt("exact", pinned, start)
    if passes > 1 or pinned is not None:
        # The pinned factors are this step's alone: the next step makes its own (a stiff closure's
        # diagonal is made again at its first iteration).
        memory.closure_diagonal = None
        memory.response_key = ()
        memory.closure_tag += 1
        problem.cut.drop_factors(before_tag=memory.closure_tag)
    if vapour is not None and not vapour.any():
        vapour = None  # all condensed: theta^{n+1} = 0 (backward Euler needs no older vapour)
    if none_below:
        cavitating = 0
    elif pinning:
        # Held cells, and any bed cell a pass that did not settle left below the bound; the cells inside
        # the sphere are clipped too (their field is only an extension of the bed's) but do not cavitate.
        below = np.count_nonzero(pressure[state["bed"]] < lowest[state["bed"]])
        pressure, _ = clip_to_bound(problem, pressure)
        cavitating = below + (len(pinned) if pinned is not None else 0)
    else:
        pressure, cavitating = clip_to_bound(problem, pressure)
    geometry = problem.geometry(pen)
    source = Source(problem, geometry, u, dt, coefficients, history, remainder)
    _, _, _, log_active = source.evaluate(pressure)
    contact, force, effective, share = contact_state(problem, geometry, pressure)
    acc = problem.gravity - law.force(pen, u, geometry.contact_radius, contact, force, scene.diameter,
                                      effective, share) / scene.mass
    memory.oldest_members, memory.oldest_fields = memory.older_members, memory.older_fields
    memory.older_members, memory.older_fields, memory.older_step = memory.members, memory.fields, memory.last_step
    memory.members, memory.fields, memory.last_step = ops.members, fields, dt
    log_packing = source.log_packing(log_active)
    solution = PressureSolution(pressure, log_packing, geometry.contact_radius, contact, force, cavitating, vapour,
                                contact_packing_fraction(problem, geometry, log_packing))
    return StepResult(u, pen, acc if coupled else 0.0, solution, iterations, passes)


def check_finite(result: StepResult, name: str, t: float, dt: float) -> None:
    """Raise :class:`SimulationError` on a non-finite pressure or speed."""
    if not np.all(np.isfinite(result.solution.pressure)) or not math.isfinite(result.speed):
        raise SimulationError(f"{name}: non-finite pressure or speed at t = {t + dt:.4g} s "
                              f"(dt = {dt:.3g} s); try a smaller numerics.time_step")
