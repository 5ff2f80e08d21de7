"""porefluid.physics.numbers: C, lambda dphi, the pressure estimates and the regime, by hand."""

import math

import numpy as np
import pytest

from porefluid.physics.constants import STANDARD_GRAVITY
from porefluid.physics.numbers import predicted_regime, scene_numbers
from tests.physics.test_materials import water_bed

D, V, RHO_S = 0.0252, 2.35, 2520.0  # the paper's Fig. 1 marble


@pytest.mark.parametrize("dphi, ratio, regime", [
    (0.019, 167.0, "solid-like"), (-0.025, 238.0, "fluid-like"),
    (0.035, 0.83, "dry granular"), (-0.155, 0.33, "dry granular"),
    (0.0, 50.0, "dry granular"),   # phi0 = phi_c: no dilatancy, whatever the fluid
    (0.01, 1.0, "solid-like"),     # the boundary P_f = P_grav belongs to the fluid-dominated side
])
def test_predicted_regime_reads_the_paper_fig_4(dphi, ratio, regime):
    assert predicted_regime(dphi, ratio) == regime


def test_dense_water_numbers_by_hand():
    n = scene_numbers(water_bed(), D, V, RHO_S, coupled=True)
    # tau_i = D/V; tau_d = eta chi D^2 / kappa = 1e-3 * 4.5e-10 * 0.0252^2 / 3e-11 = 9.5256e-6 s.
    np.testing.assert_allclose(n.impact_time, 0.0252 / 2.35, rtol=1e-14)
    np.testing.assert_allclose(n.diffusion_time, 9.5256e-6, rtol=1e-10)
    np.testing.assert_allclose(n.compressibility_number, 9.5256e-6 / (0.0252 / 2.35), rtol=1e-10)  # 8.883e-4
    # lambda = 6 A alpha eta D / (rho_s kappa V) with A alpha = 30: 25531.9 (main text).
    lam = 6 * 30.0 * 1e-3 * D / (RHO_S * 3e-11 * V)
    np.testing.assert_allclose(n.impact_parameter, lam, rtol=1e-14)
    np.testing.assert_allclose(n.lambda_dphi, lam * 0.019, rtol=1e-12)
    t_m = D / V * (lam * 0.019) ** -0.4
    np.testing.assert_allclose(n.collision_time, t_m, rtol=1e-12)
    np.testing.assert_allclose(n.predicted_max_penetration, 2.5 ** 0.4 * V * t_m, rtol=1e-12)
    # Darcy: (eta/kappa)|dphi| V D = 3.3333e7 * 0.019 * 2.35 * 0.0252 = 37 506 Pa.
    np.testing.assert_allclose(n.darcy_pressure, 37506.0, rtol=1e-4)
    # Gas state: |dphi| / (chi phi0 (1 - phi0)) = 0.019 / (4.5e-10 * 0.604 * 0.396) = 1.7653e8 Pa.
    np.testing.assert_allclose(n.gas_state_pressure, 1.7653e8, rtol=1e-4)
    assert n.predicted_pore_pressure == n.darcy_pressure  # C < 1
    # P_grav = phi0 Delta_rho g D = 0.604 * 1500 * 9.81 * 0.0252 = 223.97 Pa; the ratio 167 of the README.
    np.testing.assert_allclose(n.gravity_pressure, 0.604 * 1500 * STANDARD_GRAVITY * D, rtol=1e-14)
    np.testing.assert_allclose(n.pressure_ratio, 167.46, rtol=1e-4)
    assert n.regime == "solid-like"
    # The contact's own diffusion length a_max < D/2 gives a smaller C.
    a_max = n.predicted_max_contact_radius
    np.testing.assert_allclose(a_max, math.sqrt(n.predicted_max_penetration * (D - n.predicted_max_penetration)),
                               rtol=1e-12)
    np.testing.assert_allclose(n.compressibility_number_contact, n.compressibility_number * (a_max / D) ** 2,
                               rtol=1e-12)
    # A coupled dense scene resolves t_m (< D/V); with prescribed motion the scale is D/V.
    assert n.time_scale == n.collision_time < n.impact_time
    assert scene_numbers(water_bed(), D, V, RHO_S, coupled=False).time_scale == n.impact_time


def test_lambda_is_built_on_the_critical_bearing_factor():
    # With A(beta) at phi0 and A0 at phi_c, the Methods build lambda on A0.
    n = scene_numbers(water_bed(bearing_factor=13.48, critical_bearing_factor=10.66), D, V, RHO_S)
    np.testing.assert_allclose(n.impact_parameter, 6 * 10.66 * 2.5 * 1e-3 * D / (RHO_S * 3e-11 * V), rtol=1e-12)


def test_loose_bed_has_no_collision_time():
    n = scene_numbers(water_bed(packing_fraction=0.56), D, V, RHO_S)
    assert math.isnan(n.collision_time) and math.isnan(n.predicted_max_penetration)
    assert n.predicted_max_contact_radius == D / 2
    assert n.time_scale == n.impact_time
    assert n.regime == "fluid-like"


def test_compressible_scene_takes_the_gas_state_estimate():
    # chi 1e4 times water's: C = 8.9 > 1, so P_f is the gas-state estimate.
    n = scene_numbers(water_bed(compressibility=4.5e-6), D, V, RHO_S)
    assert n.compressibility_number > 1
    assert n.predicted_pore_pressure == n.gas_state_pressure
    np.testing.assert_allclose(n.gas_state_pressure, 0.019 / (4.5e-6 * 0.604 * 0.396), rtol=1e-12)
    assert set(n.as_dict()) == {f for f in n.__dataclass_fields__}
