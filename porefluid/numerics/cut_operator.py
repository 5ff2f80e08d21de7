"""The Darcy operator with what the sphere covers cut out, factorised on a lattice of its positions.

FiPy assembles the diffusion operator once; its face conductances are kept,
and for a sphere whose tip is at depth delta each face conducts in proportion
to its area outside the sphere and each cell stores in proportion to its
volume outside it (:mod:`porefluid.numerics.body`), so the operator is exact
and continuous in delta.  A covered face keeps a conductance ``LEAK`` times
its own: the sphere's inside then carries the harmonic extension of the
surrounding pressure (no cell is isolated, no matrix is singular) while the
flux through the sphere stays ~1e-9 of the flux around it.

What the sphere covers is a function of delta: the whole sphere below the
surface (``model.geometry = "moving_sphere"``) or only the paper's contact
disc on the surface (``"flat_punch"``).  Refactorising at every step would cost ~35 triangular solves a step, so the
operator is factorised only at sphere positions on a lattice delta_k = k s
(s = ``sphere_lattice`` core cells), and a solution at delta in
[delta_k, delta_k+1] is the linear interpolation of the two lattice
positions' solutions (each with the same right-hand side): continuous and
piecewise linear in delta, its error that of the interpolation, O(s^2) in the
smooth parts.  Factors are kept for a few recent (position, storage weight,
diagonal) keys.

A first contact a few cells wide is solved with the operator at delta itself,
which differs from its nearest lattice position's in a few cells near the
axis only: it is that position's factor and a Woodbury correction of that
rank (:class:`LowRankFactor`), exact to round-off, whose columns are solved
once per lattice factor and cell, so the first contact costs no factorisation
of its own (dense_water: 44 of the run's 67 before).
"""

from __future__ import annotations

import logging
import math
import time
from collections import Counter, OrderedDict
from typing import Callable

import numpy as np
import scipy.sparse as sparse
import scipy.sparse.linalg as sparse_linalg

from .body import BodyCover
from .factors import FACTOR_ENTRY_BYTES, Factor, LDLFactor, check_linear_solver, factorize, woodbury_coupling
from .grid import AxisymmetricGrid
from .operator import assemble_diffusion_matrix

logger = logging.getLogger(__name__)

#: Conductance (and storage) left to a face (cell) the sphere covers, relative to its own.
LEAK = 1e-9
#: Factors kept, the least recently used dropped: the two lattice positions of the current interval at the
#: step's storage weight and at the halved step's (a rejected step goes there and comes back; the start-up ramp
#: only climbs).  A dropped factor made again is the same factor (the same ordering of the same pattern), so the
#: results never depend on this, only the cost: every shipped scenario and the stability report's quick grid
#: make as many factorisations as with 8 kept, and ``dense_water`` caches 20.2 MiB of factors, 5 of its 31 with
#: a new ordering, against 32.8 MiB and 9 (measured, 2026-12-24).
FACTOR_CACHE_SIZE = 4
#: Per-operator arrays kept (covers, open fractions, storage, CSR products): small beside a factor.
OPERATOR_CACHE_SIZE = 8
#: An operator off the lattice (a first contact) that differs from its nearest lattice position in at most this
#: many cells is solved through that position's factor and a correction of that rank, not factorised.  A column
#: of the correction costs a solve, made once per lattice factor and cell; a factorisation costs 11 solves (a
#: QDLDL refill at D/32) to 45 (a new QDLDL factor at D/96).
LOW_RANK_CELLS = 64
#: Lattice factors whose correction columns are kept, and corrections kept (the ramp's storage weights come one
#: after the other).
COLUMN_CACHE_SIZE = 2


