"""XDMF sidecars: the XML parses and names existing datasets with the right shapes."""

import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from porefluid.numerics import Simulation
from porefluid.results.files import write_result
from porefluid.results.xdmf import write_xdmf
from porefluid.scenario import load_scenario
from tests.paths import SCENARIOS
from tests.results.test_files import LOOSE_QUICK as QUICK
from tests.results.test_files import VERSION_1_FILE


def _hdf_items(element):
    return [item for item in element.iter("DataItem") if item.get("Format") == "HDF"]


def _shape(item):
    return tuple(int(n) for n in item.get("Dimensions").split())


def check_sidecar(xdmf_path, time_name):
    """Every HDF reference exists with its stated shape; topology, geometry and cells agree."""
    tree = ET.parse(xdmf_path)
    series = tree.getroot().find("Domain/Grid")
    assert series.get("GridType") == "Collection" and series.get("CollectionType") == "Temporal"
    grids = series.findall("Grid")
    with h5py.File(xdmf_path.parent / _hdf_items(grids[0])[0].text.split(":")[0], "r") as f:
        times = f[time_name][()]
        assert [float(g.find("Time").get("Value")) for g in grids] == list(times)
        for k, grid in enumerate(grids):
            for item in _hdf_items(grid):
                file_name, dataset = item.text.split(":")
                assert dataset.lstrip("/") in f, dataset
                assert f[dataset].shape == _shape(item), dataset
            topology = grid.find("Topology")
            assert topology.get("TopologyType") == "2DRectMesh"
            n_z_nodes, n_r_nodes = _shape(topology)
            x, y = _hdf_items(grid.find("Geometry"))
            assert x.text.endswith("/mesh/r_faces") and y.text.endswith("/mesh/z_faces")
            assert (_shape(x), _shape(y)) == ((n_r_nodes,), (n_z_nodes,))
            names = []
            for attribute in grid.findall("Attribute"):
                assert attribute.get("Center") == "Cell"
                slab = attribute.find("DataItem")
                assert _shape(slab) == (n_z_nodes - 1, n_r_nodes - 1)
                start, stride, count = np.array(slab.find("DataItem").text.split(), dtype=int).reshape(3, 3)
                assert list(start) == [k, 0, 0] and list(stride) == [1, 1, 1]
                assert list(count) == [1, n_z_nodes - 1, n_r_nodes - 1]
                names.append(attribute.get("Name"))
            assert names[0] == "pressure"
    return names


def test_the_sidecar_of_a_run_names_its_datasets(tmp_path):
    scenario = load_scenario(SCENARIOS / "loose_water.toml", QUICK)
    path = write_result(tmp_path / "loose.h5", Simulation(scenario).run())
    sidecar = write_xdmf(path)
    assert sidecar == tmp_path / "loose.xmf"
    assert check_sidecar(sidecar, "fields/snapshot_time") == ["pressure", "packing_fraction"]


def test_a_version_1_file_gets_a_sidecar_too(tmp_path):
    copy = tmp_path / "old.h5"
    copy.write_bytes(VERSION_1_FILE.read_bytes())
    assert check_sidecar(write_xdmf(copy), "fields/time") == ["pressure", "packing_fraction"]


def test_a_result_without_snapshots_has_no_sidecar(tmp_path):
    scenario = load_scenario(SCENARIOS / "dense_water.toml", QUICK[:3] + ["output.snapshots=0"])
    path = write_result(tmp_path / "none.h5", Simulation(scenario).run())
    with pytest.raises(ValueError, match="no snapshots"):
        write_xdmf(path)
