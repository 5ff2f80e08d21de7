"""porefluid.numerics.body: the sphere's cover of cells and faces, exact, at any position."""

import math

import numpy as np
import pytest

from porefluid.numerics.body import SNAP, disc_cover, sphere_cover
from porefluid.physics.contact import contact_radius, submerged_volume

D, R = 0.0252, 0.0126
#: A non-uniform tensor grid (r to 2 D, z from -3 D to 0), so no face lines up with the sphere.
R_FACES = np.concatenate([np.linspace(0.0, 0.02, 23), 0.02 + np.cumsum(np.full(10, 0.003))])
Z_FACES = np.concatenate([-0.0756 + np.cumsum(np.r_[0.0, np.full(20, 0.0025)]), np.linspace(-0.0256, 0.0, 29)[1:]])
VOLUMES = np.outer(np.diff(Z_FACES), 0.5 * np.diff(R_FACES ** 2))   # r dr dz (without 2 pi)


@pytest.mark.parametrize("delta", [0.0007, 0.004, R, D, D + 0.013])
def test_covered_volume_is_the_submerged_cap(delta):
    cover = sphere_cover(R_FACES, Z_FACES, D, delta)
    np.testing.assert_allclose(np.sum(VOLUMES * cover.cells), submerged_volume(delta, D) / (2 * math.pi), rtol=1e-12)
    for fractions in (cover.cells, cover.radial, cover.axial):
        assert fractions.min() >= 0.0 and fractions.max() <= 1.0
        # Snapped: nothing within SNAP of 0 or 1 but not on it.
        assert not np.any((fractions > 0) & (fractions < SNAP)) and not np.any((fractions < 1) & (fractions > 1 - SNAP))


@pytest.mark.parametrize("delta", [0.004, R])
def test_surface_face_cover_is_the_contact_disc(delta):
    """The covered part of the free surface z = 0 is the disc r < a, a = D f(delta/D)."""
    cover = sphere_cover(R_FACES, Z_FACES, D, delta)
    a = float(contact_radius(delta, D))
    np.testing.assert_allclose(np.sum(cover.axial[-1] * 0.5 * np.diff(R_FACES ** 2)), 0.5 * a * a, rtol=1e-12)


def test_projected_surface_is_the_divergence_of_the_face_cover():
    """Leading (downward-facing) surface projects on pi a^2 (here a^2 / 2 without 2 pi); the whole closed surface on 0."""
    below = sphere_cover(R_FACES, Z_FACES, D, D + 0.013)
    np.testing.assert_allclose(below.projected.sum(), 0.0, atol=1e-15)
    shallow = sphere_cover(R_FACES, Z_FACES, D, 0.004)
    a = float(contact_radius(0.004, D))
    np.testing.assert_allclose(shallow.projected.sum(), 0.5 * a * a, rtol=1e-12)
    assert shallow.projected.min() >= 0.0  # nothing of the upper half is in the bed yet


def test_the_cover_moves_continuously():
    """A step of 1e-9 m changes no fraction by more than ~1e-6 (no cell or face flickers)."""
    a, b = (sphere_cover(R_FACES, Z_FACES, D, delta) for delta in (0.0123, 0.0123 + 1e-9))
    for x, y in ((a.cells, b.cells), (a.radial, b.radial), (a.axial, b.axial)):
        assert np.max(np.abs(x - y)) < 1e-5


def test_flat_punch_covers_only_the_contact_disc():
    delta = 0.004
    cover = disc_cover(R_FACES, Z_FACES, D, delta)
    a = float(contact_radius(delta, D))
    assert not cover.cells.any() and not cover.radial.any() and not cover.axial[:-1].any()
    np.testing.assert_allclose(np.sum(cover.axial[-1] * 0.5 * np.diff(R_FACES ** 2)), 0.5 * a * a, rtol=1e-12)
    np.testing.assert_allclose(cover.projected.sum(), 0.5 * a * a, rtol=1e-12)
