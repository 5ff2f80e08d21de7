"""The paper's headline numbers, from the shipped scenarios (issue 2's acceptance checks)."""

import numpy as np
import pytest

from porefluid.numerics import run_scenario
from porefluid.physics import reduced
from porefluid.physics.constants import STANDARD_GRAVITY
from porefluid.physics.contact import contact_radius
from porefluid.scenario import load_scenario, medium_of
from tests.paths import SCENARIOS


@pytest.fixture(scope="module")
def dense():
    return run_scenario(load_scenario(SCENARIOS / "dense_water.toml"))


@pytest.fixture(scope="module")
def loose():
    return run_scenario(load_scenario(SCENARIOS / "loose_water.toml"))


def test_dense_case_stops_within_5_ms_at_about_150_g(dense):
    s, d = dense.summary, dense.diagnostics
    assert d["stop_reason"] == "stopped"
    assert s["stop_time"] < 5e-3
    # The paper measures ~150 g (Fig. 1c); the tolerance is 30 %.
    np.testing.assert_allclose(s["max_deceleration"] / STANDARD_GRAVITY, 150.0, rtol=0.30)
    # The paper's measured ranges (Fig. 1c, Fig. 2b): "a few millimetres", a suction of 10 to 100 kPa.
    # Too wide to catch a factor 2: test_dense_case_follows_the_refined_model holds the same numbers
    # to the paper's own model.
    assert 1e-3 < s["max_penetration"] < 6e-3
    assert -1e5 < s["peak_contact_pressure"] < -1e4


def refined_dense_case():
    """The Methods' refined model for dense_water, built by hand from the scene's file values.

    A alpha = 12 * 2.5 = 30 constant (the scene gives A, not a friction angle, so A/A0 = 1),
    lambda = 6 A alpha eta D / (rho_s kappa V), t_m = (D/V)(lambda dphi)^(-2/5), and the
    contact radius a = D f(delta/D) with the force's f^3 (porefluid.physics.reduced).
    Returns the SI trajectory, its stop time (U = 0.05 V) and the paper's contact pressure
    P_c = -(eta/kappa) alpha dphi U a along it."""
    D, V, rho_s, kappa, eta, alpha, dphi = 0.0252, 2.35, 2520.0, 3.0e-11, 1.0e-3, 2.5, 0.604 - 0.585
    lam = 6.0 * 12.0 * alpha * eta * D / (rho_s * kappa * V)
    t_m = D / V * (lam * dphi) ** -0.4
    scaled = reduced.solve_refined_model_dimensionless(lam * dphi, 1.0, n_points=4001)
    time, penetration, speed = scaled.time * t_m, scaled.penetration * V * t_m, scaled.velocity * V
    pressure = -(eta / kappa) * alpha * dphi * speed * contact_radius(penetration, D)
    return {"time": time, "penetration": penetration, "stop_time": scaled.stop_time * t_m,
            "max_deceleration": scaled.max_deceleration * V / t_m, "contact_pressure": pressure}


def test_dense_case_follows_the_refined_model(dense):
    """The dense scene against the paper's refined model (Methods), the same physics without the grid.

    Measured: stop time -0.07 %, penetration at the stop -0.6 %, deceleration +1.6 %, peak
    contact pressure +3.2 % (-19.3 kPa against -18.7 kPa).  Allowed: the grid's error at D/96
    (porefluid report accuracy: 0.77 % on the penetration, 1.35 % on the deceleration, 2.5 % on
    the contact-pressure history), the scene's gravity, drag and lithostatic stress, which the
    refined model leaves out (the weight is 1/150 of the peak braking), and for the contact
    pressure the grid-scale ripple as the contact edge crosses the cells (1-2 % at D/96)."""
    s = dense.summary
    model = refined_dense_case()
    np.testing.assert_allclose(s["stop_time"], model["stop_time"], rtol=0.02)
    np.testing.assert_allclose(s["max_penetration"], np.interp(model["stop_time"], model["time"],
                                                               model["penetration"]), rtol=0.02)
    np.testing.assert_allclose(s["max_deceleration"], model["max_deceleration"], rtol=0.03)
    np.testing.assert_allclose(s["peak_contact_pressure"], model["contact_pressure"].min(), rtol=0.05)


