"""porefluid: pore-pressure feedback in sphere impacts on fluid-saturated granular beds.

The compressible Darcy--Reynolds equation of Jerome, Vandenberghe & Forterre
(2016), solved with FiPy on an axisymmetric grid and coupled to the sphere's
motion; SI units everywhere.  The public API below gathers the subpackages'
own; each name is imported on first use, so ``import porefluid`` stays light
(FiPy is loaded only when a solver is needed).
"""

from __future__ import annotations

import importlib

__version__ = "0.3.0"

#: Public name -> the module that defines it.
_API = {
    "load_scenario": "scenario", "parse_scenario": "scenario", "Scenario": "scenario",
    "ScenarioError": "scenario", "resolve": "scenario", "Scene": "scenario", "check_feasible": "scenario",
    "run_scenario": "numerics", "Simulation": "numerics", "SimulationResult": "numerics", "Summary": "numerics",
    "SimulationError": "numerics", "PhysicalBoundsError": "numerics", "Cancelled": "numerics",
    "write_result": "results", "read_result": "results", "is_complete_result": "results",
    "StoredResult": "results", "verify_result": "results", "ResultFileError": "results",
    "open_result": "results.xarray_view", "write_xdmf": "results.xdmf",
    "load_sweep": "studies.sweep", "run_sweep": "studies.sweep", "Sweep": "studies.sweep",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        value = getattr(importlib.import_module(f".{_API[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'porefluid' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
