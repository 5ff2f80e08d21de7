"""``porefluid benchmark``: the cost of a time step against the floor of the problem (:mod:`porefluid.benchmark`)."""

from __future__ import annotations


def add_command(subparsers, name: str) -> None:
    p = subparsers.add_parser(name, help="time per step against the floor: one triangular solve of the same grid")
    p.add_argument("scenario", nargs="?", default="scenarios/dense_water.toml")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    p.set_defaults(handler=_cmd_benchmark)


def _cmd_benchmark(args) -> int:
    from ..scenario.loading import load_scenario
    from ..studies.benchmark import measure

    numbers = measure(load_scenario(args.scenario, args.set))
    ms = 1e3
    print(f"benchmark of {numbers['scenario']} ({numbers['n_cells']} cells, {numbers['n_steps']} steps)")
    # The README's words: a pressure solve is one solve of (c M + K) P = rhs with the cached
    # LU factor (a triangular solve plus the Woodbury contact correction); the floor is one
    # bare splu triangular solve of the same system.
    print(f"  default run, per step                   {numbers['time_per_step'] * ms:8.3f} ms "
          f"({numbers['pressure_solves_per_step']:.2f} pressure solves per step, coupling included)")
    print(f"  one pressure solve inside the run       {numbers['time_per_pressure_solve'] * ms:8.3f} ms "
          f"(triangular solve with the cached factor, contact correction included)")
    print(f"  floor: one splu triangular solve        {numbers['floor'] * ms:8.3f} ms")
    print(f"  one LU factorisation                    {numbers['factorization'] * ms:8.3f} ms "
          f"({numbers['n_factorizations']} in the run)")
    print(f"  FiPy eq.solve, per step                 {numbers['fipy_eq_solve_step'] * ms:8.3f} ms "
          f"(reassembles and refactorises every step)")
    print(f"  a step costs                            {numbers['step_over_floor']:8.2f} floors")
    print(f"  FiPy eq.solve per step / porefluid step {numbers['fipy_step_over_porefluid_step']:8.2f}")
    print(f"  peak resident memory                    {numbers['peak_memory_bytes'] / 2**20:8.1f} MiB")
    return 0
