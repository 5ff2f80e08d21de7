"""``porefluid scaling``: the full simulation against the paper's reduced models (:mod:`porefluid.studies.scaling`)."""

from __future__ import annotations

from pathlib import Path

from .sweep import add_run_arguments, executor_of, run_and_report


def add_command(subparsers, name: str) -> None:
    p = subparsers.add_parser(name, help="simulation against the paper's reduced model: collapse and scaling laws",
                              description="Run the collapse scenes and the dphi x V sweep (through the sweep "
                                          "machinery: in parallel, complete results in OUTPUT/runs reused), "
                                          "then write the figure and the tables.")
    p.add_argument("--base", default="scenarios/dense_water.toml", help="medium of the sweep (default: the paper's)")
    p.add_argument("-o", "--output", default="output/scaling", help="folder for the figure, tables and runs/")
    add_run_arguments(p)
    # The old spelling of -j.
    p.add_argument("--workers", type=int, dest="jobs", help="same as -j")
    p.set_defaults(handler=_cmd_scaling)


def _cmd_scaling(args) -> int:
    from ..scenario.loading import load_scenario
    from ..studies.scaling import collapse_jobs, collapse_rows, points_of, scaling_jobs, study_sweep, write_outputs

    base = load_scenario(args.base, args.set)
    out = Path(args.output)
    collapse, scaling = collapse_jobs(base), scaling_jobs(base)
    # One sweep for both studies: the pool stays busy across them.
    sweep = study_sweep(collapse + scaling, out / "runs")
    outcomes = run_and_report(sweep, args.jobs, args.force, wait=args.wait, quiet=args.quiet,
                              executor=executor_of(args))
    points = points_of(sweep)
    rows = collapse_rows(points[:len(collapse)])
    fits = write_outputs(rows, points[len(collapse):], out)
    print("collapse on the reduced model (max |delta - delta_ref| / delta~_max over the run):")
    print(f"  {'scene':<22} {'lambda dphi':>11} {'delta_max/D':>11} {'C':>9} {'vs main ODE':>11} {'vs refined':>10}")
    for row in rows:
        p = row["point"]
        print(f"  {p.label:<22} {p.lambda_dphi:11.0f} {p.relative_penetration:11.3f} {p.compressibility_number:9.2g} "
              f"{row['deviation_main_text']:11.3f} {row['deviation_refined']:10.3f}")
    for key, fit in fits.items():
        print(f"exponents against lambda dphi ({key}, {fit['n_scenes']} scenes): "
              f"delta_max {fit['max_penetration']:+.3f}, t_end {fit['stop_time']:+.3f}, "
              f"gamma_max {fit['max_deceleration']:+.3f} (reduced model: -0.4, -0.4, +0.4)")
    print(f"wrote {out}/scaling.png, collapse.csv, sweep.csv")
    return 1 if any(o.status == "failed" for o in outcomes) else 0
