"""porefluid.physics.materials: the bed's derived properties, checked against hand arithmetic."""

import dataclasses
import math

import numpy as np
import pytest

from porefluid.physics.constants import STANDARD_GRAVITY
from porefluid.physics.materials import Medium, carman_kozeny_permeability, gas_compressibility


def water_bed(**changes) -> Medium:
    """The paper's dense bed (Fig. 1): 170 um glass beads in water, phi0 = 0.604, kappa = 3e-11 m^2."""
    values = dict(permeability=3.0e-11, viscosity=1.0e-3, compressibility=4.5e-10, packing_fraction=0.604,
                  critical_packing_fraction=0.585, grain_density=2500.0, fluid_density=1000.0,
                  ambient_pressure=101325.0, is_gas=False, vapour_pressure=2339.0, dilatancy_constant=2.5,
                  bearing_factor=12.0, critical_bearing_factor=12.0)
    values.update(changes)
    return Medium(**values)


def test_carman_kozeny_of_the_paper_beads():
    # (1 - 0.604)^3 (170e-6)^2 / (180 * 0.604^2) = 0.0620991 * 2.89e-8 / 65.6669 = 2.7330e-11 m^2,
    # the "Carman-Kozeni gives 2.7e-11" of dense_water.toml (the measured value is 3.0e-11).
    np.testing.assert_allclose(carman_kozeny_permeability(170e-6, 0.604), 2.7330e-11, rtol=1e-4)
    # d^2 scaling, and a looser bed is more permeable.
    np.testing.assert_allclose(carman_kozeny_permeability(340e-6, 0.604) / carman_kozeny_permeability(170e-6, 0.604),
                               4.0, rtol=1e-14)
    assert carman_kozeny_permeability(170e-6, 0.56) > carman_kozeny_permeability(170e-6, 0.604)


def test_gas_compressibility_is_adiabatic():
    # Air at one atmosphere: 1 / (1.4 * 101325 Pa) = 7.0497e-6 1/Pa, 15 700 times water's 4.5e-10.
    np.testing.assert_allclose(gas_compressibility(101325.0, 1.4), 7.0497e-6, rtol=1e-4)
    np.testing.assert_allclose(gas_compressibility(100.0, 1.4), 1013.25 * gas_compressibility(101325.0, 1.4),
                               rtol=1e-14)


def test_derived_properties_of_the_dense_water_bed():
    m = water_bed()
    np.testing.assert_allclose(m.packing_excess, 0.019, rtol=1e-12)
    np.testing.assert_allclose(m.mobility, 3.0e-8, rtol=1e-14)
    # chi (1 - phi0) = 4.5e-10 * 0.396 = 1.782e-10 1/Pa; D_h = 3e-8 / 1.782e-10 = 168.35 m^2/s.
    np.testing.assert_allclose(m.storage_coefficient, 1.782e-10, rtol=1e-12)
    np.testing.assert_allclose(m.pressure_diffusivity, 168.35, rtol=1e-4)
    # 0.604 * 2500 + 0.396 * 1000 = 1906 kg/m^3; Delta rho = 1500 kg/m^3.
    np.testing.assert_allclose(m.mixture_density, 1906.0, rtol=1e-14)
    assert m.buoyant_density == 1500.0
    np.testing.assert_allclose(m.lithostatic_gradient, 0.604 * 1500.0 * STANDARD_GRAVITY, rtol=1e-14)


def test_loose_bed_weight_at_the_paper_probe():
    # phi0 = 0.56: 0.56 * 1500 * 9.81 * 0.05 m = 412.0 Pa, the effective weight the loose probe must exceed.
    m = water_bed(packing_fraction=0.56)
    assert m.packing_excess < 0
    np.testing.assert_allclose(m.lithostatic_gradient * 0.05, 412.02, rtol=1e-5)


def test_lowest_excess_pressure_of_a_liquid_and_a_gas():
    liquid = water_bed()
    # Cavitation when P0 + rho_f g z + P = p_v: at 5 cm, 2339 - 101325 - 1000 * 9.81 * 0.05 = -99476.5 Pa.
    np.testing.assert_allclose(liquid.minimum_excess_pressure(0.05), -99476.5, rtol=1e-12)
    np.testing.assert_allclose(liquid.minimum_excess_pressure(np.array([0.0, 0.05])), [-98986.0, -99476.5],
                               rtol=1e-12)
    gas = water_bed(is_gas=True, vapour_pressure=0.0, ambient_pressure=100.0, fluid_density=1.2e-3,
                    compressibility=gas_compressibility(100.0, 1.4))
    # A gas: zero absolute pressure, whatever the depth (its weight is negligible).
    assert gas.minimum_excess_pressure(0.0) == gas.minimum_excess_pressure(0.09) == -100.0


def test_medium_is_immutable():
    with pytest.raises(dataclasses.FrozenInstanceError):
        water_bed().permeability = 1.0
    assert math.isclose(water_bed(viscosity=2e-3).mobility, 1.5e-8)
