"""porefluid.numerics.cut_operator: the operator with the sphere cut out, its lattice, product, factors and cache."""

import numpy as np
import pytest

from porefluid.numerics.body import sphere_cover
from porefluid.numerics import cut_operator
from porefluid.numerics.cut_operator import FACTOR_CACHE_SIZE, LEAK, LOW_RANK_CELLS, CutOperator, LowRankFactor
from porefluid.numerics.factors import FACTOR_ENTRY_BYTES, factorize
from porefluid.numerics.grid import build_grid
from porefluid.numerics.operator import DarcyOperator
from porefluid.numerics.problem import DiscreteProblem
from porefluid.scenario import load_scenario, resolve
from tests.numerics.test_factors import solvers
from tests.paths import SCENARIOS

D = 0.0252
MOBILITY, STORAGE = 3.0e-8, 1.782e-10


@pytest.fixture(scope="module")
def grid():
    return build_grid(0.05, 0.06, 0.0015, 0.02, 1.2)


def make(grid, far_field="wall", spacing=0.00075):
    return CutOperator(grid, MOBILITY, STORAGE, far_field,
                       lambda delta: sphere_cover(grid.r_faces, grid.z_faces, D, delta), spacing)


@pytest.mark.parametrize("far_field", ["wall", "drained"])
def test_without_the_sphere_it_is_fipys_operator(grid, far_field):
    """delta = 0: nothing covered, the cut operator is the FiPy-assembled one (drained surface everywhere)."""
    cut, darcy = make(grid, far_field), DarcyOperator(grid, MOBILITY, STORAGE, far_field)
    rng = np.random.default_rng(1)
    p = rng.standard_normal(grid.n_cells)
    weight = 1.0 / 1e-5
    closed = np.zeros(grid.n_r)  # no contact disc: the whole surface drained
    np.testing.assert_allclose(cut.apply(cut.exact(0.0), weight, p), darcy.apply(p, weight, closed),
                               rtol=1e-10, atol=1e-12 * np.abs(darcy.apply(p, weight, closed)).max())


def test_apply_is_the_assembled_matrix_and_solve_inverts_it(grid):
    cut = make(grid)
    member = cut.member(7)
    rng = np.random.default_rng(2)
    p = rng.standard_normal(grid.n_cells)
    np.testing.assert_allclose(cut.apply(member, 1e5, p), cut.matrix(member, 1e5) @ p, rtol=1e-12,
                               atol=1e-12 * np.abs(cut.apply(member, 1e5, p)).max())
    x = cut.solve(cut.factor(member, 1e5), cut.apply(member, 1e5, p))
    np.testing.assert_allclose(x, p, rtol=1e-8, atol=1e-8)


def test_the_sphere_is_impermeable(grid):
    """Flux through the covered faces is LEAK of the open one; the covered cells store nothing."""
    cut = make(grid)
    member = cut.member(16)   # delta = 12 mm: about half the sphere in the bed
    radial_open, axial_open, top_open, cell_open = cut._open_parts(member)
    cover = cut._member_cover(member)
    fully = cover.cells >= 1.0
    assert fully.any()
    # 1 - (1 - LEAK) in floating point: LEAK to 3e-8.
    np.testing.assert_allclose(cell_open[fully], LEAK, rtol=1e-7)
    np.testing.assert_allclose(cut.storage_diagonal(member).reshape(grid.n_z, grid.n_r)[fully],
                               STORAGE * cut.volumes[fully] * LEAK, rtol=1e-7)
    np.testing.assert_allclose(cut.bed_volume(member).sum(),
                               grid.cell_volumes.sum() - np.sum(cut.volumes * cover.cells * (1 - LEAK)), rtol=1e-12)


def test_a_closed_box_conserves_the_fluid(grid):
    """Walls, and the surface drained only outside the sphere: K has zero column sums except the drained faces."""
    cut = make(grid)
    member = cut.member(16)
    ones = np.ones(grid.n_cells)
    leak_to_surface = cut.apply(member, 0.0, ones)
    # Only the top cells lose fluid (through their drained faces), each in proportion to its open face.
    top = leak_to_surface.reshape(grid.n_z, grid.n_r)
    np.testing.assert_allclose(top[:-1], 0.0, atol=1e-12 * np.abs(top).max())
    _, _, top_open, _ = cut._open_parts(member)
    np.testing.assert_allclose(top[-1], cut.top_conductance * top_open, rtol=1e-12)


