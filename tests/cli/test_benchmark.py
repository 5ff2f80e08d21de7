"""``porefluid benchmark``: the printed report is the measurement's (monkeypatched, so it stays fast)."""

from porefluid.cli import main
from porefluid.studies import benchmark
from tests.paths import SCENARIOS

FIGURES = {"scenario": "dense_water", "n_cells": 12544, "n_steps": 643, "run_wall_time": 3.1, "time_per_step": 4.8e-3,
           "pressure_solves_per_step": 2.24, "time_per_pressure_solve": 1.25e-3, "floor": 0.98e-3,
           "factorization": 0.032, "n_factorizations": 14, "fipy_eq_solve_step": 0.049,
           "step_over_floor": 4.9, "fipy_step_over_porefluid_step": 10.2,
           "peak_memory_bytes": 305 * 2 ** 20}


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
                 "32.000 ms (14 in the run)", "49.000 ms", "4.90", "10.20", "305.0 MiB"):
        assert line in printed, line
