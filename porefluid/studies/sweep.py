"""Parameter sweeps: many scenes from one file, run in parallel, skipped when done.

:func:`load_sweep` reads a sweep file (format in its docstring and the README's "Sweeps") into
validated scenes; :func:`run_sweep` runs those whose result file is missing or does not verify on
a process pool, writes each result atomically (so an interrupted sweep resumes when run again) and
a summary table of all scenes, ``<output>/summary.csv``.

Crashes and concurrency (issue 10):

* a result counts as done only when it verifies
  (:func:`porefluid.results.files.verify_result`: completion marker and
  digest); a corrupt or incomplete one is reported and its scene run again;
* the folder is prepared first (created, writability-tested, temporary files
  of killed writers removed) and locked for the whole sweep
  (:func:`sweep_lock`, ``fcntl.flock`` on ``<output>/.porefluid-sweep.lock``):
  a second sweep into it refuses (:class:`SweepLockedError`) or, asked to,
  waits;
* the workers die with the sweep (:func:`_die_with_parent`: the kernel's
  parent-death signal, and a thread watching the parent's id), so killing the
  sweep leaves no orphan finishing scenes nobody collects;
* a worker that dies (killed, out of memory) breaks its pool: the scenes it
  had not started go to a new pool, the ones it was running are run again
  each alone (:func:`_run_with_restarts`), and one whose worker dies again is
  failed with that reason; the other scenes are not lost.

Where the scenes run is one seam: :func:`run_sweep` runs them in this
process (one worker), on a local process pool, or on whatever ``executor``
it is given (:class:`porefluid.studies.executors.DaskExecutor` runs them on a
Dask distributed cluster with the same skip, resume and Ctrl-C semantics).
Whatever the executor, the folder is prepared and locked and the results that
do not verify are run again; a dead worker is the local pool's business
(:func:`_run_with_restarts`) or the cluster's (its scheduler retries the
task).  Progress reaches the caller through callbacks only: ``report`` after
each scene, ``progress(scene, fraction)`` while one runs (fraction of its
simulated time; 0 when it starts, again if it is retried).
"""

from __future__ import annotations

import ctypes
import dataclasses
import glob
import itertools
import logging
import math
import multiprocessing
import os
import queue as queue_module
import re
import signal
import socket
import sys
import threading
import time
import tomllib
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Protocol, Sequence

from ..numerics.summary import Summary
from ..scenario.loading import load_scenario, parse_override, read_text_file
from ..scenario.schema import SCHEMA, Scenario, ScenarioError, as_identifier, scenario_digest

try:
    import fcntl
except ImportError:  # not POSIX: sweeps run unlocked
    fcntl = None

__all__ = [
    "SweepScene", "Sweep", "SceneOutcome", "load_sweep", "sweep_of_scenarios", "sweep_of_scenes", "is_sweep_file",
    "run_sweep", "run_one_scene", "SceneExecutor", "scene_table", "write_summary", "SUMMARY_COLUMNS", "sweep_lock",
    "SweepLockedError", "result_state",
]

logger = logging.getLogger(__name__)

#: Keys a sweep file may hold at its top level.
_TOP_KEYS = ("name", "description", "base", "scenarios", "output", "set", "vary", "scene")
#: Longest slug kept in a file name (characters).
_SLUG_LENGTH = 80
#: Most scenes a sweep file may make (per base scenario): a typo in [vary] should not hang the machine.
MAX_SCENES = 10000
#: The lock file of a sweep folder (:func:`sweep_lock`).
LOCK_NAME = ".porefluid-sweep.lock"
#: Seconds between two checks of a worker's watchdog that its sweep is alive (a fork server's workers are
#: ended by it: the kernel's signal waits for the server's own shut-down,
#: :func:`porefluid.results.files.process_alive`).
PARENT_POLL_INTERVAL = 0.25
#: prctl option that has the kernel signal a process when its parent dies (Linux, <sys/prctl.h>).
_PR_SET_PDEATHSIG = 1

#: Columns of the summary table, in order (SI units; the varied keys come after ``label``).
SUMMARY_COLUMNS = (
    "scene", "label", "status", "file", "overrides",
    "C", "regime", "pressure_ratio", "packing_excess", "darcy_pressure", "gas_state_pressure",
    "gravity_pressure", "collision_time",
    *Summary.names(), "stop_reason", "n_steps", "wall_time", "error",
)


@dataclass(frozen=True)
class SweepScene:
    """One scene of a sweep: its validated scenario and where its result goes."""

    name: str                      # unique scene name (= the result file's stem)
    label: str                     # short human label (base name and varied values)
    scenario: Scenario
    overrides: tuple               # ((dotted key, value), ...) applied to the base
    varied: tuple                  # the subset of overrides that distinguishes the scene
    result_path: Path


