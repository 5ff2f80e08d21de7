"""The container is real: a sphere that reaches the bottom stops there, and says so."""

import numpy as np
import pytest

from porefluid.numerics import run_scenario
from porefluid.results.files import read_result, write_result
from porefluid.scenario import load_scenario
from tests.paths import SCENARIOS

BED_DEPTH = 0.03  # m: a shallow tray, 1.2 D of the 1-inch steel ball


@pytest.fixture(scope="module")
def shallow_tray():
    """powder50_air_vacuum's steel ball (4.4 m/s) on its powder, but in a 3 cm deep tray.

    The Uehara law puts the crater 71 mm deep in this powder, so the ball must reach the bottom.
    """
    scenario = load_scenario(SCENARIOS / "powder50_air_vacuum.toml",
                             [f"domain.depth={BED_DEPTH}", "numerics.cell_size=0.0016", "output.end_time=0.05",
                              "output.probes=[]"])
    return run_scenario(scenario)


def test_sphere_stops_on_the_bottom(shallow_tray):
    summary, trajectory = shallow_tray.summary, shallow_tray.trajectory
    assert shallow_tray.diagnostics["stop_reason"] == "bottom"
    assert summary["stop_reason"] == "bottom"
    # Never below the bottom, in the summary or any sample of the trajectory; at rest there.
    assert summary["max_penetration"] == BED_DEPTH
    assert np.all(trajectory["penetration"] <= BED_DEPTH)
    assert trajectory["penetration"][-1] == BED_DEPTH and trajectory["velocity"][-1] == 0.0
    # It got there moving (the stop is the bottom's, not the speed rule's), before the end time.
    assert trajectory["velocity"][-2] > 0.05 * 4.4
    assert 0.0 < summary["stop_time"] < 0.05
    assert summary["stop_time"] == trajectory["time"][-1]


def test_bottom_stop_is_in_the_result_file(shallow_tray, tmp_path):
    path = tmp_path / "tray.h5"
    write_result(path, shallow_tray)
    stored = read_result(path)
    assert stored.attributes["stop_reason"] == "bottom"
    assert stored["summary/max_penetration"] == BED_DEPTH
    assert np.max(stored["impactor/penetration"]) == BED_DEPTH