class LowRankFactor:
    """(B + U C U^T)^{-1} from B's factor: the lattice position's solve, corrected on the cells S that differ.

    B is the operator of the nearest lattice position, U the columns of the identity on S (m cells), C the
    m x m difference of the two operators there.  With Z = B^{-1} U, the Woodbury identity in the form that
    does not invert C, (B + U C U^T)^{-1} = B^{-1} - Z (I + C Z_S)^{-1} C U^T B^{-1}, with Z_S = U^T Z.
    """

    __slots__ = ("base", "cells", "columns", "coupling")

    def __init__(self, base: tuple, cells: np.ndarray, columns: np.ndarray, difference: np.ndarray):
        self.base = base            # the factor key of B
        self.cells = cells          # S
        self.columns = columns      # Z^T, (m, n)
        self.coupling = woodbury_coupling(columns[:, cells], difference)

    @property
    def nnz(self) -> int:
        return int(self.columns.size)

    def correct(self, base_solution: np.ndarray) -> np.ndarray:
        """x = y - Z (I + C Z_S)^{-1} C y_S, for y = B^{-1} b ((n,) or (n, k))."""
        return base_solution - self.columns.T @ (self.coupling @ base_solution[self.cells])


class CutOperator:
    """c M(delta) + K(delta) [+ diag(extra)] with the sphere's cover at depth delta cut out, and its solves.

    Parameters
    ----------
    grid:
        The axisymmetric grid.
    mobility:
        kappa / eta, m^2/(Pa s).
    storage:
        chi (1 - phi0), 1/Pa.
    far_field:
        "wall" or "drained" side and bottom.
    cover_at:
        ``cover_at(penetration) -> BodyCover``: what the sphere covers with its tip there.
    lattice_spacing:
        Spacing s of the factorised sphere positions, m.
    linear_solver:
        ``"superlu"`` or ``"qdldl"`` (:func:`porefluid.extras.fastest_linear_solver`).
    """

    def __init__(self, grid: AxisymmetricGrid, mobility: float, storage: float, far_field: str,
                 cover_at: Callable[[float], BodyCover], lattice_spacing: float, linear_solver: str = "superlu"):
        start = time.perf_counter()
        self.linear_solver = check_linear_solver(linear_solver)
        self.grid = grid
        self.cover = cover_at
        self.lattice_spacing = lattice_spacing
        self.storage = storage
        mesh = grid.mesh
        far = mesh.facesRight | mesh.facesBottom if far_field == "drained" else None
        drained = mesh.facesTop if far is None else (mesh.facesTop | far)
        closed = assemble_diffusion_matrix(grid, mobility, far)
        open_top = assemble_diffusion_matrix(grid, mobility, drained)
        n_r, n_z = grid.n_r, grid.n_z
        index = np.arange(grid.n_cells).reshape(n_z, n_r)
        closed = closed.tocsr()
        # FiPy assembles -K (div grad): an interior face's conductance is its off-diagonal entry.
        self.radial_conductance = np.asarray(closed[index[:, :-1].ravel(), index[:, 1:].ravel()]).reshape(n_z, n_r - 1)
        self.axial_conductance = np.asarray(closed[index[:-1, :].ravel(), index[1:, :].ravel()]).reshape(n_z - 1, n_r)
        # The drained surface's conductances: what FiPy added to the diagonal of the top cells.
        self.top_conductance = (closed.diagonal() - open_top.diagonal()).reshape(n_z, n_r)[-1]
        # The far field's (drained walls or nothing): the diagonal beyond the interior faces.
        interior = np.zeros((n_z, n_r))
        interior[:, :-1] += self.radial_conductance
        interior[:, 1:] += self.radial_conductance
        interior[:-1] += self.axial_conductance
        interior[1:] += self.axial_conductance
        self.far_diagonal = -closed.diagonal().reshape(n_z, n_r) - interior
        self.far_diagonal[np.abs(self.far_diagonal) < 1e-12 * np.abs(interior).max()] = 0.0
        self.volumes = grid.cell_volumes.reshape(n_z, n_r)
        self._index = index
        # The CSC pattern of the 5-point operator, filled by value arrays in a fixed order.
        rows = np.concatenate([index[:, :-1].ravel(), index[:, 1:].ravel(), index[:-1].ravel(), index[1:].ravel(),
                               index.ravel()])
        cols = np.concatenate([index[:, 1:].ravel(), index[:, :-1].ravel(), index[1:].ravel(), index[:-1].ravel(),
                               index.ravel()])
        pattern = sparse.csc_matrix((np.arange(1, len(rows) + 1, dtype=float), (rows, cols)),
                                    shape=(grid.n_cells, grid.n_cells))
        pattern.sort_indices()
        self._csc_indices, self._csc_indptr = pattern.indices, pattern.indptr
        self._entry_rows, self._entry_cols = rows, cols  # of the concatenated value array's entries
        self._columns: OrderedDict[tuple, dict] = OrderedDict()  # lattice factor key -> {cell: B^{-1} e_cell}
        self._low_rank: OrderedDict[tuple, LowRankFactor] = OrderedDict()
        self.n_low_rank_operators = 0  # operators off the lattice solved by a correction of a lattice factor
        self._csc_order = pattern.data.astype(np.int64) - 1  # position in the concatenated value array
        # The upper triangle's part of that pattern (QDLDL reads the upper triangle of a symmetric matrix).
        column = np.repeat(np.arange(grid.n_cells), np.diff(pattern.indptr))
        upper = pattern.indices <= column
        self._upper_entries = np.flatnonzero(upper)
        self._upper_indptr = np.concatenate([[0], np.cumsum(np.bincount(column[upper], minlength=grid.n_cells))])
        self._spare_ldl: LDLFactor | None = None  # a dropped LDL factor, refilled in place (no new ordering)
        self._ldl_nnz: int | None = None
        self._covers: OrderedDict[int, BodyCover] = OrderedDict()
        self._operators: OrderedDict[int, tuple] = OrderedDict()
        #: Each operator's (storage diagonal, bed volume), read at every step of its lattice interval.
        self._cell_parts: OrderedDict[tuple, tuple[np.ndarray, np.ndarray]] = OrderedDict()
        self._factors: OrderedDict[tuple, Factor] = OrderedDict()
        self._order: np.ndarray | None = None  # the fill-reducing ordering, from the first factor
        self._inverse: np.ndarray | None = None
        self.factor_bytes = 0        # the cached factors' entries (values and row indices), bytes
        self.peak_factor_bytes = 0
        self._systems: OrderedDict[tuple, sparse.csr_matrix] = OrderedDict()
        self.n_factorizations = 0
        self.n_exact_factorizations = 0  # of them, of an operator off the lattice (the first contact, cavities)
        self.factorization_weights: Counter = Counter()  # of them, how many at each storage weight c1/dt
        self.n_solves = 0
        self.assembly_time = time.perf_counter() - start
        self.factorization_time = 0.0
        self.solve_time = 0.0

    # ------------------------------------------------------------------ geometry
    def bracket(self, penetration: float) -> tuple[int, float]:
        """(k, w): the lattice interval [k s, (k + 1) s] holding delta and the weight of k + 1."""
        position = max(penetration, 0.0) / self.lattice_spacing
        k = int(math.floor(position))
        return k, position - k

    def member(self, k: int) -> tuple:
        """The key of lattice position k (an operator the solves can name)."""
        return ("lattice", k)

    @staticmethod
    def exact(penetration: float) -> tuple:
        """The key of the operator at exactly this penetration (off the lattice)."""
        return ("exact", float(penetration))

    def _member_cover(self, member: tuple) -> BodyCover:
        cover = self._covers.get(member)
        if cover is None:
            kind, value = member
            cover = self.cover(value * self.lattice_spacing if kind == "lattice" else value)
            self._covers[member] = cover
            while len(self._covers) > OPERATOR_CACHE_SIZE:
                self._covers.popitem(last=False)
        return cover

    def _open_parts(self, k: tuple):
        """(radial, axial, top, cell) open fractions of an operator, with the LEAK floor."""
        cached = self._operators.get(k)
        if cached is None:
            c = self._member_cover(k)

            def opening(covered):
                return 1.0 - (1.0 - LEAK) * covered

            cached = (opening(c.radial[:, 1:-1]), opening(c.axial[1:-1, :]), opening(c.axial[-1]), opening(c.cells))
            self._operators[k] = cached
            while len(self._operators) > OPERATOR_CACHE_SIZE:
                self._operators.popitem(last=False)
        return cached

    def _cell_parts_of(self, k: tuple) -> tuple[np.ndarray, np.ndarray]:
        """(:meth:`storage_diagonal`, :meth:`bed_volume`) of operator k, made once while it is in use (read only)."""
        cached = self._cell_parts.get(k)
        if cached is None:
            cell_open = self._open_parts(k)[3]
            cached = ((self.storage * self.volumes * cell_open).ravel(), (self.volumes * cell_open).ravel())
            for part in cached:
                part.flags.writeable = False  # shared by every step that reads it
            self._cell_parts[k] = cached
            while len(self._cell_parts) > OPERATOR_CACHE_SIZE:
                self._cell_parts.popitem(last=False)
        else:
            self._cell_parts.move_to_end(k)
        return cached

    def storage_diagonal(self, k: tuple) -> np.ndarray:
        """M_k = chi (1 - phi0) x the open volume of each cell of operator k (r dr dz), flat (read only)."""
        return self._cell_parts_of(k)[0]

    def bed_volume(self, k: tuple) -> np.ndarray:
        """The volume of bed of each cell of operator k (r dr dz, the sphere's part removed), flat (read only)."""
        return self._cell_parts_of(k)[1]

    # ------------------------------------------------------------------ operator
    def _values(self, k: tuple, storage_weight: float, extra_diagonal) -> tuple[np.ndarray, np.ndarray]:
        radial_open, axial_open, top_open, cell_open = self._open_parts(k)
        gr = self.radial_conductance * radial_open
        gz = self.axial_conductance * axial_open
        diagonal = self.far_diagonal.copy()
        diagonal[:, :-1] += gr
        diagonal[:, 1:] += gr
        diagonal[:-1] += gz
        diagonal[1:] += gz
        diagonal[-1] += self.top_conductance * top_open
        if storage_weight:
            diagonal += storage_weight * self.storage * self.volumes * cell_open
        diagonal = diagonal.ravel()
        if extra_diagonal is not None:
            diagonal = diagonal + extra_diagonal
        return np.concatenate([-gr.ravel(), -gr.ravel(), -gz.ravel(), -gz.ravel(), diagonal]), diagonal

    def matrix(self, k: tuple, storage_weight: float, extra_diagonal=None) -> sparse.csc_matrix:
        """c M_k + K_k (+ diag(extra)) as a CSC matrix."""
        values, _ = self._values(k, storage_weight, extra_diagonal)
        n = self.grid.n_cells
        return sparse.csc_matrix((values[self._csc_order], self._csc_indices, self._csc_indptr), shape=(n, n))

    def apply(self, k: tuple, storage_weight: float, pressure: np.ndarray) -> np.ndarray:
        """(c M_k + K_k) P: a product with the operator's cached CSR matrix (3x cheaper than the stencil)."""
        key = (k, storage_weight)
        system = self._systems.get(key)
        if system is None:
            # The operator is symmetric: the CSC matrix's transpose is its CSR form, without a copy.
            system = self.matrix(k, storage_weight).T
            self._systems[key] = system
            while len(self._systems) > OPERATOR_CACHE_SIZE:
                self._systems.popitem(last=False)
        else:
            self._systems.move_to_end(key)
        return system @ pressure

    def apply_stencil(self, k: tuple, storage_weight: float, pressure: np.ndarray) -> np.ndarray:
        """(c M_k + K_k) P from the face fluxes, without assembling a matrix (the check of :meth:`apply`)."""
        radial_open, axial_open, top_open, cell_open = self._open_parts(k)
        p = pressure.reshape(self.grid.n_z, self.grid.n_r)
        flux_r = self.radial_conductance * radial_open * (p[:, :-1] - p[:, 1:])
        flux_z = self.axial_conductance * axial_open * (p[:-1] - p[1:])
        result = self.far_diagonal * p
        result[:, :-1] += flux_r
        result[:, 1:] -= flux_r
        result[:-1] += flux_z
        result[1:] -= flux_z
        result[-1] += self.top_conductance * top_open * p[-1]
        if storage_weight:
            result += storage_weight * self.storage * self.volumes * cell_open * p
        return result.ravel()

    def has_factor(self, k: tuple, storage_weight: float, tag: int = 0) -> bool:
        """Whether :meth:`factor` would reuse a cached factor for these arguments."""
        return (k, storage_weight, tag) in self._factors

    def factor(self, k: tuple, storage_weight: float, extra_diagonal=None, tag: int = 0) -> Factor:
        """The LU of c M_k + K_k (+ diag(extra)); ``tag`` names the extra diagonal's version."""
        key = (k, storage_weight, tag)
        lu = self._factors.get(key)
        if lu is None and k[0] == "exact" and extra_diagonal is None:
            lu = self._low_rank.get(key)
            if lu is None:
                lu = self._low_rank_factor(k, storage_weight)
            if lu is not None:
                # Kept apart from the factors: an operator at one step's penetration is not asked for at the next,
                # and the factors' cache must drop real factors, which refill (a correction is not one).
                self._low_rank[key] = lu
                while len(self._low_rank) > COLUMN_CACHE_SIZE:
                    self._low_rank.popitem(last=False)
                self._count_factor_bytes()
                return lu
        if lu is None:
            # The sphere's cover first: its geometry is timed as such (DiscreteProblem.geometry_time), not as
            # part of the factorisation, so that the benchmark's shares do not count it twice.
            self._open_parts(k)
            start = time.perf_counter()
            matrix = self.matrix(k, storage_weight, extra_diagonal)
            if self.linear_solver == "qdldl":
                lu = self._ldl_factor(matrix)
            elif self._order is None:
                first = factorize(matrix)
                # SuperLU factors A[:, perm_c] (and, symmetric, the rows alike): its order is perm_c's inverse.
                self._order = np.argsort(first.perm_c)
                self._inverse = np.asarray(first.perm_c)
                lu = Factor(first, None)
            else:
                permuted = matrix[self._order][:, self._order].tocsc()
                lu = Factor(sparse_linalg.splu(permuted, permc_spec="NATURAL", diag_pivot_thresh=0.0,
                                               options={"SymmetricMode": True}), self._order, self._inverse)
            self.factorization_time += time.perf_counter() - start
            self.n_factorizations += 1
            self.n_exact_factorizations += k[0] == "exact"
            self.factorization_weights[storage_weight] += 1
            self._factors[key] = lu
            while len(self._factors) > FACTOR_CACHE_SIZE:
                self._retire(self._factors.popitem(last=False)[1])
            self._count_factor_bytes()
        else:
            self._factors.move_to_end(key)
        return lu

    def _low_rank_factor(self, k: tuple, storage_weight: float) -> LowRankFactor | None:
        """The exact operator k as its nearest lattice position's factor and a low-rank correction, or None."""
        base = self.member(int(round(max(k[1], 0.0) / self.lattice_spacing)))
        self._open_parts(k)
        self._open_parts(base)
        start = time.perf_counter()
        difference = self._values(k, storage_weight, None)[0] - self._values(base, storage_weight, None)[0]
        # The two operators are made by the same arithmetic from the same covers wherever those agree: an entry
        # differs (exactly nonzero here) only where the sphere's cover moved between the two positions.
        entries = np.flatnonzero(difference)
        rows, cols = self._entry_rows[entries], self._entry_cols[entries]
        cells = np.unique(rows)
        if len(cells) > LOW_RANK_CELLS:
            self.factorization_time += time.perf_counter() - start
            return None
        small = np.zeros((len(cells), len(cells)))
        np.add.at(small, (np.searchsorted(cells, rows), np.searchsorted(cells, cols)), difference[entries])
        self.factorization_time += time.perf_counter() - start
        base_key = (base, storage_weight, 0)
        columns = self._columns.get(base_key)
        if columns is None:
            columns = self._columns[base_key] = {}
            while len(self._columns) > COLUMN_CACHE_SIZE:
                self._columns.popitem(last=False)
        else:
            self._columns.move_to_end(base_key)
        missing = [c for c in cells if c not in columns]
        if missing:
            unit = np.zeros((self.grid.n_cells, len(missing)))
            unit[missing, np.arange(len(missing))] = 1.0
            solved = self.solve(self.factor(base, storage_weight), unit)
            for j, c in enumerate(missing):
                columns[c] = np.ascontiguousarray(solved[:, j])
        start = time.perf_counter()
        stacked = np.array([columns[c] for c in cells]).reshape(len(cells), self.grid.n_cells)
        lu = LowRankFactor(base_key, cells, stacked, small)
        self.factorization_time += time.perf_counter() - start
        self.n_low_rank_operators += 1
        return lu

    def _ldl_factor(self, matrix: sparse.csc_matrix) -> LDLFactor:
        """The LDL^T of a matrix of the operator's pattern: a dropped factor refilled (0.5x a new one), or a new one."""
        import qdldl  # optional (porefluid[fast]); resolve() has checked that it imports

        upper = sparse.csc_matrix((matrix.data[self._upper_entries], matrix.indices[self._upper_entries],
                                   self._upper_indptr), shape=matrix.shape)
        factor, self._spare_ldl = self._spare_ldl, None
        if factor is not None:
            # Same pattern, so the same ordering and symbolic factorisation: only the numbers change.
            factor.solver.update(upper, upper=True)
            return factor
        solver = qdldl.Solver(upper, upper=True)
        if self._ldl_nnz is None:
            # Every operator of the run has this pattern, so this count (L's entries and D) is everyone's.
            self._ldl_nnz = int(solver.factors()[0].nnz) + matrix.shape[0]
        return LDLFactor(solver, self._ldl_nnz)

    def _retire(self, factor) -> None:
        """Keep one dropped LDL factor to refill: a new one would order and analyse the same pattern again."""
        if isinstance(factor, LDLFactor):
            self._spare_ldl = factor

    def diagonal(self, k: tuple, storage_weight: float) -> np.ndarray:
        """The diagonal of c M_k + K_k, flat (to judge how stiff an extra diagonal is against it)."""
        return self._values(k, storage_weight, None)[1]

    def drop_factors(self, k: tuple | None = None, before_tag: int | None = None) -> None:
        """Forget cached factors: of lattice position k (or all), or those whose extra diagonal's tag is below
        ``before_tag`` (never asked for again: tags only grow)."""
        for key in list(self._factors):
            if before_tag is not None:
                if 0 < key[2] < before_tag:
                    self._retire(self._factors.pop(key))
            elif k is None or key[0] == k:
                self._retire(self._factors.pop(key))
        self._count_factor_bytes()

    def _count_factor_bytes(self) -> None:
        """The cached factors' bytes, the spare LDL factor kept for refilling included, and their peak."""
        kept = (list(self._factors.values()) + list(self._low_rank.values())
                + ([self._spare_ldl] if self._spare_ldl is not None else []))
        columns = sum(len(c) for c in self._columns.values()) * self.grid.n_cells  # the low-rank columns kept
        self.factor_bytes = (sum(f.nnz for f in kept) + columns) * FACTOR_ENTRY_BYTES
        self.peak_factor_bytes = max(self.peak_factor_bytes, self.factor_bytes)

    def solve(self, lu: Factor, rhs: np.ndarray) -> np.ndarray:
        if isinstance(lu, LowRankFactor):
            # (its lattice factor looked up afresh: a dropped one may have been refilled with another operator)
            base, weight, _ = lu.base
            y = self.solve(self.factor(base, weight), rhs)
            start = time.perf_counter()
            x = lu.correct(y)
            self.solve_time += time.perf_counter() - start  # (the correction is part of the solve's cost)
            return x
        start = time.perf_counter()
        x = lu.solve(rhs)
        self.n_solves += 1 if rhs.ndim == 1 else rhs.shape[1]
        self.solve_time += time.perf_counter() - start
        return x
