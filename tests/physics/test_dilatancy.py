"""The dilatancy closure: phi_eq(I_v) (Boyer et al. 2011) and the smooth grain stress."""

import numpy as np
import pytest

from porefluid.physics.dilatancy import (
    equilibrium_packing,
    equilibrium_packing_and_slope,
    grain_stress,
    sphere_bearing_stress,
)

PHI_C = 0.585


def test_equilibrium_packing_is_boyers_law():
    """phi_eq = phi_c / (1 + sqrt(I_v)), I_v = eta gammadot / p: at I_v = 0.01, phi_c / 1.1."""
    viscosity, shear_rate = 1e-3, 100.0
    stress = viscosity * shear_rate / 0.01
    np.testing.assert_allclose(equilibrium_packing(PHI_C, viscosity, shear_rate, stress), PHI_C / 1.1, rtol=1e-14)
    # Where the grains carry a stress far above the viscous one, the critical state (the paper's law).
    np.testing.assert_allclose(equilibrium_packing(PHI_C, viscosity, shear_rate, 1e12), PHI_C, rtol=1e-6)


def test_equilibrium_slope_is_the_derivative():
    viscosity, shear_rate, stress, h = 1e-3, 300.0, 50.0, 1e-4
    numeric = (equilibrium_packing(PHI_C, viscosity, shear_rate, stress + h)
               - equilibrium_packing(PHI_C, viscosity, shear_rate, stress - h)) / (2 * h)
    np.testing.assert_allclose(equilibrium_packing_and_slope(PHI_C, viscosity, shear_rate, stress)[1], numeric,
                               rtol=1e-7)


@pytest.mark.parametrize("effective", [-50.0, -1.0, 0.0, 0.3, 2.0, 40.0])
def test_grain_stress_is_smooth_and_floored(effective):
    """p_g = s (1 + log(1 + exp(sigma'/s))): at least s, sigma' + s far above, derivative the sigmoid."""
    s = 2.0
    p, slope = grain_stress(np.array(effective), np.array(s))
    assert p >= s
    np.testing.assert_allclose(p, s * (1 + np.log1p(np.exp(effective / s))), rtol=1e-14)
    h = 1e-6
    numeric = (grain_stress(np.array(effective + h), np.array(s))[0]
               - grain_stress(np.array(effective - h), np.array(s))[0]) / (2 * h)
    np.testing.assert_allclose(slope, numeric, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(slope, 1.0 / (1.0 + np.exp(-effective / s)), rtol=1e-12)
    far, _ = grain_stress(np.array(1e4), np.array(s))
    np.testing.assert_allclose(far, 1e4 + s, rtol=1e-12)


def test_sphere_bearing_stress_is_the_immersed_weight_on_the_contact_area():
    """A glass sphere (D = 25.2 mm, 2500 kg/m^3) fully in water: (rho_s - rho_f) V g / (pi a^2)."""
    diameter = 0.0252
    volume = np.pi / 6 * diameter ** 3
    immersed = (2500.0 - 1000.0) * volume * 9.80665
    # By hand: 2/3 (rho_s - rho_f) g D = 2/3 x 1500 x 9.80665 x 0.0252 = 247.1 Pa.
    assert sphere_bearing_stress(immersed, diameter / 2) == pytest.approx(247.1, rel=1e-3)
    assert sphere_bearing_stress(immersed, 0.0) == 0.0           # before contact
    assert sphere_bearing_stress(-immersed, diameter / 2) == 0.0  # lighter than the fluid: no load
