"""porefluid.numerics.factors: the direct factors of c M + K, and the paper's disc operator that uses them."""

import numpy as np
import pytest
import scipy.sparse as sparse
import scipy.sparse.linalg as sparse_linalg

from porefluid.numerics.factors import LDLFactor, factorize_spd
from porefluid.numerics.grid import build_grid
from porefluid.numerics.operator import DISC_FACTORS_KEPT, DarcyOperator, contact_closed_fraction

MOBILITY, STORAGE = 3.0e-8, 1.782e-10
#: c = c1 / dt of a BDF2 step of 4.5 us (dense_water's largest).
STORAGE_WEIGHT = 1.5 / 4.5e-6


@pytest.fixture(scope="module")
def grid():
    return build_grid(0.05, 0.06, 0.0015, 0.02, 1.2)


def solvers():
    """The direct solvers installed here (QDLDL only with porefluid[fast])."""
    try:
        import qdldl  # noqa: F401
    except ImportError:
        return ["superlu"]
    return ["superlu", "qdldl"]


@pytest.mark.parametrize("linear_solver", solvers())
def test_a_factor_solves_the_operator_to_round_off(grid, linear_solver):
    """Each solver's factor of c M + K solves it for one or two right-hand sides, as the default splu does."""
    operator = DarcyOperator(grid, MOBILITY, STORAGE, "wall", linear_solver)
    matrix = operator.system_matrix(STORAGE_WEIGHT)
    rhs = np.random.default_rng(3).standard_normal((grid.n_cells, 2))
    expected = sparse_linalg.splu(matrix).solve(rhs)
    factor = factorize_spd(matrix, linear_solver)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(factor.solve(rhs), expected, rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(factor.solve(rhs[:, 1]), expected[:, 1], rtol=0, atol=1e-11 * scale)
    # A symmetric ordering of an SPD matrix: no more fill than an LU with pivoting (L D L^T keeps half).
    assert factor.nnz <= sparse_linalg.splu(matrix).nnz


def test_an_ldl_factor_counts_its_entries_when_asked():
    """L's entries and D's, counted on demand (L of a tridiagonal matrix: one entry below each pivot but the last)."""
    pytest.importorskip("qdldl")
    n = 10
    matrix = sparse.diags([np.full(n - 1, -1.0), np.full(n, 4.0), np.full(n - 1, -1.0)], [-1, 0, 1], format="csc")
    factor = factorize_spd(matrix, "qdldl")
    assert isinstance(factor, LDLFactor)
    assert factor.nnz == (n - 1) + n
    assert LDLFactor(factor.solver, 7).nnz == 7  # a count given (the cut operator's, once a run) is kept


def test_an_unknown_linear_solver_is_refused(grid):
    with pytest.raises(ValueError, match="unknown linear solver 'umfpack'; allowed: superlu, qdldl"):
        factorize_spd(sparse.identity(3, format="csc"), "umfpack")
    with pytest.raises(ValueError, match="unknown linear solver 'umfpack'; allowed: superlu, qdldl"):
        DarcyOperator(grid, MOBILITY, STORAGE, "wall", "umfpack")


@pytest.mark.parametrize("far_field", ["wall", "drained"])
def test_the_disc_operator_gives_one_solution_with_either_solver(grid, far_field):
    """The paper's disc with its Woodbury update: QDLDL and SuperLU agree to round-off, contact or none, and the
    solution satisfies the contact operator (apply) itself."""
    pytest.importorskip("qdldl")
    lu = DarcyOperator(grid, MOBILITY, STORAGE, far_field, "superlu")
    ldl = DarcyOperator(grid, MOBILITY, STORAGE, far_field, "qdldl")
    rhs = np.random.default_rng(7).standard_normal((grid.n_cells, 2))
    for contact_radius in (0.0, 0.004, 0.0087):
        closed = contact_closed_fraction(grid.r_faces, contact_radius)
        expected = lu.solve(rhs, STORAGE_WEIGHT, closed)
        got = ldl.solve(rhs, STORAGE_WEIGHT, closed)
        scale = np.abs(expected).max()
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-10 * scale)
        for k in range(2):
            np.testing.assert_allclose(ldl.apply(got[:, k], STORAGE_WEIGHT, closed), rhs[:, k], rtol=0,
                                       atol=1e-8 * np.abs(rhs).max())
    assert ldl.n_factorizations == lu.n_factorizations == 1


