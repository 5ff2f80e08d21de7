"""porefluid.physics.constants: the shared constants and where their values come from."""

import math

from porefluid.physics import constants


def test_values_and_sources():
    assert constants.STANDARD_GRAVITY == 9.81  # the paper's g
    # Water at 20 C: saturated vapour pressure 2.339 kPa; bulk modulus 2.2 GPa, so chi = 1/K = 4.55e-10,
    # which the paper rounds to 4.5e-10 1/Pa (Fig. 4 caption).
    assert constants.WATER_VAPOUR_PRESSURE == 2339.0
    assert constants.WATER_COMPRESSIBILITY == 4.5e-10
    assert math.isclose(constants.WATER_COMPRESSIBILITY, 1.0 / 2.2e9, rel_tol=0.015)
