"""The limits of the compressible Darcy--Reynolds model, the conservation and bounds of its solver.

* C -> infinity: the undrained ramp P = s t, and with the packing evolving the
  gas-state law chi (1 - phi0) P = ln(phi / phi0) and its limit at phi_c;
* C -> 0 and C -> infinity of the full transient solver against its reduced
  forms (``numerics.pressure_model`` "quasi_static" and "undrained");
* conservation of the fluid volume in a closed box;
* physical bounds (cavitation of a liquid, vacuum of a gas);
* the contact normalisation P_c = -(eta/kappa) alpha dphi U a.

The operator checks drive ``DarcyOperator.step``; the scene checks run
:class:`porefluid.numerics.Simulation` on shipped scenarios with coarse
numerics and the motion prescribed (``impactor.motion = constant_speed``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from porefluid.numerics import PhysicalBoundsError, Simulation, run_scenario
from porefluid.numerics.grid import build_grid
from porefluid.numerics.operator import DarcyOperator, contact_closed_fraction
from porefluid.numerics.timestepping import bdf_coefficients
from porefluid.numerics.shape_factor import (
    REFERENCE_SHAPE_FACTORS,
    richardson_extrapolation,
    shape_factor,
)
from porefluid.physics.kernels import kernel
from porefluid.scenario import load_scenario
from tests.numerics.verification_helpers import (
    FieldRecorder,
    doubling_times,
    independent_reference,
    integrate,
    observed_order,
)
from tests.paths import SCENARIOS

# The dense water scene's medium, on a graded grid like a scene's (uniform core, 8 % growth outside).
MOBILITY = 3.0e-8          # kappa / eta, m^2/(Pa s)
STORAGE = 1.782e-10        # chi (1 - phi0), 1/Pa
CELL = 0.002               # m


@pytest.fixture(scope="module")
def graded_grid():
    return build_grid(0.09, 0.095, CELL, 0.03, 1.08)


#: These limits are the paper's law's (flat punch, packing frozen unless a test evolves it, phi_eq = phi_c);
#: the default model's own limits are checked in tests/numerics/test_moving_sphere_limits.py.
PAPER = ['model.preset="paper"']


def run_scene(name, overrides, **kwargs):
    solver = Simulation(load_scenario(SCENARIOS / f"{name}.toml", PAPER + list(overrides)))
    recorder = FieldRecorder()
    result = solver.run(trackers=[recorder], **kwargs)
    return solver, result, recorder


# --------------------------------------------------------------------------- C -> infinity: P = s t


@pytest.mark.parametrize("order", [1, 2])
def test_undrained_model_ramp_is_exact(graded_grid, order):
    """4.2(f) with the undrained form: s dP/dt = S per cell, so P = S t / s on any step ladder."""
    operator = DarcyOperator(graded_grid, MOBILITY, STORAGE)
    source = np.linspace(0.5, 2.0, graded_grid.n_cells)  # any field: no flux couples the cells
    end_time = 1e-3
    times = doubling_times(end_time / 64, end_time)
    pressure = integrate(operator, np.zeros(graded_grid.n_cells), times, order, source=source, model="undrained")
    np.testing.assert_allclose(pressure, source * end_time / STORAGE, rtol=1e-13)


@pytest.mark.parametrize("order", [1, 2])
def test_transient_model_at_huge_storage_gives_the_ramp_away_from_drainage(graded_grid, order):
    """The transient operator with walls and the drained top: a uniform source in a buried block.

    With D_h t / h^2 = 1e-8 the flux is negligible: inside the block (two
    cells from its edge) P = S t / s to round-off; in its edge cells the loss
    is of order D_h t / h^2; outside, P is of that order times S t / s."""
    end_time = 0.01
    diffusion_number = 1e-8
    storage = MOBILITY * end_time / (CELL ** 2 * diffusion_number)
    operator = DarcyOperator(graded_grid, MOBILITY, storage, far_field="wall")
    r, z = graded_grid.cell_centres()
    block = (r < 0.03) & (z < -0.03) & (z > -0.07)
    inner = (r < 0.03 - 2 * CELL) & (z < -0.03 - 2 * CELL) & (z > -0.07 + 2 * CELL)
    source = np.where(block, 1.0, 0.0)
    times = doubling_times(end_time / 64, end_time)
    pressure = integrate(operator, np.zeros(graded_grid.n_cells), times, order, source=source)
    ramp = end_time / storage
    # Measured: inner 7e-15, edge cells 1.0e-8 (relative), outside 5.2e-9 of the ramp.
    np.testing.assert_allclose(pressure[inner], ramp, rtol=1e-13)
    np.testing.assert_allclose(pressure[block], ramp, rtol=3 * diffusion_number)
    assert np.max(np.abs(pressure[~block])) < 2 * diffusion_number * ramp


@pytest.mark.parametrize("order", [1, 2])
def test_closed_box_with_uniform_source_ramps_at_any_storage(graded_grid, order):
    """Walls and the whole surface closed: K 1 = 0, so P = S t / s everywhere even at water's D_h."""
    operator = DarcyOperator(graded_grid, MOBILITY, STORAGE, far_field="wall")
    end_time = 1e-3
    pressure = integrate(operator, np.zeros(graded_grid.n_cells), doubling_times(end_time / 64, end_time), order,
                         source=np.full(graded_grid.n_cells, 3.0), closed_fraction=np.ones(graded_grid.n_r))
    # Measured 5.5e-13 (BE) and 1.4e-13 (BDF2): the Woodbury closure of all 30 surface faces is exact.
    np.testing.assert_allclose(pressure, 3.0 * end_time / STORAGE, rtol=1e-11)


