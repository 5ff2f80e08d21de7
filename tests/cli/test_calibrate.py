"""``porefluid calibrate``: the fits printed with their residuals and sources; --predictions (fake runs)."""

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
