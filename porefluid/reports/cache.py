"""The reports' runs, kept and reused as sweeps keep their results.

The reports need more than a result file holds (the accuracy report samples
the field at fixed times while the run goes, the stability report judges the
run with the live grid), so each keeps what it measured: one file per run
in ``<output-dir>/runs/``, named ``<kind>-<label>-<digest>`` where the digest
covers the fully resolved scenario (:func:`porefluid.scenario.schema.scenario_digest`,
as a sweep's) and whatever else the measurement depends on (the sampling
window and times).  A complete file is read back instead of running the scene again; a
file is written atomically (:func:`porefluid.results.files.atomic_path`), so a
report interrupted by Ctrl-C resumes with the runs it had finished.  As result
files are, a measurement file is built in memory (a full disk is an
``OSError``, not a crash of HDF5) and sealed with a digest and a completion
marker (:func:`porefluid.results.files.sealed_hdf5_image`): one that does not
verify is run again.  As for
sweeps, the digest does not see the code: after changing the solver or a
criterion, pass ``--force`` (or remove the folder).

It also reports progress: ``progress(label, fraction)`` while a run goes and
``report(label, status, wall_time, finished, total)`` after each, as the
command line's bars want them.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import h5py
import numpy as np

from ..results.files import atomic_path, is_sealed, sealed_hdf5_image
from ..scenario.schema import Scenario, scenario_digest

__all__ = ["ReportRuns", "run_digest"]

logger = logging.getLogger(__name__)

#: Format tag of the files this module writes (not result files: the sweeps do not read them).
FORMAT = "porefluid-report-run"
#: Digits of the digest in a file name.
_HASH_LENGTH = 10


def run_digest(scenario: Scenario, **extra) -> str:
    """A digest of the scene (as a sweep's) and of what else the measurement depends on."""
    text = json.dumps({"scene": scenario_digest(scenario), **extra}, sort_keys=True, default=_plain)
    return hashlib.sha1(text.encode("utf-8")).hexdigest()[:_HASH_LENGTH]


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot digest {type(value).__name__}")


def _stem(kind: str, label: str, digest: str) -> str:
    slug = re.sub(r"[^A-Za-z0-9_.=+-]+", "-", label).strip("-")[:60]
    return f"{kind}-{slug}-{digest}"


@dataclass
class ReportRuns:
    """Where a report's runs are kept, whether to reuse them, and who hears about progress.

    ``folder`` None keeps nothing (every run is made afresh); ``force`` runs
    again even when a complete file exists (and replaces it).
    """

    folder: Path | None = None
    force: bool = False
    total: int = 0
    progress: Callable[[str, float], None] | None = None
    report: Callable[[str, str, float, int, int], None] | None = None
    finished: int = field(default=0, init=False)
    reused: int = field(default=0, init=False)

    def _done(self, label: str, status: str, wall_time: float) -> None:
        self.finished += 1
        if self.report is not None:
            self.report(label, status, wall_time, self.finished, max(self.total, self.finished))

    def _progress_of(self, label: str):
        return None if self.progress is None else (lambda fraction: self.progress(label, fraction))

    def _path(self, kind: str, label: str, digest: str, suffix: str) -> Path | None:
        return None if self.folder is None else Path(self.folder) / (_stem(kind, label, digest) + suffix)

    # ------------------------------------------------------------------ accuracy: measurements
    def measure(self, scenario: Scenario, label: str = "", window=None, field_times=()):
        """:func:`porefluid.reports.measure.measure`, or its kept result."""
        from .measure import measure

        times = [float(t) for t in field_times]
        digest = run_digest(scenario, window=None if window is None else [window.extent, window.n], times=times)
        path = self._path("measure", label or scenario.name, digest, ".h5")
        if path is not None and not self.force and path.is_file():
            kept = _read_measurement(path, scenario)
            if kept is not None:
                self.reused += 1
                self._done(label or scenario.name, "skipped", kept.wall_time)
                return kept
        measurement = measure(scenario, label, window, field_times, progress=self._progress_of(label or scenario.name))
        if path is not None:
            _write_measurement(path, measurement)
        self._done(label or scenario.name, "done", measurement.wall_time)
        return measurement

    # ------------------------------------------------------------------ stability, iteration: verdicts
    def judged(self, scene, run: Callable, kind: str = "stability"):
        """``run(scene, progress)`` -> a verdict of the report ``kind`` (:data:`VERDICT_KINDS`), or its kept copy."""
        outcome = self.kept_verdict(scene, kind)
        if outcome is None:
            outcome = self.keep_verdict(scene, run(scene, self._progress_of(scene.label)), kind)
        return outcome

    def judge_all(self, scenes: list, run: Callable, kind: str = "stability", workers: int = 1) -> list:
        """Every scene's verdict (kept, or ``run(scene, progress)``), in order.

        ``workers`` > 1 judges the scenes that have no kept verdict in as many spawned processes (each run pins
        its BLAS to one thread); the verdicts are the same, and each is kept as it arrives, so an interrupted
        report resumes from them.  The scenes' progress fractions are not reported then, only their ends.
        """
        self.total = self.total or len(scenes)
        if workers <= 1:
            return [self.judged(scene, run, kind) for scene in scenes]
        outcomes = {k: self.kept_verdict(scene, kind) for k, scene in enumerate(scenes)}
        missing = [k for k, outcome in outcomes.items() if outcome is None]
        if missing:
            import multiprocessing

            context = multiprocessing.get_context("spawn")
            pool = context.Pool(min(workers, len(missing)), initializer=_worker_init,
                                initargs=(logging.getLogger("porefluid").getEffectiveLevel(),))
            try:
                for k, outcome in pool.imap_unordered(_judge_one, [(k, scenes[k], run) for k in missing]):
                    outcomes[k] = self.keep_verdict(scenes[k], outcome, kind)
                pool.close()
            except BaseException:
                # Ctrl-C (the workers ignore it) or a failure: the running scenes are dropped, not waited for;
                # the verdicts kept so far stay, and the next report starts from them.
                pool.terminate()
                raise
            finally:
                pool.join()
        return [outcomes[k] for k in range(len(scenes))]

    def _verdict_path(self, scene, kind: str) -> Path | None:
        _, version = VERDICT_KINDS[kind]()
        digest = run_digest(scene.scenario, judged=kind, constant_speed=scene.constant_speed, criteria=version)
        return self._path(kind, scene.label, digest, ".json")

    def kept_verdict(self, scene, kind: str = "stability"):
        """The kept verdict of a scene in the report ``kind`` (counted as reused), or None."""
        path = self._verdict_path(scene, kind)
        if path is None or self.force or not path.is_file():
            return None
        outcome_type, _ = VERDICT_KINDS[kind]()
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            if data.get("format") == FORMAT:
                outcome = outcome_type(scene, checks={k: tuple(v) for k, v in data["checks"].items()},
                                       reason=data["reason"], diagnostics=data["diagnostics"],
                                       summary=data["summary"], wall_time=data["wall_time"])
                self.reused += 1
                self._done(scene.label, "skipped", outcome.wall_time)
                return outcome
        except (ValueError, KeyError, OSError):
            logger.warning("%s: unreadable, the scene runs again", path)
        return None

    def keep_verdict(self, scene, outcome, kind: str = "stability"):
        """Write a scene's new verdict atomically (when a folder is set), report it, and return it."""
        path = self._verdict_path(scene, kind)
        if path is not None:
            data = {"format": FORMAT, "label": scene.label, "checks": outcome.checks, "reason": outcome.reason,
                    "diagnostics": outcome.diagnostics, "summary": outcome.summary, "wall_time": outcome.wall_time}
            with atomic_path(path) as temporary:
                temporary.write_text(json.dumps(data, default=_plain), encoding="utf-8")
        self._done(scene.label, "done" if outcome.passed else "failed", outcome.wall_time)
        return outcome


def _stability_kind():
    from .stability import CRITERIA_VERSION, StabilityOutcome

    return StabilityOutcome, CRITERIA_VERSION


def _iteration_kind():
    from .iteration import CRITERIA_VERSION, IterationOutcome

    return IterationOutcome, CRITERIA_VERSION


#: The reports whose verdicts are kept: kind -> () -> (the verdict's class, its criteria's version).  The kind
#: is in each kept file's name and digest, so that the reports' verdicts of one scene are told apart.
VERDICT_KINDS = {"stability": _stability_kind, "iteration": _iteration_kind}


def _worker_init(log_level: int) -> None:
    """A report's worker: Ctrl-C is the parent's to handle, and it logs at the parent's level."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.getLogger("porefluid").setLevel(log_level)


def _judge_one(job):
    k, scene, run = job
    return k, run(scene, None)


# ---------------------------------------------------------------------- measurement files
_MEASUREMENT_ARRAYS = ("field_times", "fields", "time", "contact_pressure", "probe_pressure")
_MEASUREMENT_SCALARS = ("label", "cell_size", "time_step", "pressure_model", "max_penetration", "max_deceleration",
                        "peak_pressure", "stop_time", "wall_time", "n_steps", "n_cells")


def _write_measurement(path: Path, m) -> None:
    with atomic_path(path) as temporary:
        with sealed_hdf5_image(temporary) as f:  # the digest and the completion marker last
            f.attrs["format"] = FORMAT
            for name in _MEASUREMENT_SCALARS:
                f.attrs[name] = getattr(m, name)
            f.attrs["summary"] = json.dumps(m.summary, default=_plain)
            f.attrs["diagnostics"] = json.dumps(m.diagnostics, default=_plain)
            for name in _MEASUREMENT_ARRAYS:
                f.create_dataset(name, data=np.asarray(getattr(m, name)))


def _read_measurement(path: Path, scenario: Scenario):
    from .measure import Measurement

    if not is_sealed(path):
        return None  # an interrupted write or a damaged file: run again
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                return None
            scalars = {name: f.attrs[name] for name in _MEASUREMENT_SCALARS}
            arrays = {name: f[name][()] for name in _MEASUREMENT_ARRAYS}
            summary = json.loads(f.attrs["summary"])
            diagnostics = json.loads(f.attrs["diagnostics"])
    except (OSError, KeyError, ValueError, RuntimeError):  # RuntimeError: HDF5 on a damaged file
        logger.warning("%s: unreadable, the scene runs again", path)
        return None
    scalars = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in scalars.items()}
    scalars["n_steps"], scalars["n_cells"] = int(scalars["n_steps"]), int(scalars["n_cells"])
    for key in ("max_deceleration", "stop_time"):
        scalars[key] = float(scalars[key]) if scalars[key] is not None else math.nan
    return Measurement(scenario=scenario, summary=summary, diagnostics=diagnostics, **scalars, **arrays)
