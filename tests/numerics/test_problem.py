"""porefluid.numerics.problem: the discrete problem a scene builds once (grid, kernel, law, bounds)."""

import math

import numpy as np
import pytest

from porefluid.numerics.problem import DiscreteProblem
from porefluid.numerics.shape_factor import REFERENCE_SHAPE_FACTORS
from porefluid.physics.constants import STANDARD_GRAVITY
from porefluid.scenario import load_scenario, resolve
from tests.paths import SCENARIOS

COARSE = ["numerics.cell_size=0.002", "numerics.growth_factor=1.2"]
D = 0.0252


def problem_of(*overrides, name="dense_water"):
    return DiscreteProblem(resolve(load_scenario(SCENARIOS / f"{name}.toml", COARSE + list(overrides))))


@pytest.fixture(scope="module")
def dense():
    return problem_of()


def test_the_grid_and_operator_follow_the_scene(dense):
    assert dense.grid.r_faces[-1] == pytest.approx(0.09) and dense.grid.z_faces[0] == pytest.approx(-0.095)
    # The core 0.75 D = 18.9 mm holds a whole number of cells: 9 of 2.1 mm for the asked 2 mm.
    np.testing.assert_allclose(np.diff(dense.grid.r_faces)[:9], 0.75 * D / 9, rtol=1e-12)
    np.testing.assert_allclose(dense.operator.mobility, 3.0e-11 / 1.0e-3, rtol=1e-14)
    np.testing.assert_allclose(dense.operator.storage, 4.5e-10 * (1 - 0.604), rtol=1e-14)
    assert dense.shape == "hemisphere" and dense.shape_factor == REFERENCE_SHAPE_FACTORS["hemisphere"]


def test_the_contact_law_switches(dense):
    # dense_water has gravity, lithostatic stress and drag on: phi0 Delta_rho g and C_d = 0.5.
    law = dense.contact_law
    assert law.bearing_factor == 12.0 and dense.gravity == STANDARD_GRAVITY
    np.testing.assert_allclose(law.lithostatic_gradient, 0.604 * 1500.0 * STANDARD_GRAVITY, rtol=1e-14)
    assert law.drag_coefficient == 0.5
    paper = problem_of("model.gravity=false", "model.lithostatic_stress=false", "model.drag=false").contact_law
    assert (paper.lithostatic_gradient, paper.drag_coefficient) == (0.0, 0.0)


def test_lowest_pressure_per_cell(dense):
    # Water cavitates at 2339 Pa absolute: P_min = 2339 - 101325 - rho_f g depth at each cell centre.
    np.testing.assert_allclose(dense.minimum_pressure, 2339.0 - 101325.0 - 1000.0 * STANDARD_GRAVITY * dense.cell_depth,
                               rtol=1e-12)
    gas = problem_of(name="glass170_air")
    assert gas.minimum_pressure.shape == (gas.grid.n_cells,)
    np.testing.assert_allclose(gas.minimum_pressure, -101325.0, rtol=1e-14)


def test_shear_rate_is_n_u_over_a_times_the_kernel(dense):
    volumes = dense.grid.cell_volumes
    a, rate = dense.shear_rate(2.0, 0.002)
    np.testing.assert_allclose(a, D * math.sqrt(0.002 / D - (0.002 / D) ** 2), rtol=1e-12)
    # The hemisphere kernel has volume a^3/3 (without 2 pi), so the integral of gammadot is N |U| a^2 / 3.
    np.testing.assert_allclose(volumes @ rate, dense.shape_factor * 2.0 * a ** 2 / 3.0, rtol=1e-12)
    np.testing.assert_allclose(dense.shear_rate(-2.0, 0.002)[1], rate, rtol=0)  # |U|: rebound shears too
    assert dense.shear_rate(2.0, 0.0) == (0.0, pytest.approx(np.zeros(dense.grid.n_cells)))


def test_the_kernel_follows_the_sphere_only_when_asked():
    """Past delta = D/2 the contact radius stays D/2; with source_follows_sphere its centre sinks."""
    flat = problem_of()
    follows = problem_of("model.source_follows_sphere=true")
    deep = 0.5 * D + 0.006
    _, at_surface = flat.shear_rate(1.0, deep)
    _, below = follows.shear_rate(1.0, deep)
    above_centre = np.repeat(flat.grid.z_faces[:-1] >= -0.006 - 1e-12, flat.grid.n_r)  # cells wholly above z = -6 mm
    assert at_surface[above_centre].any() and not below[above_centre].any()
    np.testing.assert_allclose(flat.grid.cell_volumes @ below, flat.grid.cell_volumes @ at_surface, rtol=1e-12)
