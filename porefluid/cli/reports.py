"""``porefluid report accuracy|stability|iteration``: the verification reports of :mod:`porefluid.reports`."""

from __future__ import annotations

import os
from pathlib import Path

from ..reports import DEFAULT_OUTPUT, STABILITY_CELLS
from .common import UsageError, add_quiet_argument
from .progress import multi_progress


def add_command(subparsers, name: str) -> None:
    """Add ``porefluid report {accuracy,stability,iteration} [--quick] [--force] [--quiet]``."""
    p = subparsers.add_parser(name, help="accuracy (error against cost), stability (extreme scenes) or "
                                         "iteration (its error against the time error) report",
                              description="Run a verification report. Each run is kept in OUTPUT_DIR/runs and "
                                          "reused the next time (--force runs everything again).")
    p.add_argument("kind", choices=("accuracy", "stability", "iteration"),
                   help="which report (iteration: the stability grid's scenes, each run three ways)")
    p.add_argument("--quick", action="store_true",
                   help="coarser ladders / grid: a few minutes (what CI runs)")
    p.add_argument("--output-dir", default=str(DEFAULT_OUTPUT), help="folder of the tables and figure")
    p.add_argument("--force", action="store_true",
                   help="run every scene again, even when its kept run exists (after a change of the code)")
    p.add_argument("--liquid", default="scenarios/dense_water.toml",
                   help="accuracy: the C << 1 scene (space/time ladders, quasi_static against transient)")
    p.add_argument("--gas", default="scenarios/glass170_air.toml",
                   help="accuracy: the gas scene with C of order 0.1-1 (space/time ladders)")
    p.add_argument("--undrained", default="scenarios/powder50_air_vacuum.toml",
                   help="accuracy: the C >> 1 scene (undrained against transient)")
    p.add_argument("-j", "--jobs", type=int, default=None,
                   help="stability, iteration: scenes judged at once, in as many processes (default: all cores); the "
                        "accuracy report runs one at a time, since it measures the runs' wall time")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a key in every scene of the report, e.g. --set model.preset='\"paper\"' for "
                        "the paper's law (repeatable; kept runs are told apart by their scenario)")
    add_quiet_argument(p)
    p.set_defaults(handler=_cmd_report)


def _line(label: str, status: str, wall_time: float, finished: int, total: int) -> str:
    tail = f" ({wall_time:.1f} s)" if status in ("done", "failed") else ""
    return f"  [{finished}/{total}] {status:8s} {label}{tail}"


def _cmd_report(args) -> int:
    from ..reports.cache import ReportRuns
    from ..scenario.loading import load_scenario

    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs: {args.jobs} is outside the allowed range (1 or more)")
    out = Path(args.output_dir)
    quiet = getattr(args, "quiet", False)
    if args.kind == "accuracy":
        from ..reports import accuracy

        scenes = [load_scenario(path, args.set) for path in (args.liquid, args.gas, args.undrained)]
        plan = accuracy.QUICK_PLAN if args.quick else accuracy.FULL_PLAN
        total = accuracy.planned_runs(scenes[0], scenes[2], plan)
    else:
        from ..reports import iteration, stability

        cells = STABILITY_CELLS["quick" if args.quick else "full"]
        design = stability.design(cells, args.set)
        total = len(design)
    with multi_progress(f"report {args.kind}", total, quiet, unit="run") as display:
        runs = ReportRuns(folder=out / "runs", force=args.force, total=total,
                          progress=(lambda label, fraction: display.advance(label, label, fraction))
                          if display.enabled else None,
                          report=lambda label, status, wall, finished, n: display.finish(
                              label, _line(label, status, wall, finished, n), finished))
        if args.kind == "accuracy":
            report = accuracy.accuracy_report(*scenes, plan=plan, runs=runs)
        else:
            judge = stability.stability_report if args.kind == "stability" else iteration.iteration_report
            report = judge(cells, design, runs, workers=args.jobs or os.cpu_count() or 1)
    if args.kind == "accuracy":
        print(accuracy.render_text(report))
        paths = accuracy.write_outputs(report, out)
        failed = 0
    else:
        module = stability if args.kind == "stability" else iteration
        print(module.render_text(report))
        paths = module.write_outputs(report, out)
        failed = len(report.outcomes) - report.n_passed
    if runs.reused:
        print(f"{runs.reused} of {total} runs reused from {out / 'runs'} (--force runs them again)")
    for path in paths.values():
        print(f"wrote {path}")
    return 1 if failed else 0
