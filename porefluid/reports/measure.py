"""One measured run: the quantities the accuracy and stability reports compare.

A :class:`Measurement` keeps, from one :class:`~porefluid.numerics.Simulation`
run, the summary values a user reads (max penetration, max deceleration, peak
pore pressure), the contact-pressure history, probe signals, the step the
controller chose, and the pore-pressure field sampled on a fixed set of points
at fixed times.  Fields from grids of different cell sizes (graded, so not
nested) and runs with different time steps can then be compared point by
point: each is interpolated bilinearly in space from its own cell centres and
linearly in time between the two accepted steps around the wanted time, both
second-order accurate, i.e. more accurate than what is measured (the solution
converges at first order in space, see :mod:`porefluid.numerics.shape_factor`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..numerics import Simulation
from ..numerics.trackers import StepState
from ..scenario.schema import Scenario


def linear_interpolation_matrix(centres: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Weights (n_points, n_centres) of 1D linear interpolation, held constant beyond the ends."""
    centres = np.asarray(centres, dtype=float)
    points = np.clip(np.asarray(points, dtype=float), centres[0], centres[-1])
    upper = np.clip(np.searchsorted(centres, points, side="right"), 1, len(centres) - 1)
    lower = upper - 1
    span = centres[upper] - centres[lower]
    weight = np.where(span > 0, (points - centres[lower]) / np.where(span > 0, span, 1.0), 0.0)
    matrix = np.zeros((len(points), len(centres)))
    rows = np.arange(len(points))
    matrix[rows, lower] += 1.0 - weight
    matrix[rows, upper] += weight
    return matrix


@dataclass(frozen=True)
class SamplingWindow:
    """A uniform tensor grid of sample points (r, z) under the impact, and L2 weights.

    Points sit at the centres of ``n x n`` squares covering 0 <= r <= extent,
    -extent <= z <= 0; the L2 weight of a point is its annulus volume
    2 pi r dr dz, so norms are those of the axisymmetric field in the window.
    """

    extent: float
    n: int

    @property
    def r(self) -> np.ndarray:
        return (np.arange(self.n) + 0.5) * self.extent / self.n

    @property
    def z(self) -> np.ndarray:
        return -(np.arange(self.n) + 0.5) * self.extent / self.n

    @property
    def weights(self) -> np.ndarray:
        """(n_z, n_r) volumes 2 pi r dr dz of the sample squares, m^3."""
        h = self.extent / self.n
        return np.broadcast_to(2.0 * math.pi * self.r[None, :] * h * h, (self.n, self.n))


class FieldSampler:
    """Tracker: the pressure field on a :class:`SamplingWindow` at given times.

    Between the two accepted steps that bracket a wanted time the sampled field
    is interpolated linearly in time; a wanted time the run does not reach is
    left as NaN.
    """

    def __init__(self, grid, window: SamplingWindow, times):
        self.times = np.sort(np.asarray(times, dtype=float))
        self.window = window
        # Bilinear on a tensor grid = linear along z, then along r.
        self._weights_r = linear_interpolation_matrix(grid.r, window.r)
        self._weights_z = linear_interpolation_matrix(grid.z, window.z)
        self._n_z, self._n_r = grid.n_z, grid.n_r
        self.fields = np.full((len(self.times), window.n, window.n), np.nan)
        self._previous: tuple[float, np.ndarray] | None = None

    def _sample(self, pressure: np.ndarray) -> np.ndarray:
        image = pressure.reshape(self._n_z, self._n_r)
        return self._weights_z @ image @ self._weights_r.T

    def start(self, state: StepState) -> None:
        self._previous = (state.time, self._sample(state.pressure))

    def handle(self, state: StepState) -> None:
        t0, f0 = self._previous
        t1, f1 = state.time, self._sample(state.pressure)
        for k, wanted in enumerate(self.times):
            if t0 < wanted <= t1:
                w = (wanted - t0) / (t1 - t0)
                self.fields[k] = (1.0 - w) * f0 + w * f1
        self._previous = (t1, f1)

    def finish(self, state: StepState) -> None:
        pass


@dataclass
class Measurement:
    """What one run gave, for comparison with others (SI units)."""

    label: str
    scenario: Scenario
    cell_size: float
    time_step: float
    pressure_model: str
    max_penetration: float
    max_deceleration: float
    peak_pressure: float
    stop_time: float
    wall_time: float            # solver construction (grid, FiPy assembly) + time loop, s
    n_steps: int
    n_cells: int
    field_times: np.ndarray
    fields: np.ndarray          # (n_times, n, n) on the sampling window, Pa
    time: np.ndarray            # accepted step times, s
    contact_pressure: np.ndarray
    probe_pressure: np.ndarray
    summary: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)


def measure(scenario: Scenario, label: str = "", window: SamplingWindow | None = None,
            field_times=(), progress=None) -> Measurement:
    """Run one scene and keep what the reports compare (``progress(fraction)`` while it runs)."""
    start = time.perf_counter()
    simulation = Simulation(scenario)
    trackers = []
    sampler = None
    if window is not None and len(field_times):
        sampler = FieldSampler(simulation.grid, window, field_times)
        trackers.append(sampler)
    result = simulation.run(trackers=trackers, progress=progress)
    wall = time.perf_counter() - start
    s, d = result.summary, result.diagnostics
    numerics = simulation.scene.numerics
    return Measurement(
        label=label or scenario.name, scenario=scenario, cell_size=numerics.cell_size, time_step=numerics.max_time_step,
        pressure_model=numerics.pressure_model, max_penetration=s["max_penetration"],
        max_deceleration=s["max_deceleration"], peak_pressure=s["peak_pressure"], stop_time=s["stop_time"],
        wall_time=wall, n_steps=d["n_steps"], n_cells=d["n_cells"],
        field_times=sampler.times if sampler else np.zeros(0),
        fields=sampler.fields if sampler else np.zeros((0, 0, 0)),
        time=result.trajectory["time"], contact_pressure=result.trajectory["contact_pressure"],
        probe_pressure=result.probe_pressure, summary=dict(s), diagnostics=dict(d))
