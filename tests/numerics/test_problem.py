"""porefluid.numerics.problem: the discrete problem a scene builds once (grid, operator, zone, law, bounds)."""

import math

import numpy as np
import pytest

from porefluid.numerics.problem import DiscreteProblem
from porefluid.numerics.shape_factor import REFERENCE_SHAPE_FACTORS, reference_shape_factor
from porefluid.physics.constants import STANDARD_GRAVITY
from porefluid.physics.contact import bearing_capacity_factor, submerged_volume
from porefluid.physics.presets import PRESET_VALUES, terzaghi_failure_depth, terzaghi_failure_reach
from porefluid.scenario import load_scenario, resolve
from tests.paths import SCENARIOS

COARSE = ["numerics.cell_size=0.002", "numerics.growth_factor=1.2"]
D = 0.0252
R = D / 2
EXTENT = terzaghi_failure_depth(25.0)
LATERAL_EXTENT = terzaghi_failure_reach(25.0)


def problem_of(*overrides, name="dense_water"):
    return DiscreteProblem(resolve(load_scenario(SCENARIOS / f"{name}.toml", COARSE + list(overrides))))


@pytest.fixture(scope="module")
def dense():
    return problem_of()


@pytest.fixture(scope="module")
def paper():
    return problem_of('model.preset="paper"')


def test_the_grid_and_operator_follow_the_scene(dense, paper):
    for problem in (dense, paper):
        assert problem.grid.r_faces[-1] == pytest.approx(0.09) and problem.grid.z_faces[0] == pytest.approx(-0.095)
        # The core 0.75 D = 18.9 mm holds a whole number of cells: 9 of 2.1 mm for the asked 2 mm.
        np.testing.assert_allclose(np.diff(problem.grid.r_faces)[:9], 0.75 * D / 9, rtol=1e-12)
    np.testing.assert_allclose(paper.operator.mobility, 3.0e-11 / 1.0e-3, rtol=1e-14)
    np.testing.assert_allclose(paper.operator.storage, 4.5e-10 * (1 - 0.604), rtol=1e-14)
    assert paper.cut is None and dense.disc is None
    assert paper.shape_factor == REFERENCE_SHAPE_FACTORS["hemisphere"]
    assert dense.shape_factor == reference_shape_factor("half_spheroid", EXTENT, LATERAL_EXTENT / EXTENT)
    assert dense.aspect == pytest.approx(LATERAL_EXTENT / EXTENT) and paper.aspect == 1.0


def test_a_sinking_sphere_stays_resolved_to_the_bottom():
    """Default: below the core, vertical cells of at most D/32 as deep as the sphere can go (here the bottom,
    in a run long enough to reach it); the dense scene's path stops above; the paper's grid grows freely."""
    fine = ["numerics.cell_size=0.0004"]
    long = problem_of(*fine, "output.end_time=0.05").grid
    default, paper = problem_of(*fine).grid, problem_of(*fine, 'model.preset="paper"').grid
    assert np.diff(long.z_faces).max() <= D / 32 * (1 + 1e-12)
    assert np.diff(paper.z_faces).max() > 4 * D / 32
    # The dense scene's tip can reach 10.4 mm by its end time: D/32 cells down to 29.3 mm, growing below.
    sizes = np.diff(default.z_faces)[::-1]  # from the surface down
    from_surface = np.concatenate([[0.0], np.cumsum(sizes)[:-1]])
    assert sizes[from_surface < 0.0293].max() <= D / 32 * (1 + 1e-12) < sizes.max()
    assert long.n_z > default.n_z > paper.n_z and long.n_r == default.n_r == paper.n_r


def test_the_contact_law_of_each_preset(dense, paper):
    law = dense.contact_law
    alpha = PRESET_VALUES["default"]["dilatancy_constant"]
    beta = math.atan(math.tan(math.radians(25.0)) + alpha * (0.604 - 0.585))
    np.testing.assert_allclose(law.bearing_factor, bearing_capacity_factor(beta), rtol=1e-12)
    assert dense.gravity == STANDARD_GRAVITY
    np.testing.assert_allclose(law.lithostatic_gradient, 0.604 * 1500.0 * STANDARD_GRAVITY, rtol=1e-14)
    assert law.drag_coefficient == PRESET_VALUES["default"]["drag_coefficient"]
    assert law.liquid_drag_coefficient == 0.5
    assert law.pore_pressure_force and law.fluid_density == 1000.0
    np.testing.assert_allclose(law.mixture_density, 0.604 * 2500.0 + 0.396 * 1000.0, rtol=1e-14)
    paper_law = paper.contact_law
    assert paper_law.bearing_factor == 12.0 and paper.gravity == 0.0
    assert (paper_law.lithostatic_gradient, paper_law.drag_coefficient, paper_law.fluid_density) == (0.0, 0.0, 0.0)
    assert not paper_law.pore_pressure_force


