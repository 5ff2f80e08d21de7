"""Result files opened by xarray as they are (optional extra ``[xarray]``; skipped without it)."""

import warnings

import numpy as np
import pytest

pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")

import xarray as xr  # noqa: E402

from porefluid.numerics import Simulation  # noqa: E402
from porefluid.results.files import read_result, write_result  # noqa: E402
from porefluid.results.xarray_view import open_result  # noqa: E402
from porefluid.scenario import load_scenario  # noqa: E402
from tests.paths import SCENARIOS  # noqa: E402
from tests.results.test_files import LOOSE_QUICK, VERSION_1_FILE  # noqa: E402

GROUPS = {
    "impactor": {"time"},
    "mesh": {"r", "z", "r_faces", "z_faces"},
    "fields": {"snapshot_time", "z", "r"},
    "probes": {"time", "probe", "position_component"},
    "summary": set(),
}


@pytest.fixture(scope="module")
def loose_file(tmp_path_factory):
    # A bed wider than deep: r and z have different lengths, so a swapped dimension would show.
    scenario = load_scenario(SCENARIOS / "loose_water.toml", LOOSE_QUICK + ["domain.radius=0.12"])
    result = Simulation(scenario).run()
    assert result.grid.n_z != result.grid.n_r
    return write_result(tmp_path_factory.mktemp("nc") / "loose.h5", result), result


def _check_variables(dataset):
    for name, variable in dataset.variables.items():
        assert "units" in variable.attrs and "long_name" in variable.attrs, name
        assert not any(d.startswith("phony_dim") for d in variable.dims), (name, variable.dims)


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("group", sorted(GROUPS))
def test_open_dataset_gives_named_dimensions_and_coordinates(loose_file, group):
    path, result = loose_file
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning of any kind, from xarray or h5netcdf
        with xr.open_dataset(path, group=group, engine="h5netcdf") as ds:
            assert set(ds.dims) == GROUPS[group]
            _check_variables(ds)
            for dim in GROUPS[group] - {"position_component"}:
                assert dim in ds.coords, (group, dim)
            if group == "fields":
                assert ds["pressure"].dims == ("snapshot_time", "z", "r")
                np.testing.assert_array_equal(ds["r"], result.grid.r)
                np.testing.assert_array_equal(ds["z"], result.grid.z)
                np.testing.assert_array_equal(ds["pressure"], result.snapshot_pressure)
                # Selecting by physical coordinates works as it should: the cell nearest the axis, 2 cm down.
                column = ds["pressure"].isel(snapshot_time=-1).sel(r=0.0, z=-0.02, method="nearest")
                k_z = int(np.argmin(abs(result.grid.z + 0.02)))
                assert float(column) == result.snapshot_pressure[-1, k_z, 0]
            if group == "probes":
                assert ds["pressure"].dims == ("time", "probe")
                np.testing.assert_array_equal(ds["probe_z"], [p[1] for p in result.scenario.output.probes])
            if group == "impactor":
                np.testing.assert_array_equal(ds["time"], result.trajectory["time"])
                assert ds["penetration"].attrs["units"] == "m"


@pytest.mark.filterwarnings("error")
def test_open_datatree_gives_the_whole_file(loose_file):
    path, result = loose_file
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with xr.open_datatree(path, engine="h5netcdf") as tree:
            for group, dims in GROUPS.items():
                node = tree[group]
                assert set(node.dataset.dims) >= dims
                _check_variables(node.dataset)
            assert tree["impactor/penetration"].dims == ("time",)
            assert tree["impactor"].coords["time"].size == len(result.trajectory["time"])
            assert tree["scenario/impactor"].attrs["diameter"] == result.scenario.impactor.diameter
            assert tree["scenario/impactor"].attrs["speed_units"] == "m/s"
            assert tree.attrs["format_version"] == 2


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("which", ["version 2", "version 1"])
def test_open_result_is_the_same_tree_for_both_versions(loose_file, which):
    path = loose_file[0] if which == "version 2" else VERSION_1_FILE
    stored = read_result(path)
    with open_result(path) as tree:
        assert tree["fields/pressure"].dims == ("snapshot_time", "z", "r")
        assert tree["probes/pressure"].dims == ("time", "probe")
        assert tree["impactor/velocity"].dims == ("time",)
        np.testing.assert_array_equal(tree["fields/pressure"].values, stored["fields/pressure"])
        np.testing.assert_array_equal(tree["fields"].coords["snapshot_time"], stored["fields/snapshot_time"])
        for group in GROUPS:
            _check_variables(tree[group].dataset)


def test_open_result_names_the_missing_extra(monkeypatch):
    import sys

    from porefluid.results import xarray_view

    monkeypatch.setitem(sys.modules, "xarray", None)  # as if the extra were not installed
    with pytest.raises(xarray_view.MissingExtraError, match=r"pip install 'porefluid\[xarray\]'"):
        xarray_view.open_result(VERSION_1_FILE)
