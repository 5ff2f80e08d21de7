"""``porefluid benchmark``: the printed report is the measurement's (monkeypatched, so it stays fast)."""

from porefluid.cli import main
from porefluid.studies import benchmark
from tests.paths import SCENARIOS

FIGURES = {"scenario": "dense_water", "n_cells": 12544, "n_steps": 643, "run_wall_time": 3.1, "time_per_step": 4.8e-3,
           "pressure_solves_per_step": 2.24, "time_per_pressure_solve": 1.25e-3, "floor": 0.98e-3, "hot_floor": 0.49e-3,
           "factorization": 0.032, "n_factorizations": 14, "fipy_eq_solve_step": 0.049,
           "step_over_floor": 4.9, "fipy_step_over_porefluid_step": 10.2,
           "peak_memory_bytes": 305 * 2 ** 20, "linear_solver": "qdldl", "run_factorization_time": 0.238,
           "run_solve_time": 1.61,
           "fast_solve_times": {"QDLDL, L D L^T": {"between_steps": 2.3e-3, "hot_loop": 0.89e-3}},
           "n_exact_factorizations": 9, "n_low_rank_operators": 31, "n_ramp_factorizations": 4,
           "time_shares": {"solves": 0.41, "factorisations": 0.15, "closure": 0.12, "geometry": 0.08,
                           "the rest": 0.24}}


def test_benchmark_prints_every_figure(monkeypatch, capsys):
    seen = []

    def fake_measure(scenario, fipy_steps=3):
        seen.append(scenario)
        return FIGURES

    monkeypatch.setattr(benchmark, "measure", fake_measure)
    assert main(["benchmark", str(SCENARIOS / "dense_water.toml"), "--set", "numerics.cell_size=0.002"]) == 0
    printed = capsys.readouterr().out
    assert seen[0].numerics.cell_size == 0.002  # --set reaches the measured scene
    assert "benchmark of dense_water (12544 cells, 643 steps)" in printed
    for line in ("4.800 ms (2.24 pressure solves", "floor: one splu triangular solve           0.980 ms",
                 "32.000 ms (14 in the run)", "49.000 ms", "4.90", "10.20", "305.0 MiB",
                 "the run's direct solver: qdldl (numerics.linear_solver), 17.000 ms a factorisation, 0.24 s of "
                 "factorisations and 1.61 s of solves in the run",
                 "QDLDL, L D L^T: 2.300 ms a solve between the steps, 0.890 ms in a hot loop",
                 "the run's time is 41% solves, 15% factorisations, 12% closure, 8% geometry, 24% the rest; "
                 "9 of its 14 factorisations off the lattice (first contact, cavities), 4 for the start-up ramp's "
                 "shorter steps (the rest at its longest), 31 operators off the lattice solved as corrections of "
                 "lattice factors"):
        assert line in printed, line
    assert "py-pde: not installed (pip install py-pde to compare with it)" in printed


def test_benchmark_prints_py_pde_when_it_is_there(monkeypatch, capsys):
    peer = {"available": True, "version": "0.59.0", "shape": (136, 143), "stiffness": 1170.6,
            "implicit": "ConvergenceError: Implicit Euler step did not converge.", "explicit_substep_time": 1.65e-4,
            "substeps_per_step": 4682.6, "explicit_step_time": 0.7727}
    monkeypatch.setattr(benchmark, "measure",
                        lambda scenario, fipy_steps=3: dict(FIGURES, py_pde=peer, cpu_time_per_step=19.3e-3))
    assert main(["benchmark", str(SCENARIOS / "dense_water.toml"), "--set", "numerics.cell_size=0.002"]) == 0
    printed = capsys.readouterr().out
    assert ("py-pde 0.59.0 (uniform 136 x 143 grid, no sphere): implicit Euler at the run's step "
            "(D dt/h^2 = 1.17e+03): ConvergenceError") in printed
    assert "4683 steps of 0.165 ms for one of the run's, 773 ms (40 x porefluid's step)" in printed