@pytest.mark.parametrize("linear_solver", solvers())
def test_a_growing_contact_solves_its_operator_with_each_response_computed_once(grid, linear_solver):
    """The disc's contact grows a surface cell at a time (past its buffer's rows, which double) and shrinks: at every
    radius the Woodbury solve satisfies that contact's operator, and each surface cell's response was one solve."""
    operator = DarcyOperator(grid, MOBILITY, STORAGE, "wall", linear_solver)
    rhs = np.random.default_rng(5).standard_normal(grid.n_cells)
    radii = list(grid.r_faces[1:12]) + [grid.r_faces[3]]
    for radius in radii:
        closed = contact_closed_fraction(grid.r_faces, radius * (1 - 1e-9))
        x = operator.solve(rhs, STORAGE_WEIGHT, closed)
        np.testing.assert_allclose(operator.apply(x, STORAGE_WEIGHT, closed), rhs, rtol=0,
                                   atol=1e-8 * np.abs(rhs).max())
    count = int(np.count_nonzero(contact_closed_fraction(grid.r_faces, radii[-2] * (1 - 1e-9))))
    stored, filled = operator._columns[STORAGE_WEIGHT]
    assert filled == count and stored.shape[0] >= count
    assert operator.n_solves == len(radii) + count  # one a right-hand side, one a surface cell's response


@pytest.mark.parametrize("linear_solver", solvers())
def test_the_disc_keeps_a_few_factors_and_refills_a_dropped_one(grid, linear_solver):
    """Past DISC_FACTORS_KEPT storage weights the least recently used factor (and its contact responses) goes; a
    dropped QDLDL factor becomes the next one, refilled in place; every factor solves its own operator, one asked
    for again after it was dropped included."""
    operator = DarcyOperator(grid, MOBILITY, STORAGE, "wall", linear_solver)
    rhs = np.random.default_rng(11).standard_normal(grid.n_cells)
    closed = contact_closed_fraction(grid.r_faces, 0.004)
    weights = [STORAGE_WEIGHT / 2 ** k for k in range(DISC_FACTORS_KEPT + 2)] + [STORAGE_WEIGHT]
    made = []
    for weight in weights:
        x = operator.solve(rhs, weight, closed)
        np.testing.assert_allclose(operator.apply(x, weight, closed), rhs, rtol=0, atol=1e-8 * np.abs(rhs).max())
        made.append(operator.factor(weight))
        assert len(operator._factors) <= DISC_FACTORS_KEPT and set(operator._columns) == set(operator._factors)
    assert operator.n_factorizations == len(weights)  # the first weight was dropped, so it is made again
    assert list(operator._factors) == weights[-DISC_FACTORS_KEPT:]
    if linear_solver == "qdldl":
        # The first factor made past DISC_FACTORS_KEPT is the first one's object, refilled (no new ordering); the
        # next the second's.
        assert made[DISC_FACTORS_KEPT] is made[0] and made[DISC_FACTORS_KEPT + 1] is made[1]


def test_the_disc_keeps_the_rung_a_rejected_step_returns_to(grid):
    """The step ladder climbs (each rung twice the step, half the storage weight); a rejected step at the top
    rung halves the step, the rung below's weight, and comes back: neither is factorised again."""
    operator = DarcyOperator(grid, MOBILITY, STORAGE, "wall")
    rhs = np.random.default_rng(12).standard_normal(grid.n_cells)
    closed = contact_closed_fraction(grid.r_faces, 0.004)
    rungs = [STORAGE_WEIGHT * 2 ** k for k in (3, 2, 1, 0)]
    for weight in rungs + [rungs[-2], rungs[-1]]:
        operator.solve(rhs, weight, closed)
    assert operator.n_factorizations == len(rungs)


def test_a_spare_of_another_pattern_is_not_refilled():
    """A spare QDLDL factor is refilled only by a matrix of its own pattern: another one gets a new factor."""
    pytest.importorskip("qdldl")
    n = 10
    tridiagonal = sparse.diags([np.full(n - 1, -1.0), np.full(n, 4.0), np.full(n - 1, -1.0)], [-1, 0, 1], format="csc")
    diagonal = sparse.diags(np.full(n, 2.0), format="csc")
    spare = factorize_spd(tridiagonal, "qdldl")
    same = factorize_spd(2.0 * tridiagonal, "qdldl", spare)
    assert same is spare
    np.testing.assert_allclose(same.solve(np.ones(n)), np.linalg.solve(2.0 * tridiagonal.toarray(), np.ones(n)))
    other = factorize_spd(diagonal, "qdldl", same)
    assert other is not same
    np.testing.assert_allclose(other.solve(np.ones(n)), np.full(n, 0.5))
