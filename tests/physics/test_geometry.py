"""The exact ball fractions on an axisymmetric tensor grid, against closed-form volumes and areas."""

import math

import numpy as np
import pytest

from porefluid.physics.geometry import axial_face_fractions, ball_volume_fractions, radial_face_fractions

R_FACES = np.linspace(0.0, 0.05, 151)
Z_FACES = np.concatenate([np.linspace(-0.08, -0.03, 40, endpoint=False), np.linspace(-0.03, 0.0, 121)])


def annulus_volumes():
    return 0.5 * (R_FACES[1:] ** 2 - R_FACES[:-1] ** 2)[None, :] * np.diff(Z_FACES)[:, None]


@pytest.mark.parametrize("centre, radius", [(-0.02, 0.0126), (0.005, 0.0126), (-0.04, 0.009)])
def test_covered_volume_is_the_cap_below_the_surface(centre, radius):
    """2 pi sum(f V) = volume of the ball below z = 0 (a cap of height h: pi h^2 (3R - h) / 3), to round-off."""
    fractions = ball_volume_fractions(R_FACES, Z_FACES, centre, radius)
    assert fractions.min() >= 0.0 and fractions.max() <= 1.0
    height = min(radius - centre, 2 * radius)
    cap = math.pi * height ** 2 * (3 * radius - height) / 3
    np.testing.assert_allclose(2 * math.pi * (fractions * annulus_volumes()).sum(), cap, rtol=1e-12)


def test_half_ball_below_its_centre():
    fractions = ball_volume_fractions(R_FACES, Z_FACES, -0.02, 0.01, below=-0.02)
    np.testing.assert_allclose(2 * math.pi * (fractions * annulus_volumes()).sum(),
                               2 * math.pi * 0.01 ** 3 / 3, rtol=1e-12)


def test_a_cell_the_ball_misses_is_exactly_empty():
    fractions = ball_volume_fractions(R_FACES, Z_FACES, -0.02, 0.01)
    r0, z0, z1 = R_FACES[:-1][None, :], Z_FACES[:-1][:, None], Z_FACES[1:][:, None]
    far = (r0 >= 0.0101) | (z1 <= -0.0301) | (z0 >= -0.0099)
    assert np.all(fractions[far] == 0.0)


def test_face_fractions_integrate_to_the_sections():
    """Axial faces: sum of covered annulus areas = pi (R^2 - (z - c)^2); radial: covered height 2 sqrt(R^2 - r^2)."""
    centre, radius = -0.02, 0.0126
    axial = axial_face_fractions(R_FACES, Z_FACES, centre, radius)
    areas = math.pi * (R_FACES[1:] ** 2 - R_FACES[:-1] ** 2)
    for j in (60, 90, 130):
        chord = max(radius ** 2 - (Z_FACES[j] - centre) ** 2, 0.0)
        np.testing.assert_allclose(axial[j] @ areas, math.pi * chord, rtol=1e-12, atol=1e-18)
    radial = radial_face_fractions(R_FACES, Z_FACES, centre, radius)
    heights = np.diff(Z_FACES)
    for i in (3, 20, 37):
        np.testing.assert_allclose(radial[:, i] @ heights, 2 * math.sqrt(max(radius ** 2 - R_FACES[i] ** 2, 0.0)),
                                   rtol=1e-12, atol=1e-15)