# --------------------------------------------------------------------------- gas-state law

GAS_STATE = ["impactor.motion=constant_speed", "numerics.cell_size=0.001", "fluid.ambient_pressure=1e-3",
             "model.packing_evolution=true", "output.snapshots=5"]


@pytest.fixture(scope="module")
def gas_state_runs():
    """glass170_air at P0 = 1 mPa (chi = 714 1/Pa, C = 2.8e7), packing evolving, both pressure models."""
    return {model: run_scene("glass170_air", GAS_STATE + [f"numerics.pressure_model={model}"])
            for model in ("undrained", "transient")}


def gas_state_fields(run):
    solver, _, recorder = run
    medium = solver.scene.medium
    pressure, packing = np.array(recorder.pressure), np.array(recorder.packing)
    law = np.log(packing / medium.packing_fraction) / medium.storage_coefficient
    paper = -medium.packing_excess / (medium.compressibility * medium.packing_fraction * (1 - medium.packing_fraction))
    return medium, pressure, packing, law, paper


def test_undrained_gas_state_law_holds_to_round_off(gas_state_runs):
    """The BDF-consistent packing update: chi (1 - phi0) P = ln(phi / phi0) in every cell at every step."""
    _, pressure, _, law, paper = gas_state_fields(gas_state_runs["undrained"])
    # Measured 1.7e-14 of the gas-state scale.
    np.testing.assert_allclose(pressure, law, rtol=0, atol=1e-12 * abs(paper))


def test_gas_state_pressure_at_critical_packing(gas_state_runs):
    """Where phi has reached phi_c, P = ln(phi_c/phi0)/(chi (1-phi0)), the paper's value to O(dphi).

    With x = dphi / phi0: P / P_paper = -ln(1 - x) / x = 1 + x/2 + x^2/3 + ...,
    the remainder after x/2 at most x^2 / (3 (1 - x)) (geometric bound, x < 1).
    Here x = 0.0565: P / P_paper = 1.02934, within 1 + x/2 = 1.02823 +- 1.13e-3."""
    medium, pressure, packing, _, paper = gas_state_fields(gas_state_runs["undrained"])
    relaxed = (packing[-1] - medium.critical_packing_fraction) / medium.packing_excess < 1e-9
    assert relaxed.sum() >= 20  # the cells under the contact, sheared from the start (47 here)
    x = medium.packing_excess / medium.packing_fraction
    ratio = pressure[-1][relaxed] / paper
    np.testing.assert_allclose(ratio, -math.log(1 - x) / x, rtol=1e-8)
    np.testing.assert_allclose(ratio, 1 + x / 2, rtol=0, atol=x * x / (3 * (1 - x)))
    np.testing.assert_allclose(ratio, 1.0, rtol=0, atol=x / 2 + x * x / (3 * (1 - x)))
    # No cell overshoots the limit: phi relaxes monotonically to phi_c.
    assert np.all(pressure[-1] / paper <= -math.log(1 - x) / x * (1 + 1e-12))


