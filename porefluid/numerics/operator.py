"""The discrete compressible Darcy--Reynolds operator and its linear solves.

chi (1 - phi0) dP/dt = div((kappa/eta) grad P) + S, discretised by FiPy (finite
volumes on ``CylindricalGrid2D``), assembled once.  An implicit step solves
(c M + K) P = rhs with M the storage, K the stiffness and c = c1/dt; the
factor of each distinct c M + K (with the run's direct solver,
:mod:`porefluid.numerics.factors`) is computed once and reused while it is
among the last few used (:data:`DISC_FACTORS_KEPT`).  The impermeable
contact disc r < a on the drained surface closes each surface face in
proportion to its covered area: a diagonal change of rank k (the top cells
under the contact), applied with a Woodbury correction to the drained factor
(A = A0 - E diag(d) E^T; the responses W = A0^{-1} E are computed once per factor).
Side and bottom: impermeable walls, or drained (``far_field = "drained"``).
"""

from __future__ import annotations

import logging
import time
from collections import Counter, OrderedDict

import numpy as np
import scipy.sparse as sparse

from .factors import Factor, LDLFactor, check_linear_solver, factorize_spd
from .grid import AxisymmetricGrid, fipy

logger = logging.getLogger(__name__)

#: Factors (and their contact responses) the disc keeps: a rung of the step ladder needs one (its steps share
#: the constant step's BDF2 weight, :data:`porefluid.numerics.coupled_step.SHARED_STEP_FACTORS`), and a rejected
#: step goes down one rung and comes back.  The paper preset makes the same 8 factorisations as with 4 kept, one
#: of them new where 4 were (measured, 2026-12-24).
DISC_FACTORS_KEPT = 2


def contact_closed_fraction(r_faces: np.ndarray, contact_radius: float) -> np.ndarray:
    """Covered fraction of each surface face (annulus r_i..r_{i+1}) by the disc r < a."""
    inner, outer = r_faces[:-1], r_faces[1:]
    covered = np.clip(contact_radius, inner, outer)
    return (covered ** 2 - inner ** 2) / (outer ** 2 - inner ** 2)


def assemble_diffusion_matrix(grid: AxisymmetricGrid, mobility: float, drained_faces) -> sparse.csr_matrix:
    """FiPy's finite-volume matrix of div(mobility grad P) with P = 0 on ``drained_faces``.

    The mobility is given to FiPy as the harmonic face value of a cell field:
    an impermeable inclusion expressed as a mobility mask would leak with the
    arithmetic mean FiPy uses by default.
    """
    mesh = grid.mesh
    pressure = fipy.CellVariable(mesh=mesh, value=0.0)
    if drained_faces is not None:
        pressure.constrain(0.0, where=drained_faces)
    mobility_cells = fipy.CellVariable(mesh=mesh, value=mobility)
    equation = fipy.DiffusionTerm(coeff=mobility_cells.harmonicFaceValue)
    equation.cacheMatrix()
    equation.cacheRHSvector()
    equation.sweep(var=pressure, solver=fipy.solvers.DummySolver())
    if np.any(np.asarray(equation.RHSvector) != 0.0):
        raise RuntimeError("zero Dirichlet values produced a non-zero right-hand side")
    return sparse.csr_matrix(equation.matrix.matrix)


