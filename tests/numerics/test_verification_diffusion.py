"""Pure transient diffusion: the erf solution of a surface step and Terzaghi consolidation.

Both are 1D in depth.  The grid is a one-cell-wide cylinder from
:func:`porefluid.numerics.grid.build_grid` (uniform, growth_factor 1.0): its side wall
is impermeable, so the package's axisymmetric operator solves the 1D problem
exactly (no radial flux).  The surface z = 0 is drained, the bottom z = -H an
impermeable wall.  The medium is the dense water scene's (kappa/eta = 3e-8
m^2/(Pa s), chi (1 - phi0) = 1.78e-10 1/Pa, D_h = 168 m^2/s), so the physical
units of the operator are exercised.  Time stepping is the package's
``DarcyOperator.step`` with :func:`porefluid.numerics.timestepping.bdf_coefficients`.

A uniform P0 with a drained surface at t > 0 is the same problem as a step of
the surface pressure from P0 to 0 (P - P0 is the classic erfc solution).
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from porefluid.numerics.operator import DarcyOperator
from porefluid.scenario import load_scenario, medium_of
from tests.numerics.verification_helpers import (
    axisymmetric_laplacian,
    column_grid,
    continuous_gaussian_source,
    doubling_times,
    erf_half_line,
    gaussian_diffusion,
    integrate,
    observed_order,
    odd_gaussian_poisson,
    odd_gaussian_source,
    terzaghi_consolidation,
    terzaghi_pressure,
    uniform_grid,
    wall_flux,
)
from tests.paths import SCENARIOS


@pytest.fixture(scope="module")
def medium():
    return medium_of(load_scenario(SCENARIOS / "dense_water.toml"))


# The references' diffusivity, by hand from dense_water.toml's kappa, eta, chi and phi0 (not from
# the package's storage term, which the operator also uses): D_h = kappa / (eta chi (1 - phi0)).
PERMEABILITY, VISCOSITY, COMPRESSIBILITY, PACKING_FRACTION = 3.0e-11, 1.0e-3, 4.5e-10, 0.604
DIFFUSIVITY = PERMEABILITY / (VISCOSITY * COMPRESSIBILITY * (1.0 - PACKING_FRACTION))  # 168.35 m^2/s
INITIAL_PRESSURE = 1.0e4  # Pa
DEPTH = 0.095  # m, the paper's bed


def test_diffusivity_of_dense_water_by_hand(medium):
    """The medium the operator is built from has the hand-computed D_h = 168.4 m^2/s.

    Without the (1 - phi0) factor of the storage term D_h would be 66.7 m^2/s, and the erf and
    Terzaghi checks below, which take DIFFUSIVITY, would fail by the same factor."""
    raw = tomllib.loads((SCENARIOS / "dense_water.toml").read_text())
    assert (raw["grains"]["permeability"], raw["fluid"]["viscosity"], raw["fluid"]["compressibility"],
            raw["grains"]["packing_fraction"]) == (PERMEABILITY, VISCOSITY, COMPRESSIBILITY, PACKING_FRACTION)
    np.testing.assert_allclose(DIFFUSIVITY, 168.35, rtol=1e-4)
    np.testing.assert_allclose(medium.mobility / medium.storage_coefficient, DIFFUSIVITY, rtol=1e-12)


#: End of the erf runs: 2 sqrt(D_h t) = H / 5, so the bottom wall is 5 diffusion lengths away.
ERF_END_TIME = (DEPTH / 10.0) ** 2 / DIFFUSIVITY


def erf_column(medium, n_cells, n_steps, order, depth=DEPTH):
    """(grid, P at ERF_END_TIME) of a column of the given depth with a uniform P0 and a drained top."""
    grid = column_grid(depth, DEPTH / n_cells)
    operator = DarcyOperator(grid, medium.mobility, medium.storage_coefficient, far_field="wall")
    initial = np.full(grid.n_cells, INITIAL_PRESSURE)
    return grid, integrate(operator, initial, np.linspace(0.0, ERF_END_TIME, n_steps + 1), order)


def erf_run(medium, n_cells, n_steps, order):
    """Max error of the erf half-line at ERF_END_TIME, relative to P0."""
    grid, pressure = erf_column(medium, n_cells, n_steps, order)
    exact = erf_half_line(-grid.z, ERF_END_TIME, DIFFUSIVITY, INITIAL_PRESSURE)
    return np.max(np.abs(pressure - exact)) / INITIAL_PRESSURE


def test_erf_reference_is_far_from_the_bottom_wall(medium):
    """The wall at H changes the computed column by its image term, erfc(5) = 1.5e-12 of P0.

    With an impermeable base the exact solution adds the image erfc((2H - u) / (2 sqrt(D t)))
    at depth u, largest at the wall (u = H): erfc(5).  The same column twice as deep (same
    cells, same steps) stands for the half-line: the two computed columns must differ by about
    that much, which shows both that the wall is negligible for the erf reference and that the
    difference is the wall's (measured 1.96e-12 = 1.27 times the image term)."""
    image = math.erfc(DEPTH / (2.0 * math.sqrt(DIFFUSIVITY * ERF_END_TIME)))
    assert image < 2e-12
    grid, shallow = erf_column(medium, 100, 400, order=2)
    _, deep = erf_column(medium, 100, 400, order=2, depth=2 * DEPTH)
    deep_top = deep[-grid.n_cells:]  # the cells of the deep column that the shallow one also has
    difference = np.max(np.abs(shallow - deep_top)) / INITIAL_PRESSURE
    assert 0.5 * image < difference < 2.0 * image, (difference, image)
    # And the front has moved: it is the diffusion that the wall does not see, not a frozen field.
    assert shallow[-1] < 0.2 * INITIAL_PRESSURE


