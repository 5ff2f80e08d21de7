"""``porefluid calibrate``: the fits printed with their residuals and sources; --predictions (fake runs)."""

import math

from porefluid.cli.main import main
from porefluid.physics.presets import PRESET_VALUES
from porefluid.studies import calibration
from tests.studies.test_calibration import _synthetic_runs


def test_the_command_prints_the_constants_and_their_residuals(monkeypatch, capsys):
    def fake(scenarios, workers=None):
        scenarios = list(scenarios)
        if scenarios[0].name.startswith("dry"):
            return _synthetic_runs(3.0, -0.4, "drag")(scenarios)
        return _synthetic_runs(6.0, -0.3, "alpha")(scenarios)
    monkeypatch.setattr(calibration, "run_all", fake)
    assert main(["calibrate", "--quick", "-j", "1"]) == 0
    out = capsys.readouterr().out
    assert "drag_coefficient = 3 " in out and "dilatancy_constant = 6 " in out
    assert "Uehara et al., PRL 90, 194301" in out and "Fig. 3 and Methods" in out
    assert "steel 25.4 mm at 4.4 m/s" in out and "+0.0%" in out
    # Each dense reference's rest depth against the static sinking depth (the quick set: dphi 0.005 and 0.019).
    assert "static sinking depth" in out
    assert "6.14 mm /  6.26 mm = 0.98" in out and "3.17 mm /  6.26 mm = 0.51" in out
    assert main(["calibrate", "--predictions", "-j", "1"]) == 0
    out = capsys.readouterr().out
    # The predictions use the shipped C_d; with the fake law at best 3.0 their residuals are (C_d / 3)^-0.4 - 1.
    expected = 100 * ((PRESET_VALUES["default"]["drag_coefficient"] / 3.0) ** -0.4 - 1)
    assert f"{expected:+6.1f} %" in out and "nylon 38.1 mm at 2.5 m/s" in out


def test_alpha_evaluates_given_constants_without_a_fit(monkeypatch, capsys):
    seen = []

    def fake(scenarios, workers=None):
        scenarios = list(scenarios)
        seen.append(scenarios[0].model.dilatancy_constant)
        return _synthetic_runs(6.0, -0.3, "alpha")(scenarios)
    monkeypatch.setattr(calibration, "run_all", fake)
    assert main(["calibrate", "--quick", "-j", "1", "--alpha", "6", "4"]) == 0
    out = capsys.readouterr().out
    assert seen == [6.0, 4.0]  # one run set per constant, no fit
    assert "dilatancy_constant = 6   (rms log residual 0.000" in out
    expected = 0.3 * abs(math.log(4.0 / 6.0))  # every residual is -0.3 log(alpha / 6)
    assert f"dilatancy_constant = 4   (rms log residual {expected:.3f}" in out


def test_alpha_out_of_range_is_a_usage_error(capsys):
    assert main(["calibrate", "--alpha", "0"]) == 2
    err = capsys.readouterr().err
    assert "--alpha" in err and "(0, 1000)" in err