def test_transient_solver_at_huge_compressibility_is_the_gas_state_law(gas_state_runs):
    """The full transient equation at C = 2.8e7: drainage only through the surface faces.

    A drained top face has conductance 2 m A / h; the top cell (storage s h A)
    loses at most the rate 2 D_h / h^2 of its pressure, so over the run the
    relative departure from the undrained law is bounded by 2 D_h t / h^2
    (9.7e-5 here; measured 6.7e-5 in the fields, 1.1e-5 in the contact pressure)."""
    medium, pressure, _, law, paper = gas_state_fields(gas_state_runs["transient"])
    solver = gas_state_runs["transient"][0]
    bound = 2 * medium.pressure_diffusivity * solver.scene.numerics.end_time / solver.grid.r_faces[1] ** 2
    assert bound < 2e-4
    np.testing.assert_allclose(pressure, law, rtol=0, atol=bound * abs(paper))
    undrained = gas_state_runs["undrained"][2]
    transient = gas_state_runs["transient"][2]
    np.testing.assert_allclose(transient.contact_pressure, undrained.contact_pressure, rtol=0,
                               atol=bound * abs(paper))
    np.testing.assert_allclose(np.array(transient.pressure), np.array(undrained.pressure), rtol=0,
                               atol=bound * abs(paper))


# --------------------------------------------------------------------------- C -> 0

def quasi_static_pair(compressibility):
    common = ["impactor.motion=constant_speed", "numerics.cell_size=0.001", f"fluid.compressibility={compressibility}",
              "output.end_time=0.006", "output.snapshots=5"]
    runs = {model: run_scene("dense_water", common + [f"numerics.pressure_model={model}"])
            for model in ("quasi_static", "transient")}
    quasi, transient = runs["quasi_static"][2], runs["transient"][2]
    c = runs["transient"][0].scene.numbers.compressibility_number
    contact = np.max(np.abs(np.array(transient.contact_pressure[1:]) / np.array(quasi.contact_pressure[1:]) - 1))
    fields = np.max(np.abs(np.array(transient.pressure) - np.array(quasi.pressure))) / np.max(
        np.abs(np.array(quasi.pressure)))
    return c, contact, fields, quasi, transient


def test_transient_solver_at_tiny_compressibility_is_quasi_static():
    """dense_water with chi = 1e-13 1/Pa (C = 2e-7), constant speed, every step compared.

    The storage term relative to the flux is ~ chi (1-phi0) eta a^2 / (kappa t),
    and a^2 ~ D U t at small penetration, so ~ (1 - phi0) C at every instant:
    the difference is O(C) (measured 3.1 C in the contact pressure, 0.34 C in
    the fields) and linear in C (checked with chi 100 times larger)."""
    c_small, contact_small, fields_small, quasi, transient = quasi_static_pair(1e-13)
    assert c_small < 3e-7
    assert contact_small < 10 * c_small, contact_small
    assert fields_small < 2 * c_small, fields_small
    np.testing.assert_allclose(transient.contact_radius, quasi.contact_radius, rtol=0, atol=0)
    c_large, contact_large, _, _, _ = quasi_static_pair(1e-11)
    slope = math.log(contact_large / contact_small) / math.log(c_large / c_small)
    assert 0.95 < slope < 1.05, slope


# --------------------------------------------------------------------------- conservation

