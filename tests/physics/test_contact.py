"""porefluid.physics.contact: the contact geometry, A(beta) and every branch of ContactLaw."""

import math

import numpy as np
import pytest

from porefluid.physics.contact import (
    ContactLaw,
    bearing_capacity_factor,
    contact_function,
    contact_radius,
    dilatant_friction_angle,
)


def test_contact_function_branches():
    # f(x) = sqrt(x - x^2) below 1/2, then 1/2 (the equator is under the surface); 0 before contact.
    assert contact_function(-0.1) == 0.0 and contact_function(0.0) == 0.0
    np.testing.assert_allclose(contact_function(0.25), math.sqrt(0.1875), rtol=1e-15)
    assert contact_function(0.5) == 0.5 == contact_function(3.0)
    np.testing.assert_allclose(contact_function(0.5 - 1e-12), 0.5, rtol=1e-10)  # continuous at 1/2
    values = contact_function(np.array([0.01, 0.1, 0.7]))
    np.testing.assert_allclose(values, [math.sqrt(0.0099), math.sqrt(0.09), 0.5], rtol=1e-14)
    # Small penetration: a^2 = D delta (1 - delta/D), the main text's a^2 ~ D delta.
    np.testing.assert_allclose(contact_radius(1e-4, 0.0252) ** 2, 0.0252 * 1e-4 - 1e-8, rtol=1e-12)


def test_one_penetration_and_an_array_of_them_give_the_same_bits():
    """The scalar path (the step's) and the array path (the reports') are the same arithmetic."""
    x = np.concatenate([np.linspace(-0.2, 1.2, 2001), [0.5, 0.5 - 1e-16, 1e-300]])
    assert np.array_equal(contact_function(x), [contact_function(float(v)) for v in x])
    assert all(isinstance(contact_function(v), float) for v in (0.1, np.float64(0.1), 2))
    penetration = x * 0.0252
    assert np.array_equal(contact_radius(penetration, 0.0252), [contact_radius(float(d), 0.0252) for d in penetration])


def test_bearing_capacity_factor_is_prandtl_nq():
    # The Prandtl-Reissner factor N_q = tan^2(45 + b/2) exp(pi tan b): 1 at b = 0, 10.66 at 25 degrees
    # (the soil-mechanics tables' N_q(25) = 10.66).
    assert bearing_capacity_factor(0.0) == 1.0
    np.testing.assert_allclose(bearing_capacity_factor(math.radians(25.0)), 10.662, rtol=1e-4)
    b = math.radians(32.0)
    np.testing.assert_allclose(bearing_capacity_factor(b),
                               math.tan(math.pi / 4 + b / 2) ** 2 * math.exp(math.pi * math.tan(b)), rtol=1e-12)


def test_dilatancy_raises_the_friction_angle():
    # tan(beta) = tan(25) + 2.5 * 0.019 = 0.51381: beta = 27.19 degrees; A(beta) alpha = 33.70 (Methods).
    beta = dilatant_friction_angle(math.radians(25.0), 2.5, 0.019)
    np.testing.assert_allclose(math.tan(beta), math.tan(math.radians(25.0)) + 0.0475, rtol=1e-14)
    np.testing.assert_allclose(2.5 * bearing_capacity_factor(beta), 33.70, rtol=2e-4)
    # Loose: no peak, the critical-state friction (Bolton 1986: the dilatancy index is 0 below phi_c).
    assert dilatant_friction_angle(math.radians(25.0), 2.5, -0.025) == math.radians(25.0)


LAW = ContactLaw(bearing_factor=12.0, lithostatic_gradient=8888.0, drag_coefficient=0.5, mixture_density=1906.0)


def test_grain_contact_stress_is_effective_stress():
    # Suction presses the grains together: A (sigma_grav - P_c).
    np.testing.assert_allclose(LAW.grain_contact_stress(0.003, -2.0e4), 12.0 * (8888.0 * 0.003 + 2.0e4),
                               rtol=1e-14)
    # A positive pore pressure above the lithostatic stress carries the grains: no contact (the max(., 0)).
    assert LAW.grain_contact_stress(0.003, 8888.0 * 0.003 + 1.0) == 0.0
    np.testing.assert_allclose(LAW.grain_contact_stress(0.003, 8888.0 * 0.003 - 1.0), 12.0, rtol=1e-9)
    # Before contact (delta < 0) the lithostatic stress is zero, not negative.
    assert LAW.grain_contact_stress(-1e-3, 0.0) == 0.0
    assert LAW.grain_contact_stress(-1e-3, -100.0) == 1200.0


def test_force_with_and_without_drag():
    a, speed = 0.008, -1.5  # a sphere moving up (U < 0): the drag pushes it down (sign of U|U|)
    area = math.pi * a * a
    stress = LAW.grain_contact_stress(0.003, -1.0e4)
    drag = 0.5 * 0.5 * 1906.0 * area * speed * abs(speed)
    np.testing.assert_allclose(LAW.force(0.003, speed, a, -1.0e4), area * stress + drag, rtol=1e-14)
    assert drag < 0
    no_drag = ContactLaw(bearing_factor=12.0, lithostatic_gradient=8888.0, drag_coefficient=0.0,
                         mixture_density=1906.0)
    np.testing.assert_allclose(no_drag.force(0.003, speed, a, -1.0e4), area * stress, rtol=1e-14)


def test_with_the_extras_off_it_is_the_paper_law():
    # sigma_contact = -A P_c on the contact disc (main text), zero for a positive pore pressure.
    paper = ContactLaw(bearing_factor=12.0)
    np.testing.assert_allclose(paper.force(0.003, 2.0, 0.008, -1.93e4), math.pi * 0.008 ** 2 * 12.0 * 1.93e4,
                               rtol=1e-14)
    assert paper.force(0.003, 2.0, 0.008, 500.0) == 0.0
    assert paper.force(0.0, 2.35, 0.0, -1.0e4) == 0.0  # no contact disc, no force


@pytest.mark.parametrize("pressure", [-3e4, -1e3, 0.0, 1e3])
def test_force_never_pulls_the_sphere_into_the_bed(pressure):
    law = ContactLaw(bearing_factor=12.0, lithostatic_gradient=8888.0)
    assert law.force(0.01, 1.0, 0.01, pressure) >= 0.0
