"""porefluid.scenario.resolve: every derived value of a scene, computed once, checked by hand."""

import dataclasses
import math

import numpy as np
import pytest

from porefluid.physics.constants import WATER_VAPOUR_PRESSURE
from porefluid.scenario import load_scenario, parse_scenario, resolve
from porefluid.scenario.resolve import pressure_model_of
from porefluid.scenario.schema import MINIMAL_SCENARIO
from tests.paths import SCENARIOS

D, V, RHO_S = 0.0252, 2.35, 2520.0


def scene(*overrides):
    return resolve(parse_scenario(MINIMAL_SCENARIO, "minimal.toml", overrides))


PAPER = 'model.preset="paper"'


# --------------------------------------------------------------------------- the 'auto' pressure model
@pytest.fixture
def auto():
    return parse_scenario(MINIMAL_SCENARIO, "minimal.toml", ["numerics.pressure_model=auto"]).numerics


@pytest.mark.parametrize("C, form", [
    (9.99e-4, "quasi_static"),   # below auto_quasi_static_below = 1e-3: the storage term dropped
    (1e-3, "transient"),         # the threshold itself keeps the full equation
    (1.0, "transient"),
    (1e5, "transient"),
    (1.01e5, "undrained"),       # above auto_undrained_above = 1e5: the Darcy flux dropped
])
def test_auto_rule_at_both_thresholds(auto, C, form):
    chosen, reason = pressure_model_of(auto, C)
    assert chosen == form
    assert reason.startswith("auto: ") and f"{C:.3g}" in reason


def test_auto_thresholds_are_scenario_keys(auto):
    moved = dataclasses.replace(auto, auto_quasi_static_below=1e-4, auto_undrained_above=10.0)
    assert pressure_model_of(moved, 5e-4)[0] == "transient"
    assert pressure_model_of(moved, 11.0)[0] == "undrained"
    fixed = dataclasses.replace(auto, pressure_model="transient")
    assert pressure_model_of(fixed, 1e-9) == ("transient", "numerics.pressure_model = 'transient'")


def test_auto_on_the_shipped_water_scene():
    # dense_water has C = 8.9e-4 < 1e-3: the quasi-static form, as the README's accuracy table measures.
    dense = resolve(load_scenario(SCENARIOS / "dense_water.toml", ["numerics.pressure_model=auto"]))
    assert dense.numerics.pressure_model == "quasi_static"
    assert "auto: C = 0.000888" in dense.numerics.pressure_model_reason
    kept = resolve(load_scenario(SCENARIOS / "dense_water.toml", ["numerics.pressure_model=auto",
                                                                    "numerics.auto_quasi_static_below=5e-4"]))
    assert kept.numerics.pressure_model == "transient"


# --------------------------------------------------------------------------- the medium
def test_medium_of_the_minimal_liquid_scene():
    m = scene(PAPER).medium
    # No permeability given: Carman-Kozeni (1 - 0.604)^3 (170e-6)^2 / (180 0.604^2) = 2.7330e-11 m^2.
    np.testing.assert_allclose(m.permeability, 2.7330e-11, rtol=1e-4)
    assert m.compressibility == 4.5e-10 and not m.is_gas
    assert m.vapour_pressure == WATER_VAPOUR_PRESSURE == 2339.0
    assert m.bearing_factor == m.critical_bearing_factor == 12.0
    # A vapour pressure is never above the ambient one (a bed under a near vacuum boils at once).
    low = scene("fluid.ambient_pressure=2000.0").medium
    # The default preset: A(beta) with beta0 = 25 degrees and its alpha (4.76): tan(beta) = 0.4663 + 4.76 * 0.019.
    default = scene().medium
    np.testing.assert_allclose(default.bearing_factor, prandtl(math.atan(math.tan(math.radians(25.0)) + 4.76 * 0.019)),
                               rtol=1e-12)
    assert low.vapour_pressure == 2000.0


def test_medium_of_a_gas_scene():
    m = resolve(load_scenario(SCENARIOS / "glass170_air.toml")).medium
    np.testing.assert_allclose(m.compressibility, 1.0 / (1.4 * 101325.0), rtol=1e-12)
    assert m.is_gas and m.vapour_pressure == 0.0


def prandtl(beta):
    """A(beta) = (1 + sin b)/(1 - sin b) exp(pi tan b), the Methods' bearing factor, written out here."""
    return (1 + math.sin(beta)) / (1 - math.sin(beta)) * math.exp(math.pi * math.tan(beta))