def conservation_source(grid, amplitude):
    """A hemisphere kernel (a = 1 cm) as the dilatancy source, S = -alpha gammadot dphi, 1/s."""
    return -2.5 * 0.019 * amplitude * kernel("hemisphere", grid, 0.01)


@pytest.mark.parametrize("order", [1, 2])
def test_fluid_volume_is_conserved_in_a_closed_box(graded_grid, order):
    """Walls and a closed surface: sum(s P V) = integral of sum(S V) dt.

    Per step the scheme conserves exactly: sum s V (c1 P^{n+1} - c2 P^n + c3 P^{n-1}) / dt
    = sum V S^{n+1} (1^T K = 0); the total then matches the exact time integral
    of a smoothly varying source at the scheme's order."""
    operator = DarcyOperator(graded_grid, MOBILITY, STORAGE, far_field="wall")
    closed = np.ones(graded_grid.n_r)
    volumes = graded_grid.cell_volumes
    shape = conservation_source(graded_grid, 1.0e3)
    frequency = 1500.0  # 1/s: sin(omega T) ~ 1, so the rectangle rule's leading error term dominates
    end_time = 1e-3

    def source(t):
        return shape * (1.0 + np.sin(frequency * t))

    exact_total = (volumes @ shape) * (end_time + (1.0 - math.cos(frequency * end_time)) / frequency)
    errors = []
    for n in (16, 32, 64):
        times = np.linspace(0.0, end_time, n + 1)
        stored = [0.0]
        integrate(operator, np.zeros(graded_grid.n_cells), times, order, source=source, closed_fraction=closed,
                  record=lambda t, p: stored.append(STORAGE * volumes @ p))
        stored = np.array(stored)
        dt = times[1] - times[0]
        # The discrete balance of every step, to round-off.
        if order == 1:
            increments = np.diff(stored)
        else:
            increments = np.concatenate([[stored[1]], 1.5 * stored[2:] - 2.0 * stored[1:-1] + 0.5 * stored[:-2]])
        rates = np.array([volumes @ source(t) for t in times[1:]])
        np.testing.assert_allclose(increments, dt * rates, rtol=1e-10, atol=1e-10 * abs(dt * rates).max())
        errors.append(abs(stored[-1] - exact_total) / abs(exact_total))
    order_observed = observed_order([1.0 / 16, 1.0 / 32, 1.0 / 64], errors)
    # Measured: BE 1.9e-2, 9.6e-3, 4.8e-3 (order 0.99); BDF2 1.7e-3, 4.1e-4, 1.0e-4 (order 2.03).
    assert abs(order_observed - order) < 0.15, (order_observed, errors)
    assert errors[-1] < (6e-3 if order == 1 else 1.5e-4), errors


def test_fluid_balance_with_a_partly_closed_surface(graded_grid):
    """Contact disc a = 1 cm (partly closed face at the edge): source = storage + drained outflow.

    The outflow of a drained top face is its Darcy flux m (P_i - 0) / (h/2) through the face
    area r dr, written here from the geometry (not the operator's ``top_conductance``), times
    the face's open fraction 1 - closed_i.  With backward Euler the balance closes to
    round-off, which checks the Woodbury closure of partial faces."""
    operator = DarcyOperator(graded_grid, MOBILITY, STORAGE, far_field="wall")
    closed = contact_closed_fraction(graded_grid.r_faces, 0.0105)
    assert 0 < closed[5] < 1  # the edge face is only partly covered
    top_height = graded_grid.z_faces[-1] - graded_grid.z_faces[-2]
    assert top_height == pytest.approx(CELL, rel=1e-12)
    # The surface value is P = 0, half a cell above the top cells' centres.
    conductance = MOBILITY * 0.5 * (graded_grid.r_faces[1:] ** 2 - graded_grid.r_faces[:-1] ** 2) / (top_height / 2)
    volumes = graded_grid.cell_volumes
    source = conservation_source(graded_grid, 1.0e3)
    times = np.linspace(0.0, 1e-3, 33)
    outflow, stored = [0.0], [0.0]

    def record(t, pressure):
        stored.append(STORAGE * volumes @ pressure)
        top = pressure[graded_grid.top_cells]
        outflow.append(outflow[-1] + (times[1] - times[0]) * np.sum(conductance * (1 - closed) * top))

    integrate(operator, np.zeros(graded_grid.n_cells), times, 1, source=source, closed_fraction=closed, record=record)
    supplied = (volumes @ source) * times[1:]
    np.testing.assert_allclose(np.array(stored[1:]) + np.array(outflow[1:]), supplied, rtol=1e-10)
    assert abs(outflow[-1]) > 0.1 * abs(supplied[-1])  # the drainage is a real part of the balance


