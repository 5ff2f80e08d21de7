"""porefluid.reports.stability: its criteria on synthetic signals, and the quick grid of extreme scenes."""

import csv

import numpy as np
import pytest

from porefluid.cli import main
from porefluid.reports import stability


def test_oscillation_criterion_flags_odd_even_but_not_kinks():
    t = np.linspace(0.0, 1.0, 201)
    smooth = np.sin(3 * t)
    assert stability.longest_reversal_run(smooth) <= 1
    sawtooth = smooth + 0.05 * np.abs(np.sin(40 * t))  # kinks, a few steps apart
    assert stability.longest_reversal_run(sawtooth) < stability.OSCILLATION_RUN
    odd_even = smooth + 0.02 * (-1.0) ** np.arange(t.size) * (t > 0.5)  # steps of the slope: 0.015
    assert stability.longest_reversal_run(odd_even) >= 90
    # Below the noise floor a zig-zag is round-off, not an oscillation.
    assert stability.longest_reversal_run(smooth + 1e-9 * (-1.0) ** np.arange(t.size)) <= 1


def test_sign_and_monotone_measures():
    signal = -np.array([0.0, 1.0, 3.0, 2.0, 0.5, -0.01])
    assert stability.sign_excursion(signal, expected_sign=-1.0) == pytest.approx(0.01 / 3.0)
    assert stability.sign_excursion(-np.abs(signal), expected_sign=-1.0) == 0.0
    assert stability.monotone_overshoot(signal) == pytest.approx((3.0 - 0.01) / 3.0)
    assert stability.monotone_overshoot(np.array([0.0, 1.0, 1.0, 4.0])) == 0.0


def test_ripple_mask_leaves_out_fast_contact_growth():
    a = np.array([0.0, 0.1, 0.5, 1.0, 1.05, 1.1, 1.12])
    resolved = stability.ripple_resolved(a, cell_size=1.0)
    np.testing.assert_array_equal(resolved, [False, False, False, True, True])


def test_design_spans_the_asked_ranges():
    rows = [stability.StabilityOutcome(s).as_row() for s in stability.design(16)]
    assert 30 <= len(rows) <= 60
    C = [r["C"] for r in rows]
    assert min(C) <= 1e-9 and max(C) >= 1e6
    assert min(r["V_m_s"] for r in rows) == 0.2 and max(r["V_m_s"] for r in rows) == 300.0
    dphi = sorted({round(r["dphi"], 9) for r in rows})
    assert dphi[0] == -0.05 and dphi[-1] == 0.05 and 0.0 in dphi
    assert min(r["viscosity_Pa_s"] for r in rows) == 1e-5 and max(r["viscosity_Pa_s"] for r in rows) == 1.0
    assert min(r["grain_m"] for r in rows) == 10e-6 and max(r["grain_m"] for r in rows) == 1.3e-3
    assert {"gas", "liquid"} == {r["fluid"] for r in rows}
    assert any(r["motion"] == "constant_speed" for r in rows)


#: The scenes the default model fails, and why (issue 8, open).  All fail the oscillation check (three
#: reversals in a row of a probe above the noise floor), and which ones do depends on the grid: at D/16
#: these four, at D/32 (``porefluid report stability``) dphi=-0.05, the C ~ 1e-9 coarse-grain scene and
#: the 300 m/s constant-speed one.  The loose beds' pore pressure is a non-smooth function of the
#: penetration while the contact spans a few cells: at D/16 the probe at 1 cm swings between 23 and
#: 440 Pa over the first 1.4 mm, identically with backward Euler, BDF2 and a quarter of the step (a
#: spatial, not a temporal, oscillation: the closure switching between compaction and dilation in the
#: top cells, where the grains carry almost nothing).  The sphere's load in the closure's stress moved
#: the failures at D/16 from (dphi=-0.05, dphi=-0.02, const air 1 atm loose) to these.
KNOWN_FAILURES = {"dphi=-0.05": "no_oscillation", "dphi=-0.02": "no_oscillation",
                  "dphi=+0": "no_oscillation", "slow inviscid coarse dense": "no_oscillation"}


@pytest.mark.slow
def test_stability_grid_quick_every_scene_passes(tmp_path, capsys):
    """The quick grid (45 scenes at D/16) with the default model: all pass but the known ones, which must fail."""
    code = main(["report", "stability", "--quick", "--output-dir", str(tmp_path)])
    printed = capsys.readouterr().out
    rows = list(csv.DictReader((tmp_path / "stability.csv").open()))
    failures = {r["scene"]: r["failed"] for r in rows if r["pass"] != "True"}
    assert failures == KNOWN_FAILURES, failures
    assert code == 1  # a failing scene is an exit status 1
    assert (tmp_path / "stability.md").exists()
    assert f"{len(rows) - len(KNOWN_FAILURES)}/{len(rows)} scenes pass" in printed
    for r in rows:
        # The controller's step is reported: the first step is dt_max / 64, nothing smaller.
        assert int(r["n_steps"]) > 50
        np.testing.assert_allclose(float(r["min_time_step_used_s"]), float(r["max_time_step_s"]) / 64, rtol=1e-9)
        assert r["stop_reason"] in ("stopped", "end_time")