def test_lattice_positions_and_factor_cache(grid):
    cut = make(grid, spacing=0.001)
    k, w = cut.bracket(0.0035)
    assert (k, w) == (3, pytest.approx(0.5)) and cut.member(k) == ("lattice", 3)
    assert cut.bracket(-1.0) == (0, 0.0)
    first = cut.factor(cut.member(3), 1e5)
    assert cut.factor(cut.member(3), 1e5) is first and cut.n_factorizations == 1
    assert cut.factor(cut.member(3), 1e5, np.ones(grid.n_cells), tag=1) is not first
    cut.drop_factors(cut.member(3))
    assert cut.factor(cut.member(3), 1e5) is not first
    # The benchmark's count of factors off the lattice: the exact operators alone (one with a diagonal of its own:
    # without one, it is a correction of its lattice position's factor, below).
    assert cut.n_exact_factorizations == 0
    cut.factor(cut.exact(0.0035), 1e5, np.ones(grid.n_cells), tag=2)
    cut.factor(cut.exact(0.0035), 1e5, np.ones(grid.n_cells), tag=2)  # cached: no new factorisation
    assert (cut.n_exact_factorizations, cut.n_factorizations) == (1, 4)


@pytest.mark.parametrize("linear_solver", solvers())
def test_an_operator_off_the_lattice_is_a_correction_of_its_lattice_factor(grid, linear_solver):
    """A first contact's exact operator, solved through the nearest lattice position's factor and a Woodbury
    correction on the cells where the two differ, is the exact operator's own solve (to round-off), and costs
    no factorisation of its own."""
    cut = make_with(grid, linear_solver)
    rng = np.random.default_rng(7)
    rhs = rng.standard_normal((grid.n_cells, 2))
    weight = 3e5
    for penetration in (0.0, 1e-5, 1.2e-4, 3.1e-4, 0.0011, 0.0035):
        before = cut.n_factorizations
        lu = cut.factor(cut.exact(penetration), weight)
        assert isinstance(lu, LowRankFactor) and cut.n_exact_factorizations == 0
        assert cut.n_factorizations - before <= 1  # at most its lattice position's factor
        assert len(lu.cells) <= LOW_RANK_CELLS
        matrix = cut.matrix(cut.exact(penetration), weight)
        x = cut.solve(lu, rhs)
        expected = factorize(matrix).solve(rhs)
        np.testing.assert_allclose(x, expected, rtol=0, atol=1e-10 * np.abs(expected).max())
        np.testing.assert_allclose(cut.solve(lu, rhs[:, 0]), expected[:, 0], rtol=0,
                                   atol=1e-10 * np.abs(expected).max())
    assert cut.n_low_rank_operators == 6
    # Its lattice factor dropped (and, with QDLDL, refilled with another operator): still the right solve.
    lu = cut.factor(cut.exact(3.1e-4), weight)
    for i in range(FACTOR_CACHE_SIZE + 2):
        cut.factor(cut.member(30 + i), weight)
    expected = factorize(cut.matrix(cut.exact(3.1e-4), weight)).solve(rhs)
    np.testing.assert_allclose(cut.solve(lu, rhs), expected, rtol=0, atol=1e-10 * np.abs(expected).max())


def test_an_operator_too_far_from_the_lattice_is_factorised(grid, monkeypatch):
    monkeypatch.setattr(cut_operator, "LOW_RANK_CELLS", 3)
    cut = make(grid)
    assert isinstance(cut.factor(cut.exact(1.2e-4), 3e5), LowRankFactor)  # 2 cells differ from delta = 0
    lu = cut.factor(cut.exact(0.0035), 3e5)  # 8 cells differ from the position at 3.75 mm
    assert not isinstance(lu, LowRankFactor) and cut.n_exact_factorizations == 1
    x = cut.solve(lu, np.ones(grid.n_cells))
    assert np.linalg.norm(cut.matrix(cut.exact(0.0035), 3e5) @ x - 1.0) < 1e-10 * np.sqrt(grid.n_cells)