def row(label, **values):
    base = dict(FIGURES, label=label, model_preset="default", cpu_time_per_step=6.0e-3, step_over_floor=6.12,
                solve_over_floor=0.64, coupling_iterations_per_step=2.44, run_factorization_time=0.5,
                step_over_fastest=11.5, deep_step_over_shallow_step=float("nan"), deep_steps=0,
                max_penetration_diameters=0.12, peak_factor_bytes=70 * 2 ** 20, fastest_solver="splu, symmetric",
                fastest_floor=0.5e-3)
    base.update(values)
    return base


def test_without_a_scenario_the_set_is_printed_side_by_side(monkeypatch, capsys):
    seen = {}
    suite = {"rows": [row("dense_water, default model"),
                      row("loose_water (sinks)", deep_steps=1729, deep_step_over_shallow_step=0.44,
                          max_penetration_diameters=1.67, fipy_step_over_porefluid_step=float("nan")),
                      row("dense_water, paper preset", model_preset="paper", peak_factor_bytes=float("nan"),
                          fipy_step_over_porefluid_step=16.15)],
             "growth": [{"cells_per_diameter": 24, "n_cells": 3690, "n_steps": 900, "cpu_time_per_step": 6.5e-3,
                         "floor": 0.2e-3, "step_over_floor": 30.5},
                        {"cells_per_diameter": 48, "n_cells": 8911, "n_steps": 950, "cpu_time_per_step": 6.1e-3,
                         "floor": 0.6e-3, "step_over_floor": 9.3}],
             "fit": {"step_exponent": 0.49, "floor_exponent": 1.25}, "cpu_count": 2, "load_average": 1.5}

    def fake_suite(folder, growth_cells=(), extra_sets=(), progress=None, **kwargs):
        seen.update(folder=folder, growth=growth_cells, sets=extra_sets)
        return suite

    def fake_sweep(path, extra_sets, n_scenes, workers):
        seen.update(sweep=(path, list(extra_sets), n_scenes, workers))
        return {"n_scenes": n_scenes, "workers": workers, "serial_time": 30.0, "parallel_time": 16.0,
                "speedup": 1.875, "load_average": 0.4, "side_by_side_slowdown": 1.04, "serial_loops_time": 27.0,
                "parallel_loops_time": 28.1, "serial_outside_loops": 3.0, "parallel_outside_loops": 1.95}

    def fake_whole_run(path, extra_sets=()):
        seen.update(whole=(path, list(extra_sets)))
        return {"total_time": 7.5, "time_loop": 6.25, "outside_loop": 1.25}

    monkeypatch.setattr(benchmark, "measure_suite", fake_suite)
    monkeypatch.setattr(benchmark, "sweep_speedup", fake_sweep)
    monkeypatch.setattr(benchmark, "whole_run_time", fake_whole_run)
    assert main(["benchmark", "--scenarios", str(SCENARIOS), "--growth", "24", "48"]) == 0
    printed = capsys.readouterr().out
    dense = str(SCENARIOS / "dense_water.toml")
    assert seen.pop("whole") == (dense, [])
    assert (f"a whole 'porefluid run {dense}': 7.50 s wall, its time loop 6.25 s, start-up, set-up and the file "
            f"1.25 s" in printed)
    assert seen.pop("sweep") == (dense, [f"numerics.cell_size={0.0252 / 96!r}"], 4, 2)
    assert seen == {"folder": str(SCENARIOS), "growth": (24, 48), "sets": []}
    assert ("'porefluid sweep' of 4 equal dense_water scenes at D/96, each pass a new interpreter: 30.0 s with "
            "-j 1, 16.0 s with -j 2: -j 2 is 1.88x -j 1" in printed)
    assert ("of which: the time loops took 1.04x as long side by side as one at a time; outside them (start-up, "
            "lock, set-ups, files, summary; with -j 2 also the workers' start-up and shut-down and their uneven "
            "shares) 3.0 s with -j 1, 1.9 s with -j 2" in printed)
    for words in ("dense_water, default model", "loose_water (sinks)", "dense_water, paper preset", "6.12",
                  "1729 steps deeper than D/2 (to 1.67 D), each 0.44 x a step above D/2",
                  "cached factors at most 70.0 MiB (qdldl, numerics.linear_solver)", "cells^0.49", "cells^1.25",
                  "D/24 3690 cells 6.50 ms (30.50 floors)"):
        assert words in printed, words
    assert printed.count("cached factors") == 2  # the paper's disc keeps no lattice of factors
    # FiPy beside the rows it ran with (the default model and issue 9's own scene), not the sinking bed's
    assert "FiPy eq.solve per step / porefluid step (dense_water, default model): 10.20" in printed
    assert "FiPy eq.solve per step / porefluid step (dense_water, paper preset): 16.15" in printed
    assert printed.count("FiPy eq.solve per step") == 2
    shares = "the run's time is 41% solves, 15% factorisations, 12% closure, 8% geometry, 24% the rest"
    assert printed.count(shares) == 3