def test_erf_half_line_space_order(medium):
    """Second order in space on a uniform grid; BDF2 with T/400 makes the time error ~1e-8."""
    cells = [50, 100, 200, 400]
    errors = [erf_run(medium, n, 400, order=2) for n in cells]
    order = observed_order([DEPTH / n for n in cells], errors)
    # Measured: errors 1.31e-3, 3.25e-4, 8.1e-5, 2.05e-5 (relative to P0); order 2.00.
    assert 1.9 < order < 2.1, (order, errors)
    assert errors[-1] < 3e-5, errors


@pytest.mark.parametrize("time_order, low, high, ceiling", [(1, 0.95, 1.05, 2.0e-3), (2, 1.9, 2.35, 2.0e-5)])
def test_erf_half_line_time_order(medium, time_order, low, high, ceiling):
    """Backward Euler order 1, BDF2 order 2, on a dt ladder at a fine grid (space error 1.3e-6)."""
    steps = [10, 20, 40, 80]
    errors = [erf_run(medium, 1600, n, order=time_order) for n in steps]
    order = observed_order([1.0 / n for n in steps], errors)
    # Measured: BE 1.38e-2 .. 1.72e-3, order 1.00; BDF2 1.22e-3 .. 1.59e-5, order 2.09
    # (the step start of a discontinuous initial field costs BDF2 a little on the coarsest dt).
    assert low < order < high, (order, errors)
    assert errors[-1] < ceiling, errors


# --------------------------------------------------------------------------- Terzaghi

#: analytic-solutions.md, 4.3: T_v -> (P/P0 at zeta = 0.05, 0.1, 0.3, 0.5, 1.0; U).
TERZAGHI_TABLE = {
    0.001: ([0.73645, 0.97465, 1, 1, 1], 0.03568),
    0.01: ([0.27633, 0.52050, 0.96611, 0.99959, 1], 0.11284),
    0.05: ([0.12563, 0.24817, 0.65722, 0.88615, 0.99687], 0.25231),
    0.2: ([0.06215, 0.12387, 0.35783, 0.55318, 0.77231], 0.50409),
    0.5: ([0.02909, 0.05801, 0.16834, 0.26219, 0.37078], 0.76395),
    1.0: ([0.00847, 0.01689, 0.04902, 0.07635, 0.10798], 0.93126),
}
TABLE_DEPTHS = np.array([0.05, 0.1, 0.3, 0.5, 1.0])


