"""``porefluid crossover``: the Darcy-to-gas crossover through C (:mod:`porefluid.crossover`)."""

from __future__ import annotations

from pathlib import Path

from ..studies.crossover import (
    DEFAULT_SWEEP,
    analyse_crossover,
    constant_rows,
    crossover_points,
    plot_crossover,
    write_crossover_csv,
)
from .common import UsageError
from .sweep import add_run_arguments, executor_of, run_and_report


def add_command(subparsers, name: str) -> None:
    p = subparsers.add_parser(name, help="sweep C over decades; peak pressure over the Darcy and gas-state estimates",
                              description="Run a C sweep (default scenarios/sweeps/crossover.toml; complete "
                                          "results are reused) and plot the peak pore pressure divided by the "
                                          "Darcy and the gas-state estimates against C.")
    p.add_argument("sweep", nargs="?", default=DEFAULT_SWEEP, help=f"sweep TOML file (default {DEFAULT_SWEEP})")
    p.add_argument("-o", "--output", help="folder for results, figure and CSV (default: the sweep's output key)")
    add_run_arguments(p)
    p.set_defaults(handler=_cmd_crossover)


def _cmd_crossover(args) -> int:
    from ..results.files import read_complete_result
    from ..studies.sweep import load_sweep

    if not Path(args.sweep).is_file():
        raise UsageError(f"{args.sweep}: no such sweep file (run from the repository root, or give the file)")
    sweep = load_sweep(args.sweep, args.output, args.set)
    motions = {scene.scenario.impactor.motion for scene in sweep.scenes}
    if motions != {"constant_speed"}:
        print("  note: some scenes have coupled motion; the impact then changes with C", flush=True)
    outcomes = run_and_report(sweep, args.jobs, args.force, wait=args.wait, quiet=args.quiet,
                              executor=executor_of(args))
    results = [r for r in (read_complete_result(s.result_path) for s in sweep.scenes) if r is not None]
    try:
        analysis = analyse_crossover(crossover_points(results))
    except ValueError as exc:
        raise UsageError(f"{args.sweep}: {exc}") from None
    figure = plot_crossover(analysis, sweep.output_dir / "crossover.png", title=sweep.name)
    table = write_crossover_csv(analysis, sweep.output_dir / "crossover.csv")
    print(f"\n  {'C':>10}  {'|P|max (Pa)':>12}  {'/ Darcy':>8}  {'/ gas':>8}  scene")
    for p in analysis.points:
        print(f"  {p.compressibility_number:10.3g}  {p.peak_pressure:12.4g}  {p.darcy_ratio:8.4f}  "
              f"{p.gas_state_ratio:8.4f}  {p.label}")
    print()
    for name, value, meaning in constant_rows(analysis):
        print(f"  {name:<14} {value:10.4g}   {meaning}")
    print(f"\n  figure: {figure}\n  table:  {table}")
    return 1 if any(o.status == "failed" for o in outcomes) else 0
