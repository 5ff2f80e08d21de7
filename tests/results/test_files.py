"""HDF5 results: the schema of DESIGN.md section 4, units everywhere, atomic writes, netCDF-4 dimensions."""

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from porefluid.numerics import Cancelled, Simulation
from porefluid.results import files as files_module
from porefluid.results.files import (
    FORMAT_VERSION,
    ResultFileError,
    atomic_path,
    is_complete_result,
    read_complete_result,
    read_result,
    verify_result,
    write_result,
)
from porefluid.scenario import load_scenario
from tests.paths import SCENARIOS

#: A result written by format version 1 (see data/README.md).
VERSION_1_FILE = Path(__file__).parent / "data" / "format_v1.h5"
#: Loose water with packing evolution and probes: every optional group is there. The domain is
#: made shallower than wide so that n_z != n_r (a swapped axis would show).
LOOSE_QUICK = ["numerics.cell_size=0.002", "numerics.growth_factor=1.3", "output.end_time=0.0006",
               "output.snapshots=3", "domain.depth=0.07"]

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
    """The paper's law (frozen packing), the motion prescribed: no acceleration, probes or packing field."""
    scenario = load_scenario(SCENARIOS / "dense_water.toml", QUICK + ["impactor.motion=constant_speed",
                                                                     "output.probes=[]", 'model.preset="paper"'])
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

        def __init__(self, label, quiet=False):
            self.calls = 0

        def __call__(self, fraction):
            self.calls += 1
            if self.calls == 4:
                raise KeyboardInterrupt

        def close(self):
            pass

    monkeypatch.setattr(cli_main, "SceneBar", Interrupting)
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


def test_read_complete_result_reads_what_a_sweep_counts_as_done_and_nothing_else(dense_result, tmp_path):
    """The studies' one reading: the result where is_complete_result holds, None where it does not."""
    _, result, path = dense_result
    stored = read_complete_result(path)
    np.testing.assert_array_equal(stored["impactor/penetration"], result.trajectory["penetration"])
    broken = tmp_path / "broken.h5"
    broken.write_bytes(b"not hdf5")
    for incomplete in (broken, tmp_path / "absent.h5", VERSION_1_FILE):  # the last read by read_result, not here
        assert not is_complete_result(incomplete) and read_complete_result(incomplete) is None


def _variables(f):
    found = []
    f.visititems(lambda n, o: found.append(o) if isinstance(o, h5py.Dataset) else None)
    # netCDF dimensions without values are not variables.
    return [d for d in found if not str(d.attrs.get("NAME", b"")).count("not a netCDF variable")]


def test_every_variable_has_units_long_name_and_named_dimensions(dense_result):
    scenario, result, path = dense_result
    with h5py.File(path, "r") as f:
        assert f.attrs["format_version"] == FORMAT_VERSION == 2
        for ds in _variables(f):
            assert ds.attrs["units"] is not None and ds.attrs["long_name"], ds.name
            if ds.is_scale:
                assert ds.ndim == 1, ds.name  # a coordinate variable is its own dimension
                continue
            for axis in range(ds.ndim):
                assert len(ds.dims[axis]) == 1, f"{ds.name} axis {axis} has no dimension scale"
        n_time = f["time"].shape[0]
        assert [d[0].name for d in f["fields/pressure"].dims] == ["/fields/snapshot_time", "/fields/z", "/fields/r"]
        assert f["fields/pressure"].shape == (len(f["fields/snapshot_time"]), result.grid.n_z, result.grid.n_r)
        assert [d[0].name for d in f["impactor/penetration"].dims] == ["/impactor/time"]
        assert [d[0].name for d in f["probes/pressure"].dims] == ["/probes/time", "/probes/probe"]
        np.testing.assert_array_equal(f["impactor/time"][()], f["time"][()])
        np.testing.assert_array_equal(f["fields/r"][()], f["mesh/r"][()])
        assert f["probes/pressure"].shape == (n_time, len(scenario.output.probes))
        # The resolved scenario as attributes that need no parsing, with units beside them.
        resolved = json.loads(f.attrs["scenario_resolved"])
        impactor = f["scenario/impactor"].attrs
        assert impactor["diameter"] == resolved["impactor"]["diameter"] and impactor["diameter_units"] == "m"
        assert f["scenario/fluid"].attrs["viscosity_units"] == "Pa s"
        np.testing.assert_array_equal(f["scenario/output"].attrs["probes"], resolved["output"]["probes"])


def test_a_new_trajectory_dataset_gets_the_time_dimension(tmp_path, monkeypatch, dense_result):
    """The rule is generic: what a later version adds to impactor/ is on the time axis too."""
    _, result, _ = dense_result
    monkeypatch.setitem(files_module._TRAJECTORY_UNITS, "distance_to_bottom", "m")
    monkeypatch.setitem(result.trajectory, "distance_to_bottom", np.linspace(0.09, 0.08, len(result.trajectory["time"])))
    path = write_result(tmp_path / "new.h5", result)
    with h5py.File(path, "r") as f:
        ds = f["impactor/distance_to_bottom"]
        assert ds.dims[0][0].name == "/impactor/time" and ds.attrs["long_name"] == "distance to bottom"


def test_a_dataset_no_rule_fits_is_refused_before_any_file(tmp_path, monkeypatch, dense_result):
    _, result, _ = dense_result
    monkeypatch.setitem(files_module._TRAJECTORY_UNITS, "odd", "1")
    monkeypatch.setitem(result.trajectory, "odd", np.zeros(3))
    with pytest.raises(ValueError, match="no dimensions for impactor/odd"):
        write_result(tmp_path / "odd.h5", result)
    assert list(tmp_path.iterdir()) == []


def test_a_version_1_file_is_still_read():
    stored = read_result(VERSION_1_FILE)
    assert stored.format_version == 1
    # Presented under today's names: fields/time is fields/snapshot_time.
    assert "fields/snapshot_time" in stored.datasets and "fields/time" not in stored.datasets
    n_snapshots, n_z, n_r = stored["fields/pressure"].shape
    assert n_snapshots == len(stored["fields/snapshot_time"]) == 3
    assert (n_z, n_r) == (len(stored["mesh/z"]), len(stored["mesh/r"]))
    assert stored["fields/packing_fraction"].shape == stored["fields/pressure"].shape
    assert stored["probes/pressure"].shape == (len(stored["time"]), 3)
    assert stored.summary["peak_pressure"] > 0  # the loose bed compacts: positive pore pressure
    assert stored.scenario_resolved["name"] == "loose_water"
    # Read, but not a complete result for a sweep: it has no digest and no completion marker
    # (it predates them), so a sweep runs its scene again (the rule above verify_result).
    assert "complete" not in stored.attributes and "integrity_digest" not in stored.attributes
    assert not is_complete_result(VERSION_1_FILE)
    assert verify_result(VERSION_1_FILE, allow_unsealed_version_1=True) == 1
    with pytest.raises(ResultFileError, match="no completion marker"):
        verify_result(VERSION_1_FILE)
    with pytest.raises(ResultFileError, match="no completion marker"):
        read_result(VERSION_1_FILE, strict=True)  # the sweeps' reading, verified once with their rule


def test_a_newer_format_version_is_refused_by_name(tmp_path):
    path = tmp_path / "future.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = files_module.FORMAT
        f.attrs["format_version"] = 99
    with pytest.raises(ValueError, match="format_version 99 is newer"):
        read_result(path)