def test_terzaghi_series_reproduces_the_table():
    """The reference itself: the series (2000 terms) against the 5-digit table and the early-time forms."""
    for time_factor, (pressures, consolidation) in TERZAGHI_TABLE.items():
        np.testing.assert_allclose(terzaghi_pressure(TABLE_DEPTHS, time_factor), pressures, rtol=0, atol=6e-6)
        np.testing.assert_allclose(terzaghi_consolidation(time_factor), consolidation, rtol=0, atol=6e-6)
    for time_factor in (0.001, 0.01, 0.05):
        # Early time, the half-line erf plus the base's image.  (The notes' plain erf form is not
        # accurate to 5 digits at the base zeta = 1 for T_v = 0.05: it misses the reflection,
        # 1.6e-3 there; the image term makes it 3e-10.)
        early = (erf_half_line(TABLE_DEPTHS, time_factor, 1.0)
                 - np.array([math.erfc((2.0 - zeta) / (2.0 * math.sqrt(time_factor))) for zeta in TABLE_DEPTHS]))
        np.testing.assert_allclose(terzaghi_pressure(TABLE_DEPTHS, time_factor), early, atol=1e-9)
        np.testing.assert_allclose(terzaghi_pressure(TABLE_DEPTHS[:-1], time_factor),
                                   erf_half_line(TABLE_DEPTHS[:-1], time_factor, 1.0), atol=1e-5)
        np.testing.assert_allclose(terzaghi_consolidation(time_factor), 2 * math.sqrt(time_factor / math.pi),
                                   atol=1e-5)


def terzaghi_run(medium, n_cells, time_factors, steps_per_unit_time_factor=4000):
    """P/P0 at the table depths and U at each T_v, and the max cell error at the last T_v.

    T_v = c_v t / H^2 with c_v the hand-computed DIFFUSIVITY: the operator gets the medium's
    mobility and storage, the reference its own D_h."""
    diffusivity = DIFFUSIVITY
    grid = column_grid(DEPTH, DEPTH / n_cells)
    operator = DarcyOperator(grid, medium.mobility, medium.storage_coefficient, far_field="wall")
    points = np.column_stack([np.zeros_like(TABLE_DEPTHS), -TABLE_DEPTHS * DEPTH])
    interpolation = grid.interpolation_matrix(points)
    pressure = np.full(grid.n_cells, INITIAL_PRESSURE)
    previous_factor, values = 0.0, {}
    for time_factor in time_factors:
        n = max(2, int(round((time_factor - previous_factor) * steps_per_unit_time_factor)))
        times = np.linspace(previous_factor, time_factor, n + 1) * DEPTH ** 2 / diffusivity
        # Each segment restarts BDF2 with a backward-Euler step: O(dt^2) locally, harmless.
        pressure = integrate(operator, pressure, times, order=2)
        relative = pressure / INITIAL_PRESSURE
        consolidation = 1.0 - grid.cell_volumes @ relative / grid.cell_volumes.sum()
        values[time_factor] = (interpolation @ relative, consolidation)
        previous_factor = time_factor
    exact = terzaghi_pressure(-grid.z / DEPTH, time_factors[-1])
    return values, float(np.max(np.abs(relative - exact)))


def test_terzaghi_table_and_degree_of_consolidation(medium):
    """P/P0 at five depths and U(T_v) at T_v = 0.05, 0.2, 0.5, 1 on a 400-cell column."""
    time_factors = [0.05, 0.2, 0.5, 1.0]
    values, _ = terzaghi_run(medium, 400, time_factors)
    for time_factor in time_factors:
        pressures, consolidation = TERZAGHI_TABLE[time_factor]
        computed_pressures, computed_consolidation = values[time_factor]
        # Measured: |dP/P0| <= 4.7e-6, |dU| <= 3.5e-6 (space error ~ 0.6 (h/H)^2 = 4e-6, the
        # table rounds to 5e-6).  A 1 % error in D_h would move P/P0 by ~1e-3 here.
        np.testing.assert_allclose(computed_pressures, pressures, rtol=0, atol=1e-5)
        np.testing.assert_allclose(computed_consolidation, consolidation, rtol=0, atol=1e-5)


def test_terzaghi_space_order(medium):
    cells = [25, 50, 100, 200]
    errors = [terzaghi_run(medium, n, [0.2])[1] for n in cells]
    order = observed_order([DEPTH / n for n in cells], errors)
    # Measured at T_v = 0.2: 2.3e-4, 5.8e-5, 1.45e-5, 3.7e-6; order 1.99.
    assert 1.9 < order < 2.1, (order, errors)
    assert errors[-1] < 6e-6, errors