def test_a_first_contact_costs_no_factorisation_of_its_own(monkeypatch):
    """dense_water's first contact (the exact operator, closure out of the factor): its operators are corrections
    of lattice factors, and the run is the one whose exact operators are each factorised, to round-off."""
    from porefluid import run_scenario

    overrides = ["numerics.cell_size=0.0015", "output.end_time=0.0005", "output.snapshots=0"]
    low_rank = run_scenario(load_scenario(SCENARIOS / "dense_water.toml", overrides))
    monkeypatch.setattr(cut_operator, "LOW_RANK_CELLS", 0)
    factorised = run_scenario(load_scenario(SCENARIOS / "dense_water.toml", overrides))
    assert low_rank.diagnostics["n_exact_factorizations"] == 0
    assert factorised.diagnostics["n_exact_factorizations"] > 10
    assert low_rank.diagnostics["n_factorizations"] < factorised.diagnostics["n_factorizations"] - 10
    for key in ("penetration", "velocity", "contact_pressure"):
        expected = factorised.trajectory[key]
        np.testing.assert_allclose(low_rank.trajectory[key], expected, rtol=0, atol=1e-9 * np.abs(expected).max())



#: dense_water at D/32: the default model's cut operator.
DENSE = ["output.snapshots=0", "output.probes=[]", "numerics.cell_size=0.0007875"]


@pytest.fixture(scope="module")
def dense_cut():
    # SuperLU: these tests read its reused ordering (the LDL factor has its own, see below).
    return DiscreteProblem(resolve(load_scenario(SCENARIOS / "dense_water.toml",
                                                 DENSE + ["numerics.linear_solver='superlu'"]))).cut


def test_the_csr_product_is_the_stencil(dense_cut):
    x = np.random.default_rng(1).standard_normal(dense_cut.grid.n_cells)
    for k in (dense_cut.member(0), dense_cut.member(7), dense_cut.exact(0.0031)):
        for weight in (0.0, 1.5e5):
            expected = dense_cut.apply_stencil(k, weight, x)
            np.testing.assert_allclose(dense_cut.apply(k, weight, x), expected, rtol=0,
                                       atol=1e-13 * np.abs(expected).max())


def test_a_factor_in_the_reused_ordering_solves_its_own_operator(dense_cut):
    weight = 1.5e5
    rng = np.random.default_rng(2)
    dense_cut.factor(dense_cut.member(0), weight)  # the first factor fixes the ordering
    extra = np.abs(rng.standard_normal(dense_cut.grid.n_cells)) * dense_cut.diagonal(dense_cut.member(9), weight)
    lu = dense_cut.factor(dense_cut.member(9), weight, extra, tag=5)
    assert lu.order is not None
    matrix = dense_cut.matrix(dense_cut.member(9), weight, extra)
    b = rng.standard_normal((dense_cut.grid.n_cells, 2))
    x = dense_cut.solve(lu, b)
    assert np.linalg.norm(matrix @ x - b) < 1e-10 * np.linalg.norm(b)
    np.testing.assert_allclose(dense_cut.solve(lu, b[:, 0]), x[:, 0], rtol=1e-12, atol=1e-15 * np.abs(x).max())
    assert lu.nnz == factorize(matrix).nnz  # the same fill as its own minimum-degree ordering


def test_outdated_closure_factors_are_dropped_and_the_cache_is_bounded(dense_cut):
    weight = 2.5e5
    for tag in (11, 12, 13):
        dense_cut.factor(dense_cut.member(2), weight, dense_cut.diagonal(dense_cut.member(2), weight), tag=tag)
    dense_cut.drop_factors(before_tag=13)
    tags = {key[2] for key in dense_cut._factors if key[1] == weight}
    assert tags == {13}
    for i in range(FACTOR_CACHE_SIZE + 3):
        dense_cut.factor(dense_cut.member(i), weight)
    assert len(dense_cut._factors) == FACTOR_CACHE_SIZE
    largest = max(f.nnz for f in dense_cut._factors.values())
    assert dense_cut.factor_bytes <= FACTOR_CACHE_SIZE * largest * FACTOR_ENTRY_BYTES
    assert dense_cut.peak_factor_bytes >= dense_cut.factor_bytes


def test_the_factors_kept_are_the_intervals_two_positions_at_a_step_and_at_its_half(grid):
    """A rejected step halves the step and comes back: the two lattice positions of the interval at both storage
    weights are the factors a run asks for again, and all four stay (a fifth, the next interval's, drops the
    least recently used).  With three kept, coming back would factorise twice more."""
    cut = make(grid)
    weight = 3e5
    first, second = cut.member(4), cut.member(5)
    for w in (weight, 2.0 * weight, weight):  # the step, its half (twice the storage weight), the step again
        for member in (first, second):
            cut.factor(member, w)
    assert cut.n_factorizations == 4
    assert all(cut.has_factor(m, w) for m in (first, second) for w in (weight, 2.0 * weight))
    cut.factor(cut.member(6), weight)
    assert len(cut._factors) == FACTOR_CACHE_SIZE and not cut.has_factor(first, 2.0 * weight)


