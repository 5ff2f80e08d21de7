"""porefluid.studies.calibration and ``porefluid calibrate``: the references, the fit, the command."""

import math

import numpy as np
import pytest

from porefluid.physics.constants import STANDARD_GRAVITY
from porefluid.physics.reduced import solve_refined_model
from porefluid.studies import calibration


def test_uehara_depth_solves_its_implicit_law():
    """d = (0.14/mu)(rho_b/rho_g)^(1/2) D^(2/3) (V^2/2g + d)^(1/3), at the fixed point."""
    D, rho_b, V, rho_g, mu = 0.0254, 7800.0, 4.4, 1475.0, math.tan(math.radians(25.0))
    d = calibration.uehara_depth(D, rho_b, V, rho_g, mu)
    H = V * V / (2 * STANDARD_GRAVITY) + d
    np.testing.assert_allclose(d, 0.14 / mu * math.sqrt(rho_b / rho_g) * D ** (2 / 3) * H ** (1 / 3), rtol=1e-10)
    # Katsuragi & Durian's 1-inch steel ball at 4 m/s reaches ~7.5 cm (their force law); Uehara gives the same scale.
    assert 0.05 < d < 0.10


def test_dense_reference_is_the_papers_refined_model():
    impact = calibration.DENSE_IMPACTS[2]
    reference = calibration.dense_reference(impact)
    model = solve_refined_model(impact.diameter, impact.speed, calibration.DENSE_SPHERE_DENSITY, impact.permeability,
                                impact.viscosity, 2.5, math.radians(25.0), impact.packing_excess)
    assert reference["stop_time"] == model.stop_time and reference["max_penetration"] == model.max_penetration


def test_scenarios_carry_the_fitted_constant():
    dry = calibration.dry_scenario(calibration.DRY_IMPACTS[0], 2.5, 24)
    assert dry.model.drag_coefficient == 2.5 and dry.grains.packing_fraction == dry.grains.critical_packing_fraction
    assert dry.numerics.cell_size == pytest.approx(0.0254 / 24)
    dense = calibration.dense_scenario(calibration.DENSE_IMPACTS[0], 6.0, 24)
    assert dense.model.dilatancy_constant == 6.0 and dense.model.preset == "default"
    assert dense.grains.packing_fraction == pytest.approx(0.605)


def _synthetic_runs(best, exponent, key, curvature=0.0):
    """run_all replaced by a model whose log residual is exponent u + curvature u^2, u = log(x / best): the fit
    must find best."""
    def run_all(scenarios, workers=None):
        rows = []
        for scenario in scenarios:
            x = scenario.model.drag_coefficient if key == "drag" else scenario.model.dilatancy_constant
            u = math.log(x / best)
            factor = math.exp(exponent * u + curvature * u * u)
            if key == "drag":
                rows.append({"max_penetration": factor * calibration.uehara_reference(_dry_of(scenario)),
                             "stop_reason": "stopped"})
            else:
                reference = calibration.dense_reference(_dense_of(scenario))
                rows.append({k: factor * v for k, v in reference.items()})
        return rows
    return run_all


def _dry_of(scenario):
    return next(i for i in calibration.DRY_IMPACTS + calibration.DRY_PREDICTIONS
                if i.diameter == scenario.impactor.diameter and i.speed == scenario.impactor.speed
                and i.density == scenario.impactor.density)


def _dense_of(scenario):
    return next(i for i in calibration.DENSE_IMPACTS
                if i.diameter == scenario.impactor.diameter and i.speed == scenario.impactor.speed
                and abs(i.packing_excess - (scenario.grains.packing_fraction
                                            - scenario.grains.critical_packing_fraction)) < 1e-12)


def test_each_fit_recovers_a_known_optimum(monkeypatch):
    """Residuals exactly linear in log(value): the log-linear fit lands on the optimum in its third round and
    stops there (its next step would be zero)."""
    monkeypatch.setattr(calibration, "run_all", _synthetic_runs(3.2, -0.4, "drag"))
    drag = calibration.fit_drag_coefficient(16)
    np.testing.assert_allclose(drag.value, 3.2, rtol=1e-9)
    assert drag.rms < 1e-9 and len(drag.trials) == 3
    monkeypatch.setattr(calibration, "run_all", _synthetic_runs(5.5, -0.3, "alpha"))
    alpha = calibration.fit_dilatancy_constant(16)
    np.testing.assert_allclose(alpha.value, 5.5, rtol=1e-9)
    assert set(alpha.residuals) == {"max_penetration", "stop_time", "max_deceleration"}
    assert len(alpha.trials) == 3


