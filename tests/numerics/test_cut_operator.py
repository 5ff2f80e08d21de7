"""porefluid.numerics.cut_operator: the Darcy operator with the sphere cut out, on a lattice of positions."""

import numpy as np
import pytest

from porefluid.numerics.body import sphere_cover
from porefluid.numerics.cut_operator import LEAK, CutOperator
from porefluid.numerics.grid import build_grid
from porefluid.numerics.operator import DarcyOperator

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