# --------------------------------------------------------------------------- axisymmetric transient
# Unit diffusivity (mobility = storage = 1): the formulas are in units of the source width.

AMPLITUDE, WIDTH, SOURCE_DEPTH, EXTENT = 1.0, 1.0, 3.0, 12.0


def test_transient_references_satisfy_their_equations():
    """4.2(c) and the continuous Gaussian source: PDE residual by differences, zero on the surface."""
    r = np.array([0.4, 1.3, 2.2, 0.9])
    z = np.array([-3.0, -2.1, -4.6, -0.8])
    step = 1e-4
    for time in (0.3, 2.0):
        def initial_value(rr, zz, t=time):
            return gaussian_diffusion(rr, zz, t, AMPLITUDE, WIDTH, SOURCE_DEPTH, 1.0)

        rate = (gaussian_diffusion(r, z, time + step, AMPLITUDE, WIDTH, SOURCE_DEPTH, 1.0)
                - gaussian_diffusion(r, z, time - step, AMPLITUDE, WIDTH, SOURCE_DEPTH, 1.0)) / (2 * step)
        np.testing.assert_allclose(rate, axisymmetric_laplacian(initial_value, r, z), rtol=0, atol=1e-7)

        def continuous(rr, zz, t=time):
            return continuous_gaussian_source(rr, zz, t, AMPLITUDE, WIDTH, SOURCE_DEPTH, 1.0)

        rate = (continuous_gaussian_source(r, z, time + step, AMPLITUDE, WIDTH, SOURCE_DEPTH, 1.0)
                - continuous_gaussian_source(r, z, time - step, AMPLITUDE, WIDTH, SOURCE_DEPTH, 1.0)) / (2 * step)
        residual = rate - axisymmetric_laplacian(continuous, r, z) - odd_gaussian_source(
            r, z, AMPLITUDE, WIDTH, SOURCE_DEPTH)
        np.testing.assert_allclose(residual, 0.0, atol=1e-7)
    surface = np.linspace(0.1, 8.0, 5)
    np.testing.assert_allclose(gaussian_diffusion(surface, 0 * surface, 1.0, AMPLITUDE, WIDTH, SOURCE_DEPTH, 1.0),
                               0.0, atol=1e-15)
    np.testing.assert_allclose(continuous_gaussian_source(surface, 0 * surface, 1.0, AMPLITUDE, WIDTH, SOURCE_DEPTH,
                                                          1.0), 0.0, atol=1e-15)
    # Long times: the steady image solution of laplacian(P) = -q g_odd (4.1(c) with the opposite sign).
    np.testing.assert_allclose(continuous_gaussian_source(r, z, 1e12, AMPLITUDE, WIDTH, SOURCE_DEPTH, 1.0),
                               -odd_gaussian_poisson(r, z, AMPLITUDE, WIDTH, SOURCE_DEPTH), rtol=1e-6)


