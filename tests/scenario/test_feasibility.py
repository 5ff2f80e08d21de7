"""porefluid.feasibility: one-line reasons, naming the key, before any grid is built."""

import numpy as np
import pytest

from porefluid.numerics.grid import build_grid
from porefluid.scenario import ScenarioError, load_scenario
from porefluid.scenario.feasibility import (
    COMPRESSIBILITY_NUMBER_RANGE,
    MAX_FORCHHEIMER_NUMBER,
    MAX_IMPACT_SPEED,
    MIN_CELLS_PER_CONTACT_RADIUS,
    MIN_STEPS_PER_TIME_SCALE,
    InfeasibleScenarioError,
    check_feasible,
    estimate,
    validity_warnings,
)
from porefluid.scenario.resolve import resolve


@pytest.fixture
def dense(scenario_dir):
    return load_scenario(scenario_dir / "dense_water.toml")


def _reason(scenario, **kwargs) -> InfeasibleScenarioError:
    with pytest.raises(InfeasibleScenarioError) as info:
        check_feasible(scenario, **kwargs)
    error = info.value
    assert isinstance(error, ScenarioError)  # the CLI's exit code 2, one line
    assert "\n" not in str(error)
    return error


def test_shipped_scenes_are_feasible(scenario_dir):
    """Every shipped scene passes, and the estimate it passes on describes the grid it will get."""
    paths = sorted(scenario_dir.glob("*.toml"))
    assert len(paths) >= 10
    for path in paths:
        scenario = load_scenario(path)
        e = check_feasible(scenario)
        num = scenario.numerics
        assert e.estimated_steps <= num.max_steps and e.estimated_memory <= e.memory_limit, path.name
        # D/96 cells by default: the largest contact radius D/2 spans 48 cells.
        assert e.cells_per_contact_radius >= MIN_CELLS_PER_CONTACT_RADIUS, path.name
        D = scenario.impactor.diameter
        cell = num.cell_size if num.cell_size is not None else D / 96
        core = num.core_size if num.core_size is not None else 0.75 * D
        # The default model keeps vertical cells of at most D/32 along the sinking sphere's path: down to the
        # deepest its tip can reach by the end time plus the core, or the bottom.
        scene = resolve(scenario)
        t_end, V = scene.numerics.end_time, scenario.impactor.speed
        path_depth = V * t_end + 0.5 * 9.81 * t_end ** 2 + core
        assert scene.numerics.path_depth == (path_depth if path_depth < scenario.domain.depth else None), path.name
        grid = build_grid(scenario.domain.radius, scenario.domain.depth, cell, core, num.growth_factor, D / 32,
                          scene.numerics.path_depth)
        assert (e.n_r, e.n_z) == (grid.n_r, grid.n_z), path.name
        # At least the end time over the largest step, plus a ramp of a few dozen steps.
        assert e.end_time / e.max_time_step <= e.estimated_steps <= e.end_time / e.max_time_step + 30, path.name


def test_cell_count_matches_the_grid(dense):
    for cell in (dense.impactor.diameter / 24, 0.0013):
        scene = dense.with_values(numerics={"cell_size": cell, "growth_factor": 1.15})
        D = scene.impactor.diameter
        e = estimate(scene)
        grid = build_grid(scene.domain.radius, scene.domain.depth, cell, 0.75 * D, 1.15, D / 32,
                          resolve(scene).numerics.path_depth)
        assert (e.n_r, e.n_z, e.n_cells) == (grid.n_r, grid.n_z, grid.n_cells)
        # A longer run reaches the bottom: path cells all the way down.
        deep = scene.with_values(output={"end_time": 0.05})
        grid = build_grid(scene.domain.radius, scene.domain.depth, cell, 0.75 * D, 1.15, D / 32)
        assert resolve(deep).numerics.path_depth is None
        assert (estimate(deep).n_r, estimate(deep).n_z) == (grid.n_r, grid.n_z) and grid.n_z > e.n_z
        # The paper's flat punch has no path cells.
        paper = estimate(scene.with_values(model={"preset": "paper"}))
        grid = build_grid(scene.domain.radius, scene.domain.depth, cell, 0.75 * D, 1.15)
        assert (paper.n_r, paper.n_z) == (grid.n_r, grid.n_z) and paper.n_z < e.n_z


