"""The time loop: steps from contact to the stop rule or the end time, observed by trackers."""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
from threadpoolctl import threadpool_limits

from ..physics.numbers import SceneNumbers
from ..scenario.feasibility import check_feasible
from ..scenario.resolve import Scene, resolve
from ..scenario.schema import Scenario
from .coupled_step import (
    ConvergenceError,
    History,
    SimulationError,
    SolverMemory,
    StepResult,
    check_finite,
    coupled_step,
)
from .grid import AxisymmetricGrid
from .problem import DiscreteProblem
from .summary import Summary
from .timestepping import StepLadder, bdf_coefficients
from .trackers import (
    ExtremesTracker,
    ProbeTracker,
    ProgressTracker,
    SnapshotTracker,
    StepState,
    TrajectoryTracker,
)

logger = logging.getLogger(__name__)

#: Times a step whose iteration does not converge is halved before the run gives up.
MAX_STEP_HALVINGS = 6


class Cancelled(SimulationError):
    """The run was interrupted by its caller."""


@dataclass
class SimulationResult:
    """Everything a run produced, in memory (SI units); :mod:`porefluid.results.files` writes it."""

    scene: Scene
    grid: AxisymmetricGrid
    trajectory: dict
    probe_positions: np.ndarray
    probe_pressure: np.ndarray
    snapshot_times: np.ndarray
    snapshot_pressure: np.ndarray
    snapshot_packing: np.ndarray | None
    summary: Summary
    diagnostics: dict = field(default_factory=dict)
    snapshot_vapour: np.ndarray | None = None  # vapour per unit cell volume, only when something cavitated

    @property
    def scenario(self) -> Scenario:
        return self.scene.scenario

    @property
    def numbers(self) -> SceneNumbers:
        return self.scene.numbers

    @property
    def motion_is_coupled(self) -> bool:
        return self.scene.coupled


def stop_crossing(old_time: float, old_speed: float, speed: float, dt: float, stop_speed: float) -> float:
    """The time, interpolated linearly in the step, at which the speed fell to ``stop_speed``.

    A sphere already below it before the step (it crept on until the braking
    rule held) stops at the step's end.
    """
    if old_speed < stop_speed or old_speed <= speed:
        return old_time + dt
    return old_time + (old_speed - stop_speed) / (old_speed - speed) * dt


def ramp_factorizations(operator) -> int:
    """Factorisations at any storage weight c1/dt but the run's smallest: those of the start-up ramp.

    A factor is of c1/dt M + K, so each step size of the ramp needs its own (at BDF2's constant-step c1, the
    step after each change of size included, and backward Euler's on the first step), where the run's longest
    steps, taken at one size, share one weight (one factor per lattice position).  A step retried shorter also
    counts here.
    """
    weights = getattr(operator, "factorization_weights", None)
    return sum(weights.values()) - weights[min(weights)] if weights else 0


