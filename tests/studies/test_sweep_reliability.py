"""Issue 10, sweeps: corrupt results rerun, one sweep per folder, workers that die with the sweep or alone.

The long scenes here are cheap per step (a coarse grid, prescribed speed) and
long in steps (a 2 us step), so that a kill can land in the middle of a run.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import pytest

from porefluid.cli import main
from porefluid.results.files import is_complete_result
from porefluid.studies.sweep import SweepLockedError, load_sweep, run_sweep, scene_table, sweep_lock
from tests.paths import ROOT
from tests.reliability_helpers import (DENSE, alive, assert_one_line_error, cpu_seconds, process_state,
                                      sweep_workers)

QUICK = {"impactor.motion": "constant_speed", "numerics.cell_size": 0.0021, "domain.radius": 0.03,
         "domain.depth": 0.03, "output.end_time": 1.0e-3, "output.snapshots": 2, "output.probes": []}


def sweep_file(folder: Path, speeds, seconds_per_scene: float = 0.0, name: str = "s") -> Path:
    """A sweep of the dense scene at prescribed speeds; ``seconds_per_scene`` > 0 makes each scene last about that."""
    values = dict(QUICK)
    if seconds_per_scene:
        # ~0.2 ms a step of 2 us on this grid (measured): end time = steps x 2 us.
        values.update({"numerics.time_step": 2.0e-6, "output.end_time": 2.0e-6 * seconds_per_scene / 2.0e-4})
    fixed = "\n".join(f'"{k}" = {str(v).lower() if isinstance(v, bool) else v!r}'.replace("'", '"')
                      for k, v in values.items())
    path = folder / f"{name}.toml"
    path.write_text(f'name = "{name}"\nbase = "{DENSE.as_posix()}"\noutput = "{(folder / "out").as_posix()}"\n'
                    f'[set]\n{fixed}\n[vary]\n"impactor.speed" = {list(speeds)!r}\n', encoding="utf-8")
    return path


def run_cli_background(*args, cwd) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "porefluid", *map(str, args)], cwd=cwd, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=dict(os.environ, PYTHONPATH=str(ROOT), FIPY_SOLVERS="scipy"))


def wait_for(condition, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    pytest.fail(f"timed out waiting for {what}")


# --------------------------------------------------------------------------- corrupt results
def test_corrupt_results_are_reported_and_run_again(tmp_path, capsys):
    path = sweep_file(tmp_path, [1.0, 2.0, 3.0])
    sweep = load_sweep(path)
    assert [o.status for o in run_sweep(sweep, max_workers=1)] == ["done"] * 3
    first, second, third = (scene.result_path for scene in sweep.scenes)
    data = bytearray(first.read_bytes())
    data[-4096:] = b"\xff" * 4096                           # issue 10: the tail overwritten
    first.write_bytes(bytes(data))
    data = bytearray(second.read_bytes())
    n = len(data)
    data[n // 4: n // 2] = bytes(n // 2 - n // 4)           # issue 10: the middle quarter zeroed
    second.write_bytes(bytes(data))
    assert not is_complete_result(first) and not is_complete_result(second)

    # The table of a folder with damaged files is written, not crashed on (it raised RuntimeError).
    rows = scene_table(sweep)
    assert [bool(r["error"]) for r in rows] == [True, True, False]

    assert main(["sweep", str(path), "-j", "1"]) == 0
    printed = capsys.readouterr().out
    assert "2 run, 1 skipped" in printed and printed.count("it replaces a result that") == 2
    assert all(is_complete_result(scene.result_path) for scene in sweep.scenes)
    with open(sweep.summary_path, newline="") as handle:
        assert [r["status"] for r in csv.DictReader(handle)] == ["done", "done", "skipped"]
    assert main(["sweep", str(path), "--dry-run"]) == 0
    assert capsys.readouterr().out.count("complete") == 3


# --------------------------------------------------------------------------- one sweep per folder
def test_a_locked_folder_is_refused_or_waited_for(tmp_path, capsys):
    path = sweep_file(tmp_path, [1.0])
    sweep = load_sweep(path)
    sweep.output_dir.mkdir()
    with sweep_lock(sweep.output_dir):
        with pytest.raises(SweepLockedError, match=f"pid {os.getpid()}"):
            run_sweep(sweep, max_workers=1)
        assert main(["sweep", str(path), "-j", "1"]) == 1
        assert_one_line_error(capsys.readouterr().err, "another sweep is running into this folder")
        assert not is_complete_result(sweep.scenes[0].result_path)

        waited = []
        thread = threading.Thread(target=lambda: waited.append(run_sweep(sweep, max_workers=1, wait=True)))
        thread.start()
        time.sleep(0.5)
        assert thread.is_alive() and not waited  # blocked on the lock
    thread.join(timeout=60)
    assert [o.status for o in waited[0]] == ["done"]


@pytest.mark.slow
def test_two_real_sweeps_into_one_folder_run_each_scene_once(tmp_path):
    """Issue 10: two identical sweeps both ran every scene.  Now the second refuses, or waits and skips."""
    path = sweep_file(tmp_path, [1.0, 2.0], seconds_per_scene=1.5)
    lock = tmp_path / "out" / ".porefluid-sweep.lock"
    first = run_cli_background("sweep", path, "-j", "1", cwd=tmp_path)
    wait_for(lambda: lock.exists() and lock.read_text().startswith("pid"), 60, "the first sweep's lock")
    refused = run_cli_background("sweep", path, "-j", "1", cwd=tmp_path)
    waiting = run_cli_background("sweep", path, "-j", "1", "--wait", cwd=tmp_path)
    out_refused, err_refused = refused.communicate(timeout=120)
    assert refused.returncode == 1, err_refused
    assert_one_line_error(err_refused, "another sweep is running into this folder", f"pid {first.pid}")
    out_first, err_first = first.communicate(timeout=120)
    out_waiting, err_waiting = waiting.communicate(timeout=120)
    assert first.returncode == 0 and waiting.returncode == 0, (err_first, err_waiting)
    assert "2 run, 0 skipped" in out_first
    assert "0 run, 2 skipped" in out_waiting and "waiting for it to finish" in err_waiting


# --------------------------------------------------------------------------- workers die with the sweep
def test_the_workers_are_spawned_where_a_fork_is_not_safe(monkeypatch):
    """macOS (a fork of a process with system frameworks loaded) and Windows (no fork): spawned interpreters."""
    from porefluid.studies import sweep as sweep_module

    for platform in ("darwin", "win32"):
        # (the module's own view of sys, not the interpreter's sys.platform, which everything else reads)
        monkeypatch.setattr(sweep_module, "sys", types.SimpleNamespace(platform=platform))
        assert sweep_module.worker_context().get_start_method() == "spawn"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the fork server and /proc are Linux's here")
def test_the_workers_come_from_a_fork_server_and_see_a_dead_sweep_as_dead():
    from porefluid.results.files import process_alive
    from porefluid.studies import sweep as sweep_module

    assert sweep_module.worker_context().get_start_method() == "forkserver"
    assert process_alive(os.getpid())
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        assert process_alive(child.pid)
        child.kill()
        # Killed and not reaped: a zombie, which still owns its number (os.kill(pid, 0) succeeds on it), as a
        # killed sweep does until its shell reaps it; its workers must not wait for that.
        wait_for(lambda: process_state(child.pid) == "Z", 10, "the child to be a zombie")
        assert not process_alive(child.pid)
    finally:
        child.kill()
        child.wait()
    assert not process_alive(child.pid)


@pytest.mark.slow
def test_killing_the_sweep_kills_its_workers(tmp_path):
    path = sweep_file(tmp_path, [1.0, 2.0], seconds_per_scene=20.0)
    parent = run_cli_background("sweep", path, "-j", "2", cwd=tmp_path)
    workers = wait_for(lambda: len(sweep_workers(parent.pid)) == 2 and sweep_workers(parent.pid), 60,
                       "two workers")
    time.sleep(1.0)  # into their scenes
    parent.send_signal(signal.SIGKILL)
    parent.wait(timeout=30)
    killed_at = time.monotonic()
    wait_for(lambda: not any(alive(pid) for pid in workers), 10, "the workers to die with their parent")
    assert time.monotonic() - killed_at < 5.0  # issue 10: alive 42 s later
    # The folder is not left locked, and a sweep into it starts at once.
    with sweep_lock(tmp_path / "out"):
        pass


@pytest.mark.slow
def test_a_worker_that_dies_loses_no_scene_and_a_second_death_fails_only_its_scene(tmp_path):
    path = sweep_file(tmp_path, [1.0, 2.0], seconds_per_scene=2.5)
    sweep = load_sweep(path)
    killed: list[int] = []

    def inside_scenes(count: int, exclude: set[int]) -> list[int]:
        # A spawned worker spends about 1 s of CPU on its imports, a fork server's none; past 1.8 s it is
        # inside a scene either way.
        pids = [p for p in sweep_workers(os.getpid()) if p not in exclude]
        return pids if len(pids) >= count and all(cpu_seconds(p) > 1.8 for p in pids) else []

    def kill_two_workers():
        # First one worker of the first pool once both run a scene; then the worker of the
        # first scene run again alone.
        first = wait_for(lambda: inside_scenes(2, set()), 120, "two workers inside their scenes")
        killed.append(first[0])
        os.kill(first[0], signal.SIGKILL)
        second = wait_for(lambda: inside_scenes(1, set(first)), 120, "the worker of the rerun")
        killed.append(second[0])
        os.kill(second[0], signal.SIGKILL)

    killer = threading.Thread(target=kill_two_workers, daemon=True)
    killer.start()
    outcomes = run_sweep(sweep, max_workers=2)
    killer.join(timeout=10)
    assert len(killed) == 2
    statuses = sorted((o.status, o.error or o.note) for o in outcomes)
    # Both scenes were running when the first worker died: each ran again alone; the first of those
    # was killed too (its second death: failed), the other finished.
    assert statuses == [("done", "run again: its first worker died"),
                        ("failed", "its worker process died twice while running it (killed by a signal, "
                                   "or out of memory)")], statuses
    done = [o.scene for o in outcomes if o.status == "done"]
    assert is_complete_result(done[0].result_path)
    assert list(sweep.output_dir.glob(".*.partial")) == []
