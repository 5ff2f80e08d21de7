"""Sweep files, scene naming, the process pool, skipping done scenes and resuming."""

import csv
import threading
from pathlib import Path

import numpy as np
import pytest

from porefluid.cli import main
from porefluid.results.files import is_complete_result, read_result
from porefluid.scenario import ScenarioError
from porefluid.studies import sweep as sweep_module
from porefluid.studies.sweep import load_sweep, run_sweep, scenario_digest

# A scene that runs in well under a second: few cells, 1 ms of constant-speed impact.
TINY = {
    "impactor.motion": "constant_speed",
    "numerics.cell_size": 0.0021,
    "domain.radius": 0.03,
    "domain.depth": 0.03,
    "output.end_time": 1.0e-3,
    "output.snapshots": 2,
    "output.probes": [],
}


def write_sweep(folder: Path, scenario_dir: Path, vary: str, extra: str = "", base: str = "dense_water.toml") -> Path:
    fixed = "\n".join(f'"{k}" = {v!r}'.replace("'", '"') for k, v in TINY.items())
    text = (f'name = "tiny"\nbase = "{(scenario_dir / base).as_posix()}"\n\n[set]\n{fixed}\n\n'
            f"[vary]\n{vary}\n{extra}")
    path = folder / "tiny.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_cartesian_product_names_and_overrides(tmp_path, scenario_dir):
    path = write_sweep(tmp_path, scenario_dir,
                       '"impactor.speed" = [1.0, 2.0]\n"grains.packing_fraction" = [0.59, 0.60, 0.61]')
    sweep = load_sweep(path, tmp_path / "out")
    assert len(sweep.scenes) == 6
    speeds = sorted({s.scenario.impactor.speed for s in sweep.scenes})
    packings = sorted({s.scenario.grains.packing_fraction for s in sweep.scenes})
    assert speeds == [1.0, 2.0] and packings == [0.59, 0.60, 0.61]
    assert all(s.scenario.impactor.motion == "constant_speed" for s in sweep.scenes)
    names = [s.name for s in sweep.scenes]
    assert len(set(names)) == 6
    # Stable: the same file gives the same names (and so the same result files).
    assert names == [s.name for s in load_sweep(path, tmp_path / "out").scenes]
    assert all(s.result_path.parent == tmp_path / "out" for s in sweep.scenes)
    assert sweep.varied_keys == ("impactor.speed", "grains.packing_fraction")


def test_scene_lists_and_command_line_overrides(tmp_path, scenario_dir):
    extra = ('\n[[scene]]\n"grains.packing_fraction" = 0.56\n'
             f'\n[[scene]]\nscenario = "{(scenario_dir / "loose_water.toml").as_posix()}"\n')
    path = write_sweep(tmp_path, scenario_dir, '"impactor.speed" = [1.0, 2.0]', extra)
    sweep = load_sweep(path, tmp_path, ["impactor.density=3000.0"])
    assert len(sweep.scenes) == 4  # two entries x two speeds
    assert {s.scenario.description.count("sweep overrides") for s in sweep.scenes} == {1}
    assert all(s.scenario.impactor.density == 3000.0 for s in sweep.scenes)
    loose = [s for s in sweep.scenes if s.label.startswith("loose_water")]
    assert len(loose) == 2 and all(s.scenario.grains.packing_fraction == 0.560 for s in loose)
    assert all(s.scenario.grains.packing_fraction == 0.56 for s in sweep.scenes if s not in loose)


def test_digest_follows_the_physics_not_the_name(scenario_dir):
    from porefluid.scenario import load_scenario

    base = load_scenario(scenario_dir / "dense_water.toml")
    assert scenario_digest(base) == scenario_digest(base.with_values(name="other", description="x"))
    assert scenario_digest(base) != scenario_digest(base.with_values(numerics={"cell_size": 0.001}))
    assert scenario_digest(base) != scenario_digest(base.with_values(impactor={"speed": 2.3500001}))


def test_bad_sweep_files_are_one_line_errors(tmp_path, scenario_dir):
    path = write_sweep(tmp_path, scenario_dir, '"impactor.speed" = [1.0, -2.0]')
    with pytest.raises(ScenarioError, match=r"tiny.toml.*impactor.speed.*out of range"):
        load_sweep(path)
    path.write_text("unknown_key = 1\n" + path.read_text())
    with pytest.raises(ScenarioError, match="unknown_key.*not a known sweep key"):
        load_sweep(path)
    empty = tmp_path / "empty.toml"
    empty.write_text('name = "x"\n')
    with pytest.raises(ScenarioError, match="base.*required"):
        load_sweep(empty)
    assert main(["sweep", str(empty)]) == 2


