"""porefluid.reports.stability: its criteria on synthetic signals, and the quick grid of extreme scenes."""

import csv

import numpy as np
import pytest

from porefluid.cli import main
from porefluid.numerics import Simulation
from porefluid.reports import stability


def test_oscillation_criterion_flags_odd_even_but_not_kinks():
    t = np.linspace(0.0, 1.0, 201)
    smooth = np.sin(3 * t)
    def longest_reversal_run(signal):
        return stability.longest_run(stability.reversals(signal))

    assert longest_reversal_run(smooth) <= 1
    sawtooth = smooth + 0.05 * np.abs(np.sin(40 * t))  # kinks, a few steps apart
    assert longest_reversal_run(sawtooth) < stability.OSCILLATION_RUN
    odd_even = smooth + 0.02 * (-1.0) ** np.arange(t.size) * (t > 0.5)  # steps of the slope: 0.015
    assert longest_reversal_run(odd_even) >= 90
    # Below the noise floor a zig-zag is round-off, not an oscillation.
    assert longest_reversal_run(smooth + 1e-9 * (-1.0) ** np.arange(t.size)) <= 1


def test_time_refinement_tells_a_mode_of_the_step_from_a_wiggle_of_the_solution():
    """A signal with a run of reversals, against the same at half the step: the ratio that the check judges."""
    coarse_time, fine_time = np.linspace(0.0, 1.0, 201), np.linspace(0.0, 1.0, 401)

    def kinked(t):  # the solution's own wiggle: a kink each time a surface crosses a cell, 2.4 steps apart
        return np.sin(3 * t) + 0.02 * np.abs(np.sin(np.pi * t / 0.012))

    coarse = kinked(coarse_time)
    flags = stability.long_run_flags(stability.reversals(coarse, 1e-6))
    assert flags.sum() > 20
    # Reproduced at half the step (up to a time error of 1 % of it): far below the threshold.
    ratio = stability.refinement_difference(coarse_time, coarse, flags, fine_time, kinked(fine_time) * 1.0001)
    assert ratio < 0.05
    # An odd-even mode of the step: gone at half the step, or there too (then constant at the coarse times).
    mode = np.sin(3 * coarse_time) + 0.01 * (-1.0) ** np.arange(coarse_time.size)
    flags = stability.long_run_flags(stability.reversals(mode, 1e-6))
    gone = stability.refinement_difference(coarse_time, mode, flags, fine_time, np.sin(3 * fine_time))
    still = stability.refinement_difference(coarse_time, mode, flags, fine_time,
                                            np.sin(3 * fine_time) + 0.01 * (-1.0) ** np.arange(fine_time.size))
    assert gone == pytest.approx(1.0, rel=0.02) and still == pytest.approx(1.0, rel=0.02)
    assert min(gone, still) > 1.5 * stability.TIME_REFINEMENT_RATIO
    assert stability.refinement_difference(coarse_time, mode, np.zeros(199, bool), fine_time, fine_time) == 0.0


def test_two_halvings_tell_a_kink_that_moves_with_the_step_from_a_mode_of_the_step():
    """Runs at dt, dt/2, dt/4: a kink displaced by half a step (a discrete event whose time depends on the step)
    fails the half-step comparison but converges at first order, as does a staircase of jumps; a mode of the
    step larger than the time error, gone at dt/2 or there at every step, or a jitter that does not shrink,
    stays outside the accepted orders (the README's figures: ``synthetic_refinement_cases``)."""
    steps = [1.0 / 200, 1.0 / 400, 1.0 / 800]
    times = [np.linspace(0.0, 1.0, round(1.0 / h) + 1) for h in steps]
    low, high = (2.0 ** p for p in stability.CONVERGENCE_ORDER_RANGE)

    def runs_of(case):
        return [(t, stability.synthetic_signal(case, t, h, steps[0])) for t, h in zip(times, steps)]

    kink = runs_of("moving kink")
    flags = stability.long_run_flags(stability.reversals(kink[0][1], 1e-6))
    assert flags.sum() > 20
    assert stability.refinement_difference(times[0], kink[0][1], flags, times[1], kink[1][1]) \
        >= stability.TIME_REFINEMENT_RATIO
    # The staircase: near each drop the runs differ by the whole drop at every step (no convergence in the
    # maximum norm), in L1 by the drop times the step.
    stairs = runs_of("staircase")
    largest = [np.abs(np.interp(times[0], t, x) - np.interp(times[0], u, y)).max()
               for (t, x), (u, y) in zip(stairs, stairs[1:])]
    assert largest[0] < 1.5 * largest[1]
    assert stability.long_run_flags(stability.reversals(stairs[0][1], 1e-6)).sum() >= 20
    for case in ("mode at dt only", "mode at every step"):
        assert stability.long_run_flags(stability.reversals(runs_of(case)[0][1], 1e-6)).sum() > 100
    assert stability.long_run_flags(stability.reversals(runs_of("jitter")[0][1], 1e-6)).any()
    ratios = stability.synthetic_refinement_cases(steps)
    assert set(ratios) == set(stability.SYNTHETIC_CASES)
    assert low <= ratios["moving kink"] <= high and low <= ratios["staircase"] <= high, ratios
    # Gone at dt/2: the two finer runs alike (ratio above the range); there at every step: no fall at all.
    assert ratios["mode at dt only"] > 2 * high and ratios["mode at every step"] < low / 1.5, ratios
    assert ratios["jitter"] < low, ratios
    assert np.isnan(stability.refinement_convergence(times[0], np.zeros(199, bool), kink))
    with pytest.raises(ValueError, match="unknown synthetic case 'ramp'; allowed: moving kink"):
        stability.synthetic_signal("ramp", times[0], steps[0], steps[0])