def make_with(grid, linear_solver):
    return CutOperator(grid, MOBILITY, STORAGE, "wall",
                       lambda delta: sphere_cover(grid.r_faces, grid.z_faces, D, delta), 0.00075, linear_solver)


def test_the_ldl_factor_solves_what_superlu_solves(grid):
    """QDLDL's L D L^T (porefluid[fast]) and SuperLU's LU give one solution, for one or two right-hand sides, with
    and without a closure diagonal, and a factor refilled in place after the cache dropped it is the new one's."""
    pytest.importorskip("qdldl")
    lu, ldl = make_with(grid, "superlu"), make_with(grid, "qdldl")
    rng = np.random.default_rng(5)
    rhs = rng.standard_normal((grid.n_cells, 2))
    extra = np.where(rng.random(grid.n_cells) < 0.2, 1e-6 * rng.random(grid.n_cells), 0.0)
    for member, tag in [(lu.member(3), 0), (lu.member(9), 0), (lu.exact(0.0071), 1)]:
        diagonal = extra if tag else None
        expected = lu.solve(lu.factor(member, 2e5, diagonal, tag), rhs)
        got = ldl.solve(ldl.factor(member, 2e5, diagonal, tag), rhs)
        scale = np.abs(expected).max()
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-10 * scale)
        np.testing.assert_allclose(ldl.solve(ldl.factor(member, 2e5, diagonal, tag), rhs[:, 0]), expected[:, 0],
                                   rtol=0, atol=1e-10 * scale)
    # Past the cache's size every new factor refills a dropped one: still the right operator's.
    for k in range(FACTOR_CACHE_SIZE + 3):
        member = lu.member(20 + k)
        x = ldl.solve(ldl.factor(member, 2e5), rhs[:, 1])
        np.testing.assert_allclose(lu.matrix(member, 2e5) @ x, rhs[:, 1], rtol=0, atol=1e-8 * np.abs(rhs).max())
    assert ldl.n_factorizations == 3 + FACTOR_CACHE_SIZE + 3
    # Half the entries of the LU: L and D against L and U.
    assert ldl.factor_bytes < 0.75 * lu.factor_bytes * len(ldl._factors) / len(lu._factors)


def test_an_unknown_linear_solver_is_refused(grid):
    with pytest.raises(ValueError, match="unknown linear solver 'umfpack'; allowed: superlu, qdldl"):
        make_with(grid, "umfpack")


@pytest.mark.parametrize("name, overrides", [
    ("dense_water.toml", ["numerics.cell_size=0.0015", "output.end_time=0.001"]),  # the ramp and the lattice
    ("loose_water.toml", ["numerics.cell_size=0.0015", "output.end_time=0.01"]),  # the stiff modes' refreshes
    # the paper's disc (DarcyOperator's factors and its Woodbury update, not the cut operator)
    ("dense_water.toml", ["numerics.cell_size=0.0015", "output.end_time=0.001", 'model.preset="paper"']),
])
def test_a_run_is_the_same_with_either_direct_solver(name, overrides):
    """The pure-scipy path (SuperLU) and QDLDL give one trajectory and one field, to round-off."""
    pytest.importorskip("qdldl")
    from porefluid import run_scenario

    results = {solver: run_scenario(load_scenario(SCENARIOS / name, overrides + [f"numerics.linear_solver='{solver}'"]))
               for solver in ("superlu", "qdldl")}
    assert [r.diagnostics["linear_solver"] for r in results.values()] == ["superlu", "qdldl"]
    lu, ldl = results["superlu"], results["qdldl"]
    assert lu.diagnostics["n_steps"] == ldl.diagnostics["n_steps"]
    assert lu.diagnostics["n_factorizations"] == ldl.diagnostics["n_factorizations"]
    for key in ("penetration", "velocity", "contact_pressure"):
        expected = lu.trajectory[key]
        np.testing.assert_allclose(ldl.trajectory[key], expected, rtol=0, atol=1e-9 * np.abs(expected).max())
    np.testing.assert_allclose(ldl.snapshot_pressure, lu.snapshot_pressure, rtol=0,
                               atol=1e-9 * np.abs(lu.snapshot_pressure).max())