@dataclass(frozen=True)
class Sweep:
    """A list of scenes and the folder their results live in."""

    name: str
    output_dir: Path
    scenes: tuple
    source_path: str = "<scenes>"
    description: str = ""

    @property
    def varied_keys(self) -> tuple:
        keys: list[str] = []
        for scene in self.scenes:
            for key, _ in scene.varied:
                if key not in keys:
                    keys.append(key)
        return tuple(keys)

    @property
    def summary_path(self) -> Path:
        return self.output_dir / "summary.csv"


@dataclass(frozen=True)
class SceneOutcome:
    """What happened to one scene in :func:`run_sweep`."""

    scene: SweepScene
    status: str                    # "done" (run now), "skipped" (complete result found), "failed", "cancelled"
    error: str = ""
    wall_time: float = 0.0
    note: str = ""                 # e.g. why a result was run again (a corrupt file), or a worker's death


class SweepLockedError(RuntimeError):
    """Another sweep holds the folder's lock (:func:`sweep_lock`)."""

    def __init__(self, folder, holder: str):
        self.folder = Path(folder)
        self.holder = holder
        super().__init__(f"{folder}: another sweep is running into this folder ({holder}); wait for it to "
                         f"finish, or give another output folder")


# --------------------------------------------------------------------------- naming
def _format_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _slug(base_name: str, varied: Sequence[tuple]) -> str:
    parts = [base_name] + [f"{key.rsplit('.', 1)[-1]}={_format_value(v)}" for key, v in varied]
    text = "_".join(parts)
    text = re.sub(r"[^A-Za-z0-9_.=+-]+", "-", text)
    return text[:_SLUG_LENGTH]


def _label(base_name: str, varied: Sequence[tuple]) -> str:
    if not varied:
        return base_name
    return base_name + " " + ", ".join(f"{key.rsplit('.', 1)[-1]}={_format_value(v)}" for key, v in varied)


# --------------------------------------------------------------------------- building scenes
def _override_pairs(table, source: str, what: str) -> list[tuple]:
    if not isinstance(table, dict):
        raise ScenarioError(source, what, "must be a table of \"section.key\" = value entries")
    pairs = []
    for key, value in table.items():
        if isinstance(value, dict):
            # [set] written as sub-tables ([set.impactor] speed = 3.0): flatten one level.
            pairs.extend((f"{key}.{k}", v) for k, v in value.items())
        else:
            pairs.append((key, value))
    return pairs


def _make_scene(base_path: Path, overrides: list[tuple], varied: list[tuple], output_dir: Path,
                source: str) -> SweepScene:
    try:
        scenario = load_scenario(base_path, overrides)
    except ScenarioError as exc:
        if exc.source == str(base_path) and overrides:
            # Name the sweep file too: the bad value may come from it.
            raise ScenarioError(f"{source} (scene from {base_path})", exc.key,
                                str(exc).split(": ", 2)[-1]) from None
        raise
    digest = scenario_digest(scenario)
    slug = _slug(scenario.name, varied)
    name = f"{slug}-{digest}"
    label = _label(scenario.name, varied)
    description = scenario.description
    if overrides:
        description = (description.rstrip() + "\n" if description.strip() else "") + \
            "sweep overrides: " + ", ".join(f"{k}={_format_value(v)}" for k, v in overrides)
    # The scenario is named by its label (base name and varied values); the file name adds the digest.
    scenario = scenario.with_values(name=as_identifier(label), description=description)
    return SweepScene(name=name, label=label, scenario=scenario, overrides=tuple(overrides),
                      varied=tuple(varied), result_path=output_dir / f"{name}.h5")


def _resolve_bases(patterns, folder: Path, source: str) -> list[Path]:
    bases: list[Path] = []
    for pattern in patterns:
        if not isinstance(pattern, str):
            raise ScenarioError(source, "scenarios", f"entry {pattern!r} must be a path string")
        full = pattern if os.path.isabs(pattern) else str(folder / pattern)
        matches = sorted(glob.glob(full)) if any(c in pattern for c in "*?[") else [full]
        if not matches:
            raise ScenarioError(source, "scenarios", f"{pattern!r} matches no scenario file")
        for match in matches:
            path = Path(os.path.normpath(match))
            if not path.is_file():
                raise ScenarioError(source, "base" if len(patterns) == 1 else "scenarios",
                                    f"{pattern!r}: no such scenario file {path}")
            if path not in bases:
                bases.append(path)
    return bases


