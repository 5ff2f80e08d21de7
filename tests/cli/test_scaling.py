"""``porefluid scaling`` end to end, on a tiny study (one collapse scene, three sweep scenes, coarse cells)."""

import csv
import functools

import numpy as np
import pytest

from porefluid.cli import main
from porefluid.studies import scaling
from tests.paths import SCENARIOS


@pytest.fixture
def tiny_study(monkeypatch, tmp_path):
    # The paper's dense case only, and dphi 0.02..0.05 at 1 m/s: delta_max/D = 0.06..0.08, all in the
    # small-penetration fit (which needs three scenes).
    monkeypatch.setattr(scaling, "COLLAPSE_SCENES", scaling.COLLAPSE_SCENES[:1])
    # (The command builds its scenes with scaling_jobs and runs them as one sweep.)
    monkeypatch.setattr(scaling, "scaling_jobs", functools.partial(
        scaling.scaling_jobs, packing_excesses=(0.02, 0.03, 0.05), speeds=(1.0,)))
    base = tmp_path / "coarse_dense.toml"
    base.write_text((SCENARIOS / "dense_water.toml").read_text() +
                    "\n[numerics]\ncell_size = 0.002\ngrowth_factor = 1.2\n", encoding="utf-8")
    return base, tmp_path / "out"


@pytest.mark.slow
def test_scaling_command_writes_the_figure_and_tables(tiny_study, capsys):
    base, out = tiny_study
    assert main(["scaling", "--base", str(base), "-o", str(out), "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert (out / "scaling.png").stat().st_size > 20_000
    with open(out / "collapse.csv", newline="") as handle:
        collapse = list(csv.DictReader(handle))
    with open(out / "sweep.csv", newline="") as handle:
        sweep = list(csv.DictReader(handle))
    assert [r["scene"] for r in collapse] == ["paper dense case"]
    assert list(collapse[0]) == list(scaling.COLLAPSE_COLUMNS)
    assert [r["scene"] for r in sweep] == ["dphi=0.02 V=1", "dphi=0.03 V=1", "dphi=0.05 V=1"]
    # What is printed is what is written: the collapse row and the exponents fitted on sweep.csv.
    assert "paper dense case" in printed and "vs refined" in printed
    lam = np.array([float(r["lambda_dphi"]) for r in sweep])
    depth = np.array([float(r["delta_max_over_D"]) for r in sweep])
    slope = np.polyfit(np.log(lam), np.log(depth), 1)[0]
    assert f"delta_max {slope:+.3f}" in printed
    assert "3 scenes" in printed and f"wrote {out}/scaling.png" in printed
    # Even this coarse, the collapse is the refined model's to a few per cent (D/12.6 cells).
    assert float(collapse[0]["deviation_refined"]) < 0.05