def test_lowest_pressure_per_cell(dense):
    # Water cavitates at 2339 Pa absolute: P_min = 2339 - 101325 - rho_f g depth at each cell centre.
    np.testing.assert_allclose(dense.minimum_pressure, 2339.0 - 101325.0 - 1000.0 * STANDARD_GRAVITY * dense.cell_depth,
                               rtol=1e-12)
    gas = problem_of(name="glass170_air")
    assert gas.minimum_pressure.shape == (gas.grid.n_cells,)
    np.testing.assert_allclose(gas.minimum_pressure, -101325.0, rtol=1e-14)


def _zone_volume(problem, penetration):
    return problem.grid.cell_volumes @ problem.geometry(penetration).zone


def test_the_sheared_zone_is_the_half_spheroid_less_the_sphere(dense):
    """delta < D/2: the half spheroid e a deep and L a wide under the surface, less the sphere's cap (r dr dz)."""
    delta = 0.003
    a = math.sqrt(D * delta - delta ** 2)
    expected = (LATERAL_EXTENT * a) ** 2 * EXTENT * a / 3.0 - submerged_volume(delta, D) / (2 * math.pi)
    np.testing.assert_allclose(_zone_volume(dense, delta), expected, rtol=1e-9)


def test_the_zone_follows_the_sphere_once_its_equator_is_under(dense, paper):
    """delta > D/2: the half spheroid of a = D/2 below the equator plane, less the sphere's lower half."""
    delta = R + 0.006
    geometry = dense.geometry(delta)
    above_equator = np.repeat(dense.grid.z_faces[:-1] >= -0.006 - 1e-12, dense.grid.n_r)
    assert not geometry.zone[above_equator].any()
    expected = (LATERAL_EXTENT * R) ** 2 * EXTENT * R / 3.0 - R ** 3 / 3.0
    np.testing.assert_allclose(_zone_volume(dense, delta), expected, rtol=1e-9)
    # The paper's zone stays at the surface, radius a = D/2.
    np.testing.assert_allclose(_zone_volume(paper, delta), R ** 3 / 3.0, rtol=1e-9)


def test_the_sphere_is_cut_out_of_the_bed_exactly(dense):
    """The covered volume is the sphere's submerged volume; its leading surface projects to pi a^2."""
    for delta in (0.002, R, D + 0.004):
        cover = dense.geometry(delta).cover
        covered = dense.grid.cell_volumes @ cover.cells.ravel()
        np.testing.assert_allclose(covered, submerged_volume(delta, D) / (2 * math.pi), rtol=1e-9)
        a = math.sqrt(max(D * delta - delta ** 2, 0.0)) if delta < R else R
        leading = np.maximum(cover.projected, 0.0).sum()
        # Exact while the equator is not under; below, a cell straddling the equator holds a piece of
        # both halves and counts their net (measured -2.5e-4 at 2 mm cells).
        np.testing.assert_allclose(leading, a ** 2 / 2.0, rtol=1e-9 if delta <= R else 1e-3)


def test_geometry_is_cached_on_a_fine_grid_of_positions(dense):
    g = dense.geometry(0.003)
    assert dense.geometry(0.003 + 1e-4 * dense._geometry_resolution) is g
    assert dense.geometry(0.003 + 2 * dense._geometry_resolution) is not g


@pytest.mark.parametrize("preset", ["default", "paper"])
def test_a_geometrys_first_rows_hold_every_nonzero_cell_of_its_cover_and_zone(dense, paper, preset):
    """The cover and the zone are zero below the blocks they are computed on, so the cells found in the rows above
    are all of them (what the source and the contact surface read), from the first contact to a sphere well under."""
    problem = dense if preset == "default" else paper
    n_z, n_r = problem.grid.n_z, problem.grid.n_r
    for penetration in (1e-5, 0.5e-3, 3e-3, 0.6 * D, 1.4 * D):
        geometry = problem.geometry(penetration)
        zone = geometry.zone.reshape(n_z, n_r)
        assert zone.min() >= 0.0
        for values, first_row in ((geometry.cover.projected, geometry.cover_first_row),
                                  (zone, geometry.zone_first_row)):
            assert first_row > 0  # (a block, not the whole grid)
            np.testing.assert_array_equal(geometry.nonzero_cells(values, first_row), np.flatnonzero(values))
        assert len(np.flatnonzero(zone)) > 0 and len(np.flatnonzero(geometry.cover.projected)) > 0