def is_sweep_file(path: str | Path) -> bool:
    """True for a TOML file that describes a sweep (it has ``base``, ``scenarios`` or ``[[scene]]``)."""
    path = Path(path)
    if path.suffix != ".toml":
        return False
    try:
        data = tomllib.loads(read_text_file(path, "sweep file"))
    except (tomllib.TOMLDecodeError, ScenarioError):
        return False
    return any(key in data for key in ("base", "scenarios", "vary")) or (
        isinstance(data.get("scene"), list))


def load_sweep(path: str | Path, output_dir: str | Path | None = None, extra_overrides: Iterable = ()) -> Sweep:
    """Read a sweep file and build (and validate) all its scenes.

    A sweep file is TOML (SI units), stored in ``scenarios/sweeps/``::

        name = "crossover"                        # optional; default: the file's stem
        base = "../glass170_air.toml"             # the base scenario, relative to this file
        # scenarios = ["../*.toml"]               # or several bases (paths or globs)
        output = "output/crossover"               # optional; default output/sweeps/<name>

        [set]                                     # fixed overrides, applied to every scene
        "impactor.motion" = "constant_speed"

        [vary]                                    # Cartesian product of these values
        "fluid.ambient_pressure" = [1e9, 1e8, 1e7]

        [[scene]]                                 # or/and explicit scenes
        scenario = "../loose_water.toml"          # optional: this scene's own base
        "grains.packing_fraction" = 0.57

    The scenes are: for every base, for every ``[[scene]]`` entry (one empty entry when there
    is none), for every combination of the ``[vary]`` values, the base with the overrides
    ``[set]``, then the entry's, then the combination's (later ones win), plus
    ``extra_overrides`` (which win over all).  Every scene is validated before anything runs,
    so a bad value stops the sweep at once with a one-line
    :class:`~porefluid.scenario.ScenarioError`.  Each scene's result is
    ``<output>/<slug>-<hash>.h5``: the slug is the base name and the varied values, for people;
    the hash a digest of the fully resolved scenario (name and description excluded,
    :func:`scenario_digest`), so the file name changes whenever anything that changes the
    result changes.

    Parameters
    ----------
    path:
        The sweep TOML file.
    output_dir:
        Folder for the results; default the file's ``output`` key, else
        ``output/sweeps/<name>`` (relative to the working directory, like every
        output of the command line).
    extra_overrides:
        ``"section.key=value"`` strings (or pairs) applied to every scene last.
    """
    path = Path(path)
    source = str(path)
    text = read_text_file(path, "sweep file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, "<syntax>", f"is not valid TOML: {exc}") from None
    unknown = [k for k in data if k not in _TOP_KEYS]
    if unknown:
        raise ScenarioError(source, unknown[0], "is not a known sweep key; allowed: " + ", ".join(_TOP_KEYS))
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise ScenarioError(source, "name", "must be a non-empty string")
    problem = SCHEMA[""]["name"].check(name)
    if problem:  # it names the default folder output/sweeps/<name>: never a path
        raise ScenarioError(source, "name", f"= {name!r} {problem}")
    folder = path.parent
    if "base" in data and "scenarios" in data:
        raise ScenarioError(source, "scenarios", "give either base (one scenario) or scenarios (several), not both")
    if "base" in data:
        if not isinstance(data["base"], str):
            raise ScenarioError(source, "base", "must be the path of a scenario file")
        patterns = [data["base"]]
    else:
        patterns = data.get("scenarios", [])
        if not isinstance(patterns, list):
            raise ScenarioError(source, "scenarios", "must be a list of scenario paths or globs")
    fixed = _override_pairs(data.get("set", {}), source, "set")
    vary = _override_pairs(data.get("vary", {}), source, "vary")
    for key, values in vary:
        if not isinstance(values, list) or not values:
            raise ScenarioError(source, f"vary.{key}", "must be a non-empty list of values")
    entries = data.get("scene", [])
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise ScenarioError(source, "scene", "must be written as [[scene]] tables")
    every_entry_has_base = bool(entries) and all("scenario" in e for e in entries)
    if not patterns and not every_entry_has_base:
        raise ScenarioError(source, "base", "is required (or give every [[scene]] its own scenario = \"...\")")
    extra = [parse_override(o) if isinstance(o, str) else tuple(o) for o in extra_overrides]
    if not isinstance(data.get("output", ""), str):
        raise ScenarioError(source, "output", f"= {data['output']!r} must be the path of a folder")
    output = Path(output_dir) if output_dir is not None else Path(data.get("output", f"output/sweeps/{name}"))
    n_scenes = max(1, len(entries)) * math.prod(len(values) for _, values in vary)
    if n_scenes > MAX_SCENES:
        raise ScenarioError(source, "vary", f"gives {n_scenes} scenes per base scenario; allowed at most {MAX_SCENES}")

    default_bases = _resolve_bases(patterns, folder, source) if patterns else []
    combinations = list(itertools.product(*[values for _, values in vary])) if vary else [()]
    keys = [key for key, _ in vary]
    scenes: list[SweepScene] = []
    for entry in entries or [{}]:
        entry = dict(entry)
        own = entry.pop("scenario", None)
        bases = _resolve_bases([own], folder, source) if own is not None else default_bases
        entry_pairs = _override_pairs(entry, source, "scene")
        for base in bases:
            for combination in combinations:
                varied_pairs = list(zip(keys, combination))
                overrides = fixed + entry_pairs + varied_pairs + extra
                varied = entry_pairs + varied_pairs
                scenes.append(_make_scene(base, overrides, varied, output, source))
    _check_unique(scenes, source)
    description = data.get("description", "")
    return Sweep(name=name, output_dir=output, scenes=tuple(scenes), source_path=source,
                 description=description if isinstance(description, str) else "")


def sweep_of_scenarios(paths: Sequence[str | Path], output_dir: str | Path, name: str = "scenes",
                       overrides: Iterable = ()) -> Sweep:
    """A sweep of plain scenario files, each with the same overrides (for ``compare``)."""
    pairs = [parse_override(o) if isinstance(o, str) else tuple(o) for o in overrides]
    output = Path(output_dir)
    scenes = [_make_scene(Path(p), list(pairs), [], output, str(p)) for p in paths]
    _check_unique(scenes, "<command line>")
    return Sweep(name=name, output_dir=output, scenes=tuple(scenes))


def sweep_of_scenes(scenes: Sequence[tuple[Scenario, str]], output_dir: str | Path, name: str = "scenes") -> Sweep:
    """A sweep of scenarios built in code, each with its label (studies that derive their scenes).

    The result files are named and skipped as every sweep's: ``<slug of the
    label>-<digest>.h5``, so a study run again reuses its complete results.
    """
    output = Path(output_dir)
    built = []
    for scenario, label in scenes:
        stem = f"{_slug(label, ())}-{scenario_digest(scenario)}"
        built.append(SweepScene(name=stem, label=label, scenario=scenario, overrides=(), varied=(),
                                result_path=output / f"{stem}.h5"))
    _check_unique(built, "<scenes>")
    return Sweep(name=name, output_dir=output, scenes=tuple(built))


def _check_unique(scenes: Sequence[SweepScene], source: str) -> None:
    seen: dict[str, SweepScene] = {}
    for scene in scenes:
        if scene.name in seen:
            logger.warning("%s: scenes %r and %r are the same scene; it is run once",
                           source, seen[scene.name].label, scene.label)
        seen.setdefault(scene.name, scene)


# --------------------------------------------------------------------------- running
#: ``progress(scene, fraction)``: a scene's fraction of simulated time, while it runs.
ProgressCallback = Callable[[SweepScene, float], None]
#: ``report(outcome, n_finished, n_total)``: after each scene (skipped ones first).
ReportCallback = Callable[[SceneOutcome, int, int], None]


class SceneExecutor(Protocol):
    """Where a sweep's scenes run (the seam of :func:`run_sweep`).

    ``run`` runs every scene (each through :func:`run_one_scene`, which writes
    its result atomically), calls ``record(outcome)`` once per scene as it
    finishes and ``progress(scene, fraction)`` while it runs; on Ctrl-C it
    stops the running scenes without writing, records them ``cancelled`` and
    re-raises ``KeyboardInterrupt``.
    """

    def run(self, scenes: Sequence[SweepScene], record: Callable[[SceneOutcome], None],
            progress: ProgressCallback | None) -> None: ...


_cancel_event = None
_started_queue = None
_progress_queue = None


def _worker_init(event, parent_pid: int | None = None, log_level: int = logging.WARNING, started=None,
                 progress_queue=None, from_fork_server: bool = False) -> None:
    """Pool initializer: the workers leave Ctrl-C to the parent, which sets ``event``, and die with it.

    ``started`` (a SimpleQueue: a put is in the pipe before the worker goes on, so it survives a
    SIGKILL right after) learns which scenes a worker starts; ``progress_queue`` carries the
    running scenes' progress (a lost message is a missed bar update, nothing more).
    """
    global _cancel_event, _started_queue, _progress_queue
    _cancel_event = event
    _started_queue = started
    _progress_queue = progress_queue
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")  # as the command line's
    logging.getLogger("porefluid").setLevel(log_level)  # the parent's (porefluid --debug reaches the workers)
    if parent_pid is not None:
        _die_with_parent(parent_pid, from_fork_server)


def _die_with_parent(parent_pid: int, from_fork_server: bool = False) -> None:
    """Make this worker end when the sweep that started it ends (SIGKILL, crash, anything).

    A worker outliving its sweep runs scenes nobody collects (issue 10: two
    workers of 218 and 314 MB alive 42 s after the parent was killed).  The
    process that forked the worker is the sweep (spawn) or the sweep's fork
    server (:func:`worker_context`), which exits as soon as the sweep has gone
    (its end of a pipe the sweep holds is closed).  On Linux the kernel sends
    SIGKILL at that process's death (prctl PR_SET_PDEATHSIG; it fires when the
    *thread* that forked the worker ends: the sweep's pool is created and fed
    by the sweep's own thread, which outlives it, and the fork server has one
    thread).  Everywhere, a daemon thread also polls ``os.getppid()``, which
    changes when that process dies and the worker is re-parented, and whether
    the sweep itself still exists.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError) as exc:
            logging.getLogger(__name__).debug("prctl(PR_SET_PDEATHSIG) unavailable: %s", exc)
    from ..results.files import process_alive

    forker = os.getppid()
    if (forker != parent_pid and not from_fork_server) or not process_alive(parent_pid):
        os._exit(1)  # re-parented already: the sweep (or its fork server) died before prctl took effect
    threading.Thread(target=_watch_parent, args=(forker, parent_pid), name="porefluid-parent-watchdog",
                     daemon=True).start()


def _watch_parent(forker: int, parent_pid: int) -> None:
    from ..results.files import process_alive

    while True:
        time.sleep(PARENT_POLL_INTERVAL)
        if os.getppid() != forker or not process_alive(parent_pid):
            os._exit(1)  # no cleanup to do: an unfinished result is only a temporary file


def worker_context():
    """The multiprocessing context of the sweep's pools: a fork server on Linux, spawn elsewhere.

    A spawned worker is a new interpreter that imports porefluid, FiPy and
    SciPy itself: two of them side by side took 1.0-1.2 s until both could run
    a scene, and 0.13 s to shut down, where a sweep of four D/96 scenes runs
    12 s on two workers.  The fork server is one such interpreter, started
    once per sweep process with this module and the time loop imported (its
    preload, by name: importing this module alone no longer brings the time
    loop and FiPy in), which then forks each worker: 0.67 s until both run, no
    shut-down of their own (a scratch timing of the two pools, 2026-12-23).
    The server holds no scene state, no open file and no BLAS work, so a fork
    of it is as clean as a spawned worker.  Two things differ: the server lives as long as the
    process that started it (an interpreter with porefluid imported, 91 MiB
    resident), and the workers have the environment and ``sys.path`` that
    process had when its first pool started (porefluid's own settings reach
    them through the pool's initializer, not the environment).  Elsewhere
    (macOS, where a fork of a process that has loaded system frameworks is
    not safe, and Windows, which cannot fork) the workers are spawned.
    """
    if sys.platform.startswith("linux") and "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        # (ignored once the server runs: it is one per process, and has imported this module already)
        context.set_forkserver_preload([__name__, "porefluid.results.files", "porefluid.numerics.controller"])
        return context
    return multiprocessing.get_context("spawn")


def _cancelled() -> bool:
    return _cancel_event is not None and _cancel_event.is_set()


def run_one_scene(scene: SweepScene, cancel: Callable[[], bool] | None = None,
                  progress: Callable[[float], None] | None = None) -> tuple[str, str, float]:
    """Run one scene and write its result; returns (status, error, wall time).

    What every executor runs, in whatever process: ``cancel()`` is checked
    between steps (True: status "cancelled", nothing written), ``progress``
    gets the fraction of simulated time.
    """
    from ..numerics import Cancelled, SimulationError, run_scenario
    from ..results.files import write_result

    start = time.perf_counter()
    try:
        if cancel is not None and cancel():
            raise Cancelled(f"{scene.label}: not started, the sweep was interrupted")
        result = run_scenario(scene.scenario, cancel=cancel, progress=progress)
        write_result(scene.result_path, result)
    except Cancelled:
        return "cancelled", "interrupted before the end of the run", time.perf_counter() - start
    except Exception as exc:  # noqa: BLE001 - reported in the table, never hidden
        # A scene that fails (non-finite values, no convergence, a physical bound
        # with cavitation = "error", a full disk, or a bug) is reported with its
        # exception type, and the other scenes go on.  The traceback only with
        # debug logging (porefluid --debug): the table and the terminal get one line.
        if not isinstance(exc, (SimulationError, OSError)):  # an OSError is a full disk or I/O: expected
            logger.error("%s: unexpected %s: %s", scene.label, type(exc).__name__, exc,
                         exc_info=logger.isEnabledFor(logging.DEBUG))
        return "failed", f"{type(exc).__name__}: {exc}", time.perf_counter() - start
    return "done", "", time.perf_counter() - start


def _run_one(scene: SweepScene) -> tuple[str, str, float]:
    """:func:`run_one_scene` in a pool worker: the parent's cancel event and progress queue."""
    if _started_queue is not None:
        _started_queue.put(scene.name)  # the parent learns which scenes a dying worker was running

    def post(fraction: float, name=scene.name) -> None:
        _progress_queue.put((name, fraction))
    return run_one_scene(scene, cancel=_cancelled, progress=post if _progress_queue is not None else None)


def run_sweep(sweep: Sweep, max_workers: int | None = None, force: bool = False,
              report: ReportCallback | None = None, progress: ProgressCallback | None = None,
              executor: SceneExecutor | None = None, wait: bool = False) -> list[SceneOutcome]:
    """Run the scenes whose result is missing, incomplete or corrupt (here, on a process pool or an executor).

    Parameters
    ----------
    sweep:
        From :func:`load_sweep` or :func:`sweep_of_scenarios`.
    max_workers:
        Processes in the pool (default ``os.cpu_count()``); 1 runs in this process.
    force:
        Run every scene even when its result exists (the old file is replaced atomically).
    report:
        Optional ``callback(outcome, n_finished, n_total)`` after each scene.
    progress:
        Optional ``callback(scene, fraction)`` while a scene runs (fraction of
        its simulated time, 0 to 1), called in this process.
    executor:
        Where to run the scenes instead of the local pool (a
        :class:`SceneExecutor`, e.g. :class:`porefluid.studies.executors.DaskExecutor`);
        ``max_workers`` is then the executor's business.  The folder's lock and
        the rerun of results that do not verify are the same for every executor.
    wait:
        When another sweep holds the folder's lock, wait for it (default: raise
        :class:`SweepLockedError` at once).

    A scene whose file exists and verifies (:func:`result_state`, through
    :func:`porefluid.results.files.verify_result`) is skipped.  Ctrl-C sets a shared event that
    the running scenes check between steps: they stop without writing, and the results already
    written stay.

    Returns
    -------
    list of SceneOutcome
        One per distinct scene, in sweep order.  The summary CSV is written
        (:func:`write_summary`) before returning, also when interrupted.

    Raises
    ------
    KeyboardInterrupt
        After the running scenes have stopped without writing; completed results stay.
    porefluid.results.files.OutputPathError
        The folder cannot be created or written (before anything runs).
    SweepLockedError
        Another sweep runs into the same folder.
    """
    from ..results.files import prepare_output_folder

    unique: dict[str, SweepScene] = {}
    for scene in sweep.scenes:
        unique.setdefault(scene.name, scene)
    scenes = list(unique.values())
    prepare_output_folder(sweep.output_dir)
    with sweep_lock(sweep.output_dir, wait=wait):
        outcomes: dict[str, SceneOutcome] = {}
        skipped, pending, problems = _classify(scenes, force)
        for scene in skipped:
            outcomes[scene.name] = SceneOutcome(scene, "skipped")
        total = len(scenes)

        def record(outcome: SceneOutcome) -> None:
            if outcome.scene.name in problems and not outcome.note:
                outcome = dataclasses.replace(outcome, note=f"it replaces a result that {problems[outcome.scene.name]}")
            outcomes[outcome.scene.name] = outcome
            if outcome.status == "failed":
                logger.warning("%s: %s", outcome.scene.label, outcome.error)
            if report is not None:
                report(outcome, len(outcomes), total)

        for name, outcome in list(outcomes.items()):
            if report is not None:
                report(outcome, list(outcomes).index(name) + 1, total)
        logger.info("sweep %s: %d scenes, %d to run, %d already done", sweep.name, total, len(pending),
                    total - len(pending))
        workers = max_workers or os.cpu_count() or 1
        workers = max(1, min(workers, len(pending))) if pending else 1
        try:
            if pending and executor is not None:
                executor.run(pending, record, progress)
            elif pending and workers == 1:
                for scene in pending:
                    status, error, wall = run_one_scene(scene, _cancelled, _local_progress(scene, progress))
                    record(SceneOutcome(scene, status, error, wall))
            elif pending:
                _run_with_restarts(pending, workers, record, progress)
        finally:
            ordered = [outcomes[s.name] for s in scenes if s.name in outcomes]
            write_summary(sweep, ordered)
    return ordered


def _local_progress(scene: SweepScene, progress: ProgressCallback | None):
    return None if progress is None else (lambda fraction: progress(scene, fraction))


def result_state(path: str | Path) -> str:
    """``"complete"``, ``"missing"``, or what is wrong with the file (a corrupt or incomplete result)."""
    from ..results.files import ResultFileError, verify_result

    if not os.path.lexists(path):
        return "missing"
    try:
        verify_result(path)
    except ResultFileError as exc:
        return exc.problem
    return "complete"


def _classify(scenes: Sequence[SweepScene], force: bool) -> tuple[list, list, dict]:
    """(skipped, pending, problems): complete results are skipped; a damaged one is reported and rerun."""
    skipped, pending, problems = [], [], {}
    for scene in scenes:
        state = result_state(scene.result_path)
        if state == "complete" and not force:
            skipped.append(scene)
            continue
        if state not in ("complete", "missing"):
            problems[scene.name] = state
            logger.warning("%s: the result %s %s; its scene runs again", scene.label, scene.result_path, state)
        pending.append(scene)
    return skipped, pending, problems


@contextmanager
def sweep_lock(folder: str | Path, wait: bool = False):
    """Hold the sweep lock of ``folder`` (``fcntl.flock`` on :data:`LOCK_NAME`) for the block.

    Two sweeps into one folder would both run every scene they find missing
    (issue 10).  The lock is the kernel's: it is released when its holder
    ends, however it ends, so a killed sweep never leaves the folder locked.
    The file keeps the holder's process id and host for the message.

    Raises :class:`SweepLockedError` if another process holds it, unless
    ``wait``; then it logs who holds it and blocks until it is free.
    """
    folder = Path(folder)
    if fcntl is None:
        logger.warning("%s: no file locking on this platform; do not run two sweeps into it at once", folder)
        yield
        return
    path = folder / LOCK_NAME
    # "a+": opening must not truncate what the holder wrote.
    with open(path, "a+", encoding="utf-8") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _lock_holder(handle)
            if not wait:
                raise SweepLockedError(folder, holder) from None
            logger.warning("%s: another sweep is running into this folder (%s); waiting for it to finish",
                           folder, holder)
            fcntl.flock(handle, fcntl.LOCK_EX)
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()} on {socket.gethostname()}, since "
                     f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n")
        handle.flush()
        yield  # closing the file releases the lock


def _lock_holder(handle) -> str:
    handle.seek(0)
    text = handle.read().strip()
    return text or "process unknown"


def _run_with_restarts(pending: Sequence[SweepScene], workers: int, record, progress=None) -> None:
    """Run scenes in a pool; when a worker dies, run the unfinished ones again, the dead worker's alone.

    A worker that dies (SIGKILL, the kernel's out-of-memory killer) breaks its
    ProcessPoolExecutor: every unfinished future fails with BrokenProcessPool,
    also those of scenes that never started.  Scenes that had not started are
    run again in a new pool; the ones that were running (one of them killed
    the worker, or was killed) are run again each in a pool of its own, so
    that a second death is that scene's: it is then failed with that reason.
    """
    def record_again(outcome: SceneOutcome) -> None:
        record(dataclasses.replace(outcome, note=outcome.note or "run again: its first worker died"))

    queue, deaths_before_any_start = list(pending), 0
    while queue:
        broken, started = _run_in_pool(queue, workers, record, progress)
        if not broken:
            return
        suspects = [scene for scene in broken if scene.name in started]
        queue = [scene for scene in broken if scene.name not in started]
        if not suspects:
            # Workers that die before they start any scene (broken environment):
            # retried twice, then the scenes are failed rather than looped on.
            deaths_before_any_start += 1
            if deaths_before_any_start > 2:
                for scene in queue:
                    record(SceneOutcome(scene, "failed", "worker processes keep dying before they start a scene",
                                        math.nan))
                return
        logger.warning("a worker process died while running %s; %s run again",
                       ", ".join(scene.label for scene in suspects) or "no scene yet",
                       "it is" if len(suspects) == 1 else "they are")
        for scene in suspects:
            again, _ = _run_in_pool([scene], 1, record_again, progress)
            if again:
                record(SceneOutcome(scene, "failed", "its worker process died twice while running it "
                                                     "(killed by a signal, or out of memory)", math.nan))


def _run_in_pool(pending: Sequence[SweepScene], workers: int, record, progress=None) -> tuple[list, set]:
    """Run scenes in one process pool; returns (scenes lost to a dead worker, names of the scenes started).

    The pool is created and fed by the calling thread, which waits here until
    it is shut down: the workers' parent-death signal (:func:`_die_with_parent`)
    fires when the thread that started them ends, so it must outlive them.
    """
    # A fork server that imported porefluid once, or spawn: never a fork of the sweep itself (its threads,
    # BLAS pool and open files).
    context = worker_context()
    event = context.Event()
    started_queue = context.SimpleQueue()
    # The workers' progress comes back through a queue that the wait loop drains.
    progress_queue = context.Queue() if progress is not None else None
    by_name = {scene.name: scene for scene in pending}
    executor = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_worker_init,
                                   initargs=(event, os.getpid(), logging.getLogger("porefluid").getEffectiveLevel(),
                                             started_queue, progress_queue, context.get_start_method() == "forkserver"))
    futures = {}
    recorded = set()
    broken: list[SweepScene] = []

    def drain() -> None:
        while progress_queue is not None:
            try:
                name, fraction = progress_queue.get_nowait()
            except queue_module.Empty:
                return
            progress(by_name[name], fraction)

    def collect(future) -> None:
        scene = futures[future]
        recorded.add(future)
        try:
            status, error, wall = future.result()
        except BrokenProcessPool:
            broken.append(scene)  # a worker died: decided by _run_with_restarts
            return
        except Exception as exc:  # noqa: BLE001 - e.g. a result that cannot be sent back
            status, error, wall = "failed", f"worker error: {type(exc).__name__}: {exc}", math.nan
        record(SceneOutcome(scene, status, error, wall))

    try:
        futures = {executor.submit(_run_one, scene): scene for scene in pending}
        remaining = set(futures)
        while remaining:
            done, remaining = wait(remaining, timeout=0.2, return_when=FIRST_COMPLETED)
            drain()
            for future in done:
                collect(future)
    except BaseException:
        # Ctrl-C, or an error of the caller's report (a closed pipe): tell the
        # running scenes to stop between steps (they write nothing), drop the
        # queued ones, wait for the workers to exit, then re-raise.
        event.set()
        executor.shutdown(wait=True, cancel_futures=True)
        for future in futures:
            if future not in recorded and future.done() and not future.cancelled():
                collect(future)
        raise
    executor.shutdown(wait=True)
    started = set()
    while not started_queue.empty():
        started.add(started_queue.get())
    return broken, started


