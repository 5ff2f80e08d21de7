"""Sweeps on a Dask distributed cluster: the same results, retried when a worker dies (extra ``[dask]``)."""

import csv
import os
import signal
import threading

import pytest

distributed = pytest.importorskip("distributed")

from porefluid.results.files import is_complete_result, read_result  # noqa: E402
from porefluid.studies.executors import DaskExecutor  # noqa: E402
from porefluid.studies.sweep import load_sweep, run_sweep  # noqa: E402
from tests.studies.test_sweep import write_sweep  # noqa: E402

# Tiny scenes that still take ~2 s each (8000 short steps), so that one is
# surely running when its worker is killed.
SLOW_ENOUGH = {"numerics.time_step": 2.5e-7, "output.end_time": 2.0e-3}
SPEEDS = [1.0, 1.5, 2.0, 2.5]


@pytest.fixture(scope="module")
def cluster():
    """A real cluster: in-process scheduler, two single-threaded worker processes under nannies."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  scheduler_port=0) as local:
        with distributed.Client(local) as client:
            yield local, client


def _sweep(tmp_path, scenario_dir):
    path = write_sweep(tmp_path, scenario_dir, '"impactor.speed" = ' + repr(SPEEDS))
    return load_sweep(path, tmp_path / "out", [f"{key}={value!r}" for key, value in SLOW_ENOUGH.items()])


@pytest.mark.slow
def test_a_sweep_on_a_cluster_survives_a_killed_worker(tmp_path, scenario_dir, cluster):
    local, client = cluster
    sweep = _sweep(tmp_path, scenario_dir)
    assert [s.scenario.numerics.time_step for s in sweep.scenes] == [2.5e-7] * len(SPEEDS)
    starts: dict[str, int] = {}
    killed: dict[str, object] = {}
    lock = threading.Lock()

    def progress(scene, fraction):
        with lock:
            if fraction == 0.0:
                starts[scene.name] = starts.get(scene.name, 0) + 1
            if killed or fraction < 0.2:
                return
            # The first scene a fifth done: kill the worker process that runs it, as the
            # out-of-memory killer or a lost node would (SIGKILL: no cleanup at all).
            for address, keys in client.processing().items():
                if any(scene.name in str(key) for key in keys):
                    pid = client.run(os.getpid, workers=[address])[address]
                    os.kill(pid, signal.SIGKILL)
                    killed.update(scene=scene.name, address=address)
                    return

    outcomes = run_sweep(sweep, executor=DaskExecutor(client=client), progress=progress)
    assert killed, "no scene was caught running"
    assert [o.status for o in outcomes] == ["done"] * len(SPEEDS), [o.error for o in outcomes]
    # The killed scene started again (on the other worker or on the nanny's new one).
    assert starts[killed["scene"]] >= 2, starts
    # Nothing lost: every result complete, with the scene's own speed, and no partial file.
    for scene in sweep.scenes:
        assert is_complete_result(scene.result_path)
        assert read_result(scene.result_path)["impactor/velocity"][0] == scene.scenario.impactor.speed
    assert list((tmp_path / "out").glob("*.partial")) == []
    with open(sweep.summary_path, newline="") as handle:
        assert [r["status"] for r in csv.DictReader(handle)] == ["done"] * len(SPEEDS)

    # Same semantics as the local pool: a second run skips every complete result.
    again = run_sweep(sweep, executor=DaskExecutor(client=client))
    assert [o.status for o in again] == ["skipped"] * len(SPEEDS)


@pytest.mark.slow
def test_a_cancel_on_the_cluster_writes_nothing_and_resumes(tmp_path, scenario_dir, cluster):
    """Ctrl-C during a cluster sweep: the running scenes stop without writing; the rerun finishes."""
    local, client = cluster
    sweep = _sweep(tmp_path, scenario_dir)
    seen = []

    def progress(scene, fraction):
        seen.append(scene.name)
        if fraction >= 0.1:
            raise KeyboardInterrupt  # what the terminal's Ctrl-C does in the client's loop

    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep, executor=DaskExecutor(client=client), progress=progress)
    with open(sweep.summary_path, newline="") as handle:
        statuses = [r["status"] for r in csv.DictReader(handle)]
    assert "cancelled" in statuses and set(statuses) <= {"done", "cancelled"}
    assert all(is_complete_result(s.result_path) == (st == "done") for s, st in zip(sweep.scenes, statuses))
    assert list((tmp_path / "out").glob("*.partial")) == []
    outcomes = run_sweep(sweep, executor=DaskExecutor(client=client))
    assert sorted(o.status for o in outcomes) == sorted("skipped" if st == "done" else "done" for st in statuses)



@pytest.mark.slow
def test_the_command_line_runs_a_sweep_on_a_dask_scheduler(tmp_path, scenario_dir, cluster, capsys):
    """``porefluid sweep FILE --scheduler ADDRESS``: the same lines, files and summary as the local pool."""
    from porefluid.cli import main
    from tests.studies.test_sweep import write_sweep as write

    local, _ = cluster
    path = write(tmp_path, scenario_dir, '"impactor.speed" = [1.0, 2.0]')
    out = tmp_path / "cli"
    assert main(["sweep", str(path), "-o", str(out), "--scheduler", local.scheduler_address]) == 0
    printed = capsys.readouterr().out
    assert "(on a Dask cluster)" in printed and "2 run, 0 skipped" in printed
    assert printed.count("] done ") == 2  # one line per finished scene (not a terminal: no bars)
    assert main(["sweep", str(path), "-o", str(out), "--scheduler", local.scheduler_address, "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "0 run, 2 skipped" in printed and "] skipped" not in printed