def test_repeated_passes_end_with_issue_9s_targets_as_a_markdown_table(monkeypatch, capsys):
    """--repeat N measures the set N times and prints each target's smallest and largest value over the N, the
    design's floor beside a step's, and how many passes met it; the machine and the software head the table."""
    steps = iter([2.59, 3.17])
    calls = []

    def fake_suite(folder, growth_cells=(), extra_sets=(), progress=None, **kwargs):
        calls.append("suite")
        dense = row(benchmark.DENSE_DEFAULT, step_over_floor=next(steps), linear_algebra_over_floor=1.3,
                    essential_work_over_floor=1.9, fipy_step_over_porefluid_step=8.1)
        return {"rows": [dense], "growth": [], "fit": {"step_exponent": 1.2, "floor_exponent": 1.1},
                "cpu_count": 2, "load_average": 0.5 + 0.2 * len(calls)}

    monkeypatch.setattr(benchmark, "measure_suite", fake_suite)
    monkeypatch.setattr(benchmark, "whole_run_time",
                        lambda path, extra_sets=(): {"total_time": 6.0, "time_loop": 4.9, "outside_loop": 1.1})
    assert main(["benchmark", "--scenarios", str(SCENARIOS), "--sweep-scenes", "0", "--repeat", "2"]) == 0
    printed = capsys.readouterr().out
    assert calls == ["suite", "suite"] and "pass 1 of 2" in printed and "pass 2 of 2" in printed
    assert "issue 9's targets, 2 passes of 'porefluid benchmark' (" in printed
    assert "2 cores" in printed and "load average 0.70-0.90" in printed and "porefluid " in printed
    assert "| figure | measured | at this design's floor | target | met |" in printed
    assert f"| {benchmark.DENSE_DEFAULT}: step / floor | 2.59-3.17 | 1.90 | <= 1.5 | 0 of 2 |" in printed
    # FiPy's step (49 ms) over the floor (0.98 ms) over a step at the design's floor (1.9 floors)
    assert (f"| FiPy's eq.solve per step / porefluid's ({benchmark.DENSE_DEFAULT}) | 8.10x | 26.32x | >= 30x "
            f"| 0 of 2 |") in printed
    assert "| whole 'porefluid run scenarios/dense_water.toml', wall time | 6.00 s |  | <= 1.5 s | 0 of 2 |" in printed
    assert "| time per step against cells: fitted exponent | 1.20 |  | <= 1.2 | 2 of 2 |" in printed
    assert "sweep" not in printed.split("| figure |")[1]  # not timed: no row
    # and the shares line gives the same design floor
    assert "a step's solves and factorisations 1.30 floors, with the closure and the geometry 1.90" in printed


def test_a_repeat_count_below_one_or_beside_one_scene_is_refused(capsys):
    import pytest

    with pytest.raises(SystemExit) as stop:
        main(["benchmark", "--repeat", "0"])
    assert stop.value.code == 2
    assert "--repeat: '0' is not a whole number of passes, 1 or more" in capsys.readouterr().err
    # one scene's report is one pass: more is refused before anything runs
    assert main(["benchmark", str(SCENARIOS / "dense_water.toml"), "--repeat", "2"]) == 2
    assert "--repeat: 2 passes are for the set (no scenario)" in capsys.readouterr().err
