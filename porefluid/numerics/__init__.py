"""The discretisation: grid, operator, one coupled step, the time loop and its trackers (FiPy).

The names below load on first use (PEP 562): a module that needs only :class:`Summary` (the result
files, the sweeps' tables, the command line's parser) does not import FiPy and SciPy's sparse solvers
with it, which take most of a second.
"""

import importlib

#: Each public name and the submodule that defines it.
_SUBMODULE_OF = {
    "Simulation": "controller", "SimulationResult": "controller", "run_scenario": "controller",
    "Cancelled": "controller", "SimulationError": "coupled_step", "PhysicalBoundsError": "coupled_step",
    "AxisymmetricGrid": "grid", "build_grid": "grid", "DarcyOperator": "operator", "DiscreteProblem": "problem",
    "Summary": "summary",
}

__all__ = ["Simulation", "SimulationResult", "run_scenario", "Cancelled", "SimulationError", "PhysicalBoundsError",
           "AxisymmetricGrid", "build_grid", "DarcyOperator", "DiscreteProblem", "Summary"]


def __getattr__(name: str):
    submodule = _SUBMODULE_OF.get(name)
    if submodule is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{submodule}"), name)
    globals()[name] = value  # (looked up once)
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