# --------------------------------------------------------------------------- physical bounds

def test_liquid_cavitation_is_clipped_at_the_vapour_pressure():
    """cornstarch.toml: Darcy suction of MPa; the absolute pressure is held at the vapour pressure."""
    solver, result, recorder = run_scene("cornstarch", ["numerics.cell_size=0.001"])
    bound = solver.scene.medium.minimum_excess_pressure(-solver.grid.cell_centres()[1])
    pressure = np.array(recorder.pressure)
    assert np.all(pressure >= bound)
    assert np.any(pressure == bound)  # held exactly at the bound where it would cross it
    assert result.diagnostics["max_cavitating_cells"] >= 1
    assert np.count_nonzero(result.trajectory["cavitating_cells"]) >= 10
    np.testing.assert_array_equal(result.trajectory["cavitating_cells"], recorder.cavitating)
    # The vapour bound at depth: P0 + rho g depth + P = p_v in the clipped cells.
    clipped = pressure == bound
    absolute = solver.scene.medium.ambient_pressure + 1000.0 * 9.81 * np.broadcast_to(
        -solver.grid.cell_centres()[1], pressure.shape)[clipped] + pressure[clipped]
    np.testing.assert_allclose(absolute, 2339.0, rtol=1e-9)
    assert result.summary["min_pressure"] >= bound.min()


@pytest.mark.slow
def test_a_cavitating_run_converges_in_time():
    """cornstarch (0.5 mm cells) at dt, dt/2, dt/4: the bound held inside the implicit step is the same at any step.

    Measured 2026-12-24: max deceleration 3323.1, 3323.7, 3324.3 m/s^2 (within 3e-4, not falling with the step)
    and 50 cavitating cells at every step size; with an earlier model, 4105.70, 4106.01, 4106.11 and 17.
    The clip of each step's converged field, before, gave 4018, 3952, 3903 m/s^2 (3 % apart, observed order 0.44)
    and 4018 to 3903 cells.
    """
    decelerations, penetrations, cells, largest_step = [], [], [], None
    for fraction in (1, 2, 4):
        overrides = ["numerics.cell_size=0.0005"] + ([f"numerics.time_step={largest_step / fraction!r}"]
                                                      if fraction > 1 else [])
        result = run_scenario(load_scenario(SCENARIOS / "cornstarch.toml", overrides))
        largest_step = largest_step or result.diagnostics["max_time_step"]
        cells.append(result.diagnostics["max_cavitating_cells"])
        decelerations.append(result.summary["max_deceleration"])
        penetrations.append(result.summary["max_penetration"])
        assert result.trajectory["vapour_volume"].max() > 0.0
    assert min(cells) > 0 and max(cells) - min(cells) <= 0.05 * max(cells), cells
    np.testing.assert_allclose(decelerations, decelerations[-1], rtol=1e-3)
    np.testing.assert_allclose(penetrations, penetrations[-1], rtol=1e-3)


