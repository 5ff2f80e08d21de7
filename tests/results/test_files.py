"""HDF5 results: the schema of DESIGN.md section 4, units everywhere, atomic writes."""

import h5py
import numpy as np
import pytest

from porefluid.numerics import Cancelled, Simulation
from porefluid.results.files import (
    atomic_path,
    is_complete_result,
    read_result,
    write_result,
)
from porefluid.scenario import load_scenario
from tests.paths import SCENARIOS

QUICK = ["numerics.cell_size=0.0008", "numerics.growth_factor=1.2", "numerics.time_step=2e-5",
         "output.end_time=0.0005", "output.snapshots=3"]


@pytest.fixture(scope="module")
def dense_result(tmp_path_factory):
    scenario = load_scenario(SCENARIOS / "dense_water.toml", QUICK)
    result = Simulation(scenario).run()
    path = tmp_path_factory.mktemp("io") / "dense.h5"
    write_result(path, result)
    return scenario, result, path


def test_schema_and_units(dense_result):
    scenario, result, path = dense_result
    required = ["time", "impactor/penetration", "impactor/velocity", "impactor/acceleration",
                "impactor/contact_pressure", "mesh/r", "mesh/z", "fields/pressure", "probes/pressure",
                "probes/position", "summary/max_penetration", "summary/max_deceleration",
                "summary/stop_time", "summary/peak_pressure"]
    with h5py.File(path, "r") as f:
        for name in required:
            assert name in f, name
        datasets = []
        f.visititems(lambda n, o: datasets.append(o) if isinstance(o, h5py.Dataset) else None)
        for ds in datasets:
            assert "units" in ds.attrs, ds.name
        for key in ("C", "regime", "n_steps", "wall_time", "scenario", "porefluid_version", "scenario_resolved"):
            assert key in f.attrs, key
        n_time = f["time"].shape[0]
        assert f["fields/pressure"].shape[1:] == (result.grid.n_z, result.grid.n_r)
        assert f["probes/pressure"].shape == (n_time, len(scenario.output.probes))
        assert f["fields/pressure"].attrs["units"] == "Pa"
        assert f.attrs["scenario"] == scenario.source_text


def test_round_trip(dense_result):
    scenario, result, path = dense_result
    stored = read_result(path)
    np.testing.assert_array_equal(stored["impactor/penetration"], result.trajectory["penetration"])
    np.testing.assert_array_equal(stored["fields/pressure"], result.snapshot_pressure)
    assert stored.summary["max_penetration"] == result.summary["max_penetration"]
    assert stored.scenario_resolved["impactor"]["speed"] == scenario.impactor.speed
    assert is_complete_result(path)


def test_prescribed_motion_stores_no_dynamics_and_no_packing(tmp_path):
    scenario = load_scenario(SCENARIOS / "dense_water.toml", QUICK + ["impactor.motion=constant_speed",
                                                                     "output.probes=[]"])
    path = write_result(tmp_path / "c.h5", Simulation(scenario).run())
    with h5py.File(path, "r") as f:
        assert "impactor/acceleration" not in f
        assert "probes" not in f
        assert "fields/packing_fraction" not in f


def test_failed_write_leaves_nothing(tmp_path):
    final = tmp_path / "result.h5"
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(final) as temporary:
            with h5py.File(temporary, "w") as f:
                f["x"] = 1
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_cancelled_run_raises_before_any_file(tmp_path, monkeypatch):
    """Ctrl-C during a ``porefluid run``: exit 130, and no result and no partial file in the folder."""
    import importlib

    # porefluid.cli.main is also the name of the function the package exports: import the module itself.
    cli_main = importlib.import_module("porefluid.cli.main")

    class Interrupting:
        """The progress bar the command line draws, pressed Ctrl-C on at its fourth update."""

        def __init__(self, label):
            self.calls = 0

        def __call__(self, fraction):
            self.calls += 1
            if self.calls == 4:
                raise KeyboardInterrupt

    monkeypatch.setattr(cli_main, "ProgressBar", Interrupting)
    out = tmp_path / "run" / "dense.h5"
    code = cli_main.main(["run", str(SCENARIOS / "dense_water.toml"), "-o", str(out)] +
                         [item for o in QUICK for item in ("--set", o)])
    assert code == 130
    assert not out.exists() and not list(tmp_path.rglob("*.partial"))
    # The cancel hook of the library: asked before every step, the run stops at the first True.
    calls = []
    with pytest.raises(Cancelled):
        Simulation(load_scenario(SCENARIOS / "dense_water.toml", QUICK)).run(
            cancel=lambda: calls.append(1) or len(calls) > 3)
    assert len(calls) == 4


def test_interrupted_write_leaves_no_file(dense_result, tmp_path, monkeypatch):
    """Ctrl-C in the middle of write_result (after the trajectory, before the summary): nothing stays."""
    _, result, _ = dense_result
    from porefluid.results import files

    real = files._dataset

    def interrupted(group, name, *args, **kwargs):
        if group.name == "/summary":
            raise KeyboardInterrupt
        return real(group, name, *args, **kwargs)

    monkeypatch.setattr(files, "_dataset", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_result(tmp_path / "dense.h5", result)
    assert list(tmp_path.iterdir()) == []


def test_incomplete_file_is_not_complete(tmp_path):
    broken = tmp_path / "broken.h5"
    broken.write_bytes(b"not hdf5")
    assert not is_complete_result(broken)
    assert not is_complete_result(tmp_path / "absent.h5")
