"""``porefluid calibrate``: refit the default model's constants (:mod:`porefluid.studies.calibration`)."""

from __future__ import annotations

import math

from .common import UsageError


def add_command(subparsers, name: str) -> None:
    p = subparsers.add_parser(name, help="refit the default model's constants: C_d from the Uehara law, alpha "
                                         "from the paper's Fig. 3",
                              description="Run the default model on dry impacts (against the Uehara law) and on "
                                          "the paper's Fig. 3 conditions (against its fit), fit the inertial drag "
                                          "coefficient and the dilatancy constant, and print them with their "
                                          "residuals and sources.")
    p.add_argument("--cells", type=int, default=32, help="cells per sphere diameter (default 32)")
    p.add_argument("--rounds", type=int, default=6,
                   help="most trials of each constant (default 6; a fit stops when its next step is under 1 %%)")
    p.add_argument("-j", "--jobs", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--quick", action="store_true", help="two dry and two dense conditions at 16 cells (a check)")
    p.add_argument("--predictions", action="store_true",
                   help="no fit: the shipped constants on dry impacts the fit did not use, against the Uehara law")
    p.add_argument("--alpha", type=float, nargs="+", default=None, metavar="ALPHA",
                   help="no fit: the default model on the Fig. 3 conditions at each of these dilatancy constants, "
                        "with its residuals (e.g. the literature's 4 against the shipped 4.76)")
    p.set_defaults(handler=_cmd_calibrate)


def _print_fit(fit) -> None:
    print(f"\n{fit.name} = {fit.value:.4g}   (rms log residual {fit.rms:.3f}; {fit.source})")
    for value, rms in fit.trials:
        print(f"  trial {value:.4g}: rms log residual {rms:.3f}")
    keys = list(fit.residuals)
    print("  " + "condition".ljust(36) + "".join(f"{k:>20}" for k in keys))
    for k, label in enumerate(fit.labels):
        # round(...) + 0.0: a residual of -1e-16 prints +0.0 %, not -0.0 %.
        row = "".join(f"{round(100 * math.expm1(fit.residuals[q][k]), 1) + 0.0:+19.1f}%" for q in keys)
        print("  " + label.ljust(36) + row)


def _cmd_calibrate(args) -> int:
    from ..studies import calibration

    if args.rounds < 2:
        raise UsageError(f"--rounds: {args.rounds} is outside the allowed range (2 or more: a secant needs two trials)")
    cells = 16 if args.quick else args.cells
    if args.predictions:
        print(f"shipped C_d on dry impacts outside the fit, at {cells} cells per diameter "
              "(Uehara law, mu = tan 25 deg)")
        for row in calibration.dry_predictions(cells, workers=args.jobs):
            print(f"  {row['label']:<28} {1e3 * row['depth']:7.2f} mm   Uehara {1e3 * row['uehara_depth']:7.2f} mm   "
                  f"{100 * (row['depth'] / row['uehara_depth'] - 1):+6.1f} %   ({row['stop_reason']})")
        return 0
    dry = calibration.DRY_IMPACTS[:2] if args.quick else calibration.DRY_IMPACTS
    dense = calibration.DENSE_IMPACTS[1:3] if args.quick else calibration.DENSE_IMPACTS
    if args.alpha:
        bad = [value for value in args.alpha if not 0.0 < value < 1e3]
        if bad:
            raise UsageError(f"--alpha: {bad[0]:g} is outside the allowed range (0, 1000) of a dilatancy constant")
        print(f"the default model at given alpha, {len(dense)} Fig. 3 conditions at {cells} cells per diameter")
        for value in args.alpha:
            _print_fit(calibration.evaluate_dilatancy_constant(value, cells, dense, args.jobs))
        return 0
    print(f"calibrating at {cells} cells per diameter: {len(dry)} dry impacts, {len(dense)} dense ones")
    drag = calibration.fit_drag_coefficient(cells, dry, args.jobs, rounds=args.rounds)
    _print_fit(drag)
    alpha = calibration.fit_dilatancy_constant(cells, dense, args.jobs, drag_coefficient=drag.value,
                                               rounds=args.rounds)
    _print_fit(alpha)
    print("\n  the reference's rest depth against the static sinking depth (Uehara law at V = 0, immersed weights;"
          "\n  near 1, gravity, which the refined model leaves out, governs the end of the stop):")
    for impact in dense:
        reference = calibration.dense_reference(impact)["max_penetration"]
        static = calibration.static_sinking_depth(impact)
        print(f"  {impact.label:<36}{1e3 * reference:7.2f} mm / {1e3 * static:5.2f} mm = {reference / static:4.2f}")
    print(f"\nshipped (porefluid.physics.presets): put drag_coefficient = {drag.value:.3g}, "
          f"dilatancy_constant = {alpha.value:.3g}")
    return 0
