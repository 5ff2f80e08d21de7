"""``porefluid benchmark``: the cost of a time step against the floor of the problem.

The floor is one sparse triangular solve (a forward and a back substitution)
of the same grid's system with a reused LU factor (scipy ``splu``): no
implicit scheme can step for less.  In one process, on one machine state, the
command measures

* a default run of the scenario: wall time per step, and per pressure solve
  (one solve with the cached LU factor: a triangular solve plus the Woodbury
  correction of the contact mask; a step makes one per coupling iteration);
* the floor: ``splu(...).solve`` of the same matrix, repeated;
* what FiPy would cost if it stepped on its own: ``eq.solve`` (rebuilds and
  refactorises every call), on the same grid;
* the peak resident memory.

Only ratios measured in the same run are meaningful on a shared machine.
"""

from __future__ import annotations

import resource
import time

import numpy as np
import scipy.sparse.linalg as sparse_linalg


def _repeat(function, minimum_time: float = 0.5, minimum_repeats: int = 5) -> float:
    """Median time of ``function()`` over enough repeats to fill ``minimum_time``."""
    times = []
    start = time.perf_counter()
    while len(times) < minimum_repeats or time.perf_counter() - start < minimum_time:
        t0 = time.perf_counter()
        function()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def measure(scenario, fipy_steps: int = 3) -> dict:
    """Run the scene and the reference kernels; return the timings (s) and their ratios."""
    from ..numerics import Simulation
    from ..numerics.grid import fipy

    simulation = Simulation(scenario)
    result = simulation.run()
    d = result.diagnostics
    problem = simulation.problem
    operator = problem.operator
    medium = simulation.scene.medium
    max_time_step = simulation.scene.numerics.max_time_step
    weight = 1.5 / max_time_step
    matrix = operator.system_matrix(weight)
    rhs = np.random.default_rng(0).standard_normal(matrix.shape[0])
    t0 = time.perf_counter()
    lu = sparse_linalg.splu(matrix)
    factor_time = time.perf_counter() - t0
    triangular = _repeat(lambda: lu.solve(rhs))

    # FiPy on its own: the same equation, eq.solve every step.
    mesh = problem.grid.mesh
    pressure = fipy.CellVariable(mesh=mesh, value=0.0)
    pressure.constrain(0.0, where=mesh.facesTop)
    source = fipy.CellVariable(mesh=mesh, value=rhs / problem.grid.cell_volumes)
    mobility = fipy.CellVariable(mesh=mesh, value=medium.mobility)
    equation = (fipy.TransientTerm(coeff=medium.storage_coefficient)
                == fipy.DiffusionTerm(coeff=mobility.harmonicFaceValue) + source)
    lu_solver = fipy.LinearLUSolver()

    def fipy_step():
        equation.solve(var=pressure, dt=max_time_step, solver=lu_solver)

    fipy_step()
    fipy_time = _repeat(fipy_step, minimum_time=0.0, minimum_repeats=fipy_steps)
    per_step = d["wall_time"] / d["n_steps"]
    per_solve = d["solve_time"] / d["n_triangular_solves"]
    peak_memory = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # bytes (Linux reports KiB)
    return {
        "scenario": scenario.name,
        "n_cells": problem.grid.n_cells,
        "n_steps": d["n_steps"],
        "run_wall_time": d["wall_time"],
        "time_per_step": per_step,
        "pressure_solves_per_step": d["n_triangular_solves"] / d["n_steps"],
        "time_per_pressure_solve": per_solve,
        "floor": triangular,
        "factorization": factor_time,
        "n_factorizations": d["n_factorizations"],
        "fipy_eq_solve_step": fipy_time,
        "step_over_floor": per_step / triangular,
        "fipy_step_over_porefluid_step": fipy_time / per_step,
        "peak_memory_bytes": peak_memory,
    }
