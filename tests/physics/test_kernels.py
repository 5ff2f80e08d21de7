"""porefluid.physics.kernels: the shear-rate shapes g(r/a, z/a) the sphere carries.

The hemisphere's and the half spheroid's covered fractions are exact (their
volume integrals are a^3/3 and lambda^2 a^3/3 on any grid), the Gaussian's
volume converges at the midpoint rule's order; the kernel sits under the
centre it is given and nowhere above it.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from porefluid.numerics.grid import build_grid
from porefluid.physics.kernels import SHAPES, kernel
from tests.numerics.verification_helpers import observed_order


@pytest.mark.parametrize("contact_radius", [0.01, 0.0137, 0.02])
def test_hemisphere_kernel_is_the_exact_covered_fraction(contact_radius):
    """Sum g V = a^3 / 3 (the half ball's volume / 2 pi) on a graded grid, whether or not a is on a face."""
    grid = build_grid(0.09, 0.095, 0.0015, 0.015, 1.08)
    g = kernel("hemisphere", grid, contact_radius)
    np.testing.assert_allclose(grid.cell_volumes @ g, contact_radius ** 3 / 3, rtol=1e-12)
    assert g.min() >= 0.0 and g.max() <= 1.0 + 1e-12
    # Cells entirely inside are full, cells entirely outside are empty (judged by their corners).
    rr0, zz0 = np.meshgrid(grid.r_faces[:-1], grid.z_faces[:-1])
    rr1, zz1 = np.meshgrid(grid.r_faces[1:], grid.z_faces[1:])
    farthest = rr1 ** 2 + zz0 ** 2
    nearest = rr0 ** 2 + zz1 ** 2
    image = grid.as_image(g)
    np.testing.assert_allclose(image[farthest <= contact_radius ** 2], 1.0, rtol=1e-12)
    np.testing.assert_array_equal(image[nearest >= contact_radius ** 2], 0.0)


def test_gaussian_kernel_volume_converges_at_second_order():
    """Sum g V -> integral of exp(-(r^2+z^2)/a^2) r dr dz over z < 0 = sqrt(pi) a^3 / 4 (midpoint rule)."""
    a = 1.0
    sizes, errors = [0.2, 0.1, 0.05], []
    for h in sizes:
        grid = build_grid(6.0, 6.0, h, 6.0, 1.0)
        g = kernel("gaussian", grid, a)
        assert abs(g.max() - math.exp(-(h / 2) ** 2 * 2)) < 1e-14  # the corner cell's centre
        errors.append(abs(grid.cell_volumes @ g / (math.sqrt(math.pi) * a ** 3 / 4) - 1))
    order = observed_order(sizes, errors)
    # Measured: 3.36e-3, 8.35e-4, 2.08e-4; order 2.00.  (Euler-Maclaurin: the midpoint rule of
    # r exp(-r^2) from the axis errs by h^2/12 relative; in z the error is of higher order.)
    assert 1.9 < order < 2.1, (order, errors)
    assert errors[-1] < 2.5e-4, errors


def tensor_grid(radius, depth, n_r, n_z):
    """A uniform tensor grid as the kernels read it (no FiPy): faces, centres and n_cells."""
    r_faces = np.linspace(0.0, radius, n_r + 1)
    z_faces = np.linspace(-depth, 0.0, n_z + 1)
    return SimpleNamespace(r_faces=r_faces, z_faces=z_faces, r=0.5 * (r_faces[1:] + r_faces[:-1]),
                           z=0.5 * (z_faces[1:] + z_faces[:-1]), n_cells=n_r * n_z)


def volumes_of(grid):
    """r dr dz of each cell (FiPy order, r fastest), without 2 pi, as the kernels' normalisation uses."""
    ring = 0.5 * (grid.r_faces[1:] ** 2 - grid.r_faces[:-1] ** 2)
    return np.outer(np.diff(grid.z_faces), ring).ravel()


def test_unknown_shape_names_the_choices():
    with pytest.raises(ValueError, match="unknown source shape 'cone'; allowed: gaussian, half_spheroid, hemisphere"):
        kernel("cone", tensor_grid(1.0, 1.0, 4, 4), 0.5)
    assert set(SHAPES) == {"gaussian", "half_spheroid", "hemisphere"}


@pytest.mark.parametrize("shape", SHAPES)
def test_no_contact_no_shear(shape):
    g = kernel(shape, tensor_grid(1.0, 1.0, 5, 7), 0.0)
    assert g.shape == (35,) and not g.any()


@pytest.mark.parametrize("depth", [0.0, 0.3, 0.55])
def test_hemisphere_follows_its_centre_down(depth):
    """Centred at z = -depth: still a^3/3 below the centre (the grid reaches deep enough), nothing above."""
    grid = tensor_grid(1.0, 1.5, 40, 60)
    a = 0.4
    g = kernel("hemisphere", grid, a, depth)
    np.testing.assert_allclose(volumes_of(grid) @ g, a ** 3 / 3, rtol=1e-12)
    above = np.repeat(grid.z_faces[:-1] >= -depth, 40)  # cells wholly above the centre
    assert not g[above].any()


def test_gaussian_is_the_product_of_its_factors_and_cut_above_its_centre():
    grid = tensor_grid(2.0, 2.0, 8, 8)
    a, depth = 0.7, 0.5
    g = kernel("gaussian", grid, a, depth).reshape(8, 8)  # rows in z, columns in r
    rr, zz = np.meshgrid(grid.r, grid.z)
    expected = np.where(zz + depth <= 0.0, np.exp(-(rr ** 2 + (zz + depth) ** 2) / a ** 2), 0.0)
    np.testing.assert_allclose(g, expected, rtol=1e-14)
    assert g.max() <= 1.0


@pytest.mark.parametrize("aspect, depth", [(2.90540891691833, 0.0), (2.90540891691833, 0.003), (1.6, 0.0017)])
def test_half_spheroid_is_the_exact_covered_fraction(aspect, depth):
    """Sum g V = lambda^2 a^3 / 3 on a graded grid (its semi-axes off the faces), nothing above its centre."""
    grid = build_grid(0.09, 0.095, 0.0015, 0.03, 1.08)
    a = 0.0101
    g = kernel("half_spheroid", grid, a, depth, aspect)
    np.testing.assert_allclose(grid.cell_volumes @ g, aspect ** 2 * a ** 3 / 3, rtol=1e-12)
    # Full inside, empty outside, judged by each cell's corners in the spheroid's own metric.
    centre = -depth
    rr0, zz0 = np.meshgrid(grid.r_faces[:-1], grid.z_faces[:-1] - centre)
    rr1, zz1 = np.meshgrid(grid.r_faces[1:], np.minimum(grid.z_faces[1:] - centre, 0.0))
    image = grid.as_image(g)
    farthest = (rr1 / aspect) ** 2 + zz0 ** 2
    nearest = (rr0 / aspect) ** 2 + zz1 ** 2
    inside = (farthest <= a ** 2) & (grid.z_faces[1:, None] <= centre + 1e-15)
    np.testing.assert_allclose(image[inside], 1.0, rtol=1e-12)
    np.testing.assert_array_equal(image[nearest >= a ** 2], 0.0)


def test_half_spheroid_of_aspect_one_is_the_hemisphere():
    grid = build_grid(0.09, 0.095, 0.0015, 0.015, 1.08)
    np.testing.assert_array_equal(kernel("half_spheroid", grid, 0.0123, 0.002, 1.0),
                                  kernel("hemisphere", grid, 0.0123, 0.002))
