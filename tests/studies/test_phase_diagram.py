"""The Fig. 4 phase diagram: literature bars, the scenes' predicted points, the simulated behaviour."""

import csv
import math

import numpy as np
import pytest

from porefluid.cli import main
from porefluid.scenario import load_scenario, resolve
from porefluid.studies.literature import load_literature_studies
from porefluid.studies.phase_diagram import (
    classify_motion,
    literature_points,
    study_point,
    study_scenario,
)
from tests.paths import SCENARIOS

G = 9.81  # the paper's g (porefluid.physics.constants.STANDARD_GRAVITY)



@pytest.fixture(scope="module")
def points():
    return {p.key: p for p in literature_points()}


def test_every_study_has_a_finite_range(points):
    studies = load_literature_studies()
    assert set(points) == {s.key for s in studies}
    for p in points.values():
        low, high = p.ratio_range
        assert math.isfinite(low) and math.isfinite(high) and 0 < low <= high, p.key
        assert all(math.isfinite(c) and c > 0 for c in p.compressibility_range), p.key
        assert p.packing_excess_range[0] <= p.packing_excess <= p.packing_excess_range[1] + 1e-12
        assert set(p.predicted_regimes) <= {"solid-like", "fluid-like", "dry granular"}


def test_paper_dense_water_case_is_solid_like_near_1e2(points):
    p = points["jvf2016_170um_water"]
    assert p.predicted_regimes == ("solid-like",) and p.observed_behaviour == "solid-like"
    # By hand: (eta/kappa) dphi V D / (phi0 (rho_p - rho_f) g D) for V = 1.0-5.3 m/s, C << 1.
    per_speed = 1e-3 / 3.0e-11 * 0.019 / (0.604 * 1500.0 * G)
    np.testing.assert_allclose(p.ratio_range, (per_speed * 1.0, per_speed * 5.3), rtol=1e-9)
    assert 50 < p.ratio < 500
    assert p.compressibility_range[1] < 0.01
    # The shipped scene of Fig. 1 sits in the same place.
    numbers = resolve(load_scenario(SCENARIOS / "dense_water.toml")).numbers
    assert numbers.regime == "solid-like"
    np.testing.assert_allclose(numbers.pressure_ratio, per_speed * 2.35, rtol=1e-9)


def test_gas_studies_switch_formula_at_c_equal_one(points):
    study = {s.key: s for s in load_literature_studies()}["royer2005"]
    # Caballero 2007 from 1 atm (C = 0.3) to 1/40 atm (C = 13): the bar crosses the switch.
    low_c, high_c = points["caballero2007"].compressibility_range
    assert low_c < 1.0 < high_c
    assert set(points["caballero2007"].predicted_regimes) == {"fluid-like"}
    # Royer 2005 at 1 kPa, C ~ 100: the gas-state formula.
    high = resolve(study_scenario(study, 4.4, 1.0e3)).numbers
    gas = abs(study.packing_excess) * 1.4 * 1.0e3 / (0.43 * 0.57)
    np.testing.assert_allclose(high.predicted_pore_pressure, gas, rtol=1e-9)
    np.testing.assert_allclose(high.gravity_pressure, 0.43 * (2500.0 - 1.2) * G * 0.0254, rtol=1e-9)
    # Yamamoto's evacuated chamber: deep in the gas-state regime, dry granular, as observed.
    assert points["yamamoto2006"].predicted_regimes == ("dry granular",)
    assert points["yamamoto2006"].compressibility_range[0] > 100
    assert points["royer2005"].agrees and points["yamamoto2006"].agrees


def test_the_bar_spans_the_switch_inside_the_box():
    """With the switch inside the (V, P0) box the extremes need not be at its corners."""
    study = {s.key: s for s in load_literature_studies()}["caballero2007"]
    fine = study_point(study, samples=201)
    coarse = study_point(study, samples=41)
    np.testing.assert_allclose(coarse.ratio_range, fine.ratio_range, rtol=1e-6)
    # The top of the bar is the gas-state value just past C = 1: Darcy / (phi0 (1 - phi0)) there.
    darcy = resolve(study_scenario(study, 1.7, 101325.0)).numbers
    np.testing.assert_allclose(fine.ratio_range[1], darcy.pressure_ratio / (0.41 * 0.59), rtol=1e-6)


@pytest.mark.parametrize("case, expected", [
    (dict(max_penetration=0.003, stop_time=0.0028, final_speed=0.1, collision_time=0.0009), "stopped"),
    (dict(max_penetration=0.012, stop_time=0.0094, final_speed=0.1, collision_time=0.0021), "stopped"),
    (dict(max_penetration=0.015, stop_time=0.0189, final_speed=0.1, collision_time=0.0021), "shallow crater"),
    (dict(max_penetration=0.015, stop_time=0.0189, final_speed=0.1, collision_time=math.nan), "shallow crater"),
    (dict(max_penetration=0.036, stop_time=0.0189, final_speed=0.1, collision_time=0.0021), "sank"),
    (dict(max_penetration=0.020, stop_time=math.nan, final_speed=1.1, collision_time=math.nan), "sank"),
    (dict(max_penetration=0.020, stop_time=math.nan, final_speed=0.3, collision_time=math.nan), "undecided"),
])
def test_motion_classes(case, expected):
    assert classify_motion(coupled=True, diameter=0.0252, speed=2.35, **case) == expected
    assert classify_motion(coupled=False, diameter=0.0252, speed=2.35, **case) == "prescribed"


@pytest.mark.slow
def test_command_simulates_and_flags(tmp_path, scenario_dir, capsys):
    sweep = tmp_path / "scenes.toml"
    sweep.write_text(
        f'name = "two"\noutput = "{(tmp_path / "results").as_posix()}"\n'
        f'[[scene]]\nscenario = "{(scenario_dir / "dense_water.toml").as_posix()}"\n'
        f'[[scene]]\nscenario = "{(scenario_dir / "loose_water.toml").as_posix()}"\n'
        '[set]\n"numerics.cell_size" = 0.0021\n"output.end_time" = 0.006\n', encoding="utf-8")
    out = tmp_path / "pd"
    assert main(["phase-diagram", "--scenes", str(sweep), "-o", str(out)]) == 0
    assert "run with --simulate" in capsys.readouterr().out
    assert main(["phase-diagram", "--simulate", "--scenes", str(sweep), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert (out / "phase_diagram.png").stat().st_size > 30_000
    with open(out / "scenes.csv", newline="") as handle:
        rows = {r["scene"]: r for r in csv.DictReader(handle)}
    assert rows["dense_water"]["predicted_regime"] == "solid-like"
    assert rows["dense_water"]["simulated_motion"] == "stopped" and rows["dense_water"]["motion_agrees"] == "yes"
    assert rows["loose_water"]["simulated_motion"] == "sank" and rows["loose_water"]["motion_agrees"] == "yes"
    assert float(rows["dense_water"]["simulated_Pc_over_P_grav"]) > 10
    with open(out / "literature.csv", newline="") as handle:
        literature = list(csv.DictReader(handle))
    assert len(literature) == len(load_literature_studies())
    assert "jvf2016_170um_water" in text and "DISAGREE" not in text.split("porefluid scenes")[0]


def test_shipped_scene_sweep_covers_every_scenario(scenario_dir):
    from porefluid.studies.sweep import load_sweep

    sweep = load_sweep(scenario_dir / "sweeps" / "phase_diagram.toml")
    shipped = sorted(p.stem for p in scenario_dir.glob("*.toml"))
    assert sorted(s.label for s in sweep.scenes) == shipped
