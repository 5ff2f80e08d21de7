"""The ``porefluid`` command: the core verbs (run, info, plot, export, shape-factor, keys) and :func:`main`.

The other verbs live beside this module in :mod:`porefluid.cli`
(:data:`EXTERNAL_COMMANDS`).  The command line is the only code that prints
or exits.

Exit codes: 0 success; 1 a run failed (numerical or physical-bound error, a
full disk or another I/O error, a sweep folder in use, an internal error); 2
bad input (scenario file, key or value, output path, result file; one line on
stderr, no output file); 130 interrupted.  Every failure is one line on
stderr; a traceback only with ``--debug`` or the environment variable
``POREFLUID_DEBUG=1``.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
import traceback
from pathlib import Path

from .. import __version__
from ..extras import MissingExtraError
from ..scenario.loading import load_scenario
from ..scenario.schema import ScenarioError
from .common import UsageError, add_quiet_argument, model_constants_table, numbers_table, print_rows, summary_rows
from .progress import SceneBar

logger = logging.getLogger("porefluid")

#: Environment variable that asks for tracebacks (as ``--debug`` does), e.g. POREFLUID_DEBUG=1.
DEBUG_VARIABLE = "POREFLUID_DEBUG"
#: Cells per contact radius that ``shape-factor --cells`` accepts: 1 gives N 40 % off; 256 takes 35 s.
SHAPE_FACTOR_CELLS = (2, 256)

#: Verbs in their own modules of porefluid.cli: name -> "module:function that adds the sub-parser".
EXTERNAL_COMMANDS = {
    "benchmark": "porefluid.cli.benchmark:add_command",
    "scaling": "porefluid.cli.scaling:add_command",
    "report": "porefluid.cli.reports:add_command",
    "sweep": "porefluid.cli.sweep:add_command",
    "compare": "porefluid.cli.compare:add_command",
    "crossover": "porefluid.cli.crossover:add_command",
    "phase-diagram": "porefluid.cli.phase_diagram:add_command",
    "calibrate": "porefluid.cli.calibrate:add_command",
}


# --------------------------------------------------------------------------- verbs
def _cmd_info(args) -> int:
    from ..scenario.feasibility import validity_warnings
    from ..scenario.resolve import resolve

    scenario = load_scenario(args.scenario, args.set)
    print(f"{scenario.name}: {scenario.description.strip().splitlines()[0] if scenario.description.strip() else ''}")
    scene = resolve(scenario)
    print_rows(numbers_table(scene.numbers) + model_constants_table(scene.medium))
    for warning in validity_warnings(scene):
        print(f"  warning: {warning}")
    return 0


def default_output_path(scenario, output: str | None) -> Path:
    return Path(output) if output else Path("output") / f"{scenario.name}.h5"


def _check_new_file(path: Path, overwrite: bool) -> None:
    """A file the run adds beside its result (the ParaView sidecar, the --plot figure): not replaced unasked."""
    from ..results.files import OutputPathError

    if path.is_dir():
        raise OutputPathError(path, "is a folder")
    if os.path.lexists(path) and not overwrite:
        raise OutputPathError(path, "already exists; not replaced", exists=True)


def _cmd_run(args) -> int:
    from ..results.files import prepare_result_path, write_result
    from ..results.xdmf import xdmf_path_of
    from ..scenario.feasibility import check_feasible
    from ..scenario.resolve import resolve

    scenario = load_scenario(args.scenario, args.set)
    scene = resolve(scenario)
    check_feasible(scene)  # refused here (exit 2) before any folder is made
    # The output path is checked, its folder created and tested for writing,
    # before any time is spent on the simulation; so are the files written beside it.
    path = prepare_result_path(default_output_path(scenario, args.output), overwrite=args.overwrite)
    if scenario.output.snapshots > 0:
        _check_new_file(xdmf_path_of(path), args.overwrite)
    if args.plot:
        _check_new_file(path.with_suffix(".png"), args.overwrite)
    from ..numerics import run_scenario
    from ..results.xdmf import write_xdmf

    bar = SceneBar(scenario.name, args.quiet)
    try:
        result = run_scenario(scene, progress=bar)
    finally:
        bar.close()
    write_result(path, result)
    print(f"{scenario.name}: wrote {path}")
    if len(result.snapshot_times):
        # After write_result has sealed the result: the sidecar only points into it (a few kB of
        # XML that ParaView opens as it is), so the result's digest does not depend on it.
        print(f"  for ParaView: {write_xdmf(path)}")
    print_rows(summary_rows(result))
    if args.plot:
        from ..results.figures import plot_result
        from ..results.files import read_result

        figure = plot_result(read_result(path), path.with_suffix(".png"))
        print(f"  figure: {figure}")
    return 0


def _cmd_plot(args) -> int:
    from ..results.figures import plot_result, plot_trajectories
    from ..results.files import read_result

    results = [read_result(p) for p in args.results]
    if args.output:
        out = Path(args.output)
    elif len(results) == 1:
        out = Path(args.results[0]).with_suffix(".png")
    else:
        out = Path("output") / "trajectories.png"
    if len(results) == 1 and not args.trajectories_only:
        plot_result(results[0], out)
    else:
        plot_trajectories(results, out)
    print(f"wrote {out}")
    return 0


def _cmd_export(args) -> int:
    from ..results.files import verify_result
    from ..results.xdmf import write_xdmf

    if args.output and len(args.results) > 1:
        raise UsageError("-o names one sidecar: give one result with it")
    if args.output and Path(args.output).suffix not in (".xmf", ".xdmf"):
        raise UsageError(f"-o {args.output}: the sidecar must end in .xmf or .xdmf")
    for item in args.results:
        path = Path(item)
        # What a reader accepts (read_result's rule): a verified result, or a version 1 file.
        verify_result(path, allow_unsealed_version_1=True)
        try:
            written = write_xdmf(path, args.output)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        print(f"wrote {written}")
    return 0


def _cmd_shape_factor(args) -> int:
    from ..numerics.shape_factor import richardson_extrapolation, shape_factor, tabulated_shape_factor
    from ..physics.kernels import SHAPES

    low, high = SHAPE_FACTOR_CELLS
    for n in args.cells:
        if not low <= n <= high:
            raise UsageError(f"--cells {n}: cells per contact radius must be in [{low}, {high}]")

    if not 0.5 <= args.extent <= 10.0:
        raise UsageError(f"--extent {args.extent}: the kernel's radius in contact radii must be in [0.5, 10]")
    lateral_extent = args.lateral_extent if args.lateral_extent is not None else args.extent
    if not 0.5 <= lateral_extent <= 20.0:
        raise UsageError(f"--lateral-extent {lateral_extent}: the half spheroid's top radius in contact radii "
                         "must be in [0.5, 20]")
    for shape in SHAPES:
        aspect = lateral_extent / args.extent if shape == "half_spheroid" else 1.0
        if shape == "half_spheroid" and args.lateral_extent is None:
            continue  # without --lateral-extent it is the hemisphere
        values = [shape_factor(shape, n, extent=args.extent, aspect=aspect).value for n in args.cells]
        reference = tabulated_shape_factor(shape, args.extent, aspect, tolerance=1e-3)
        size = f"extent {args.extent:g} a" + (f", {lateral_extent:g} a wide" if shape == "half_spheroid" else "")
        print(f"{shape} ({size}): reference (continuum) N = "
              + (f"{reference:.4f}" if reference is not None else "not tabulated"))
        for n, v in zip(args.cells, values):
            print(f"  {n:4d} cells per contact radius: N = {v:.6f}")
        if len(values) >= 3:
            limit, order = richardson_extrapolation(values[-3:])
            print(f"  Richardson extrapolation: N = {limit:.4f} (observed order {order:.2f})")
    return 0


#: The lines that enclose the generated key table in a Markdown file (the README's "Scenario files").
KEYS_START, KEYS_END = "<!-- keys:start -->", "<!-- keys:end -->"


def replace_key_block(text: str, table: list[str], source: str = "<text>") -> str:
    """``text`` with the lines between :data:`KEYS_START` and :data:`KEYS_END` replaced by ``table``."""
    start, end = text.find(KEYS_START), text.find(KEYS_END)
    if start < 0 or end < start:
        raise UsageError(f"{source}: no {KEYS_START} ... {KEYS_END} block to replace")
    return text[:start] + KEYS_START + "\n" + "\n".join(table) + "\n" + text[end:]


def _cmd_keys(args) -> int:
    from ..scenario.schema import key_table

    if args.readme is None:
        print("\n".join(key_table()))
        return 0
    from ..results.files import atomic_path

    path = Path(args.readme)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"{path}: cannot be read: {exc.strerror}") from None
    updated = replace_key_block(text, key_table(), str(path))
    if updated == text:
        print(f"{path}: the key table is up to date")
        return 0
    with atomic_path(path) as temporary:
        temporary.write_text(updated, encoding="utf-8")
    print(f"{path}: key table regenerated")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="porefluid",
        description="Pore-pressure feedback in sphere impacts on fluid-saturated granular beds.")
    parser.add_argument("--version", action="version", version=f"porefluid {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="log more (-vv for debug)")
    parser.add_argument("--debug", action="store_true",
                        help=f"on an error, print its traceback (also: environment variable {DEBUG_VARIABLE}=1)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars and no line per scene")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def scenario_args(p):
        p.add_argument("scenario", help="scenario TOML file")
        p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                       help="override a scenario value (repeatable), e.g. --set impactor.speed=3.0")

    p = sub.add_parser("run", help="run one scene and write its HDF5 result")
    scenario_args(p)
    p.add_argument("-o", "--output", help="result file (default output/<name>.h5)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing result file (without it, an existing file is never replaced)")
    p.add_argument("--plot", action="store_true", help="also write a PNG figure beside the result")
    add_quiet_argument(p)
    p.set_defaults(handler=_cmd_run)

    p = sub.add_parser("info", help="dimensionless numbers and the predicted regime, without solving")
    scenario_args(p)
    p.set_defaults(handler=_cmd_info)

    p = sub.add_parser("plot", help="figure of one result, or trajectories of several")
    p.add_argument("results", nargs="+", help="result .h5 files")
    p.add_argument("-o", "--output", help="PNG file")
    p.add_argument("--trajectories-only", action="store_true")
    p.set_defaults(handler=_cmd_plot)

    p = sub.add_parser("export", help="XDMF sidecars, so that ParaView opens results on the real (r, z) grid",
                       description="Write RESULT.xmf beside each RESULT.h5: an XDMF description of the "
                                   "pressure (and packing) snapshots on the graded (r, z) grid, read by "
                                   "ParaView's Xdmf reader. porefluid run writes it already.")
    p.add_argument("results", nargs="+", help="result .h5 files (format version 1 or 2)")
    p.add_argument("-o", "--output", help="the .xmf file (one result only; default beside it)")
    p.set_defaults(handler=_cmd_export)

    p = sub.add_parser("keys", help="every scenario key with its unit, default, allowed range and meaning")
    p.add_argument("--readme", metavar="FILE", default=None,
                   help=f"rewrite the table between {KEYS_START} and {KEYS_END} in FILE instead of printing it")
    p.set_defaults(handler=_cmd_keys)

    p = sub.add_parser("shape-factor", help="normalisation N of the shear-rate kernels, from the discrete problem")
    p.add_argument("--cells", type=int, nargs="+", default=[16, 32, 64],
                   help=f"cells per contact radius, {SHAPE_FACTOR_CELLS[0]} to {SHAPE_FACTOR_CELLS[1]}")
    p.add_argument("--extent", type=float, default=1.0,
                   help="the kernel's radius in contact radii (the paper's 1; the default preset's 2.0802)")
    p.add_argument("--lateral-extent", type=float, default=None,
                   help="also the half spheroid this wide at its top, in contact radii (the default preset's 6.0439)")
    p.set_defaults(handler=_cmd_shape_factor)

    for name, target in EXTERNAL_COMMANDS.items():
        module_name, function = target.split(":")
        getattr(importlib.import_module(module_name), function)(sub, name)
    # --debug is accepted before or after the verb (SUPPRESS: the verb's parser
    # must not reset what the main parser read).
    for verb in sub.choices.values():
        verb.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    return parser


def _debug_requested(args) -> bool:
    return bool(getattr(args, "debug", False)) or os.environ.get(DEBUG_VARIABLE, "").strip() not in ("", "0")


def _fail(message: str, code: int, debug: bool) -> int:
    """Print one line (the traceback first, if asked for) and return the exit code."""
    from ..scenario.schema import one_line

    if debug:
        traceback.print_exc(file=sys.stderr)
    print(one_line(message), file=sys.stderr)
    return code


def _silence_stdout() -> None:
    """After a closed pipe (``porefluid ... | head``) no later write (exit's flush) may fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # stdout without a file descriptor (captured in tests)
        pass


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = _debug_requested(args)
    logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2), format="%(levelname)s %(name)s: %(message)s")
    if debug:  # porefluid's own debug messages, not those of matplotlib or FiPy
        logging.getLogger("porefluid").setLevel(logging.DEBUG)
    hint = f" (run with --debug, or {DEBUG_VARIABLE}=1, for the traceback)"
    from ..results.files import OutputPathError, ResultFileError
    from ..studies.sweep import SweepLockedError

    try:
        code = int(args.handler(args) or 0)
        sys.stdout.flush()  # here, not at exit, so that a closed pipe is handled below
        return code
    except (ScenarioError, UsageError, ResultFileError, MissingExtraError) as exc:
        return _fail(f"error: {exc}", 2, debug)
    except OutputPathError as exc:
        return _fail(f"error: {exc}" + (" (pass --overwrite to replace it)" if exc.exists else ""), 2, debug)
    except KeyboardInterrupt:
        print("\ninterrupted: the running scene was not written; finished result files are complete",
              file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of our output went away (| head): nothing left to say to it.
        _silence_stdout()
        return 1
    except SweepLockedError as exc:
        return _fail(f"error: {exc}", 1, debug)
    except MemoryError:
        return _fail("error: out of memory; coarsen numerics.cell_size or close other programs" + hint, 1, debug)
    except OSError as exc:  # a full disk, an I/O error: the previous file under that name is intact
        where = f"{exc.filename}: " if exc.filename else ""
        return _fail(f"error: {where}{exc.strerror or exc}", 1, debug)
    except Exception as exc:  # noqa: BLE001 - a failed run or a bug: one line, exit 1
        from ..numerics import SimulationError

        if isinstance(exc, SimulationError):
            return _fail(f"run failed: {exc}", 1, debug)
        return _fail(f"error: internal error: {type(exc).__name__}: {exc}" + hint, 1, debug)


if __name__ == "__main__":
    sys.exit(main())
