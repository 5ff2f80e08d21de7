"""``porefluid phase-diagram``: the paper's Fig. 4 with the literature and the shipped scenes (:mod:`porefluid.phase_diagram`)."""

from __future__ import annotations

from pathlib import Path

from ..studies.phase_diagram import (
    DEFAULT_SCENES,
    literature_points,
    plot_phase_diagram,
    scene_points,
    write_literature_csv,
    write_scene_csv,
)
from .common import UsageError
from .sweep import add_run_arguments, executor_of, run_and_report


def add_command(subparsers, name: str) -> None:
    p = subparsers.add_parser(name, help="the paper's Fig. 4: literature studies and porefluid's scenes",
                              description="Plot P_f/P_grav against dphi with the regime regions, the literature "
                                          "studies (reconstructed Table S1) and the shipped scenes; with "
                                          "--simulate, run the scenes (complete results are reused) and compare "
                                          "the predicted regime with the simulated behaviour.")
    p.add_argument("--simulate", action="store_true", help="run the scenes that have no complete result yet")
    p.add_argument("--scenes", default=DEFAULT_SCENES, help=f"sweep file of the scenes (default {DEFAULT_SCENES})")
    p.add_argument("-o", "--output", default="output/phase_diagram", help="folder of the figure and tables")
    add_run_arguments(p)
    p.set_defaults(handler=_cmd_phase_diagram)


def _cmd_phase_diagram(args) -> int:
    from ..studies.sweep import load_sweep

    if not Path(args.scenes).is_file():
        raise UsageError(f"{args.scenes}: no such sweep file (run from the repository root, or give --scenes)")
    sweep = load_sweep(args.scenes, None, args.set)
    failed = False
    if args.simulate:
        outcomes = run_and_report(sweep, args.jobs, args.force, wait=args.wait, quiet=args.quiet,
                                  executor=executor_of(args))
        failed = any(o.status == "failed" for o in outcomes)
    studies = literature_points()
    scenes = scene_points(sweep)
    out = Path(args.output)
    figure = plot_phase_diagram(studies, scenes, out / "phase_diagram.png")
    literature_table = write_literature_csv(studies, out / "literature.csv")
    scene_table = write_scene_csv(scenes, out / "scenes.csv")

    print("\nliterature (P_f/P_grav over each study's speeds and pressures, nominal dphi; inputs approximate):")
    print(f"  {'study':<22}{'dphi':>8}{'P_f/P_grav':>22}{'C':>20}  predicted -> observed")
    for s in studies:
        print(f"  {s.key:<22}{s.packing_excess:8.3f}{s.ratio_range[0]:11.3g} - {s.ratio_range[1]:<8.3g}"
              f"{s.compressibility_range[0]:10.2g} - {s.compressibility_range[1]:<8.2g}  "
              f"{'/'.join(s.predicted_regimes)} -> {s.observed_behaviour}{'' if s.agrees else '   DISAGREE'}")
    print("\nporefluid scenes (predicted from the estimates; simulated from the runs):")
    print(f"  {'scene':<28}{'dphi':>7}{'C':>9}{'P_f/P_grav':>11}  {'predicted':<13}"
          f"{'|Pc|/P_grav':>11}  {'sim. pressure':<14}{'sim. motion':<15}{'d/D':>6}{'t/t_m':>7}  flags")
    for p in scenes:
        b = p.behaviour
        flags = []
        if p.motion_agrees is False:
            flags.append(f"MOTION: expected {p.expected_motion}")
        if p.pressure_agrees is False:
            flags.append("PRESSURE regime differs")
        sim = (f"{b.contact_pressure_ratio:11.3g}  {b.pressure_regime:<14}{b.motion:<15}"
               f"{b.penetration_over_diameter:6.2f}{b.stop_over_collision_time:7.2f}") if b else \
            f"{'':11}  {'not run':<14}{'':<15}{'':6}{'':7}"
        print(f"  {p.name:<28}{p.packing_excess:7.3f}{p.compressibility_number:9.2g}{p.pressure_ratio:11.3g}  "
              f"{p.regime:<13}{sim}  {'; '.join(flags)}")
    if not any(p.behaviour for p in scenes):
        print("  (no results yet: run with --simulate to mark the simulated behaviour)")
    print(f"\n  figure: {figure}\n  tables: {literature_table}, {scene_table}")
    return 1 if failed else 0