def test_vapour_volume_is_the_volume_the_undrained_pores_cannot_fill():
    """Undrained water (no flux), the default model, the sphere pushed at 2.35 m/s into the dilatant dense bed.

    Cell by cell, the fluid's volume balance with the vapour: y = V (chi (1 - phi0) P - ln(phi/phi0)) is the
    volume the fluid cannot supply, and each step's BDF increment of y is the vapour's backward-Euler increment,
    to round-off; P sits at the vapour bound wherever theta > 0 and above it elsewhere (where theta = 0 this is
    the gas-state law).  theta and y themselves differ by BDF2's lag behind backward Euler, within the largest
    one-step increment of y.  420 cells hold vapour among those the sphere never covers.
    """
    solver = Simulation(load_scenario(SCENARIOS / "dense_water.toml", [
        "impactor.motion=constant_speed", "numerics.pressure_model=undrained", "numerics.cell_size=0.001",
        "output.end_time=0.004", "output.snapshots=0", "output.probes=[]"]))
    states = []

    class Keep:
        start = finish = staticmethod(lambda state: None)

        @staticmethod
        def handle(state):
            states.append((state.penetration, state.time_step, state.pressure.copy(),
                           state.log_packing_fraction.copy(),
                           np.zeros(len(state.pressure)) if state.vapour_volume is None else state.vapour_volume))

    solver.run(trackers=[Keep()])
    problem = solver.problem
    volume, bound = problem.grid.cell_volumes.ravel(), problem.minimum_pressure
    storage = solver.scene.medium.storage_coefficient
    never_covered = np.ones(problem.grid.n_cells, dtype=bool)
    for penetration, *_ in states:
        never_covered &= problem.geometry(penetration).cover.cells.ravel() == 0.0
    zero = np.zeros(problem.grid.n_cells)
    unfilled, vapour_before, step_before, holding = [zero, zero], zero, None, 0
    for _, step, pressure, log_packing, vapour in states:
        dilated = volume * (log_packing - problem.log_initial_packing)
        unfilled.append(volume * storage * pressure - dilated)
        c1, c2, c3 = bdf_coefficients(solver.scene.numerics.time_order,
                                      None if step_before is None else step / step_before)
        increment = c1 * unfilled[-1] - c2 * unfilled[-2] + c3 * unfilled[-3]
        np.testing.assert_allclose((increment - (vapour - vapour_before))[never_covered], 0.0,
                                   atol=1e-12 * np.abs(dilated).max())
        assert np.all(vapour >= 0.0) and np.all(pressure >= bound)
        np.testing.assert_array_equal(pressure[vapour > 0.0], bound[vapour > 0.0])
        holding = max(holding, np.count_nonzero(vapour[never_covered] > 0.0))
        vapour_before, step_before = vapour, step
    assert holding > 100
    # The two schemes' totals differ by BDF2's lag behind backward Euler: measured 2.9 % of the largest theta,
    # below the largest one-step increment of y (3.5 %), which is what first order in time allows.
    gap = np.abs(vapour - unfilled[-1])[never_covered]
    assert gap.max() <= np.abs(unfilled[-1] - unfilled[-2])[never_covered].max()


def test_liquid_cavitation_raises_with_error_policy():
    with pytest.raises(PhysicalBoundsError, match="vapour pressure"):
        run_scene("cornstarch", ["numerics.cell_size=0.001", "model.cavitation=error"])


GAS_VACUUM = ["impactor.motion=constant_speed", "numerics.cell_size=0.001", "fluid.ambient_pressure=10.0"]


def test_gas_vacuum_is_clipped_at_zero_absolute_pressure():
    """glass170_air at P0 = 10 Pa, C = 2800, packing fixed: the undrained suction grows without
    bound (-alpha gammadot dphi t / s) until the absolute pressure reaches zero, P = -P0."""
    solver, result, recorder = run_scene("glass170_air", GAS_VACUUM)
    pressure = np.array(recorder.pressure)
    assert np.all(pressure >= -10.0)
    assert np.count_nonzero(pressure == -10.0) > 100
    assert result.diagnostics["max_cavitating_cells"] > 10
    assert result.summary["min_pressure"] == -10.0


