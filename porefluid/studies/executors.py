"""Where a sweep's scenes run, beyond the local process pool: a Dask distributed cluster.

:func:`porefluid.studies.sweep.run_sweep` takes an ``executor``; this module's
:class:`DaskExecutor` submits each scene that has no complete result to a
``distributed`` scheduler (``pip install 'porefluid[dask]'``), one task per
scene, and keeps the local pool's semantics:

* **content-hashed and resumable**: the sweep decides which scenes to run
  (missing or incomplete results) before anything is submitted; each task
  writes its result atomically (:func:`porefluid.results.files.write_result`)
  under the sweep's output folder, given to the workers as an absolute path,
  so the workers must see that folder (a shared file system, as on a
  cluster);
* **retried, not lost**: a task whose worker dies (killed, out of memory, a
  node lost) is rescheduled by the scheduler on another worker, up to
  ``distributed.scheduler.allowed-failures`` times (3 by default), then
  reported ``failed`` with the scheduler's ``KilledWorker`` error; a killed
  run never leaves a file under its final name;
* **Ctrl-C safe**: a named ``distributed.Event`` that the tasks check between
  steps (at most every :data:`CANCEL_POLL_INTERVAL` s: each check is a message
  to the scheduler): running scenes stop without writing, queued ones stop
  before they start, all are recorded ``cancelled``, and ``KeyboardInterrupt``
  is raised again;
* **progress**: each task posts its fraction of simulated time to a named
  ``distributed.Queue`` (at most every :data:`PROGRESS_INTERVAL` s), which
  the client drains into the sweep's ``progress`` callback.

On SLURM, dask-jobqueue makes the cluster (see the README)::

    from dask_jobqueue import SLURMCluster
    cluster = SLURMCluster(cores=1, processes=1, memory="4GB", walltime="02:00:00")
    cluster.scale(jobs=50)
    run_sweep(load_sweep("scenarios/sweeps/phase_diagram.toml"), executor=DaskExecutor(cluster=cluster))

or, from the command line, ``porefluid sweep FILE --scheduler tcp://HOST:PORT``
against a scheduler started by ``dask scheduler`` / ``dask worker``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
import uuid
from typing import Callable, Sequence

from ..extras import MissingExtraError, require
from .sweep import ProgressCallback, SceneOutcome, SweepScene, run_one_scene

__all__ = ["DaskExecutor", "MissingExtraError"]

logger = logging.getLogger(__name__)
#: Seconds between two checks of the cancel event by a running task.
CANCEL_POLL_INTERVAL = 0.5
#: Seconds between two progress messages of a running task (its start and end always go).
PROGRESS_INTERVAL = 0.25
#: Seconds the client waits between two looks at the futures and the progress queue.
POLL_INTERVAL = 0.2
#: Seconds to wait, after Ctrl-C, for the running tasks to notice the event and stop.
CANCEL_GRACE = 60.0


def _require_distributed():
    return require(("distributed",), "dask", "running scenes on a Dask cluster")


def run_scene_on_worker(scene: SweepScene, cancel_name: str, queue_name: str | None) -> tuple[str, str, float]:
    """The task: :func:`run_one_scene` with the sweep's named event and queue (runs on a worker).

    ``queue_name`` None: nobody listens, so nothing is posted (a queue nobody
    drains would grow on the scheduler for the whole sweep).
    """
    import distributed

    event = distributed.Event(cancel_name)
    messages = distributed.Queue(queue_name) if queue_name is not None else None
    checked = {"at": -math.inf, "set": False}
    posted = {"at": -math.inf}

    def cancelled() -> bool:
        now = time.monotonic()
        if now - checked["at"] >= CANCEL_POLL_INTERVAL:
            checked["at"], checked["set"] = now, event.is_set()
        return checked["set"]

    def progress(fraction: float) -> None:
        now = time.monotonic()
        if fraction in (0.0, 1.0) or now - posted["at"] >= PROGRESS_INTERVAL:
            posted["at"] = now
            messages.put((scene.name, fraction))

    return run_one_scene(scene, cancel=cancelled, progress=progress if messages is not None else None)


class DaskExecutor:
    """Run sweep scenes as tasks on a Dask distributed cluster (a :class:`~porefluid.studies.sweep.SceneExecutor`).

    Give one of ``scheduler`` (an address, ``tcp://HOST:PORT``), ``client``
    (a ``distributed.Client``, left open) or ``cluster`` (e.g. a
    ``LocalCluster`` or a dask-jobqueue cluster; a client is opened on it and
    closed after the run).  With none, a ``LocalCluster`` of ``n_workers``
    single-threaded worker processes is started for the run (one per core by
    default) and closed after it.
    """

    def __init__(self, scheduler: str | None = None, client=None, cluster=None, n_workers: int | None = None):
        if sum(x is not None for x in (scheduler, client, cluster)) > 1:
            raise ValueError("give one of scheduler, client or cluster")
        _require_distributed()
        self.scheduler, self.client, self.cluster, self.n_workers = scheduler, client, cluster, n_workers

    def _open(self):
        """(client, things to close afterwards)."""
        distributed = _require_distributed()
        if self.client is not None:
            return self.client, []
        if self.scheduler is not None:
            client = distributed.Client(self.scheduler)
            return client, [client]
        if self.cluster is not None:
            client = distributed.Client(self.cluster)
            return client, [client]
        # Processes, one thread each: the solver holds the GIL (FiPy, scipy's LU) most of a step.
        cluster = distributed.LocalCluster(n_workers=self.n_workers, threads_per_worker=1, processes=True)
        client = distributed.Client(cluster)
        return client, [client, cluster]

    def run(self, scenes: Sequence[SweepScene], record: Callable[[SceneOutcome], None],
            progress: ProgressCallback | None) -> None:
        """Submit every scene, record each outcome as it comes back (see :class:`SceneExecutor`)."""
        distributed = _require_distributed()
        client, to_close = self._open()
        token = uuid.uuid4().hex[:12]
        event = distributed.Event(f"porefluid-cancel-{token}", client=client)
        messages = distributed.Queue(f"porefluid-progress-{token}", client=client)
        # The workers may run elsewhere, in another folder: results go to absolute paths.
        shipped = {scene.name: dataclasses.replace(scene, result_path=scene.result_path.resolve())
                   for scene in scenes}
        originals = {scene.name: scene for scene in scenes}
        remaining = {}
        try:
            for name, scene in shipped.items():
                future = client.submit(run_scene_on_worker, scene, event.name,
                                       messages.name if progress is not None else None,
                                       key=f"porefluid-{name}-{token}", pure=False)
                remaining[future] = originals[name]
            while remaining:
                time.sleep(POLL_INTERVAL)
                self._drain(messages, progress, originals)
                for future in [f for f in remaining if f.done()]:
                    record(self._outcome(future, remaining.pop(future)))
                    # The outcome is recorded: let the cluster forget the task (closing a
                    # cluster that still holds results warns that they are lost).
                    future.release()
        except KeyboardInterrupt:
            event.set()
            self._stop(client, remaining, record)
            raise
        finally:
            for item in to_close:  # the client first, then the cluster it used
                item.close()

    @staticmethod
    def _drain(messages, progress, scenes: dict) -> None:
        if progress is None:
            return
        try:
            items = messages.get(batch=True)
        except Exception:  # noqa: BLE001 - a lost message is a missed bar update, never a lost scene
            return
        for name, fraction in items:
            if name in scenes:
                progress(scenes[name], fraction)

    @staticmethod
    def _outcome(future, scene: SweepScene) -> SceneOutcome:
        try:
            status, error, wall = future.result()
        except Exception as exc:  # noqa: BLE001 - KilledWorker after the allowed retries, or a lost task
            status, error, wall = "failed", f"worker error: {type(exc).__name__}: {exc}", math.nan
        return SceneOutcome(scene, status, error, wall)

    @staticmethod
    def _stop(client, remaining: dict, record) -> None:
        """After Ctrl-C: let the unfinished tasks see the event and stop, cancel the rest, record them."""
        distributed = _require_distributed()
        try:
            # Queued tasks return at once (they check the event before starting);
            # running ones within a step and CANCEL_POLL_INTERVAL.
            distributed.wait(list(remaining), timeout=CANCEL_GRACE)
        except (TimeoutError, KeyboardInterrupt):
            pass
        finally:
            client.cancel([f for f in remaining if not f.done()])
        for future, scene in remaining.items():
            if future.status in ("finished", "error"):
                record(DaskExecutor._outcome(future, scene))
            else:
                record(SceneOutcome(scene, "cancelled", "interrupted before the end of the run"))
