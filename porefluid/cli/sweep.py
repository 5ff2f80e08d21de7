"""``porefluid sweep``, and what every verb that runs a sweep shares.

:func:`add_run_arguments` adds the options -j, --force and --set;
:func:`run_and_report` runs a sweep (:func:`porefluid.sweep.run_sweep`) with
one printed line per finished scene (:func:`print_progress`) and a closing
count.
"""

from __future__ import annotations

from ..studies.sweep import SceneOutcome, Sweep, load_sweep, run_sweep
from .common import UsageError


def add_run_arguments(parser, set_help: str = "override a value in every scene (repeatable)") -> None:
    """The options every command that runs scenes through a sweep shares: -j, --force, --set."""
    parser.add_argument("-j", "--jobs", type=int, default=None, help="worker processes (default: all cores)")
    parser.add_argument("--force", action="store_true",
                        help="rerun scenes whose result exists (needed after a change of the code, not of a scenario)")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help=set_help)
    parser.add_argument("--wait", action="store_true",
                        help="if another sweep runs into the same folder, wait for it (default: refuse)")


def add_command(subparsers, name: str) -> None:
    p = subparsers.add_parser(name, help="run a sweep file's scenes in parallel (done scenes are skipped)",
                              description="Run every scene of a sweep file (scenarios/sweeps/*.toml) on a "
                                          "process pool. Scenes whose result exists and is complete are "
                                          "skipped, so an interrupted sweep resumes where it stopped.")
    p.add_argument("sweep", help="sweep TOML file")
    p.add_argument("-o", "--output", help="results folder (default: the file's output key)")
    add_run_arguments(p)
    p.add_argument("--dry-run", action="store_true", help="list the scenes and their result files, run nothing")
    p.set_defaults(handler=_cmd_sweep)


def print_progress(outcome: SceneOutcome, finished: int, total: int) -> None:
    """Command-line reporter: one line per finished scene."""
    tail = f" ({outcome.wall_time:.1f} s)" if outcome.status == "done" else ""
    error = f": {outcome.error}" if outcome.error else ""
    note = f" [{outcome.note}]" if outcome.note else ""
    print(f"  [{finished}/{total}] {outcome.status:8s} {outcome.scene.label}{tail}{error}{note}", flush=True)


def run_and_report(sweep: Sweep, jobs: int | None, force: bool = False, wait: bool = False) -> list[SceneOutcome]:
    """Run a sweep with one printed line per scene and a closing count."""
    from ..results.files import prepare_output_folder

    if jobs is not None and jobs < 1:
        raise UsageError(f"-j {jobs}: need at least one worker")
    prepare_output_folder(sweep.output_dir)  # a bad folder is refused before anything runs
    print(f"{sweep.name}: {len(sweep.scenes)} scenes -> {sweep.output_dir}", flush=True)
    try:
        outcomes = run_sweep(sweep, max_workers=jobs, force=force, report=print_progress, wait=wait)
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
    outcomes = run_and_report(sweep, args.jobs, args.force, args.wait)
    return 1 if any(o.status == "failed" for o in outcomes) else 0
