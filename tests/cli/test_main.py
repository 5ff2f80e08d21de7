"""The command line as a user meets it: runs, summaries, exit codes, no stray files."""

import subprocess
import sys

import h5py
import pytest

from porefluid.cli import main
from tests.paths import ROOT

SHIPPED = sorted((ROOT / "scenarios").glob("*.toml"))
SHORT = ["--set", "numerics.cell_size=0.001", "--set", "numerics.growth_factor=1.25",
         "--set", "output.snapshots=2"]


@pytest.mark.parametrize("scenario", SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_scenario_runs_and_writes_a_result(scenario, tmp_path, capsys):
    out = tmp_path / f"{scenario.stem}.h5"
    code = main(["run", str(scenario), "-o", str(out), "--set", "output.end_time=0.0004", *SHORT])
    printed = capsys.readouterr().out
    assert code == 0
    for word in ("C", "regime", "max penetration", "max deceleration", "stop time", "peak pore pressure",
                 "steps", "wall time", *(["probe r = "] if "probes" in scenario.read_text() else [])):
        assert word in printed
    with h5py.File(out, "r") as f:
        assert f.attrs["name"] == scenario.stem
        assert f["time"].shape[0] == f.attrs["n_steps"] + 1


def run_cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "porefluid", *args], cwd=cwd, capture_output=True, text=True)


@pytest.mark.parametrize("override, key", [
    ("grains.packing_fraction=0.9", "grains.packing_fraction"),
    ("fluid.viscosity=-1", "fluid.viscosity"),
    ("impactor.diameter=25.2", "impactor.diameter"),
    ("numerics.unknown=1", "numerics.unknown"),
])
def test_bad_input_is_one_line_exit_2_and_no_output(override, key, tmp_path):
    scenario = ROOT / "scenarios" / "dense_water.toml"
    result = run_cli("run", str(scenario), "--set", override, cwd=tmp_path)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr
    assert str(scenario) in lines[0] and key in lines[0]
    assert list(tmp_path.iterdir()) == []  # no output/ folder, no partial file