def test_step_estimate_is_end_time_over_time_step(dense):
    e = estimate(dense)
    assert e.end_time / e.max_time_step <= e.estimated_steps <= e.end_time / e.max_time_step + 30


def test_too_many_steps_names_max_steps(dense):
    error = _reason(dense.with_values(numerics={"max_steps": 100}))
    assert error.key == "numerics.max_steps"
    assert "estimated" in str(error) and "100" in str(error)


def test_unresolved_contact_names_cell_size(dense):
    D = dense.impactor.diameter
    error = _reason(dense.with_values(numerics={"cell_size": D / 7}))
    assert error.key == "numerics.cell_size"
    assert "unresolved" in str(error) and "3.5 cells" in str(error)
    check_feasible(dense.with_values(numerics={"cell_size": D / 8}))  # exactly 4 cells: allowed


def test_core_smaller_than_the_contact_names_core_size(dense):
    D = dense.impactor.diameter
    error = _reason(dense.with_values(numerics={"core_size": 0.4 * D}))
    assert error.key == "numerics.core_size"


def test_memory_limit_names_cell_size(dense):
    error = _reason(dense, memory_limit=2 ** 20)
    assert error.key == "numerics.cell_size"
    assert "GiB" in str(error) and "LU factors" in str(error)
    # The estimate of the default grid: 112 x 117 = 13.1k cells (path cells down to 2.9 cm, where the tip
    # could be at the end time, 1.0 cm, plus the core), a few hundred MiB.
    e = estimate(dense)
    assert e.n_cells == 112 * 117
    assert 2 ** 27 < e.estimated_memory < 2 ** 30


def test_compressibility_number_below_round_off(dense):
    # chi at its minimum with 1 cm grains and a nearly inviscid liquid: C ~ 1e-19.
    scene = dense.with_values(fluid={"compressibility": 1e-13, "viscosity": 2e-6},
                              grains={"diameter": 1e-2, "permeability": None})
    assert estimate(scene).compressibility_number < COMPRESSIBILITY_NUMBER_RANGE[0]
    error = _reason(scene)
    assert error.key == "fluid.compressibility"
    assert "quasi_static" in str(error)
    check_feasible(scene.with_values(numerics={"pressure_model": "quasi_static"}))
    check_feasible(scene.with_values(numerics={"pressure_model": "auto"}))


def test_compressibility_number_above_round_off(scenario_dir):
    gas = load_scenario(scenario_dir / "glass170_air.toml")
    scene = gas.with_values(fluid={"ambient_pressure": 1e-3, "viscosity": 1.0}, grains={"diameter": 1e-6})
    assert estimate(scene).compressibility_number > COMPRESSIBILITY_NUMBER_RANGE[1]
    error = _reason(scene)
    assert error.key == "fluid.ambient_pressure"
    assert "undrained" in str(error)
    check_feasible(scene.with_values(numerics={"pressure_model": "undrained"}))


def test_estimate_reports_the_resolved_pressure_model(dense):
    assert estimate(dense).pressure_model == "transient"
    assert estimate(dense.with_values(numerics={"pressure_model": "undrained"})).estimated_factors == 0
    assert estimate(dense.with_values(numerics={"pressure_model": "quasi_static"})).estimated_factors == 1
    np.testing.assert_allclose(estimate(dense).cells_per_contact_radius, 48.0, rtol=1e-12)


