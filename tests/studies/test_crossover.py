"""The Darcy-to-gas crossover: both plateaus, their values, and where the crossover sits."""

import csv
import math

import numpy as np
import pytest

from porefluid.cli import main
from porefluid.results.files import read_result
from porefluid.studies.crossover import (
    CrossoverPoint,
    analyse_crossover,
    crossover_points,
    gas_state_limit_ratio,
)
from porefluid.studies.sweep import load_sweep, run_sweep
from tests.paths import SCENARIOS

# D/24 in the core (the shipped file uses D/48): the plateaus move by ~2 %, not their flatness.
COARSE = ["numerics.cell_size=6.875e-4"]


@pytest.fixture(scope="module")
def crossover_run(tmp_path_factory):

    path = SCENARIOS / "sweeps" / "crossover.toml"
    out = tmp_path_factory.mktemp("crossover")
    sweep = load_sweep(path, out, COARSE)
    outcomes = run_sweep(sweep)
    assert all(o.status == "done" for o in outcomes), [o.error for o in outcomes if o.error]
    results = [read_result(s.result_path) for s in sweep.scenes]
    return path, out, sweep, analyse_crossover(crossover_points(results))


@pytest.mark.slow
def test_the_sweep_spans_eight_decades_of_one_impact(crossover_run):
    _, _, sweep, analysis = crossover_run
    C = analysis.compressibility_numbers
    assert math.log10(C.max() / C.min()) >= 8.0
    assert np.all(np.diff(C) > 0)
    # One impact: same sphere, speed, grains and prescribed motion in every scene.
    darcy = [p.darcy_pressure for p in analysis.points]
    np.testing.assert_allclose(darcy, darcy[0], rtol=1e-12)
    assert {s.scenario.impactor.motion for s in sweep.scenes} == {"constant_speed"}
    assert {s.scenario.model.packing_evolution for s in sweep.scenes} == {True}


@pytest.mark.slow
def test_both_ratios_tend_to_constants(crossover_run):
    _, _, _, a = crossover_run
    darcy_low = [p.darcy_ratio for p in a.points[:3]]
    gas_high = [p.gas_state_ratio for p in a.points[-3:]]
    np.testing.assert_allclose(darcy_low, np.mean(darcy_low), rtol=0.01)
    np.testing.assert_allclose(gas_high, np.mean(gas_high), rtol=0.02)
    assert a.darcy_spread < 0.01 and a.gas_state_spread < 0.02
    # Undrained and relaxed to phi_c: chi (1 - phi0) P = ln(phi_c / phi0) exactly.
    np.testing.assert_allclose(a.gas_state_limit, 0.62 * math.log(0.62 / 0.585) / 0.035, rtol=1e-12)
    np.testing.assert_allclose(a.gas_state_constant, a.gas_state_limit, rtol=0.015)
    # Each ratio falls away on the other side: the estimates only hold on their own side.
    assert a.points[-1].darcy_ratio < 1e-3 * a.darcy_constant
    assert a.points[0].gas_state_ratio < 1e-5 * a.gas_state_constant


@pytest.mark.slow
def test_the_plateaus_are_the_reduced_models(crossover_run):
    """The C -> 0 plateau is the quasi-static solution, the C -> inf one the undrained solution."""
    path, out, sweep, a = crossover_run
    limits = load_sweep(path, out / "limits", COARSE + ["numerics.pressure_model=quasi_static"]).scenes[:1] + \
        load_sweep(path, out / "limits", COARSE + ["numerics.pressure_model=undrained"]).scenes[-1:]
    from porefluid.studies.sweep import Sweep

    run_sweep(Sweep(name="limits", output_dir=out / "limits", scenes=tuple(limits)))
    quasi_static, undrained = crossover_points([read_result(s.result_path) for s in limits])
    np.testing.assert_allclose(a.points[0].darcy_ratio, quasi_static.darcy_ratio, rtol=1e-3)
    np.testing.assert_allclose(undrained.gas_state_ratio, a.gas_state_limit, rtol=1e-3)
    np.testing.assert_allclose(a.points[-1].gas_state_ratio, undrained.gas_state_ratio, rtol=0.01)
    # So the crossover is fixed by the two limits alone: C_x = (k_g / k_D) / (phi0 (1 - phi0)) with k_g
    # the exact undrained value phi0 |ln(phi_c/phi0)| / |dphi| and k_D the quasi-static solution's.  The
    # fitted plateaus reach them to 1.5 % (k_g) and 0.1 % (k_D): measured 14.10 against 14.15 at D/24.
    from_the_limits = a.gas_state_limit / quasi_static.darcy_ratio / (0.62 * (1 - 0.62))
    np.testing.assert_allclose(a.crossover_number, from_the_limits, rtol=0.02)


@pytest.mark.slow
def test_where_the_crossover_sits(crossover_run):
    _, _, _, a = crossover_run
    phi0 = 0.62
    # For a sweep of the gas pressure P_g / P_D = 1 / (C phi0 (1 - phi0)): the asymptotes meet there.
    np.testing.assert_allclose(a.crossover_number,
                               a.gas_state_constant / a.darcy_constant / (phi0 * (1 - phi0)), rtol=0.02)
    assert 1.0 < a.crossover_number < 100.0
    assert a.darcy_band_edge < a.crossover_number < a.gas_state_band_edge
    # The paper switches at C = 1, inside the band's Darcy end; the simulated crossover is resolved.
    # These windows stay a decade wide: the paper places the switch only "at C of order one", and no
    # independent source places the band's edges more precisely (measured at D/24: C_D = 0.94,
    # C_g = 198).  Where the crossover sits, C_x, is held to its two limits in
    # test_the_plateaus_are_the_reduced_models.
    assert 0.1 < a.darcy_band_edge < 10.0 and 30.0 < a.gas_state_band_edge < 3000.0


@pytest.mark.slow
def test_command_writes_figure_and_tables(crossover_run, capsys):
    path, out, _, a = crossover_run
    assert main(["crossover", str(path), "-o", str(out)] + ["--set", COARSE[0]]) == 0
    text = capsys.readouterr().out
    assert "0 run, 19 skipped" in text and "C_x" in text
    assert (out / "crossover.png").stat().st_size > 20_000
    with open(out / "crossover.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 19
    np.testing.assert_allclose([float(r["peak_over_darcy"]) for r in rows],
                               [p.darcy_ratio for p in a.points], rtol=1e-5)
    with open(out / "crossover_constants.csv", newline="") as handle:
        constants = {r["quantity"]: float(r["value"]) for r in csv.DictReader(handle)}
    np.testing.assert_allclose(constants["C_x"], a.crossover_number, rtol=1e-5)


def test_analysis_rejects_what_it_cannot_read():
    def point(c, phi0=0.62):
        return CrossoverPoint("p", c, 1.0, 1.0, 1.0 / c, phi0, 0.585, 1.0 if c < 1 else 1.0 / c)

    with pytest.raises(ValueError, match="at least 6 scenes"):
        analyse_crossover([point(c) for c in (1e-3, 1.0, 1e3)])
    with pytest.raises(ValueError, match="share phi0"):
        analyse_crossover([point(10.0 ** k, 0.62 if k else 0.61) for k in range(-3, 4)])
    assert gas_state_limit_ratio(0.56, 0.585) == pytest.approx(0.56 * math.log(0.585 / 0.56) / 0.025)
