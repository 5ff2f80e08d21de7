"""porefluid.numerics.grid: the FiPy mesh's geometry, probe interpolation.

(The graded spacing it is built on: tests/scenario/test_spacing.py.)
"""

import numpy as np
import pytest

from porefluid.numerics.grid import build_grid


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
