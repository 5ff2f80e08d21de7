"""``porefluid compare``: several scenes, one figure and one table side by side (:mod:`porefluid.compare`)."""

from __future__ import annotations

import re
from pathlib import Path

from ..studies.compare import (
    comparison_rows,
    format_table,
    plot_comparison,
    write_comparison_csv,
)
from .common import UsageError
from .sweep import add_run_arguments, executor_of, run_and_report


def add_command(subparsers, name: str) -> None:
    p = subparsers.add_parser(name, help="run or read several scenes; one figure and one table side by side",
                              description="Compare scenes: scenario files are run (in parallel; complete "
                                          "results are reused), sweep files contribute all their scenes, "
                                          ".h5 results are read as they are.")
    p.add_argument("inputs", nargs="+", metavar="SCENARIO_OR_RESULT",
                   help="scenario .toml, sweep .toml or result .h5 files")
    p.add_argument("-o", "--output", help="folder for results, figure and table (default output/compare/<name>)")
    p.add_argument("--name", help="name of the comparison (figure and table file names)")
    add_run_arguments(p, set_help="override a value in every scene that is run (repeatable)")
    p.set_defaults(handler=_cmd_compare)


def _cmd_compare(args) -> int:
    from ..results.files import read_complete_result, read_result, verify_result
    from ..studies.sweep import Sweep, is_sweep_file, load_sweep, sweep_of_scenarios

    kinds = []
    for item in args.inputs:
        path = Path(item)
        if path.suffix in (".h5", ".hdf5"):
            verify_result(path, allow_unsealed_version_1=True)  # read_result's rule: refused in one line
            kinds.append(("result", path))
        elif path.suffix == ".toml":
            if not path.is_file():
                raise UsageError(f"{path}: no such file")
            kinds.append(("sweep" if is_sweep_file(path) else "scenario", path))
        else:
            raise UsageError(f"{path}: expected a scenario or sweep .toml, or a result .h5")
    sweeps = [p for kind, p in kinds if kind == "sweep"]
    if args.name:
        name = args.name
    elif len(kinds) == 1 and sweeps:
        name = sweeps[0].stem
    else:
        name = "_vs_".join(p.stem for _, p in kinds)[:80]
    name = re.sub(r"[^A-Za-z0-9_.=+-]+", "-", name)
    if args.output:
        out = Path(args.output)
    elif len(kinds) == 1 and sweeps:
        out = load_sweep(sweeps[0]).output_dir
    else:
        out = Path("output") / "compare" / name

    # Every scene to run goes into one sweep, so that they share one process pool.
    per_input = []
    for kind, path in kinds:
        if kind == "sweep":
            per_input.append(load_sweep(path, out, args.set).scenes)
        elif kind == "scenario":
            per_input.append(sweep_of_scenarios([path], out, overrides=args.set).scenes)
        else:
            per_input.append(())
    scenes = tuple(scene for group in per_input for scene in group)
    outcomes = (run_and_report(Sweep(name=name, output_dir=out, scenes=scenes), args.jobs, args.force,
                               wait=args.wait, quiet=args.quiet, executor=executor_of(args))
                if scenes else [])
    failed = {o.scene.name for o in outcomes if o.status in ("failed", "cancelled")}

    results = []
    for (kind, path), group in zip(kinds, per_input):
        if kind == "result":
            results.append(read_result(path))
        for scene in group:
            stored = read_complete_result(scene.result_path) if scene.name not in failed else None
            if stored is not None:
                results.append(stored)
    if not results:
        raise UsageError("no scene produced a result; nothing to compare")
    rows = comparison_rows(results)
    figure = plot_comparison(results, out / f"{name}.png", title=name)
    table = write_comparison_csv(rows, out / f"{name}.csv")
    print()
    for line in format_table(rows):
        print("  " + line)
    print(f"\n  figure: {figure}\n  table:  {table}")
    return 1 if failed else 0
