"""``porefluid sweep``, and what every verb that runs a sweep shares.

:func:`add_run_arguments` adds the options -j, --force, --set, --wait, --quiet,
--executor and --scheduler; :func:`run_and_report` runs a sweep
(:func:`porefluid.studies.sweep.run_sweep`) with progress bars on a terminal
(:mod:`porefluid.cli.progress`), one printed line per finished scene
(:func:`progress_line`) and a closing count.
"""

from __future__ import annotations

import logging

from ..studies.sweep import SceneOutcome, Sweep, load_sweep, run_sweep
from .common import UsageError, add_quiet_argument
from .progress import multi_progress


def add_run_arguments(parser, set_help: str = "override a value in every scene (repeatable)") -> None:
    """The options every command that runs scenes through a sweep shares."""
    parser.add_argument("-j", "--jobs", type=int, default=None,
                        help="worker processes (default: all cores; with --executor dask, local workers)")
    parser.add_argument("--force", action="store_true",
                        help="rerun scenes whose result exists (needed after a change of the code, not of a scenario)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help=set_help)
    parser.add_argument("--wait", action="store_true",
                        help="if another sweep runs into the same folder, wait for it (default: refuse)")
    parser.add_argument("--executor", choices=("local", "dask"), default="local",
                        help="where scenes run: a local process pool (default) or a Dask cluster "
                             "(a local one unless --scheduler is given; needs porefluid[dask])")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="a Dask scheduler, e.g. tcp://HOST:8786 (implies --executor dask); the workers must "
                             "see the output folder (shared file system)")
    add_quiet_argument(parser)


def executor_of(args):
    """The sweep executor the options ask for (None: the local pool)."""
    scheduler = getattr(args, "scheduler", None)
    if scheduler is None and getattr(args, "executor", "local") == "local":
        return None
    from ..studies.executors import DaskExecutor

    executor = DaskExecutor(scheduler=scheduler) if scheduler is not None else DaskExecutor(n_workers=args.jobs)
    # Importing distributed (above) sets its loggers to INFO, its own configuration: a local
    # cluster then narrates every start and stop. Keep them to warnings unless -v asked for more.
    logging.getLogger("distributed").setLevel(min(logging.WARNING, logging.getLogger().getEffectiveLevel()))
    return executor


def add_command(subparsers, name: str) -> None:
    p = subparsers.add_parser(name, help="run a sweep file's scenes in parallel (done scenes are skipped)",
                              description="Run every scene of a sweep file (scenarios/sweeps/*.toml) on a "
                                          "process pool or a Dask cluster. Scenes whose result exists and "
                                          "verifies are skipped, so an interrupted sweep resumes where it stopped.")
    p.add_argument("sweep", help="sweep TOML file")
    p.add_argument("-o", "--output", help="results folder (default: the file's output key)")
    add_run_arguments(p)
    p.add_argument("--dry-run", action="store_true", help="list the scenes and their result files, run nothing")
    p.set_defaults(handler=_cmd_sweep)


def progress_line(outcome: SceneOutcome, finished: int, total: int) -> str:
    """The line printed for a finished scene."""
    tail = f" ({outcome.wall_time:.1f} s)" if outcome.status == "done" else ""
    error = f": {outcome.error}" if outcome.error else ""
    note = f" [{outcome.note}]" if outcome.note else ""
    return f"  [{finished}/{total}] {outcome.status:8s} {outcome.scene.label}{tail}{error}{note}"


def print_progress(outcome: SceneOutcome, finished: int, total: int) -> None:
    """Command-line reporter without bars: one line per finished scene."""
    print(progress_line(outcome, finished, total), flush=True)


def run_and_report(sweep: Sweep, jobs: int | None, force: bool = False, wait: bool = False, quiet: bool = False,
                   executor=None) -> list[SceneOutcome]:
    """Run a sweep with progress bars (on a terminal), one line per scene and a closing count.

    The output folder is checked (created, write-tested) before anything runs; ``wait`` waits for
    another sweep that holds the folder's lock instead of refusing.
    """
    from ..results.files import prepare_output_folder

    if jobs is not None and jobs < 1:
        raise UsageError(f"-j {jobs}: need at least one worker")
    prepare_output_folder(sweep.output_dir)  # a bad folder is refused before anything runs
    n_scenes = len({scene.name for scene in sweep.scenes})
    if not quiet:
        where = "" if executor is None else " (on a Dask cluster)"
        print(f"{sweep.name}: {n_scenes} scenes -> {sweep.output_dir}{where}", flush=True)
    try:
        with multi_progress(sweep.name, n_scenes, quiet) as display:
            outcomes = run_sweep(
                sweep, max_workers=jobs, force=force, wait=wait, executor=executor,
                report=lambda o, finished, total: display.finish(o.scene.name, progress_line(o, finished, total),
                                                                 finished),
                progress=(lambda scene, fraction: display.advance(scene.name, scene.label, fraction))
                if display.enabled else None)
    except KeyboardInterrupt:
        print(f"interrupted: completed results kept in {sweep.output_dir}; run the same command to resume")
        raise
    counts = {s: sum(o.status == s for o in outcomes) for s in ("done", "skipped", "failed")}
    print(f"  {counts['done']} run, {counts['skipped']} skipped (complete), {counts['failed']} failed; "
          f"table: {sweep.summary_path}")
    return outcomes


def _cmd_sweep(args) -> int:
    from ..studies.sweep import result_state

    sweep = load_sweep(args.sweep, args.output, args.set)
    if args.dry_run:
        for scene in sweep.scenes:
            state = result_state(scene.result_path)
            problem = "" if state in ("complete", "missing") else f"  [to run again: the file {state}]"
            print(f"  {'complete' if state == 'complete' else 'to run':8s} {scene.result_path}  "
                  f"({scene.label}){problem}")
        return 0
    outcomes = run_and_report(sweep, args.jobs, args.force, wait=args.wait, quiet=args.quiet,
                              executor=executor_of(args))
    return 1 if any(o.status == "failed" for o in outcomes) else 0