def test_gas_vacuum_with_the_moving_sphere_is_held_without_cycling():
    """The default model's moving sphere, packing frozen, pushed into glass170_air at P0 = 10 Pa: the cavity is
    held at zero absolute pressure and the held set settles at once.  Measured: 8 passes beyond the first in 424
    steps, 309 cells; before the degenerate band (cells within the iteration's tolerance of the bound keep their
    state), 90 steps cycled to the pass limit (997 extra passes)."""
    result = run_scenario(load_scenario(SCENARIOS / "glass170_air.toml", GAS_VACUUM + [
        "model.packing_evolution=false", "output.snapshots=3"]))
    assert result.diagnostics["max_cavitating_cells"] > 100
    assert result.diagnostics["cavitation_extra_passes"] <= 0.05 * result.diagnostics["n_steps"]
    assert result.summary["min_pressure"] == -10.0
    assert np.all(result.snapshot_pressure >= -10.0) and result.trajectory["vapour_volume"].max() > 0.0


def test_gas_vacuum_raises_with_error_policy():
    with pytest.raises(PhysicalBoundsError, match="zero absolute pressure of the gas"):
        run_scene("glass170_air", GAS_VACUUM + ["model.cavitation=error"])


# --------------------------------------------------------------------------- contact normalisation

DENSE_DIAMETER = 0.0252


def contact_deviation(shape, cells_per_half_diameter):
    """dense_water, quasi-static, constant speed: P_c / (-(eta/kappa) alpha dphi U a) - 1 at every step.

    The run ends at delta = D/2 (t = D / 2V), where a = D/2 sits on a face."""
    cell = DENSE_DIAMETER / 2 / cells_per_half_diameter
    solver, result, _ = run_scene("dense_water", ["impactor.motion=constant_speed", f"numerics.cell_size={cell!r}",
                                                  "numerics.pressure_model=quasi_static",
                                                  f"model.source_shape={shape}", "output.snapshots=0",
                                                  f"output.end_time={DENSE_DIAMETER / 2 / 2.35!r}"])
    m, tr = solver.scene.medium, result.trajectory
    paper = -(m.viscosity / m.permeability) * m.dilatancy_constant * m.packing_excess * tr["velocity"] * tr[
        "contact_radius"]
    keep = tr["contact_radius"] > 0
    return solver, tr["contact_radius"][keep] / cell, tr["contact_pressure"][keep] / paper[keep] - 1.0


@pytest.mark.parametrize("shape", ["hemisphere", "gaussian"])
def test_contact_pressure_is_the_paper_scale_up_to_the_shape_factor_error(shape):
    """With a = D/2 on a face (n = a/h whole), P_c = P_paper N_ref / N(n, R/a) exactly.

    The solver normalises with the continuum N_ref; on its grid the discrete
    contact average is that of :func:`shape_factor` at the scene's cells per
    radius and domain extent R/a = 7.14 (measured agreement 1.5e-4; the
    residual is the depth 7.5 a and the graded cells).  The deviation from
    the paper's value converges at order ~1 (the edge singularity), to the
    container's wall effect, N_ref/N(32, 7.14) - N_ref/N(32, 24) = 2.4e-3
    (hemisphere) and 4.4e-3 (Gaussian)."""
    reference = REFERENCE_SHAPE_FACTORS[shape]
    deviations = []
    for n in (8, 16, 32):
        solver, cells_per_radius, deviation = contact_deviation(shape, n)
        extent = solver.scene.scenario.domain.radius / (DENSE_DIAMETER / 2)
        assert abs(cells_per_radius[-1] - n) < 1e-9
        expected = reference / shape_factor(shape, n, extent).value - 1.0
        # Measured: 0.10845, 0.05599, 0.02936 against 0.10830, 0.05592, 0.02933 (hemisphere);
        # 0.11732, 0.06040, 0.03226 against 0.11720, 0.06036, 0.03225 (Gaussian).
        np.testing.assert_allclose(deviation[-1], expected, rtol=0, atol=5e-4)
        deviations.append(deviation[-1])
    order = observed_order([1 / 8, 1 / 16, 1 / 32], deviations)
    limit, _ = richardson_extrapolation(deviations)
    wall_effect = (reference / shape_factor(shape, 32, extent).value
                   - reference / shape_factor(shape, 32).value)
    # In the continuum limit P_c / P_paper = N_ref / N_true (times the wall effect): the paper's scale
    # is reached only if the shipped N_ref is the true N.  For the hemisphere N_true is the
    # independent finite-element value (verification_helpers.FINITE_ELEMENT_HEMISPHERE), 1.4e-4 below N_ref;
    # the Gaussian has no independent value, so there the check is of the solver's consistency.
    normalisation = reference / independent_reference(shape) - 1.0
    # Measured order 0.94 (hemisphere), 0.93 (Gaussian); limits 1.9e-3 and 4.7e-3 against wall
    # effects 2.4e-3 and 4.4e-3 (plus 1.4e-4 of normalisation for the hemisphere).
    assert 0.85 < order < 1.1, (order, deviations)
    assert abs(limit - wall_effect - normalisation) < 1e-3, (limit, wall_effect, normalisation)
    assert deviations[-1] < 0.035


