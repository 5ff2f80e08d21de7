"""``porefluid compare``: scenes run or read, one figure and one table."""

import csv

import numpy as np
import pytest

from porefluid.cli import main
from porefluid.results.files import read_result
from porefluid.studies.compare import comparison_rows

# Coarse numerics: the whole dense and loose scenes, a few seconds each.
COARSE = ["numerics.cell_size=0.0021", "output.snapshots=3"]


def _set(values):
    return [item for value in values for item in ("--set", value)]


@pytest.mark.slow
def test_compare_runs_scenarios_and_reads_results(tmp_path, scenario_dir, capsys):
    out = tmp_path / "cmp"
    args = ["compare", str(scenario_dir / "dense_water.toml"), str(scenario_dir / "loose_water.toml"),
            "-o", str(out), "--name", "fig1"] + _set(COARSE + ["output.end_time=0.006"])
    assert main(args) == 0
    text = capsys.readouterr().out
    assert (out / "fig1.png").stat().st_size > 10_000
    with open(out / "fig1.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["scene"] for r in rows] == ["dense_water", "loose_water"]
    assert list(rows[0])[:9] == ["scene", "C", "predicted_regime", "P_f_over_P_grav", "max_penetration_m",
                                 "max_deceleration_m_s2", "stop_time_s", "peak_pressure_Pa", "simulated_motion"]
    dense, loose = rows
    assert dense["predicted_regime"] == "solid-like" and loose["predicted_regime"] == "fluid-like"
    # The paper's Fig. 1: dense stops at ~150 g with suction, loose keeps sinking with a pressure rise.
    assert 80 * 9.81 < float(dense["max_deceleration_m_s2"]) < 250 * 9.81
    # (The loose bed's largest |P| in these 6 ms is a suction near the surface, where the grains carry
    # almost nothing and dilate at high viscous number; below, the compaction pressure rises.)
    assert float(dense["peak_pressure_Pa"]) < 0
    assert dense["simulated_motion"] == "stopped" and loose["stop_time_s"] == "nan"
    assert "dense_water" in text and "solid-like" in text and "figure:" in text

    # The CSV holds the result files' own numbers.
    results = [read_result(f) for f in (r["file"] for r in rows)]
    np.testing.assert_allclose([float(r["max_penetration_m"]) for r in rows],
                               [s.summary["max_penetration"] for s in results], rtol=1e-5)
    assert comparison_rows(results)[1]["motion"] == loose["simulated_motion"]
    assert results[1].summary["max_pressure"] > 0 > results[0].summary["min_pressure"]

    # Existing results and an already-run scenario: nothing is run again.
    again = ["compare", rows[0]["file"], str(scenario_dir / "loose_water.toml"), "-o", str(out),
             "--name", "again"] + _set(COARSE + ["output.end_time=0.006"])
    assert main(again) == 0
    assert "0 run, 1 skipped" in capsys.readouterr().out
    assert (out / "again.png").exists() and (out / "again.csv").exists()


def test_compare_bad_inputs_exit_2(tmp_path, scenario_dir, capsys):
    assert main(["compare", str(tmp_path / "missing.toml")]) == 2
    (tmp_path / "x.txt").write_text("")
    assert main(["compare", str(tmp_path / "x.txt")]) == 2
    assert main(["compare", str(scenario_dir / "dense_water.toml"), "-o", str(tmp_path),
                 "--set", "grains.packing_fraction=0.9"]) == 2
    err = capsys.readouterr().err
    assert "grains.packing_fraction" in err and "Traceback" not in err
    assert not list(tmp_path.glob("*.h5"))


def test_shipped_comparison_files_load(scenario_dir):
    from porefluid.studies.sweep import is_sweep_file, load_sweep

    expected = {"compare_fig1.toml": ["dense_water", "loose_water"],
                "compare_glass170.toml": ["glass170_air", "glass170_air_low_pressure", "glass170_water"],
                "compare_powder50.toml": ["powder50_air", "powder50_air_vacuum",
                                          "powder50_air_vacuum packing_evolution=false"]}
    for name, labels in expected.items():
        path = scenario_dir / "sweeps" / name
        assert is_sweep_file(path)
        sweep = load_sweep(path)
        assert [s.label for s in sweep.scenes] == labels
        assert str(sweep.output_dir).startswith("output/compare/")
    glass = load_sweep(scenario_dir / "sweeps" / "compare_glass170.toml").scenes
    # The same beads and impact; only the fluid differs.
    for attribute in ("diameter", "packing_fraction", "critical_packing_fraction"):
        assert len({getattr(s.scenario.grains, attribute) for s in glass}) == 1
    assert len({(s.scenario.impactor.diameter, s.scenario.impactor.speed) for s in glass}) == 1
    assert [s.scenario.fluid.is_gas for s in glass] == [True, True, False]