def test_a_fit_started_far_off_iterates_to_the_optimum(monkeypatch):
    """Residuals curved in log(value), the start 55 % above the optimum (alpha 7.4 against 4.76): three rounds
    stop at 5.35, as the real fit stopped at 5.31; the default rounds reach it and stop before the last."""
    monkeypatch.setattr(calibration, "run_all", _synthetic_runs(4.76, -0.6, "alpha", curvature=-0.4))
    short = calibration.fit_dilatancy_constant(16, start=7.4, rounds=3)
    assert abs(math.log(short.value / 4.76)) > 2 * calibration.FIT_TOLERANCE
    fit = calibration.fit_dilatancy_constant(16, start=7.4)
    np.testing.assert_allclose(fit.value, 4.76, rtol=calibration.FIT_TOLERANCE)
    assert len(fit.trials) < 6


def test_first_slow_time_is_the_papers_t_end():
    """t_end is the first crossing of 0.05 V (Fig. 3's definition), a creeping tail below it included."""
    tau, V = 1e-3, 2.5
    t = np.linspace(0.0, 10e-3, 2001)
    decaying = V * np.exp(-t / tau)
    np.testing.assert_allclose(calibration.first_slow_time(t, decaying, V), tau * math.log(20.0), rtol=1e-4)
    # A sphere that slows to 0.03 V and creeps on there (no stop by the run's rule) still has its t_end.
    creeping = np.maximum(decaying, 0.03 * V)
    assert calibration.first_slow_time(t, creeping, V) == calibration.first_slow_time(t, decaying, V)
    assert math.isnan(calibration.first_slow_time(t, np.maximum(decaying, 0.06 * V), V))


def test_calibration_runs_report_the_papers_t_end(monkeypatch):
    """The dense fit compares the paper's t_end, not the run's stop rule (nan for a creeping sphere)."""
    import porefluid.numerics

    t = np.linspace(0.0, 0.02, 401)
    velocity = np.maximum(2.5 * (1.0 - t / 0.008), 0.05)   # 0.05 V at t = 7.6 ms, then creeps at 0.02 V

    class Summary:
        def as_dict(self):
            return {"max_penetration": 0.007, "stop_time": math.nan, "stop_reason": "end_time"}

    class Result:
        summary = Summary()
        trajectory = {"time": t, "velocity": velocity}

    monkeypatch.setattr(porefluid.numerics, "run_scenario", lambda scenario: Result)
    row = calibration._summary(calibration.dense_scenario(calibration.DENSE_IMPACTS[1], 7.4, 16))
    np.testing.assert_allclose(row["stop_time"], 0.008 * 0.95, rtol=1e-9)
    assert row["max_penetration"] == 0.007


def test_static_sinking_depth_is_the_uehara_law_at_rest():
    """d = (0.14/mu)(rho_b'/rho_g')^(1/2) D^(2/3) d^(1/3) with immersed densities: its non-zero fixed point."""
    impact = calibration.DENSE_IMPACTS[1]
    d = calibration.static_sinking_depth(impact)
    sphere, bed = 2520.0 - 1000.0, 0.585 * (2500.0 - 1000.0)
    mu = math.tan(math.radians(25.0))
    np.testing.assert_allclose(d, 0.14 / mu * math.sqrt(sphere / bed) * 0.0252 ** (2 / 3) * d ** (1 / 3), rtol=1e-12)
    # The two Fig. 3 conditions whose reference comes to rest at this depth (Delta phi = 0.005; 5.3 m/s).
    ratios = [calibration.dense_reference(i)["max_penetration"] / calibration.static_sinking_depth(i)
              for i in calibration.DENSE_IMPACTS]
    assert [round(r, 2) for r in ratios] == [0.34, 0.98, 0.51, 0.98, 0.68, 0.44]