@pytest.mark.parametrize("shape", ["hemisphere", "gaussian"])
def test_contact_pressure_along_the_penetration(shape):
    """Every step with a >= 8 h: 0 < P_c/P_paper - 1 <= (N_ref/N(floor(a/h)) - 1) + wall effect.

    Between whole cells per radius the partly closed edge face makes the
    discrete contact more drained than with the edge on the face below (at
    12 cells per radius: 0.071 on the face, 0.026 half a cell further), so the
    shape factor of the face below bounds it; the wall effect is the largest
    one, at a = D/2.  The 5e-4 allowance is the scene-versus-shape_factor grid
    difference measured in the test above (1.5e-4).  Measured: deviations
    0.021..0.108 (hemisphere), 0.026..0.117 (Gaussian); the bound is attained
    within 6e-5 (on whole cells per radius, where it is exact)."""
    reference = REFERENCE_SHAPE_FACTORS[shape]
    solver, cells_per_radius, deviation = contact_deviation(shape, 16)
    extent = solver.scene.scenario.domain.radius / (DENSE_DIAMETER / 2)
    resolved = cells_per_radius >= 8
    wall_effect = reference / shape_factor(shape, 16, extent).value - reference / shape_factor(shape, 16).value
    bound = np.array([reference / shape_factor(shape, int(math.floor(n + 1e-9))).value - 1.0
                      for n in cells_per_radius[resolved]])
    assert np.all(deviation[resolved] > 0)
    assert np.all(deviation[resolved] <= bound + wall_effect + 5e-4), np.max(deviation[resolved] - bound)


def test_a_cavitating_run_writes_its_vapour_field(tmp_path):
    """cornstarch (1 mm cells): fields/vapour_fraction is written, and at each snapshot its volume integral is the
    trajectory's vapour volume at that time (to round-off); a run that does not cavitate writes no such field."""
    from porefluid.results.files import read_result, write_result
    from porefluid.results.xdmf import write_xdmf

    result = run_scenario(load_scenario(SCENARIOS / "cornstarch.toml", [
        "numerics.cell_size=0.001", "output.snapshots=6"]))
    assert result.snapshot_vapour is not None and result.snapshot_vapour.max() > 0.0
    volumes = result.grid.cell_volumes.reshape(result.snapshot_vapour.shape[1:])
    times = result.trajectory["time"]
    for k, t in enumerate(result.snapshot_times):
        step = int(np.argmin(np.abs(times - t)))
        total = float((result.snapshot_vapour[k] * volumes).sum())
        np.testing.assert_allclose(total, result.trajectory["vapour_volume"][step], rtol=1e-12, atol=1e-30)
    path = tmp_path / "c.h5"
    write_result(path, result)
    stored = read_result(path)
    np.testing.assert_array_equal(stored["fields/vapour_fraction"], result.snapshot_vapour)
    assert 'Name="vapour_fraction"' in write_xdmf(path).read_text()
    dry = run_scenario(load_scenario(SCENARIOS / "dense_water.toml", [
        "numerics.cell_size=0.002", "output.end_time=0.0005", "output.snapshots=2"]))
    assert dry.snapshot_vapour is None