# --------------------------------------------------------------------------- summary
def _row_of(scene: SweepScene, outcome: SceneOutcome | None) -> dict:
    from ..results.files import ResultFileError, read_result

    row = {column: "" for column in SUMMARY_COLUMNS}
    row.update(scene=scene.name, label=scene.label, file=str(scene.result_path),
               overrides="; ".join(f"{k}={_format_value(v)}" for k, v in scene.overrides))
    for key, value in scene.varied:
        row[key] = value
    status = outcome.status if outcome is not None else "not run"
    stored, problem = None, ""
    if os.path.lexists(scene.result_path):
        try:
            # The sweeps' rule (strict verify_result): an unsealed version 1 file is no result of the
            # sweep, as its scene was run again.  (Verified once: 4 ms of a D/96 file's 40 ms read.)
            stored = read_result(scene.result_path, strict=True)
        except ResultFileError as exc:  # a damaged file is a row of the table, never a crash of it
            problem = f"result file {exc.problem}"
    if stored is not None:
        attrs = stored.attributes
        summary = stored.summary
        row.update(
            C=attrs["numbers_compressibility_number"], regime=attrs["numbers_regime"],
            pressure_ratio=attrs["numbers_pressure_ratio"], packing_excess=attrs["numbers_packing_excess"],
            darcy_pressure=attrs["numbers_darcy_pressure"], gas_state_pressure=attrs["numbers_gas_state_pressure"],
            gravity_pressure=attrs["numbers_gravity_pressure"], collision_time=attrs["numbers_collision_time"],
            stop_reason=attrs["stop_reason"], n_steps=attrs["n_steps"], wall_time=attrs["wall_time"])
        for key in Summary.names():
            row[key] = summary.get(key, math.nan)
        if status == "not run":
            status = "skipped"
    row["status"] = status
    row["error"] = "; ".join(e for e in (outcome.error if outcome is not None else "", problem) if e)
    return row


def scene_table(sweep: Sweep, outcomes: Sequence[SceneOutcome] = ()) -> list[dict]:
    """One row per scene (the :data:`SUMMARY_COLUMNS` plus the varied keys), read from the result files."""
    by_name = {o.scene.name: o for o in outcomes}
    seen, rows = set(), []
    for scene in sweep.scenes:
        if scene.name in seen:
            continue
        seen.add(scene.name)
        rows.append(_row_of(scene, by_name.get(scene.name)))
    return rows


def write_summary(sweep: Sweep, outcomes: Sequence[SceneOutcome] = (), path: str | Path | None = None) -> Path:
    """Write the scene table as CSV (atomically: a reader never sees half a table)."""
    from ..results.tables import write_csv

    path = Path(path) if path is not None else sweep.summary_path
    columns = list(SUMMARY_COLUMNS[:2]) + list(sweep.varied_keys) + list(SUMMARY_COLUMNS[2:])
    write_csv(path, columns, scene_table(sweep, outcomes))
    return path
