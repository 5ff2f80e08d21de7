"""Issue 10 at the command line: each bad input, output path and file conflict, reproduced and refused.

Every case is refused with exit status 2 and one line on stderr (no
traceback), before the simulation starts (``run_scenario`` is replaced by a
function that fails the test), and leaves no file behind.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

import porefluid.numerics
from porefluid.cli import main
from porefluid.results.files import is_complete_result, verify_result
from tests.paths import ROOT
from tests.reliability_helpers import DENSE, TINY, assert_one_line_error, run_cli

BASE_TEXT = DENSE.read_text(encoding="utf-8")


@pytest.fixture
def work(tmp_path, monkeypatch):
    """An empty working folder (the default output/ lands there); the inputs live beside it."""
    folder = tmp_path / "work"
    folder.mkdir()
    monkeypatch.chdir(folder)
    return folder


@pytest.fixture
def no_simulation(monkeypatch):
    """A refusal must come before the simulation: running one fails the test."""
    def refuse(*args, **kwargs):
        raise AssertionError("the simulation started before the input was refused")
    monkeypatch.setattr(porefluid.numerics, "run_scenario", refuse)


def files_under(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*"))


def scenario_file(folder: Path, name: str, text: str | bytes) -> Path:
    path = folder / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def inputs(tmp_path: Path) -> dict:
    """The bad inputs of issue 10 that are files: name -> path."""
    folder = tmp_path / "inputs"
    folder.mkdir(exist_ok=True)
    fifo = folder / "fifo.toml"
    if not fifo.exists():
        os.mkfifo(fifo)
    return {
        "absolute name": scenario_file(folder, "absolute.toml", BASE_TEXT.replace(
            'name = "dense_water"', f'name = "{(tmp_path / "escape" / "abs").as_posix()}"')),
        "empty name": scenario_file(folder, "empty.toml", BASE_TEXT.replace('name = "dense_water"', 'name = ""')),
        "NUL in name": scenario_file(folder, "nul.toml", BASE_TEXT.replace('name = "dense_water"', r'name = "a\u0000b"')),
        "300-character name": scenario_file(folder, "long.toml", BASE_TEXT.replace(
            'name = "dense_water"', f'name = "{"n" * 300}"')),
        # A top-level key must come before the first [table]; the [domain] table goes.
        "domain = 5": scenario_file(folder, "domain.toml", "domain = 5\n" + BASE_TEXT.replace(
            "[domain]\nradius = 0.09            # m: the container is 18 cm wide (Methods)\n"
            "depth = 0.095            # m: bed height h0 = 9-10 cm (Fig. 1)\n", "")),
        "binary file": scenario_file(folder, "binary.toml", bytes(range(256)) * 4),
        "latin-1 comment": scenario_file(folder, "latin1.toml", ("# d\u00e9j\u00e0 vu\n" + BASE_TEXT).encode("latin-1")),
        "FIFO": fifo,
        "/dev/zero": Path("/dev/zero"),
        "a folder": folder,
    }


#: Bad --set values of issue 10 (and their neighbours): (id, override, the key the error names).
BAD_OVERRIDES = [
    ("name through --set", "name=../../escape/viaset", "name"),
    ("NaN probe", "output.probes=[[nan,-0.02]]", "output.probes"),
    ("infinite probe", "output.probes=[[0.0,-inf]]", "output.probes"),
    ("--set grains=5", "grains=5", "grains"),
    ("time step 10 s", "numerics.time_step=10", "numerics.time_step"),
    ("10 km/s", "impactor.speed=10000", "impactor.speed"),
    ("two values in one --set", "impactor.speed=1\nimpactor.density=5", "impactor.speed"),
    ("key with a newline", "impactor.spe\ned=1", "impactor.spe\\ned"),
]


@pytest.mark.parametrize("case", ["absolute name", "empty name", "NUL in name", "300-character name", "domain = 5",
                                  "binary file", "latin-1 comment", "FIFO", "/dev/zero", "a folder"])
@pytest.mark.parametrize("verb", ["run", "info"])
def test_bad_scenario_files_are_one_line_exit_2(case, verb, tmp_path, work, no_simulation, capsys):
    path = inputs(tmp_path)[case]
    assert main([verb, str(path)]) == 2
    captured = capsys.readouterr()
    line = assert_one_line_error(captured.err, str(path))
    assert line.startswith("error: ")
    if case == "empty name":  # issue 10: it was reported as "-o output/.h5: must end in .h5"
        assert "name: = ''" in line and "-o output" not in line
    if case == "domain = 5":  # it was "domain: is not a known key"
        assert "domain: must be a [domain] table" in line
    assert files_under(work) == []
    assert not (tmp_path / "escape").exists()


@pytest.mark.parametrize("case, override, key", BAD_OVERRIDES, ids=[c[0] for c in BAD_OVERRIDES])
def test_bad_overrides_are_one_line_exit_2(case, override, key, tmp_path, work, no_simulation, capsys):
    assert main(["run", str(DENSE), *TINY, "--set", override]) == 2
    assert_one_line_error(capsys.readouterr().err, key)
    assert files_under(work) == []
    assert not (tmp_path / "escape").exists()


def test_a_non_utf8_sweep_file_and_a_sweep_named_like_a_path(tmp_path, work, capsys):
    latin = scenario_file(tmp_path, "latin.toml", f'# caf\u00e9\nbase = "{DENSE.as_posix()}"\n'.encode("latin-1"))
    assert main(["sweep", str(latin)]) == 2
    assert_one_line_error(capsys.readouterr().err, "not UTF-8")
    named = scenario_file(tmp_path, "named.toml", f'name = "../escape"\nbase = "{DENSE.as_posix()}"\n')
    assert main(["sweep", str(named)]) == 2
    assert_one_line_error(capsys.readouterr().err, "name")
    assert files_under(work) == [] and not (tmp_path / "escape").exists()


# --------------------------------------------------------------------------- output paths
def output_cases(tmp_path: Path) -> dict:
    (tmp_path / "a_file").write_text("not a folder\n")
    (tmp_path / "folder.h5").mkdir()
    return {
        "-o a folder": (str(tmp_path / "folder.h5"), "is a folder"),
        "-o under a regular file": (str(tmp_path / "a_file" / "x.h5"), "is a file, not a folder"),
        "-o with NUL": ("out\0put.h5", "NUL"),
        "-o of 300 characters": ("r" * 300 + ".h5", "bytes"),
        "-o without .h5": ("result.txt", "must end in .h5"),
        # /proc takes no new files, even from root (whom permission bits would not stop).
        "-o in an unwritable folder": ("/proc/porefluid-test/x.h5", "cannot be created"),
    }


@pytest.mark.parametrize("case", ["-o a folder", "-o under a regular file", "-o with NUL", "-o of 300 characters",
                                  "-o without .h5", "-o in an unwritable folder"])
def test_output_path_is_refused_before_the_run(case, tmp_path, work, no_simulation, capsys):
    if case.endswith("unwritable folder") and not Path("/proc/self").exists():
        pytest.skip("needs Linux's /proc")
    target, words = output_cases(tmp_path)[case]
    assert main(["run", str(DENSE), *TINY, "-o", target]) == 2
    assert_one_line_error(capsys.readouterr().err, words)
    assert files_under(work) == []


def test_sweep_output_at_a_file_is_refused_before_the_run(tmp_path, work, monkeypatch, capsys):
    import porefluid.cli.sweep

    monkeypatch.setattr(porefluid.cli.sweep, "run_sweep", lambda *a, **k: pytest.fail("the sweep started"))
    sweep = scenario_file(tmp_path, "s.toml", f'base = "{DENSE.as_posix()}"\n[vary]\n"impactor.speed" = [1.0]\n')
    target = tmp_path / "a_file"
    target.write_text("keep me\n")
    assert main(["sweep", str(sweep), "-o", str(target)]) == 2
    assert_one_line_error(capsys.readouterr().err, str(target), "is a file, not a folder")
    assert target.read_text() == "keep me\n"


# --------------------------------------------------------------------------- no file replaced unasked
def test_an_existing_result_is_replaced_only_with_overwrite(work, capsys):
    assert main(["run", str(DENSE), *TINY]) == 0
    result = work / "output" / "dense_water.h5"
    before = result.read_bytes()
    capsys.readouterr()

    assert main(["run", str(DENSE), *TINY]) == 2
    assert_one_line_error(capsys.readouterr().err, str(Path("output") / "dense_water.h5"), "already exists",
                          "--overwrite")
    assert result.read_bytes() == before

    assert main(["run", str(DENSE), *TINY, "--overwrite"]) == 0
    assert result.read_bytes() != before  # a new run: its wall time and creation time differ
    verify_result(result)
    # No temporary file left; beside the result, its ParaView sidecar (replaced with it).
    assert sorted(p.name for p in (work / "output").iterdir()) == ["dense_water.h5", "dense_water.xmf"]


def test_a_file_that_is_not_a_result_is_never_replaced(work, capsys):
    notes = work / "notes.h5"
    notes.write_text("my notes, not HDF5\n")
    for extra in ([], ["--overwrite"]):
        assert main(["run", str(DENSE), *TINY, "-o", str(notes), *extra]) == 2
        assert_one_line_error(capsys.readouterr().err, str(notes))
        assert notes.read_text() == "my notes, not HDF5\n"


def test_the_plot_beside_a_result_is_not_replaced_either(work, no_simulation, capsys):
    (work / "r.png").write_bytes(b"an image someone made")
    assert main(["run", str(DENSE), *TINY, "-o", "r.h5", "--plot"]) == 2
    assert_one_line_error(capsys.readouterr().err, "r.png", "already exists")
    assert (work / "r.png").read_bytes() == b"an image someone made"


def test_the_paraview_sidecar_beside_a_result_is_not_replaced_either(work, no_simulation, capsys):
    """The .xmf that run writes after the result (issue 11) is checked with the result, before the run."""
    (work / "r.xmf").write_text("<Xdmf>someone's own view</Xdmf>\n")
    assert main(["run", str(DENSE), *TINY, "-o", "r.h5"]) == 2
    assert_one_line_error(capsys.readouterr().err, "r.xmf", "already exists", "--overwrite")
    assert (work / "r.xmf").read_text() == "<Xdmf>someone's own view</Xdmf>\n"
    assert not (work / "r.h5").exists()


# --------------------------------------------------------------------------- plot, shape-factor
@pytest.fixture
def tiny_result(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tiny_result")
    path = folder / "tiny.h5"
    assert main(["run", str(DENSE), *TINY, "-o", str(path), "--set", "output.snapshots=0"]) == 0
    return path


def test_plot_of_missing_truncated_foreign_and_corrupt_files(tiny_result, tmp_path, capsys):
    data = tiny_result.read_bytes()
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(data[: len(data) // 2])
    foreign = tmp_path / "foreign.h5"
    foreign.write_text("hello\n")
    corrupt = tmp_path / "corrupt.h5"
    corrupt.write_bytes(data[:-4096] + b"\xff" * 4096)
    with h5py.File(tmp_path / "other.h5", "w") as f:  # HDF5, but not porefluid's
        f["x"] = 1
    for path, words in [(tmp_path / "missing.h5", "no such file"), (truncated, "truncated"),
                        (foreign, "not a readable HDF5"), (corrupt, ""), (tmp_path / "other.h5", "not a porefluid")]:
        assert main(["plot", str(path), "-o", str(tmp_path / "x.png")]) == 2, path
        assert_one_line_error(capsys.readouterr().err, str(path), words)
    assert not (tmp_path / "x.png").exists()


def test_plot_of_a_result_without_snapshots(tiny_result, tmp_path, capsys):
    assert main(["plot", str(tiny_result), "-o", str(tmp_path / "t.png")]) == 0
    assert (tmp_path / "t.png").stat().st_size > 10_000


@pytest.mark.parametrize("cells", ["0", "-4", "1", "100000"])
def test_shape_factor_cells_out_of_range(cells, capsys):
    assert main(["shape-factor", "--cells", cells]) == 2
    assert_one_line_error(capsys.readouterr().err, f"--cells {cells}", "[2, 256]")


def test_info_reports_where_darcy_holds(capsys):
    # The paper's law (alpha = 2.5): q = alpha |dphi| V = 0.112 m/s, Darcy holds.
    assert main(["info", str(DENSE), "--set", 'model.preset="paper"']) == 0
    printed = capsys.readouterr().out
    rows = {line.split("  ")[1].strip(): line.split()[-1] for line in printed.splitlines()[1:] if "  " in line.strip()}
    assert rows["particle Reynolds Re_p = rho_f q d / eta"] == "18.98"
    assert rows["Forchheimer (1.75/150) Re_p / phi0"] == "0.3665"
    assert "warning" not in printed
    # The default model (alpha = 4.76): the estimate q = 0.21 m/s keeps the Forchheimer number below 1;
    # alpha = 7.4 (before the failure-zone kernel) put it just above.
    assert main(["info", str(DENSE)]) == 0
    printed = capsys.readouterr().out
    assert "36.13" in printed and "0.6979" in printed and "Darcy's law fails" not in printed
    assert main(["info", str(DENSE), "--set", "model.dilatancy_constant=7.4"]) == 0
    printed = capsys.readouterr().out
    assert "56.17" in printed and "1.085  (> 1: Darcy's law fails)" in printed
    assert main(["info", str(DENSE), "--set", "impactor.speed=50"]) == 0
    assert "warning: Darcy's law fails" in capsys.readouterr().out


# --------------------------------------------------------------------------- pipes, tracebacks
def test_a_closed_pipe_ends_quietly(tmp_path):
    """``porefluid sweep --dry-run | head -1``: the reader goes away; no BrokenPipeError traceback."""
    sweep = scenario_file(tmp_path, "s.toml", f'base = "{DENSE.as_posix()}"\n[vary]\n"impactor.speed" = [1.0, 2.0]\n')
    process = subprocess.Popen([sys.executable, "-m", "porefluid", "sweep", str(sweep), "--dry-run"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path,
                               env=dict(os.environ, PYTHONPATH=str(ROOT), FIPY_SOLVERS="scipy"))
    process.stdout.close()  # before the child writes: its first write meets a closed pipe
    stderr = process.stderr.read().decode()
    assert process.wait(timeout=60) == 1
    assert stderr == ""


def test_tracebacks_only_when_asked(tmp_path, monkeypatch, capsys):
    missing = str(tmp_path / "missing.h5")
    assert main(["plot", missing]) == 2
    assert "Traceback" not in capsys.readouterr().err
    for argv, environment in ((["--debug", "plot", missing], None), (["plot", missing, "--debug"], None),
                              (["plot", missing], "1")):
        if environment:
            monkeypatch.setenv("POREFLUID_DEBUG", environment)
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "Traceback" in err and err.strip().splitlines()[-1] == f"error: {missing}: no such file"


def test_an_internal_error_is_one_line_exit_1(monkeypatch, capsys):
    cli_main = sys.modules["porefluid.cli.main"]  # (porefluid.cli.main is also the function)

    def broken(args):
        raise RuntimeError("a bug")
    monkeypatch.setattr(cli_main, "_cmd_keys", broken)
    assert main(["keys"]) == 1
    line = assert_one_line_error(capsys.readouterr().err, "internal error: RuntimeError: a bug", "--debug")
    assert line.startswith("error: ")


@pytest.mark.slow
def test_the_real_command_line_refuses_without_traceback(tmp_path):
    """One of each, through a real process (exit status and stderr as a shell sees them)."""
    (tmp_path / "bad.toml").write_bytes(b"name = \"x\xe9\"\n")
    for args, code, words in [(["run", "bad.toml"], 2, "not UTF-8"),
                              (["run", str(DENSE), "--set", "name=../escape"], 2, "name"),
                              (["run", str(DENSE), "-o", str(tmp_path / "bad.toml" / "x.h5")], 2, "not a folder")]:
        result = run_cli(*args, cwd=tmp_path)
        assert result.returncode == code, result.stderr
        assert_one_line_error(result.stderr, words)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]
    assert not is_complete_result(tmp_path / "bad.toml")
