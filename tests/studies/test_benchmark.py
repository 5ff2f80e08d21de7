"""porefluid.studies.benchmark on a small grid: every figure measured, and consistent with the run."""

import numpy as np
import pytest

from porefluid.numerics import run_scenario
from porefluid.scenario import load_scenario
from porefluid.studies import benchmark
from tests.paths import SCENARIOS

SMALL = ["numerics.cell_size=0.002", "numerics.growth_factor=1.2", "output.end_time=0.0005", "output.snapshots=0",
         "output.probes=[]"]


@pytest.fixture(scope="module")
def measured():
    scenario = load_scenario(SCENARIOS / "dense_water.toml", SMALL)
    with pytest.MonkeyPatch.context() as patch:
        # The medians need no half-second of repeats here: a few calls each keep the test fast.
        fast = benchmark._repeat
        patch.setattr(benchmark, "_repeat", lambda f, minimum_time=0.0, minimum_repeats=3: fast(f, 0.0, 3))
        return scenario, benchmark.measure(scenario, fipy_steps=2)


def test_every_figure_is_there_and_positive(measured):
    _, m = measured
    for key in ("run_wall_time", "time_per_step", "time_per_pressure_solve", "floor", "factorization",
                "fipy_eq_solve_step", "peak_memory_bytes"):
        assert m[key] > 0, key
    assert m["scenario"] == "dense_water"


def test_figures_describe_the_same_run(measured):
    scenario, m = measured
    again = run_scenario(scenario)  # the step count is deterministic: the benchmark ran this scene
    assert m["n_steps"] == again.diagnostics["n_steps"]
    assert m["n_cells"] == again.grid.n_cells
    assert m["n_factorizations"] == again.diagnostics["n_factorizations"]
    np.testing.assert_allclose(m["time_per_step"], m["run_wall_time"] / m["n_steps"], rtol=1e-12)
    np.testing.assert_allclose(m["step_over_floor"], m["time_per_step"] / m["floor"],
                               rtol=1e-12)
    np.testing.assert_allclose(m["fipy_step_over_porefluid_step"], m["fipy_eq_solve_step"] / m["time_per_step"],
                               rtol=1e-12)
    # A coupled step costs at least two pressure solves (the secant's two points).
    assert m["pressure_solves_per_step"] >= 2.0
