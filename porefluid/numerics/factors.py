"""Direct factorisations of the pressure operator c M + K, and their solves.

The operator is symmetric positive definite, so it needs no pivoting and a
symmetric fill-reducing ordering serves it: SuperLU (scipy, always there) with
the minimum-degree ordering of A + A^T in symmetric mode, or QDLDL's L D L^T
(``pip install 'porefluid[fast]'``, a wheel), which keeps half the entries of
an LU.  :func:`porefluid.extras.fastest_linear_solver` picks between them
(``numerics.linear_solver``).  Both operators of a run factorise here: the cut
operator of the moving sphere (:mod:`porefluid.numerics.cut_operator`) and the
paper's disc with its Woodbury update (:mod:`porefluid.numerics.operator`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sparse
import scipy.sparse.linalg as sparse_linalg

__all__ = ["FACTOR_ENTRY_BYTES", "LINEAR_SOLVERS", "Factor", "LDLFactor", "check_linear_solver", "factorize",
           "factorize_spd", "woodbury_coupling"]

#: Bytes a factor entry takes (a float64 value and an int32 row index).
FACTOR_ENTRY_BYTES = 12


#: The direct solvers a run can factorise with: SuperLU (scipy, always there) and QDLDL
#: (:func:`porefluid.extras.fastest_linear_solver`).
LINEAR_SOLVERS = ("superlu", "qdldl")


def check_linear_solver(linear_solver: str) -> str:
    """``linear_solver`` itself if it is one of :data:`LINEAR_SOLVERS`; else ValueError naming them."""
    if linear_solver not in LINEAR_SOLVERS:
        raise ValueError(f"unknown linear solver {linear_solver!r}; allowed: {', '.join(LINEAR_SOLVERS)}")
    return linear_solver


def factorize(matrix: sparse.csc_matrix) -> sparse_linalg.SuperLU:
    """LU of a symmetric positive definite operator: symmetric ordering, no pivoting needed."""
    return sparse_linalg.splu(matrix, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                              options={"SymmetricMode": True})


class Factor:
    """An LU factor of P^T A P for a fixed symmetric ordering P, solving A x = b.

    Every operator of a run has the same sparsity pattern (a covered face keeps
    its ``LEAK`` conductance), so the minimum-degree ordering of the first one
    serves them all: factorising the permuted matrix in its natural order skips
    the ordering and costs ~0.7x a full ``splu``, with the same fill and the
    same elimination.
    """

    __slots__ = ("lu", "order", "inverse")

    def __init__(self, lu: sparse_linalg.SuperLU, order: np.ndarray | None, inverse: np.ndarray | None = None):
        self.lu, self.order = lu, order
        self.inverse = inverse if inverse is not None or order is None else np.argsort(order)

    @property
    def nnz(self) -> int:
        return int(self.lu.nnz)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        if self.order is None:
            return self.lu.solve(rhs)
        # np.take, not fancy indexing: 10x faster on the rows of a two-column right-hand side.
        return np.take(self.lu.solve(np.take(rhs, self.order, axis=0)), self.inverse, axis=0)


class LDLFactor:
    """A QDLDL factor P L D L^T P^T (its own approximate-minimum-degree ordering) of a symmetric operator."""

    __slots__ = ("solver", "_nnz", "pattern")

    def __init__(self, solver, nnz: int | None = None, pattern: tuple[np.ndarray, np.ndarray] | None = None):
        #: (indptr, indices) of the upper triangle factorised, when :func:`factorize_spd` made it (what a refill
        #: must match).
        self.solver, self._nnz, self.pattern = solver, nnz, pattern

    @property
    def nnz(self) -> int:
        """L's entries and D's (counted when first asked for: counting copies the factor out of QDLDL)."""
        if self._nnz is None:
            lower, diagonal = self.solver.factors()[:2]
            self._nnz = int(lower.nnz) + len(diagonal)
        return self._nnz

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        if rhs.ndim == 1:
            return self.solver.solve(rhs)
        return np.column_stack([self.solver.solve(np.ascontiguousarray(rhs[:, k])) for k in range(rhs.shape[1])])


def woodbury_coupling(responses_on_cells: np.ndarray, difference: np.ndarray) -> np.ndarray:
    """(I + C Z_S)^{-1} C, the small matrix of a low-rank correction of a factored operator B.

    For B + U C U^T, with U the identity's columns on m cells S, C the m x m change there and Z = B^{-1} U
    (``responses_on_cells`` = Z_S^T = (U^T Z)^T, the responses' values on S, shape (m, m)), the Woodbury
    identity in the form that does not invert C: (B + U C U^T)^{-1} b = y - Z (I + C Z_S)^{-1} C y_S with
    y = B^{-1} b.  The cut operator's first contact keeps it with its factor
    (:class:`porefluid.numerics.cut_operator.LowRankFactor`); the paper's disc, whose contact changes every
    step, solves the same small system for its right-hand side instead (``DarcyOperator.solve``).
    """
    return np.linalg.solve(np.eye(len(difference)) + difference @ responses_on_cells.T, difference)


def factorize_spd(matrix: sparse.csc_matrix, linear_solver: str, spare: LDLFactor | None = None) -> Factor | LDLFactor:
    """A factor of a symmetric positive definite matrix with ``linear_solver`` (one of :data:`LINEAR_SOLVERS`).

    For operators factorised a handful of times a run (the paper's disc, once per time step of the ladder).
    ``spare``: a dropped QDLDL factor, refilled in place with this matrix's numbers when its pattern is this
    one's (its ordering and symbolic analysis kept: about half the cost of a new factor, from the paper preset's
    diagnostics_factorization_time, 0.15 s for 4 new factors and 10 refills against 0.22 s for 14 new ones);
    it is then the factor returned, and no longer the old one.  Otherwise, or with SuperLU, the matrix is
    ordered and analysed afresh.  (The cut operator keeps its own ordering and spare.)
    """
    if check_linear_solver(linear_solver) == "qdldl":
        import qdldl  # optional (porefluid[fast]); resolve() has checked that it imports

        upper = sparse.triu(matrix, format="csc")
        upper.sort_indices()
        pattern = (upper.indptr, upper.indices)
        if (spare is not None and spare.pattern is not None and np.array_equal(spare.pattern[0], pattern[0])
                and np.array_equal(spare.pattern[1], pattern[1])):
            spare.solver.update(upper, upper=True)
            return spare
        return LDLFactor(qdldl.Solver(upper, upper=True), pattern=pattern)
    return Factor(factorize(matrix.tocsc()), None)