def test_friction_angle_gives_the_methods_bearing_factor():
    m = scene(PAPER, "model.friction_angle=25.0").medium
    beta0 = math.radians(25.0)
    beta = math.atan(math.tan(beta0) + 2.5 * 0.019)  # tan(beta) = tan(beta0) + alpha dphi
    np.testing.assert_allclose(m.critical_bearing_factor, prandtl(beta0), rtol=1e-12)  # 10.66
    np.testing.assert_allclose(m.bearing_factor, prandtl(beta), rtol=1e-12)            # 13.48
    # lambda is built on A0 (Methods), so the numbers see A0 alpha = 26.7, not A alpha = 33.7.
    n = scene(PAPER, "model.friction_angle=25.0", "grains.permeability=3e-11").numbers
    np.testing.assert_allclose(n.impact_parameter, 6 * prandtl(beta0) * 2.5 * 1e-3 * D / (RHO_S * 3e-11 * V),
                               rtol=1e-12)


def test_friction_angle_of_a_loose_bed():
    """Loose (dphi = -0.025): no peak friction, A(beta0) (Bolton 1986; the friction is never below beta0)."""
    loose = scene(PAPER, "model.friction_angle=25.0", "grains.packing_fraction=0.56").medium
    np.testing.assert_allclose(loose.bearing_factor, prandtl(math.radians(25.0)), rtol=1e-12)
    assert loose.bearing_factor == loose.critical_bearing_factor
    # However loose and however small beta0, the bearing stays A(beta0) > 0.
    weak = scene(PAPER, "model.friction_angle=1.0", "grains.packing_fraction=0.50").medium
    np.testing.assert_allclose(weak.bearing_factor, prandtl(math.radians(1.0)), rtol=1e-12)


# --------------------------------------------------------------------------- numerical defaults
def test_default_numerics_of_a_dense_coupled_scene():
    s = scene(PAPER, "grains.permeability=3e-11")
    lam = 6 * 30.0 * 1e-3 * D / (RHO_S * 3e-11 * V)
    t_m = D / V * (lam * 0.019) ** -0.4  # 0.9036 ms
    num = s.numerics
    np.testing.assert_allclose(num.cell_size, D / 96, rtol=1e-14)
    np.testing.assert_allclose(num.core_size, 0.75 * D, rtol=1e-14)
    # The scene's time scale is t_m (shorter than D/V); the step is t_m / 200.
    np.testing.assert_allclose(num.max_time_step, t_m / 200, rtol=1e-12)
    # It stops near 2.86 t_m: the run ends at 6 t_m (below 2 D/V = 21 ms).
    np.testing.assert_allclose(num.end_time, 6 * t_m, rtol=1e-12)
    np.testing.assert_allclose(num.stop_speed, 0.05 * V, rtol=1e-14)
    np.testing.assert_allclose(s.mass, RHO_S * math.pi * D ** 3 / 6, rtol=1e-14)  # 21.1 g
    assert s.coupled and s.name == "minimal" and s.diameter == D and s.impact_speed == V


@pytest.mark.parametrize("overrides", [("grains.packing_fraction=0.56",), ("impactor.motion=constant_speed",)])
def test_default_numerics_without_a_collision_time(overrides):
    """A loose bed (no t_m) or prescribed motion: D/V sets the step (/200) and the end (2 D/V)."""
    num = scene(*overrides).numerics
    np.testing.assert_allclose(num.max_time_step, D / V / 200, rtol=1e-12)  # 5.36e-5 s
    np.testing.assert_allclose(num.end_time, 2 * D / V, rtol=1e-12)
    if "constant_speed" in overrides[0]:
        assert num.stop_speed == 0.0  # prescribed motion never stops


def test_given_values_win_over_the_defaults():
    num = scene("numerics.cell_size=0.001", "numerics.core_size=0.02", "numerics.time_step=1e-6",
                "output.end_time=0.004", "output.stop_speed_fraction=0.1").numerics
    assert (num.cell_size, num.core_size, num.max_time_step, num.end_time) == (0.001, 0.02, 1e-6, 0.004)
    np.testing.assert_allclose(num.stop_speed, 0.235, rtol=1e-14)


# --------------------------------------------------------------------------- the direct solver
def test_auto_linear_solver_is_the_fastest_installed(monkeypatch):
    """'auto' takes QDLDL when it imports and SuperLU otherwise; an explicit choice is kept."""
    import importlib.util

    installed = importlib.util.find_spec("qdldl") is not None
    assert scene().numerics.linear_solver == ("qdldl" if installed else "superlu")
    assert scene("numerics.linear_solver='superlu'").numerics.linear_solver == "superlu"
    monkeypatch.setitem(__import__("sys").modules, "qdldl", None)  # as if porefluid[fast] were not installed
    assert scene().numerics.linear_solver == "superlu"
    with pytest.raises(ValueError, match=r"minimal.toml: numerics.linear_solver: .*pip install 'porefluid\[fast\]'"):
        scene("numerics.linear_solver='qdldl'")
