"""The reports keep their runs and reuse them, as sweeps reuse complete results."""

import numpy as np
import pytest

from porefluid.reports import cache as cache_module
from porefluid.reports import measure as measure_module
from porefluid.reports import stability
from porefluid.reports.cache import ReportRuns
from porefluid.reports.measure import SamplingWindow
from porefluid.scenario import load_scenario
from tests.paths import SCENARIOS

TINY = ["impactor.motion=constant_speed", "numerics.cell_size=0.0021", "domain.radius=0.03", "domain.depth=0.03",
        "output.end_time=1e-3", "output.snapshots=2", "output.probes=[[0.0, -0.01]]"]


def test_a_kept_measurement_is_reused_and_equal(tmp_path, monkeypatch):
    scenario = load_scenario(SCENARIOS / "dense_water.toml", TINY)
    window = SamplingWindow(extent=scenario.impactor.diameter, n=8)
    events = []
    runs = ReportRuns(folder=tmp_path, total=1, progress=lambda label, f: events.append(("progress", label, f)),
                      report=lambda label, status, wall, done, total: events.append((status, done, total)))
    first = runs.measure(scenario, "tiny", window, [5e-4])
    assert ("done", 1, 1) in events and any(e[0] == "progress" and e[2] == 1.0 for e in events)
    assert len(list(tmp_path.glob("measure-tiny-*.h5"))) == 1

    def no_solving(*args, **kwargs):
        raise AssertionError("the kept run should have been reused")

    monkeypatch.setattr(measure_module, "measure", no_solving)
    again = ReportRuns(folder=tmp_path)
    second = again.measure(scenario, "tiny", window, [5e-4])
    assert again.reused == 1
    for name in ("fields", "time", "contact_pressure", "probe_pressure", "field_times"):
        np.testing.assert_array_equal(getattr(second, name), getattr(first, name))
    for name in ("max_penetration", "peak_pressure", "wall_time", "n_steps", "n_cells", "pressure_model"):
        assert getattr(second, name) == getattr(first, name)
    assert second.summary == pytest.approx(first.summary, nan_ok=True)
    # A different sampling time is a different measurement: it must run.
    with pytest.raises(AssertionError, match="reused"):
        again.measure(scenario, "tiny", window, [6e-4])
    # --force runs again.
    with pytest.raises(AssertionError, match="reused"):
        ReportRuns(folder=tmp_path, force=True).measure(scenario, "tiny", window, [5e-4])


def test_a_kept_stability_verdict_is_reused(tmp_path, monkeypatch):
    base = stability.base_scenario(8).with_values(output={"end_time": 1e-3})
    scene = stability.StabilityScene("tiny", "base", base)
    first = stability.stability_report(8, [scene], ReportRuns(folder=tmp_path))
    assert first.outcomes[0].checks["completed"][0]
    monkeypatch.setattr(stability, "run_scene", lambda *a, **k: pytest.fail("the kept verdict should be reused"))
    runs = ReportRuns(folder=tmp_path)
    second = stability.stability_report(8, [scene], runs)
    assert runs.reused == 1
    assert second.rows() == first.rows()


def test_a_half_written_measurement_is_not_reused(tmp_path):
    path = tmp_path / "measure-x-0123456789.h5"
    path.write_bytes(b"not hdf5")
    assert cache_module._read_measurement(path, None) is None