class DarcyOperator:
    """K, M and the surface conductances of one grid and medium, with cached factors.

    Parameters
    ----------
    grid:
        The axisymmetric grid.
    mobility:
        kappa / eta, m^2/(Pa s).
    storage:
        chi (1 - phi0), 1/Pa.
    far_field:
        "wall" (impermeable side and bottom) or "drained" (P = 0 there).
    linear_solver:
        ``"superlu"`` or ``"qdldl"`` (:func:`porefluid.extras.fastest_linear_solver`).
    """

    def __init__(self, grid: AxisymmetricGrid, mobility: float, storage: float, far_field: str = "wall",
                 linear_solver: str = "superlu"):
        start = time.perf_counter()
        self.linear_solver = check_linear_solver(linear_solver)
        self.grid = grid
        mesh = grid.mesh
        far = mesh.facesRight | mesh.facesBottom if far_field == "drained" else None
        drained = mesh.facesTop if far is None else (mesh.facesTop | far)
        operator_drained = assemble_diffusion_matrix(grid, mobility, drained)
        operator_closed = assemble_diffusion_matrix(grid, mobility, far)
        # K is symmetric positive definite: FiPy assembles -K (div grad is negative).
        self.stiffness = (-operator_drained).tocsc()
        # (its rows, for the residuals' products: scipy's CSR product is faster than its CSC one)
        self._stiffness_rows = self.stiffness.tocsr()
        top = grid.top_cells
        self.top_cells = top
        # The conductance FiPy gave each drained surface face: the diagonal it added.
        self.top_conductance = (operator_closed.diagonal() - operator_drained.diagonal())[top]
        self.storage_diagonal = storage * grid.cell_volumes
        self.storage = storage
        self.mobility = mobility
        # Factors by storage weight, the most recently used last: the ladder only climbs (and a halved step comes
        # back to where it was), so the oldest are never asked for again and are dropped past DISC_FACTORS_KEPT,
        # a dropped QDLDL factor kept to be refilled by the next one (bounded memory, half the cost of a new one).
        self._factors: OrderedDict[float, Factor | LDLFactor] = OrderedDict()
        self._spare: LDLFactor | None = None
        self._columns: dict[float, tuple[np.ndarray, int]] = {}  # (buffer, rows filled)
        self.n_factorizations = 0
        self.factorization_weights: Counter = Counter()  # of them, how many at each storage weight c1/dt
        self.n_solves = 0
        self.assembly_time = time.perf_counter() - start
        self.factorization_time = 0.0
        self.solve_time = 0.0

    def system_matrix(self, storage_weight: float) -> sparse.csc_matrix:
        """c M + K for a storage weight c (1/s)."""
        if storage_weight == 0.0:
            return self.stiffness
        return (self.stiffness + sparse.diags(storage_weight * self.storage_diagonal)).tocsc()

    def factor(self, storage_weight: float) -> Factor | LDLFactor:
        """The factor of c M + K, computed once per distinct c while it is among the last DISC_FACTORS_KEPT used."""
        lu = self._factors.get(storage_weight)
        if lu is None:
            # Room first, so that a dropped QDLDL factor is refilled by this one (at most DISC_FACTORS_KEPT held).
            while len(self._factors) >= DISC_FACTORS_KEPT:
                dropped_weight, dropped = self._factors.popitem(last=False)
                del self._columns[dropped_weight]
                if isinstance(dropped, LDLFactor):
                    self._spare = dropped
            start = time.perf_counter()
            # (symmetric positive definite: a solve with the default splu's column ordering and pivoting cost
            # 2.2x one with the symmetric ordering, 3.7x QDLDL's; porefluid benchmark scenarios/dense_water.toml
            # --set 'model.preset="paper"')
            lu = factorize_spd(self.system_matrix(storage_weight), self.linear_solver, self._spare)
            self._spare = None
            self.factorization_time += time.perf_counter() - start
            self.n_factorizations += 1
            self.factorization_weights[storage_weight] += 1
            self._factors[storage_weight] = lu
            self._columns[storage_weight] = np.empty((0, self.grid.n_cells)), 0
            logger.debug("factorised c M + K with c = %.6g 1/s (%d factors)", storage_weight, len(self._factors))
        else:
            self._factors.move_to_end(storage_weight)
        return lu

    def _columns_for(self, storage_weight: float, lu, count: int) -> np.ndarray:
        """Rows 0..count-1 of W^T, W = A0^{-1} E: the responses to the first ``count`` surface cells.

        The contact disc always covers the surface cells from the axis out, so
        the closed cells are a prefix of ``top_cells`` and the responses are
        computed once each, in order, and kept contiguous (rows of W^T), in a
        buffer whose rows double when it fills: the contact grows a cell at a
        time, and a copy of every stored row at each new one cost the saturated
        contact's run about a hundred megabytes of copying.
        """
        stored, filled = self._columns[storage_weight]
        if filled < count:
            if stored.shape[0] < count:
                grown = np.empty((max(count, 2 * stored.shape[0]), self.grid.n_cells))
                grown[:filled] = stored[:filled]
                stored = grown
            unit = np.zeros(self.grid.n_cells)
            for i in range(filled, count):
                unit[self.top_cells[i]] = 1.0
                stored[i] = lu.solve(unit)
                unit[self.top_cells[i]] = 0.0
                self.n_solves += 1
            self._columns[storage_weight] = stored, count
        return stored[:count]

    def solve(self, rhs: np.ndarray, storage_weight: float, closed_fraction: np.ndarray) -> np.ndarray:
        """Solve (c M + K_contact) P = rhs, the contact closing ``closed_fraction`` of each surface face.

        ``rhs`` is one right-hand side (n,) or several as columns (n, m).
        """
        lu = self.factor(storage_weight)
        start = time.perf_counter()
        solution = lu.solve(rhs)
        self.n_solves += 1 if rhs.ndim == 1 else rhs.shape[1]
        count = int(np.count_nonzero(closed_fraction))
        if count:
            if np.any(closed_fraction[:count] <= 0.0):
                raise ValueError("the closed surface cells must be a prefix from the axis")
            # The contact closes part of each covered face: the diagonal falls by that conductance there, a
            # change C = diag(-reduction) on the surface cells S.  Woodbury: x = y - Z (I + C Z_S)^{-1} C y_S,
            # its small system solved for the right-hand side C y_S alone, not for C's columns (the contact
            # changes every step, so (I + C Z_S)^{-1} C served one solve).
            reduction = closed_fraction[:count] * self.top_conductance[:count]
            responses = self._columns_for(storage_weight, lu, count)  # Z^T, (count, n_cells)
            rows = self.top_cells[:count]
            small = np.eye(count) - reduction[:, None] * responses[:, rows].T
            scaled = -(reduction[:, None] if solution.ndim > 1 else reduction) * solution[rows]
            solution = solution - responses.T @ np.linalg.solve(small, scaled)
        self.solve_time += time.perf_counter() - start
        return solution

    def apply(self, pressure: np.ndarray, storage_weight: float, closed_fraction: np.ndarray) -> np.ndarray:
        """(c M + K_contact) P: the operator itself, for residuals."""
        result = self._stiffness_rows @ pressure + storage_weight * self.storage_diagonal * pressure
        count = int(np.count_nonzero(closed_fraction))
        if count:
            rows = self.top_cells[:count]
            result[rows] -= closed_fraction[:count] * self.top_conductance[:count] * pressure[rows]
        return result

    def step(self, model: str, coefficients, time_step: float, pressure_n: np.ndarray,
             pressure_nm1: np.ndarray | None, source: np.ndarray, closed_fraction: np.ndarray) -> np.ndarray:
        """P^{n+1} of one implicit step of the pressure equation.

        ``coefficients`` are BDF's (c1, c2, c3) (see
        :func:`porefluid.timestepping.bdf_coefficients`); ``source`` is S per
        unit volume (1/s).  ``model`` selects the form of the equation:

        * "transient": s (c1 P - c2 P^n + c3 P^{n-1}) / dt = div(m grad P) + S;
        * "quasi_static": 0 = div(m grad P) + S (the C -> 0 limit, no storage);
        * "undrained": s dP/dt = S cell by cell (the C -> infinity limit, no flux).
        """
        c1, c2, c3 = coefficients
        old = c2 * pressure_n - (c3 * pressure_nm1 if c3 else 0.0)
        volumes = self.grid.cell_volumes
        if model == "undrained":
            return (old + time_step * source / self.storage) / c1
        if model == "quasi_static":
            return self.solve(volumes * source, 0.0, closed_fraction)
        if model != "transient":
            raise ValueError(f"unknown pressure model {model!r}; allowed: transient, quasi_static, undrained")
        rhs = self.storage_diagonal * (old / time_step) + volumes * source
        return self.solve(rhs, c1 / time_step, closed_fraction)

    def contact_average(self, pressure: np.ndarray, closed_fraction: np.ndarray) -> float:
        """Area average of P over the contact disc (the top cells' values, Pa).

        Under the closed faces dP/dz = 0, so the top cell value equals the
        surface value to second order in the cell size.
        """
        weights = closed_fraction * self.grid.top_face_areas
        total = weights.sum()
        top_pressure = pressure[self.top_cells]
        if total <= 0.0:
            return float(top_pressure[0])
        return float(weights @ top_pressure / total)