def test_long_run_flags_keep_only_runs_of_the_asked_length():
    flags = np.array([1, 1, 0, 1, 1, 1, 0, 1, 1, 1, 1], dtype=bool)
    np.testing.assert_array_equal(stability.long_run_flags(flags, 3), [0, 0, 0, 1, 1, 1, 0, 1, 1, 1, 1])
    assert not stability.long_run_flags(np.zeros(4, bool)).any()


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


#: The scenes of the quick grid (D/16) whose probe or contact pressure reverses three times in a row or more,
#: and whose run at half the time step reproduces the wiggle (``refined_difference`` below
#: ``TIME_REFINEMENT_RATIO``): the dense bed pushed at 300 m/s has a kink each time a cell joins or leaves its
#: cavity.  Measured: 0.16.  With the half ball of radius 2.08 a as the sheared zone (until the failure-zone
#: kernel) the Delta phi = -0.05 scene and the slow coarse dense one had runs of reversals too (0.28 and 0.069,
#: the latter's contact pressure kinking as its edge crossed cells); with the failure zone they have none.  Until
#: the closure took the least stress and I_v of a cell the zone's edge cuts at the zone's shear rate (not at the
#: cell's mean rate), the loose beds Delta phi = -0.02 and +0 had runs of reversals too (0.026 and 0.028, the
#: same at half the step); since, they have none.
WIGGLING_SCENES = ("const V=300 dense",)


@pytest.mark.slow
def test_stability_grid_quick_every_scene_passes(tmp_path, capsys):
    """The quick grid (47 scenes at D/16) with the default model: every scene passes every criterion."""
    code = main(["report", "stability", "--quick", "--output-dir", str(tmp_path)])
    printed = capsys.readouterr().out
    rows = list(csv.DictReader((tmp_path / "stability.csv").open()))
    failures = {r["scene"]: r["failed"] for r in rows if r["pass"] != "True"}
    assert failures == {}, failures
    assert code == 0
    assert (tmp_path / "stability.md").exists()
    assert f"{len(rows)}/{len(rows)} scenes pass" in printed
    # The time-refinement judgement ran where (and only where) a run of reversals asked for it.
    refined = {r["scene"]: float(r["refined_difference"]) for r in rows if r["refined_difference"] != "nan"}
    assert set(refined) == set(WIGGLING_SCENES), refined
    assert all(float(rows[[r["scene"] for r in rows].index(k)]["oscillation_run"]) >= stability.OSCILLATION_RUN
               for k in refined)
    assert max(refined.values()) < stability.TIME_REFINEMENT_RATIO
    for r in rows:
        # The controller's step is reported: the first step is dt_max / 64, nothing smaller.
        assert int(r["n_steps"]) > 50
        np.testing.assert_allclose(float(r["min_time_step_used_s"]), float(r["max_time_step_s"]) / 64, rtol=1e-9)
        assert r["stop_reason"] in ("stopped", "end_time")