def test_bad_file_contents_name_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "scenarios" / "dense_water.toml").read_text().replace(
        "packing_fraction = 0.604", "packing_fraction = 1.5"))
    result = run_cli("info", str(bad), cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.startswith(f"error: {bad}: grains.packing_fraction: = 1.5 is out of range")


def test_info_prints_the_dimensionless_numbers(capsys):
    assert main(["info", str(ROOT / "scenarios" / "dense_water.toml")]) == 0
    printed = capsys.readouterr().out
    for label in ("C = tau_d / tau_i", "lambda dphi", "t_m", "reduced model: gamma_max", "P_f / P_grav",
                  "predicted regime", "solid-like"):
        assert label in printed


def test_info_prints_the_contact_law_constants(capsys):
    # A(beta) with tan beta = tan 25 deg + alpha dphi (dphi = 0.019): 16.64 at the default alpha = 4.76, 15.51 at 4.
    assert main(["info", str(ROOT / "scenarios" / "dense_water.toml")]) == 0
    rows = capsys.readouterr().out
    assert "dilatancy constant alpha" in rows and "16.64" in rows and "10.66" in rows
    assert main(["info", str(ROOT / "scenarios" / "dense_water.toml"), "--set", "model.dilatancy_constant=4"]) == 0
    assert "15.51" in capsys.readouterr().out


def test_shape_factor_command_prints_the_normalisation(capsys):
    assert main(["shape-factor", "--cells", "8", "16"]) == 0
    printed = capsys.readouterr().out
    assert "hemisphere (extent 1 a): reference (continuum) N = 5.7343" in printed
    assert "gaussian (extent 1 a): reference (continuum) N = 7.0010" in printed
    assert main(["shape-factor", "--cells", "8", "--extent", "2.0802"]) == 0
    printed = capsys.readouterr().out
    assert "hemisphere (extent 2.0802 a): reference (continuum) N = 2.3460" in printed
    assert "gaussian (extent 2.0802 a): reference (continuum) N = not tabulated" in printed
    assert main(["shape-factor", "--extent", "0.1"]) == 2
    # The default preset's half spheroid: its tabulated N, and at 8 cells a value below it (first order, from below).
    assert main(["shape-factor", "--cells", "8", "--extent", "2.0802", "--lateral-extent", "6.0439"]) == 0
    printed = capsys.readouterr().out
    assert "half_spheroid (extent 2.0802 a, 6.0439 a wide): reference (continuum) N = 1.5276" in printed
    coarse = float(printed.split("half_spheroid")[1].split("N = ")[2].split()[0])
    assert 1.2 < coarse < 1.5276
    assert main(["shape-factor", "--extent", "2.0802", "--lateral-extent", "30"]) == 2
    assert "--lateral-extent 30.0: the half spheroid's top radius in contact radii must be in [0.5, 20]" in \
        capsys.readouterr().err


def test_plot_writes_a_png(tmp_path, capsys):
    out = tmp_path / "d.h5"
    assert main(["run", str(ROOT / "scenarios" / "dense_water.toml"), "-o", str(out),
                 "--set", "output.end_time=0.0003", *SHORT, "--plot"]) == 0
    assert out.with_suffix(".png").stat().st_size > 10_000
    assert main(["plot", str(out), str(out), "-o", str(tmp_path / "t.png")]) == 0
    assert (tmp_path / "t.png").exists()


def test_wrong_output_suffix_is_a_usage_error(tmp_path):
    result = run_cli("run", str(ROOT / "scenarios" / "dense_water.toml"), "-o", "x.txt", cwd=tmp_path)
    assert result.returncode == 2 and "must end in .h5" in result.stderr


def test_run_writes_a_paraview_sidecar_and_export_writes_more(tmp_path, capsys):
    from tests.results.test_files import VERSION_1_FILE
    from tests.results.test_xdmf import check_sidecar

    out = tmp_path / "d.h5"
    assert main(["run", str(ROOT / "scenarios" / "dense_water.toml"), "-o", str(out),
                 "--set", "output.end_time=0.0003", *SHORT, "--quiet"]) == 0
    printed = capsys.readouterr()
    assert f"for ParaView: {out.with_suffix('.xmf')}" in printed.out
    assert printed.err == ""  # not a terminal: no bar
    check_sidecar(out.with_suffix(".xmf"), "fields/snapshot_time")
    old = tmp_path / "old.h5"
    old.write_bytes(VERSION_1_FILE.read_bytes())
    assert main(["export", str(old), "-o", str(tmp_path / "old_view.xmf")]) == 0
    assert (tmp_path / "old_view.xmf").exists()
    assert main(["export", str(tmp_path / "missing.h5")]) == 2


def test_a_missing_extra_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    from tests.studies.test_sweep import write_sweep

    monkeypatch.setitem(sys.modules, "distributed", None)  # as if dask[distributed] were not installed
    path = write_sweep(tmp_path, ROOT / "scenarios", '"impactor.speed" = [1.0]')
    assert main(["sweep", str(path), "-o", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'porefluid[dask]'" in err[0]


def test_benchmark_speaks_of_pressure_solves_and_the_floor(capsys):
    assert main(["benchmark", str(ROOT / "scenarios" / "dense_water.toml"), "--set", "numerics.cell_size=0.002",
                 "--set", "numerics.growth_factor=1.3", "--set", "output.end_time=0.0003"]) == 0
    printed = capsys.readouterr().out
    for words in ("pressure solves per step", "one pressure solve inside the run", "floor: one splu triangular solve",
                  "a step costs", "floors"):
        assert words in printed, words
    assert "triangular solves per step" not in printed


def test_a_linear_solver_that_is_not_installed_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "qdldl", None)  # as if porefluid[fast] were not installed
    out = tmp_path / "never.h5"
    assert main(["run", str(ROOT / "scenarios" / "dense_water.toml"), "-o", str(out),
                 "--set", "numerics.linear_solver='qdldl'"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "dense_water.toml: numerics.linear_solver:" in err[0] and "pip install 'porefluid[fast]'" in err[0]
    assert "allowed without it: 'auto', 'superlu'" in err[0]
    assert not out.exists()