def test_dense_case_agrees_with_the_reduced_model(dense):
    """C ~ 1e-3 and delta/D ~ 0.12: the paper's ODE holds to within ~10 %."""
    n, s = dense.numbers, dense.summary
    np.testing.assert_allclose(s["max_deceleration"], n.predicted_max_deceleration, rtol=0.10)
    np.testing.assert_allclose(s["stop_time"], n.predicted_stop_time, rtol=0.12)
    np.testing.assert_allclose(s["max_penetration"], n.predicted_max_penetration, rtol=0.06)


def test_loose_case_keeps_sinking_with_a_kilopascal_peak_at_5_cm(loose):
    s, d = loose.summary, loose.diagnostics
    assert d["stop_reason"] == "end_time" and s["final_time"] >= 0.02 * (1 - 1e-9)
    assert np.isnan(s["stop_time"])
    # Still sinking at 20 ms, near the drag-limited speed (~1.3 m/s for C_d = 0.5), far above 5 % of V.
    assert s["final_speed"] > 0.4 * loose.scenario.impactor.speed
    assert s["max_deceleration"] < 20 * STANDARD_GRAVITY  # no transient solidification
    assert s["max_penetration"] > loose.scenario.impactor.diameter
    assert np.all(np.diff(loose.trajectory["penetration"]) > 0)
    probe = [i for i, (r, z) in enumerate(loose.probe_positions) if r == 0.0 and z == -0.05][0]
    peak = loose.probe_pressure[:, probe].max()
    weight = medium_of(loose.scenario).lithostatic_gradient * 0.05  # phi0 Delta_rho g z ~ 400 Pa
    np.testing.assert_allclose(weight, 412.0, rtol=0.01)
    # "Of order 1 kPa, above the bed's effective weight" (the paper, Fig. 2).  A wide window: a wrong
    # contact-area power passes it.  It is not tightened here: no paper-law reference exists for the
    # loose case, and the model issue (issue 8) changes the loose numbers.
    assert weight < peak < 3000.0, peak
    assert loose.probe_pressure[:, probe].min() >= 0.0


QUICK = ["numerics.cell_size=0.0006", "numerics.growth_factor=1.2", "output.snapshots=0", "output.probes=[]",
         "impactor.motion=constant_speed"]


@pytest.mark.parametrize("diameter, speed", [(0.0165, 1.0), (0.0252, 4.8)])
def test_peak_pressure_sign_flips_at_the_critical_packing(diameter, speed):
    base = ["impactor.diameter=%r" % diameter, "impactor.speed=%r" % speed,
            "output.end_time=%r" % (0.3 * diameter / speed)] + QUICK
    peaks = {}
    for phi0 in (0.575, 0.585, 0.595):
        scenario = load_scenario(SCENARIOS / "dense_water.toml", base + [f"grains.packing_fraction={phi0}"])
        peaks[phi0] = run_scenario(scenario).summary
    assert peaks[0.575]["peak_pressure"] > 0 and peaks[0.575]["min_pressure"] == 0.0
    assert peaks[0.595]["peak_pressure"] < 0 and peaks[0.595]["max_pressure"] == 0.0
    assert peaks[0.585]["peak_pressure"] == 0.0  # phi0 = phi_c: no dilatancy, no pore pressure
    # Linear in dphi at fixed kinematics: equal and opposite, up to the storage
    # chi (1 - phi0), which differs by 2 % between the two beds and enters at O(C).
    np.testing.assert_allclose(peaks[0.575]["peak_pressure"], -peaks[0.595]["peak_pressure"], rtol=1e-4)