def test_gaussian_initial_condition_with_image_converges_at_second_order():
    """4.2(c): BDF2 with dt proportional to h, so space and time errors both fall as h^2.

    The walls at 12 source widths see |P| and its flux below 1e-9 of the peak
    up to t = 0.5 (sigma_t^2 = 2), so they need no boundary data."""
    end_time = 0.5
    cells = [48, 96, 192]
    errors = []
    for n in cells:
        grid = uniform_grid(EXTENT, EXTENT, EXTENT / n)
        operator = DarcyOperator(grid, 1.0, 1.0, far_field="wall")
        r, z = grid.cell_centres()
        initial = gaussian_diffusion(r, z, 0.0, AMPLITUDE, WIDTH, SOURCE_DEPTH, 1.0)
        pressure = integrate(operator, initial, np.linspace(0.0, end_time, 10 * n // 48 + 1), order=2)
        errors.append(np.max(np.abs(pressure - gaussian_diffusion(r, z, end_time, AMPLITUDE, WIDTH,
                                                                   SOURCE_DEPTH, 1.0))))
    order = observed_order([EXTENT / n for n in cells], errors)
    # Measured: 3.55e-3, 8.82e-4, 2.20e-4 (peak 0.353: 1 %, 0.25 %, 0.06 %); order 2.00.
    assert 1.9 < order < 2.1, (order, errors)
    assert errors[-1] < 3e-4, errors


def run_continuous_source(n_cells, end_time=700.0):
    """Gaussian source switched on at t = 0; exact wall fluxes make the box a half-space."""
    grid = uniform_grid(EXTENT, EXTENT, EXTENT / n_cells)
    operator = DarcyOperator(grid, 1.0, 1.0, far_field="wall")
    r, z = grid.cell_centres()
    volumes = grid.cell_volumes
    source = odd_gaussian_source(r, z, AMPLITUDE, WIDTH, SOURCE_DEPTH)

    def source_with_walls(t):
        return source + wall_flux(grid, lambda rr, zz: continuous_gaussian_source(
            rr, zz, t, AMPLITUDE, WIDTH, SOURCE_DEPTH, 1.0)) / volumes

    def steady_exact(rr, zz):
        return -odd_gaussian_poisson(rr, zz, AMPLITUDE, WIDTH, SOURCE_DEPTH)

    steady = operator.solve(volumes * source + wall_flux(grid, steady_exact), 0.0, np.zeros(grid.n_r))
    history = {}
    # dt ~ t / steps_per_level at time t, proportional to h: the time error falls as h^2 too.
    times = doubling_times(0.16 / n_cells, end_time, steps_per_level=n_cells // 8)
    integrate(operator, np.zeros(grid.n_cells), times, order=2, source=source_with_walls,
              record=lambda t, p: history.__setitem__(t, p.copy()))
    return r, z, steady, steady_exact(r, z), history


@pytest.mark.slow
def test_continuous_source_tends_to_the_steady_image_solution():
    """4.2(b) with a Gaussian: P(t) against its closed form, then the gap to the steady image solution."""
    cells = [32, 64, 128]
    errors = []
    for n in cells:
        r, z, steady, steady_exact, history = run_continuous_source(n)
        transient_error = 0.0
        for t, pressure in history.items():
            exact = continuous_gaussian_source(r, z, t, AMPLITUDE, WIDTH, SOURCE_DEPTH, 1.0)
            transient_error = max(transient_error, np.max(np.abs(pressure - exact)))
        steady_error = np.max(np.abs(steady - steady_exact))
        errors.append(transient_error)
        # The package's steady solve matches 4.1(c), and no transient error exceeds the steady one much.
        assert transient_error < 1.3 * steady_error, (n, transient_error, steady_error)
    order = observed_order([EXTENT / n for n in cells], errors)
    assert 1.9 < order < 2.1, (order, errors)
    # Measured max over all times: 7.6e-4, 1.9e-4, 4.8e-5 (steady alone 7.1e-4, 1.8e-4, 4.5e-5;
    # steady peak 0.0503); order 1.99.
    assert errors[-1] < 6e-5, errors
    # Approach to the steady state on the finest grid: the computed gap max|P_steady - P(t)|
    # follows the analytic one (which decays as t^-3/2 once sigma_t >> h) to the discretisation error.
    late = [t for t in history if t >= 10.0]
    gap = np.array([np.max(np.abs(steady - history[t])) for t in late])
    gap_exact = np.array([np.max(np.abs(steady_exact - continuous_gaussian_source(
        r, z, t, AMPLITUDE, WIDTH, SOURCE_DEPTH, 1.0))) for t in late])
    np.testing.assert_allclose(gap, gap_exact, rtol=0, atol=2 * errors[-1])
    assert np.all(np.diff(gap) < 0)
    # Measured |gap - gap_exact| <= 1.3e-6 while the gap falls from 4.5e-3 (t = 10) to 4.2e-5 (t = 700).
    latest = [k for k, t in enumerate(late) if t >= 100.0]
    slope = np.polyfit(np.log(np.array(late)[latest]), np.log(gap[latest]), 1)[0]
    slope_exact = np.polyfit(np.log(np.array(late)[latest]), np.log(gap_exact[latest]), 1)[0]
    assert abs(slope - slope_exact) < 0.02, (slope, slope_exact)
    assert -1.6 < slope < -1.2, slope  # tending to -3/2 as sigma_t outgrows the source depth
