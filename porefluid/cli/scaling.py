"""``porefluid scaling``: the full simulation against the paper's reduced models (:mod:`porefluid.studies.scaling`)."""

from __future__ import annotations

from pathlib import Path


def add_command(subparsers, name: str) -> None:
    p = subparsers.add_parser(name, help="simulation against the paper's reduced model: collapse and scaling laws")
    p.add_argument("--base", default="scenarios/dense_water.toml", help="medium of the sweep (default: the paper's)")
    p.add_argument("-o", "--output", default="output/scaling", help="folder for the figure and tables")
    p.add_argument("--workers", type=int, default=None, help="processes (default: one per core)")
    p.set_defaults(handler=_cmd_scaling)


def _cmd_scaling(args) -> int:
    from ..scenario.loading import load_scenario
    from ..studies.scaling import collapse_study, scaling_study, write_outputs

    base = load_scenario(args.base)
    collapse = collapse_study(base, workers=args.workers)
    sweep = scaling_study(base, workers=args.workers)
    fits = write_outputs(collapse, sweep, Path(args.output))
    print("collapse on the reduced model (max |delta - delta_ref| / delta~_max over the run):")
    print(f"  {'scene':<22} {'lambda dphi':>11} {'delta_max/D':>11} {'C':>9} {'vs main ODE':>11} {'vs refined':>10}")
    for row in collapse:
        p = row["point"]
        print(f"  {p.label:<22} {p.lambda_dphi:11.0f} {p.relative_penetration:11.3f} {p.compressibility_number:9.2g} "
              f"{row['deviation_main_text']:11.3f} {row['deviation_refined']:10.3f}")
    for key, fit in fits.items():
        print(f"exponents against lambda dphi ({key}, {fit['n_scenes']} scenes): "
              f"delta_max {fit['max_penetration']:+.3f}, t_end {fit['stop_time']:+.3f}, "
              f"gamma_max {fit['max_deceleration']:+.3f} (reduced model: -0.4, -0.4, +0.4)")
    print(f"wrote {args.output}/scaling.png, collapse.csv, sweep.csv")
    return 0