# --------------------------------------------------------------------------- issue 10: accepted nonsense
def test_a_time_step_that_cannot_resolve_the_scene_is_refused(dense):
    # Issue 10: numerics.time_step = 10 ran one step and reported 37 g for the paper's 150 g.
    error = _reason(dense.with_values(numerics={"time_step": 10.0}))
    assert error.key == "numerics.time_step"
    t_m = estimate(dense).max_time_step * 200  # the default step is t_m / 200
    assert f"allowed (0, {t_m / MIN_STEPS_PER_TIME_SCALE:.4g}] s" in str(error)
    assert "t_m" in str(error)
    check_feasible(dense.with_values(numerics={"time_step": t_m / MIN_STEPS_PER_TIME_SCALE}))


def test_impacts_past_the_grains_sound_speed_are_refused(dense):
    # Issue 10: a 10 kg/m^3 sphere at 10 km/s "ran" to 6.6 km/s and 9.5e8 m/s^2.
    error = _reason(dense.with_values(impactor={"density": 10.0, "speed": 1.0e4}))
    assert error.key == "impactor.speed"
    assert f"allowed (0, {MAX_IMPACT_SPEED:g}] m/s" in str(error) and "sound speed" in str(error)
    check_feasible(dense.with_values(impactor={"speed": MAX_IMPACT_SPEED}))


def test_darcy_validity_numbers_of_the_paper_scene(dense):
    dense = dense.with_values(model={"preset": "paper"})
    numbers = resolve(dense).numbers
    q = 2.5 * 0.019 * 2.35  # alpha |dphi| V
    np.testing.assert_allclose(numbers.darcy_flux, q, rtol=1e-12)
    np.testing.assert_allclose(numbers.particle_reynolds_number, 1000.0 * q * 170e-6 / 1e-3, rtol=1e-12)  # 19.0
    np.testing.assert_allclose(numbers.forchheimer_number, 1.75 / 150 * numbers.particle_reynolds_number / 0.604,
                               rtol=1e-12)  # 0.37
    assert validity_warnings(dense) == ()


def test_darcy_failure_is_flagged_and_recorded(dense):
    fast = dense.with_values(impactor={"speed": 20.0}, grains={"diameter": 1e-3, "permeability": None})
    warnings = validity_warnings(fast)
    assert len(warnings) == 1 and "Darcy's law fails" in warnings[0] and "Forchheimer number" in warnings[0]
    assert estimate(fast).warnings == warnings
    assert resolve(fast).numbers.forchheimer_number > MAX_FORCHHEIMER_NUMBER


#: The water scenes whose estimated pore flow alpha |dphi| V, with the default model's alpha = 4.76, puts the
#: Forchheimer number above 1 (dense_water 0.70 and loose_water are not); with the paper's alpha = 2.5 none is flagged.
FORCHHEIMER_FLAGGED = {"beads500_water.toml", "glass170_water.toml"}


def test_only_the_forchheimer_estimate_flags_shipped_scenes(scenario_dir):
    for path in sorted(scenario_dir.glob("*.toml")):
        warnings = validity_warnings(load_scenario(path))
        if path.name in FORCHHEIMER_FLAGGED:
            assert len(warnings) == 1 and "Forchheimer number" in warnings[0], path.name
        else:
            assert warnings == (), path.name
        assert validity_warnings(load_scenario(path, ['model.preset="paper"'])) == (), path.name


def test_an_unresolved_contact_radius_and_a_short_run_are_flagged(dense):
    D = dense.impactor.diameter
    dense = dense.with_values(model={"preset": "paper"})  # no Forchheimer warning in the way
    coarse = dense.with_values(numerics={"cell_size": D / 8})  # D/2 spans 4 cells: runs; a_max = 8.2 mm spans 2.6
    (warning,) = validity_warnings(coarse)
    assert warning.startswith("numerics.cell_size") and "under-resolved" in warning
    (warning,) = validity_warnings(dense.with_values(output={"end_time": 1e-4}))
    assert warning.startswith("output.end_time") and "only the start of the impact" in warning
    # A prescribed speed may look at the start alone.
    assert validity_warnings(dense.with_values(output={"end_time": 1e-4}, impactor={"motion": "constant_speed"})) == ()