class Simulation:
    """One scene's discrete problem and its time loop.

    Refuses what cannot run (unresolved contact, too many steps, memory)
    before a grid is built (:func:`porefluid.scenario.check_feasible`).
    """

    def __init__(self, scene: Scene | Scenario):
        self.scene = scene if isinstance(scene, Scene) else resolve(scene)
        self.feasibility = check_feasible(self.scene)
        for warning in self.feasibility.warnings:
            logger.warning("%s: %s", self.scene.name, warning)
        self.problem = DiscreteProblem(self.scene)
        num = self.scene.numerics
        self.ladder = StepLadder(num.max_time_step, num.initial_time_step_fraction, num.ramp_fraction, num.end_time)

    @property
    def grid(self) -> AxisymmetricGrid:
        return self.problem.grid

    def run(self, trackers=(), progress=None, cancel=None) -> SimulationResult:
        """Integrate to the end time or the stop rule (BLAS on one thread, see :func:`_run`).

        ``trackers``: extra :class:`~porefluid.numerics.trackers.Tracker` objects;
        ``progress``: optional ``callback(fraction)``; ``cancel``: optional
        ``callable() -> bool``, checked between steps (True raises :class:`Cancelled`).
        """
        # The loop's dense algebra is small (vectors of the grid, a few dozen columns): BLAS threads
        # cost more than they give, and stall outright when the other cores are busy.
        with threadpool_limits(limits=1, user_api="blas"):
            return self._run(trackers, progress, cancel)

    def _run(self, trackers, progress, cancel) -> SimulationResult:
        wall_start = time.perf_counter()
        scene, problem, num = self.scene, self.problem, self.scene.numerics
        n_cells = problem.grid.n_cells
        zero = np.zeros(n_cells)
        log_phi = np.full(n_cells, problem.log_initial_packing) if scene.model.packing_evolution else None
        history = History(zero, zero, log_phi, log_phi)
        t, penetration, speed = 0.0, 0.0, scene.impact_speed
        acceleration = problem.gravity if scene.coupled else 0.0
        previous, dt_previous = None, None
        memory = SolverMemory()

        trajectory, extremes = TrajectoryTracker(), ExtremesTracker()
        probes = (ProbeTracker(scene.scenario.output.probes, problem.grid.interpolation_matrix(
            scene.scenario.output.probes)) if scene.scenario.output.probes else None)
        snapshots = SnapshotTracker(scene.scenario.output.snapshots, num.end_time, log_phi is not None,
                                    problem.grid.cell_volumes.ravel())
        observers = [trajectory, snapshots, extremes] + ([probes] if probes else []) + list(trackers)
        if progress is not None:
            observers.append(ProgressTracker(progress, num.end_time))

        state = StepState(step=0, time=0.0, time_step=0.0, penetration=0.0, speed=speed, acceleration=acceleration,
                          contact_radius=0.0, contact_pressure=0.0, pressure=zero, log_packing_fraction=log_phi,
                          coupling_iterations=0, cavitating_cells=0,
                          contact_packing_fraction=scene.scenario.grains.packing_fraction)
        for tracker in observers:
            tracker.start(state)

        stop_reason, stop_time = "end_time", math.nan
        step, evaluations, most_evaluations, steps_used, rejected_steps = 0, 0, 0, set(), 0
        extra_passes = 0
        while t < num.end_time * (1 - 1e-12):
            if step >= num.max_steps:
                stop_reason = "max_steps"
                logger.warning("%s: stopped after numerics.max_steps = %d steps at t = %.4g s", scene.name, step, t)
                break
            if cancel is not None and cancel():
                raise Cancelled(f"run of {scene.name} cancelled at t = {t:.4g} s")
            dt = self.ladder.next(t, dt_previous)
            for halving in range(MAX_STEP_HALVINGS + 1):
                ratio = None if (dt_previous is None or num.time_order == 1) else dt / dt_previous
                coefficients = bdf_coefficients(num.time_order, ratio)
                try:
                    result: StepResult = coupled_step(problem, penetration, speed, acceleration, previous, dt,
                                                      coefficients, history, memory)
                    break
                except ConvergenceError as error:
                    # The closure is steepest where the grains lose contact; a shorter step starts closer.
                    if halving == MAX_STEP_HALVINGS:
                        raise
                    logger.info("%s: %s; retrying t = %.6g s with the step halved to %.3g s",
                                scene.name, error, t, dt / 2)
                    dt *= 0.5
                    rejected_steps += 1
            check_finite(result, scene.name, t, dt)
            previous, old_time, old_speed = (penetration, speed), t, speed
            t, penetration, speed, acceleration = t + dt, result.penetration, result.speed, result.acceleration
            at_bottom = penetration >= problem.bottom_depth
            if at_bottom:
                # The container's bottom: the sphere's tip cannot go below it, and it stops there (the
                # step is cut at the crossing, interpolated linearly; the pressure is the step's).
                t = old_time + (problem.bottom_depth - previous[0]) / (penetration - previous[0]) * dt
                penetration, speed = problem.bottom_depth, 0.0
            solution = result.solution
            history = history.advanced(solution.pressure, solution.log_packing, solution.vapour_volume)
            dt_previous = dt
            step += 1
            evaluations += result.evaluations
            extra_passes += result.active_set_passes - 1
            most_evaluations = max(most_evaluations, result.evaluations)
            steps_used.add(dt)
            state = StepState(step=step, time=t, time_step=dt, penetration=penetration, speed=speed,
                              acceleration=acceleration, contact_radius=solution.contact_radius,
                              contact_pressure=solution.contact_pressure, pressure=solution.pressure,
                              log_packing_fraction=solution.log_packing, coupling_iterations=result.evaluations,
                              cavitating_cells=solution.cavitating_cells, pressure_force=solution.pressure_force,
                              vapour_volume=solution.vapour_volume,
                              contact_packing_fraction=solution.contact_packing_fraction)
            for tracker in observers:
                tracker.handle(state)
            if at_bottom:
                stop_reason, stop_time = "bottom", t
                break
            # Stopped: slow, and braking hard enough to come to rest within half the time it has run
            # (a sphere that sinks steadily below the stop speed is not stopped).
            if scene.coupled and speed < num.stop_speed and acceleration < 0.0 and speed < -0.5 * acceleration * t:
                stop_reason = "stopped"
                stop_time = stop_crossing(old_time, old_speed, speed, dt, num.stop_speed)
                break

        for tracker in observers:
            tracker.finish(state)
        diagnostics = {"stop_reason": stop_reason, "n_steps": step, "wall_time": time.perf_counter() - wall_start,
                       "closure_refreshes": memory.refreshes, "stiff_steps": memory.stiff_steps,
                       "round_off_stops": memory.round_off_stops,
                       "round_off_correction": memory.round_off_correction,
                       "tolerance_stops": memory.tolerance_stops,
                       "tolerance_stop_correction": memory.tolerance_stop_correction,
                       "rejected_steps": rejected_steps,
                       # Solves beyond a step's first that a change of the cells held at the cavitation bound cost.
                       "cavitation_extra_passes": extra_passes,
                       "coupling_evaluations": evaluations, "max_coupling_evaluations": most_evaluations,
                       "min_time_step_used": float(min(steps_used)) if steps_used else math.nan,
                       "n_distinct_time_steps": len(steps_used)}
        return self._result(trajectory, probes, snapshots, extremes, stop_time, diagnostics)

    def _path_warnings(self, arrays) -> tuple[str, ...]:
        """A warning, logged, if the sphere's tip went deeper than the path cells were planned for."""
        num = self.scene.numerics
        if num.path_cell_size is None or num.path_depth is None:
            return ()
        planned = num.path_depth - num.core_size
        deepest = float(arrays["penetration"].max())
        if deepest <= planned * (1.0 + 1e-9):  # a prescribed speed ends exactly there, to round-off
            return ()
        warning = (f"the sphere's tip reached {deepest:.4g} m, below the {planned:.4g} m its path cells were "
                   f"planned for (numerics.path_depth = {num.path_depth:.4g} m less the core): set "
                   f"numerics.path_depth to at least {deepest + num.core_size:.4g} m")
        logger.warning("%s: %s", self.scene.name, warning)
        return (warning,)

    def _iteration_stop_warnings(self, diagnostics) -> tuple[str, ...]:
        """Warnings, logged, for steps whose iteration stopped short of the tolerances: at its round-off floor, or
        within the default tolerances but not the run's tighter ones in all its iterations."""
        num = self.scene.numerics
        tolerances = (f"numerics.closure_tolerance = {num.closure_tolerance:.3g} or coupling_tolerance = "
                      f"{num.coupling_tolerance:.3g}")
        kinds = (("round_off_stops", "round_off_correction",
                  "stopped at their iteration's round-off floor", f"short of {tolerances}: tolerances below about "
                  f"1e-11 buy nothing here"),
                 ("tolerance_stops", "tolerance_stop_correction",
                  f"met the default tolerances but not {tolerances} in numerics.max_closure_iterations = "
                  f"{num.max_closure_iterations} iterations", "and were taken as they were"))
        warnings = []
        for count, correction, what, tail in kinds:
            if diagnostics[count]:
                warnings.append(f"{diagnostics[count]} of {diagnostics['n_steps']} steps {what} (relative "
                                f"corrections up to {diagnostics[correction]:.2g}), {tail}")
                logger.warning("%s: %s", self.scene.name, warnings[-1])
        return tuple(warnings)

    def _result(self, trajectory, probes, snapshots, extremes, stop_time, diagnostics) -> SimulationResult:
        scene, problem = self.scene, self.problem
        arrays = trajectory.arrays()
        max_penetration = float(arrays["penetration"].max())
        if diagnostics["stop_reason"] == "bottom":
            max_penetration = problem.bottom_depth
        elif math.isfinite(stop_time):
            # The run ends on the step after U fell below the stop speed; its
            # penetration overshoots the stop by up to stop_speed * dt (first
            # order in dt); at the interpolated stop time it is second order.
            max_penetration = float(np.interp(stop_time, arrays["time"], arrays["penetration"]))
        contact = arrays["contact_pressure"]
        summary = Summary(
            max_penetration=max_penetration,
            max_deceleration=float((-arrays["acceleration"]).max()) if scene.coupled else math.nan,
            stop_time=float(stop_time), peak_pressure=float(extremes.peak),
            min_pressure=float(extremes.minimum[0]), max_pressure=float(extremes.maximum[0]),
            peak_contact_pressure=float(contact[np.argmax(np.abs(contact))]),
            final_speed=float(arrays["velocity"][-1]), final_time=float(arrays["time"][-1]),
            stop_reason=diagnostics["stop_reason"])
        op = problem.operator
        diagnostics.update({
            "end_time": scene.numerics.end_time, "max_time_step": scene.numerics.max_time_step,
            "n_factorizations": op.n_factorizations, "n_triangular_solves": op.n_solves,
            "n_exact_factorizations": getattr(op, "n_exact_factorizations", 0),
            "n_low_rank_operators": getattr(op, "n_low_rank_operators", 0),
            "n_ramp_factorizations": ramp_factorizations(op),
            "assembly_time": op.assembly_time, "factorization_time": op.factorization_time,
            "solve_time": op.solve_time,
            "geometry_time": problem.geometry_time, "closure_time": problem.closure_time,
            "max_cavitating_cells": int(arrays["cavitating_cells"].max()) if len(arrays["cavitating_cells"]) else 0,
            "shape_factor": problem.shape_factor, "n_cells": problem.grid.n_cells,
            "model_preset": scene.model.preset, "geometry": scene.model.geometry,
            "pressure_model": scene.numerics.pressure_model,
            "pressure_model_reason": scene.numerics.pressure_model_reason,
            "linear_solver": op.linear_solver,  # (the operator's own: what its factors were made with)
            "time_order": scene.numerics.time_order,
            # Doubts about the result itself (porefluid.scenario.feasibility.validity_warnings), kept with it.
            "validity_warnings": " | ".join(self.feasibility.warnings + self._path_warnings(arrays)
                                            + self._iteration_stop_warnings(diagnostics))})
        logger.info("%s: %s after %d steps, %.3g s wall", scene.name, diagnostics["stop_reason"],
                    diagnostics["n_steps"], diagnostics["wall_time"])
        shape = (len(snapshots.times), problem.grid.n_z, problem.grid.n_r)
        packing = np.array(snapshots.packing).reshape(shape) if snapshots.store_packing and snapshots.packing else None
        vapour = np.array(snapshots.vapour).reshape(shape) if snapshots.any_vapour else None
        return SimulationResult(
            scene=scene, grid=problem.grid, trajectory=arrays,
            probe_positions=probes.positions if probes else np.zeros((0, 2)),
            probe_pressure=probes.values() if probes else np.zeros((len(arrays["time"]), 0)),
            snapshot_times=np.array(snapshots.times), snapshot_pressure=np.array(snapshots.pressure).reshape(shape),
            snapshot_packing=packing, summary=summary, diagnostics=diagnostics, snapshot_vapour=vapour)


def run_scenario(scenario: Scenario | Scene, trackers=(), progress=None, cancel=None) -> SimulationResult:
    """Build and run one scene."""
    return Simulation(scenario).run(trackers=trackers, progress=progress, cancel=cancel)
