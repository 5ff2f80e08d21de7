"""porefluid.numerics.grid: the graded spacing, the FiPy mesh's geometry, probe interpolation."""

import numpy as np
import pytest

from porefluid.numerics.grid import build_grid, graded_spacing


def test_graded_spacing_is_uniform_in_the_core_then_grows():
    sizes = graded_spacing(0.09, 0.0005, 0.0189, 1.08)
    np.testing.assert_allclose(sizes.sum(), 0.09, rtol=1e-14)
    n_core = round(0.0189 / 0.0005)  # 38 cells: a face sits exactly at the core's edge
    np.testing.assert_allclose(sizes[:n_core], 0.0189 / n_core, rtol=1e-14)
    np.testing.assert_allclose(np.cumsum(sizes)[n_core - 1], 0.0189, rtol=1e-14)
    outside = sizes[n_core - 1:-1]
    np.testing.assert_allclose(outside[1:] / outside[:-1], 1.08, rtol=1e-12)
    # The last cell absorbs the remainder: between half the next size and 1.5 times it (no sliver).
    planned = sizes[-2] * 1.08
    assert 0.5 * planned <= sizes[-1] < planned * (1 + 0.5 * 1.08)


def test_the_cap_holds_down_to_the_capped_length_then_the_cells_grow_again():
    core, cap, capped_length = 0.0189, 0.0008, 0.04
    sizes = graded_spacing(0.095, 0.0002625, core, 1.08, cap, capped_length)
    np.testing.assert_allclose(sizes.sum(), 0.095, rtol=1e-14)
    starts = np.concatenate([[0.0], np.cumsum(sizes)[:-1]])
    below_core = starts >= core - 1e-12
    within = below_core & (starts < capped_length)
    assert np.all(sizes[within] <= cap * (1 + 1e-12))
    np.testing.assert_allclose(sizes[within][-5:], cap, rtol=1e-12)  # reached the cap before the capped length
    beyond = sizes[starts >= capped_length][:-1]
    np.testing.assert_allclose(beyond[1:] / beyond[:-1], 1.08, rtol=1e-12)  # then grows as outside any cap
    assert beyond.max() > 2 * cap
    # Without a capped length the cap holds to the bottom; a capped length at the core means no cap.
    assert graded_spacing(0.095, 0.0002625, core, 1.08, cap)[1:-2].max() <= cap * (1 + 1e-12)
    np.testing.assert_array_equal(graded_spacing(0.095, 0.0002625, core, 1.08, cap, core),
                                  graded_spacing(0.095, 0.0002625, core, 1.08))


def test_uniform_grid_without_growth():
    sizes = graded_spacing(0.01, 0.001, 0.01, 1.0)
    np.testing.assert_allclose(sizes, 0.001, rtol=1e-12)
    assert len(sizes) == 10


@pytest.fixture(scope="module")
def grid():
    return build_grid(0.05, 0.04, 0.002, 0.012, 1.2)


def test_faces_span_the_bed(grid):
    assert grid.r_faces[0] == 0.0 and grid.z_faces[-1] == 0.0
    np.testing.assert_allclose([grid.r_faces[-1], grid.z_faces[0]], [0.05, -0.04], rtol=1e-14)
    assert np.all(np.diff(grid.r_faces) > 0) and np.all(np.diff(grid.z_faces) > 0)
    # Uniform cells at the surface and the axis (the impact), stretched towards the walls.
    np.testing.assert_allclose(np.diff(grid.z_faces)[-6:], 0.002, rtol=1e-12)
    np.testing.assert_allclose(np.diff(grid.r_faces)[:6], 0.002, rtol=1e-12)
    assert grid.n_cells == grid.n_r * grid.n_z == len(grid.cell_volumes)


def test_cell_volumes_omit_two_pi(grid):
    # FiPy's cylindrical volumes are r dr dz: they add up to R^2 H / 2, the bed's volume / (2 pi).
    np.testing.assert_allclose(grid.cell_volumes.sum(), 0.05 ** 2 * 0.04 / 2, rtol=1e-12)
    np.testing.assert_allclose(grid.top_face_areas.sum(), 0.05 ** 2 / 2, rtol=1e-12)
    r, z = grid.cell_centres()
    np.testing.assert_allclose(grid.cell_volumes, np.outer(np.diff(grid.z_faces), np.diff(grid.r_faces)).ravel() * r,
                               rtol=1e-12)


def test_cell_order_is_fipy_order(grid):
    r, z = grid.cell_centres()
    centres = np.asarray(grid.mesh.cellCenters)
    np.testing.assert_allclose(r, centres[0], rtol=1e-12)
    np.testing.assert_allclose(z, centres[1], rtol=1e-12, atol=1e-15)
    top = grid.top_cells
    np.testing.assert_allclose(z[top], grid.z[-1], rtol=1e-14)
    np.testing.assert_allclose(r[top], grid.r, rtol=1e-14)
    image = grid.as_image(z)
    assert image.shape == (grid.n_z, grid.n_r) and image[0, 0] == z.min()  # row 0 the deepest


def test_probe_interpolation_is_exact_for_bilinear_fields(grid):
    r, z = grid.cell_centres()
    field = (1.0 + 40.0 * r) * (2.0 - 25.0 * z)
    points = np.array([[0.0031, -0.0057], [0.02, -0.03], [grid.r[3], grid.z[-2]]])
    weights = grid.interpolation_matrix(points)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, rtol=1e-14)
    np.testing.assert_allclose(weights @ field, (1.0 + 40.0 * points[:, 0]) * (2.0 - 25.0 * points[:, 1]),
                               rtol=1e-12)
    # Between the axis (or the surface) and the first centre the value is held: the surface probe
    # reads the top cell, not an extrapolation.
    surface = grid.interpolation_matrix([[0.0, 0.0]])
    np.testing.assert_allclose(surface @ field, field[grid.top_cells[0]], rtol=1e-14)
