"""porefluid.reports.accuracy: the Richardson reference and observed orders, and the quick report itself."""

import csv
import math

import numpy as np
import pytest

from porefluid.reports import accuracy
from porefluid.reports.measure import SamplingWindow
from tests.paths import SCENARIOS


def _synthetic_quantities(steps, order, limit=2.0, field_limit=None):
    field_limit = np.linspace(1.0, 2.0, 48 * 48).reshape(48, 48) if field_limit is None else field_limit
    out = []
    for h in steps:
        error = 0.3 * h ** order
        out.append({"max_penetration": limit * (1 + error), "max_deceleration": -limit * (1 - 2 * error),
                    "peak_pressure": limit * (1 + 5 * error), "pressure_field": field_limit * (1 + error),
                    "contact_pressure_history": np.linspace(-1, -2, 400) * (1 + error)})
    return out


@pytest.mark.parametrize("order", [1.0, 2.0])
def test_richardson_reference_and_observed_orders_on_exact_power_laws(order):
    steps = [0.4, 0.2, 0.1, 0.05]
    quantities = _synthetic_quantities(steps, order)
    window = SamplingWindow(1.0, 48)
    reference = accuracy.richardson_reference(quantities[-1], quantities[-2], 2.0, order)
    np.testing.assert_allclose(reference["max_penetration"], 2.0, rtol=1e-12)
    np.testing.assert_allclose(reference["pressure_field"], np.linspace(1.0, 2.0, 48 * 48).reshape(48, 48),
                               rtol=1e-12)
    orders = accuracy.observed_orders(steps, quantities, reference, window)
    for key in accuracy.METRICS:
        np.testing.assert_allclose(orders[key], order, rtol=1e-10)
    errors = accuracy.relative_errors(quantities[0], reference, window)
    np.testing.assert_allclose(errors["max_penetration"], 0.3 * 0.4 ** order, rtol=1e-10)
    np.testing.assert_allclose(errors["pressure_field"], 0.3 * 0.4 ** order, rtol=1e-10)
    np.testing.assert_allclose(errors["contact_pressure_history"], 0.3 * 0.4 ** order, rtol=1e-10)


# Tolerances of the quick accuracy report, from its measurement (dense_water, glass170_air):
# * space, D/16..D/128 at dt0: orders 0.86, 0.90 (max_penetration), 1.36, 1.7 (pressure_field),
#   0.95, 0.98 (contact_pressure_history); the formal order is 1 (the contact edge is a
#   drained/no-flux switch, singular).  The peak values (max_deceleration 0.22, 0.52,
#   peak_pressure 0.24, 1.25) are not tested: they pick up the grid-scale ripple of the
#   contact pressure (an extremum of a rippled signal converges non-monotonically).
#   Floors 0.6 and 0.8 leave ~0.3 of margin and would still catch a zeroth-order error.
# * time, dt0 x 4..1/2 at D/24: orders 1.2-3.4 on every metric (below the formal 2 because the
#   contact closure is only Lipschitz in time, with a kink at each cell crossing); floor 0.8.
# * ceilings at D/128 (measured 0.58 %, 0.62 % / 0.51 %, 0.14 % / 1.8 %, 0.86 %) and at dt0
#   (measured at most 9.6e-4, the contact-pressure history).
SPACE_ORDER_FLOORS = {"max_penetration": 0.6, "pressure_field": 0.8, "contact_pressure_history": 0.8}
TIME_ORDER_FLOORS = {metric: 0.8 for metric in accuracy.METRICS}
SPACE_CEILINGS = {"max_penetration": 0.015, "pressure_field": 0.015, "contact_pressure_history": 0.04}