@pytest.mark.slow
def test_scenes_judged_in_two_processes_get_the_verdicts_of_one_and_are_kept(tmp_path):
    """workers=2: the same checks as in this process, kept as they arrive and reused by the next report."""
    from porefluid.reports.cache import ReportRuns

    scenes = [s for s in stability.design(16) if s.label in ("air P0=0.03 dphi=-0.05", "air P0=100 dphi=-0.05")]
    assert len(scenes) == 2
    serial = stability.stability_report(16, scenes)
    parallel = stability.stability_report(16, scenes, ReportRuns(folder=tmp_path), workers=2)
    assert [o.scene.label for o in parallel.outcomes] == [s.label for s in scenes]
    for one, two in zip(serial.outcomes, parallel.outcomes):
        assert one.checks == two.checks and one.passed and two.passed
        assert one.diagnostics["n_steps"] == two.diagnostics["n_steps"]
    again = ReportRuns(folder=tmp_path)
    kept = stability.stability_report(16, scenes, again, workers=2)
    assert again.reused == 2 and [o.checks for o in kept.outcomes] == [o.checks for o in parallel.outcomes]


@pytest.mark.slow
def test_ctrl_c_on_a_parallel_report_keeps_its_verdicts_and_the_rerun_reuses_them(tmp_path):
    """A real SIGINT to the process group of ``porefluid report stability --quick -j 2``: the workers ignore it,
    the parent drops the running scenes at once, exits 130, and the next report starts from the kept verdicts."""
    from tests.processes import interrupt_when

    runs = tmp_path / "runs"
    code, text = interrupt_when(["report", "stability", "--quick", "-j", "2", "--output-dir", str(tmp_path)],
                                lambda: bool(list(runs.glob("stability-*.json"))))
    assert code == 130, text
    kept = sorted(runs.glob("stability-*.json"))
    assert 1 <= len(kept) < len(stability.design(16)), text
    assert list(runs.glob("*.partial")) == [] and not (tmp_path / "stability.csv").exists()
    from porefluid.reports.cache import ReportRuns

    # Each kept verdict is a finished scene's, and the next report reads it instead of running the scene.
    again = ReportRuns(folder=runs)
    reused = [s for s in stability.design(16) if again.kept_verdict(s) is not None]
    assert len(reused) == len(kept) == again.reused
    assert all(again.kept_verdict(s).passed for s in reused)


def test_a_failing_scene_is_listed_and_exits_with_status_one(tmp_path, capsys, monkeypatch):
    scene = stability.design(16)[0]
    failing = stability.StabilityOutcome(scene, checks={"feasible": (True, 0.0), "no_oscillation": (False, 7.0)},
                                         reason="no_oscillation (7)")
    monkeypatch.setattr(stability, "stability_report",
                        lambda *args, **kwargs: stability.StabilityReport([failing], 16))
    code = main(["report", "stability", "--quick", "--output-dir", str(tmp_path)])
    printed = capsys.readouterr().out
    assert code == 1
    assert "0/1 scenes pass" in printed and "FAIL base: no_oscillation (7)" in printed


@pytest.mark.slow
def test_the_cavitating_300_m_s_scene_passes_and_its_cavity_does_not_depend_on_the_step():
    """The dense bed pushed at 300 m/s at D/32, cavitating in ~1 300 cells.  With the bound a projection of each
    step's converged field it failed the oscillation check (3 reversals, half the step changed them by 3.9 of
    themselves; 2 807, 2 203, 1 589, 1 234 cavitating cells at dt ... dt/8).  Held inside the implicit step,
    measured: 6 reversals whose half-step run changes them by 0.25 of themselves (kinks where a cell joins or
    leaves the cavity, not a mode of the step), 1 278 cells at dt, dt/2, dt/4 and dt/8."""
    scene = next(s for s in stability.design(32) if s.label == "const V=300 dense")
    outcome = stability.run_scene(scene)
    assert outcome.failures == []
    assert outcome.checks["refined_difference"][1] < stability.TIME_REFINEMENT_RATIO
    coarse = Simulation(scene.scenario).run()
    fine = Simulation(scene.scenario.with_values(
        numerics={"time_step": coarse.diagnostics["max_time_step"] / 2})).run()
    cells = [r.diagnostics["max_cavitating_cells"] for r in (coarse, fine)]
    assert cells[0] > 1000 and abs(cells[0] - cells[1]) <= 0.02 * cells[0], cells
