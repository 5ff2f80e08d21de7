"""Observers of a run: each gets ``start``, ``handle`` (every step) and ``finish``.

The loop (:mod:`porefluid.numerics.controller`) owns only the physical state;
whatever is recorded, probed, snapshotted or reported goes through a tracker,
which reads the state it is handed and never changes it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np


@dataclass
class StepState:
    """What a tracker sees after each accepted step (SI units).

    ``pressure`` (and ``log_packing_fraction``) are the solver's live arrays:
    copy them to keep them.  ``acceleration`` is positive downward (d2 delta/dt2).
    """

    step: int
    time: float
    time_step: float
    penetration: float
    speed: float
    acceleration: float
    contact_radius: float
    contact_pressure: float
    pressure: np.ndarray
    log_packing_fraction: np.ndarray | None
    coupling_iterations: int
    cavitating_cells: int
    pressure_force: float = 0.0
    vapour_volume: np.ndarray | None = None  # per cell, m^3 (None: nothing has cavitated)
    contact_packing_fraction: float = float("nan")  # phi averaged over the sphere's leading surface

    @property
    def packing_fraction(self) -> np.ndarray | None:
        """phi per cell (computed on demand: most steps nobody asks)."""
        return None if self.log_packing_fraction is None else np.exp(self.log_packing_fraction)


class Tracker(Protocol):
    def start(self, state: StepState) -> None: ...
    def handle(self, state: StepState) -> None: ...
    def finish(self, state: StepState) -> None: ...


class TrajectoryTracker:
    """The impactor's trajectory and the contact pressure at every step."""

    def __init__(self):
        self.rows: list[tuple] = []

    def _record(self, s: StepState) -> None:
        self.rows.append((s.time, s.penetration, s.speed, s.acceleration, s.contact_radius,
                          s.contact_pressure, s.pressure_force, s.time_step, s.coupling_iterations,
                          s.cavitating_cells, 0.0 if s.vapour_volume is None else float(s.vapour_volume.sum()),
                          s.contact_packing_fraction))

    start = handle = _record

    def finish(self, state: StepState) -> None:
        pass

    def arrays(self) -> dict[str, np.ndarray]:
        names = ("time", "penetration", "velocity", "acceleration", "contact_radius",
                 "contact_pressure", "pressure_force", "time_step", "coupling_iterations", "cavitating_cells",
                 "vapour_volume", "contact_packing_fraction")
        table = np.array(self.rows, dtype=float).reshape(-1, len(names))
        return {name: table[:, k] for k, name in enumerate(names)}


class ProbeTracker:
    """Pore pressure at fixed points, interpolated bilinearly from cell centres."""

    def __init__(self, positions, weights: np.ndarray):
        self.positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        self.weights = weights
        self.rows: list[np.ndarray] = []

    def _record(self, s: StepState) -> None:
        self.rows.append(self.weights @ s.pressure)

    start = handle = _record

    def finish(self, state: StepState) -> None:
        pass

    def values(self) -> np.ndarray:
        return np.array(self.rows).reshape(-1, len(self.positions))


class SnapshotTracker:
    """Whole pressure fields at evenly spaced simulation times, and the last one.

    With ``cell_volumes``, also the vapour fraction theta / V_cell of each cell (the pores' vapour per unit
    volume of the whole cell, the sphere's part included, so that its volume integral is the vapour volume);
    :attr:`any_vapour` says whether any snapshot holds some.
    """

    def __init__(self, n_snapshots: int, end_time: float, store_packing: bool,
                 cell_volumes: np.ndarray | None = None):
        self.times_wanted = np.linspace(0.0, end_time, n_snapshots) if n_snapshots > 0 else np.array([])
        self.store_packing = store_packing
        self.cell_volumes = cell_volumes
        self.times: list[float] = []
        self.pressure: list[np.ndarray] = []
        self.packing: list[np.ndarray] = []
        self.vapour: list[np.ndarray] = []
        self.any_vapour = False
        self._next = 0

    def _store(self, s: StepState) -> None:
        self.times.append(s.time)
        self.pressure.append(s.pressure.copy())
        if self.store_packing:
            self.packing.append(s.packing_fraction)
        if self.cell_volumes is not None:
            if s.vapour_volume is None:
                self.vapour.append(np.zeros_like(s.pressure))
            else:
                self.vapour.append(s.vapour_volume / self.cell_volumes)
                self.any_vapour = self.any_vapour or bool(np.any(s.vapour_volume > 0.0))

    def start(self, s: StepState) -> None:
        self.handle(s)

    def handle(self, s: StepState) -> None:
        stored = False
        while self._next < len(self.times_wanted) and s.time >= self.times_wanted[self._next] * (1 - 1e-12):
            self._next += 1
            stored = True
        if stored:
            self._store(s)

    def finish(self, s: StepState) -> None:
        if len(self.times_wanted) and (not self.times or self.times[-1] < s.time):
            self._store(s)


class ExtremesTracker:
    """The most negative and most positive pore pressure anywhere, and when."""

    def __init__(self):
        self.minimum = (0.0, 0.0)  # (pressure, time)
        self.maximum = (0.0, 0.0)

    def start(self, s: StepState) -> None:
        self.handle(s)

    def handle(self, s: StepState) -> None:
        low, high = float(s.pressure.min()), float(s.pressure.max())
        if low < self.minimum[0]:
            self.minimum = (low, s.time)
        if high > self.maximum[0]:
            self.maximum = (high, s.time)

    def finish(self, s: StepState) -> None:
        pass

    @property
    def peak(self) -> float:
        """The signed extreme: the larger in magnitude of the minimum and maximum."""
        return self.minimum[0] if -self.minimum[0] > self.maximum[0] else self.maximum[0]


class ProgressTracker:
    """Calls ``callback(fraction_done)`` as simulation time advances (for a progress bar)."""

    def __init__(self, callback: Callable[[float], None], end_time: float, interval: float = 0.01):
        self.callback = callback
        self.end_time = end_time
        self.interval = interval
        self._last = -1.0

    def start(self, s: StepState) -> None:
        self.callback(0.0)

    def handle(self, s: StepState) -> None:
        fraction = min(s.time / self.end_time, 1.0)
        if fraction - self._last >= self.interval:
            self._last = fraction
            self.callback(fraction)

    def finish(self, s: StepState) -> None:
        self.callback(1.0)