@pytest.fixture(scope="module")
def quick_accuracy(tmp_path_factory):
    from porefluid.scenario import load_scenario

    out = tmp_path_factory.mktemp("accuracy")
    # The flat punch with the paper's law plus the sphere's weight and the overburden (porefluid 0.2's
    # model, each scene with the switches its file had then), whose numerics these tolerances were
    # measured on; the default model's grid and time convergence are checked in tests/numerics.
    flat_punch = ['model.preset="paper"', "model.gravity=true", "model.lithostatic_stress=true"]
    scenes = [load_scenario(SCENARIOS / name, flat_punch + extra) for name, extra in
              (("dense_water.toml", ["model.drag=true"]), ("glass170_air.toml", []),
               ("powder50_air_vacuum.toml", ["model.drag=true", "model.packing_evolution=true"]))]
    report = accuracy.accuracy_report(*scenes, plan=accuracy.QUICK_PLAN)
    paths = accuracy.write_outputs(report, out)
    return report, paths


@pytest.mark.slow
def test_accuracy_quick_writes_its_tables(quick_accuracy):
    report, paths = quick_accuracy
    for key in ("csv", "orders_csv", "markdown", "figure"):
        assert paths[key].exists() and paths[key].stat().st_size > 0
    rows = list(csv.DictReader(paths["csv"].open()))
    assert len(rows) == len(report.rows) == 2 * (4 + 4) + 4 * 2
    for row in rows:
        for key in accuracy.METRICS:
            assert math.isfinite(float(row[f"err_{key}"])), (row["scene"], row["setting"], key)
    for o in report.orders:
        assert math.isfinite(o.order), (o.scene, o.study, o.metric)
    assert "Observed orders" in accuracy.render_text(report)


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["dense_water", "glass170_air"])
def test_accuracy_quick_errors_decrease_with_resolution(quick_accuracy, scene):
    report, _ = quick_accuracy
    space = report.study_rows(scene, "space")
    time = report.study_rows(scene, "time")
    # Observed orders from successive differences, against floors set from the measurement
    # (see SPACE_ORDER_FLOORS and TIME_ORDER_FLOORS).
    for metric, lowest in SPACE_ORDER_FLOORS.items():
        assert report.order(scene, "space", metric) > lowest, metric
    for metric, lowest in TIME_ORDER_FLOORS.items():
        assert report.order(scene, "time", metric) > lowest, metric
    # Errors fall from the coarsest to the finest level, and stay under a ceiling at D/96 and dt0.
    for metric in ("max_penetration", "pressure_field", "contact_pressure_history"):
        assert space[-1].errors[metric] < space[0].errors[metric] / 4, metric
        assert time[-1].errors[metric] < time[0].errors[metric] / 8, metric
    for metric, ceiling in SPACE_CEILINGS.items():
        assert space[-1].errors[metric] < ceiling, metric  # at D/128
    dt0 = [r for r in time if r.setting.startswith("dt0*1 ")][0]
    for metric in accuracy.METRICS:
        assert dt0.errors[metric] < 2e-3, metric


@pytest.mark.slow
def test_reduced_forms_error_and_saving(quick_accuracy):
    report, _ = quick_accuracy

    def reduced(scene, model):
        return [r for r in report.study_rows(scene, "reduced") if r.measurement.pressure_model == model][0]

    quasi, quasi_x10 = reduced("dense_water", "quasi_static"), reduced("dense_water_chi_x10", "quasi_static")
    undrained = reduced("powder50_air_vacuum", "undrained")
    undrained_x10 = reduced("powder50_air_vacuum_P0_div10", "undrained")
    # C ~ 1e-3: dropping the storage changes the field by ~C/3 (measured 3.3e-4; 5.3e-3 at C x 10).
    assert quasi.errors["pressure_field"] < 3e-3
    assert quasi.errors["max_deceleration"] < 1e-3
    assert quasi_x10.errors["pressure_field"] > 5 * quasi.errors["pressure_field"]
    # C ~ 1e3: dropping the flux misses the drained boundary layer at the surface (measured 7.4 %
    # on the field, 17 % on the contact pressure at D/48; 0.9 % and 3.4 % at C ~ 1e4), but it
    # needs no linear solve at all.
    assert undrained.errors["pressure_field"] < 0.15
    assert undrained.errors["contact_pressure_history"] < 0.3
    for metric in ("pressure_field", "contact_pressure_history"):
        assert undrained_x10.errors[metric] < undrained.errors[metric] / 3, metric
    assert undrained.measurement.diagnostics["n_factorizations"] == 0