@pytest.mark.slow
def test_skip_and_resume_with_the_pool(tmp_path, scenario_dir):
    path = write_sweep(tmp_path, scenario_dir, '"impactor.speed" = [1.0, 2.0, 3.0]')
    sweep = load_sweep(path, tmp_path / "out")
    first = run_sweep(sweep, max_workers=2)
    assert [o.status for o in first] == ["done"] * 3
    assert all(is_complete_result(s.result_path) for s in sweep.scenes)
    stamps = [s.result_path.stat().st_mtime_ns for s in sweep.scenes]

    second = run_sweep(sweep, max_workers=2)
    assert [o.status for o in second] == ["skipped"] * 3
    assert [s.result_path.stat().st_mtime_ns for s in sweep.scenes] == stamps

    # An interrupted sweep leaves some results missing: only those run again.
    sweep.scenes[1].result_path.unlink()
    third = run_sweep(sweep, max_workers=2)
    assert [o.status for o in third] == ["skipped", "done", "skipped"]
    assert [sweep.scenes[k].result_path.stat().st_mtime_ns for k in (0, 2)] == [stamps[0], stamps[2]]

    # The results are those of the scenes: the stored speed is the swept one.
    for scene in sweep.scenes:
        stored = read_result(scene.result_path)
        np.testing.assert_allclose(stored["impactor/velocity"], scene.scenario.impactor.speed, rtol=0, atol=0)

    with open(sweep.summary_path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["status"] for r in rows] == ["skipped", "done", "skipped"]
    assert [float(r["impactor.speed"]) for r in rows] == [1.0, 2.0, 3.0]
    assert all(float(r["C"]) > 0 and float(r["peak_pressure"]) < 0 for r in rows)  # dense: suction


def test_a_cancelled_scene_writes_nothing_and_is_rerun(tmp_path, scenario_dir, monkeypatch):
    path = write_sweep(tmp_path, scenario_dir, '"impactor.speed" = [1.0]')
    scene = load_sweep(path, tmp_path / "out").scenes[0]
    event = threading.Event()
    event.set()  # what the parent does on Ctrl-C
    monkeypatch.setattr(sweep_module, "_cancel_event", event)
    status, error, _ = sweep_module._run_one(scene)
    assert status == "cancelled" and "interrupted" in error
    assert not scene.result_path.exists()
    assert list((tmp_path / "out").glob("*.partial")) == []
    monkeypatch.setattr(sweep_module, "_cancel_event", None)
    assert [o.status for o in run_sweep(load_sweep(path, tmp_path / "out"), max_workers=1)] == ["done"]


def test_a_failing_scene_is_reported_and_the_others_run(tmp_path, scenario_dir):
    # A vapour pressure just below the ambient one: the dense bed's suction
    # cavitates at once, and cavitation = "error" makes that run fail.
    extra = ('\n[[scene]]\n"model.cavitation" = "error"\n"fluid.vapour_pressure" = 101000.0\n'
             '\n[[scene]]\n"model.cavitation" = "clip"\n')
    path = write_sweep(tmp_path, scenario_dir, '"impactor.motion" = ["coupled"]', extra)
    sweep = load_sweep(path, tmp_path / "out")
    outcomes = run_sweep(sweep, max_workers=1)
    assert [o.status for o in outcomes] == ["failed", "done"]
    assert "PhysicalBoundsError" in outcomes[0].error and "vapour pressure" in outcomes[0].error
    assert not outcomes[0].scene.result_path.exists()
    with open(sweep.summary_path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["status"] for r in rows] == ["failed", "done"]
    assert "vapour pressure" in rows[0]["error"] and rows[0]["C"] == ""
    assert main(["sweep", str(path), "-o", str(tmp_path / "out")]) == 1  # a failed scene: exit 1


def test_command_line_dry_run_and_run(tmp_path, scenario_dir, capsys):
    path = write_sweep(tmp_path, scenario_dir, '"impactor.speed" = [1.0, 2.0]')
    out = tmp_path / "cli"
    assert main(["sweep", str(path), "-o", str(out), "--dry-run"]) == 0
    assert capsys.readouterr().out.count("to run") == 2
    assert main(["sweep", str(path), "-o", str(out), "-j", "1"]) == 0
    assert "2 run, 0 skipped" in capsys.readouterr().out
    assert main(["sweep", str(path), "-o", str(out)]) == 0
    assert "0 run, 2 skipped" in capsys.readouterr().out


@pytest.mark.slow
def test_ctrl_c_keeps_finished_results_and_the_rerun_resumes(tmp_path, scenario_dir):
    """A real SIGINT to the whole process group, as a terminal's Ctrl-C sends it."""
    from tests.processes import interrupt_when

    path = tmp_path / "ctrl_c.toml"
    out = tmp_path / "out"
    # Two quick scenes, then two slow ones (the paper's law, 3 mm then 0.4 mm cells): with two workers
    # the first result appears while the slow ones still run, whatever the machine's load.
    path.write_text(
        f'base = "{(scenario_dir / "dense_water.toml").as_posix()}"\noutput = "{out.as_posix()}"\n'
        '[set]\n"model.preset" = "paper"\n'
        '[vary]\n"numerics.cell_size" = [0.003, 0.0029, 0.0004, 0.00039]\n', encoding="utf-8")
    code, text = interrupt_when(["sweep", str(path), "-j", "2"], lambda: bool(list(out.glob("*.h5"))), wait=120)
    assert code == 130, text
    assert "run the same command to resume" in text
    finished = sorted(out.glob("*.h5"))
    assert 1 <= len(finished) < 4, text
    assert all(is_complete_result(f) for f in finished)
    assert list(out.glob("*.partial")) == []
    # The rerun runs only what is missing.
    outcomes = run_sweep(load_sweep(path), max_workers=2)
    assert sum(o.status == "skipped" for o in outcomes) == len(finished)
    assert sum(o.status == "done" for o in outcomes) == 4 - len(finished)
