"""A result file as an xarray DataTree (the optional extra ``pip install 'porefluid[xarray]'``).

:func:`open_result` is what a user in Jupyter calls::

    import porefluid
    with porefluid.open_result("output/dense_water.h5") as tree:
        tree["fields/pressure"].sel(snapshot_time=2e-3, method="nearest").plot()
        tree["impactor/penetration"].plot()                  # against time
        tree["scenario/impactor"].attrs["diameter"]          # 0.0252 (m)

Format version 2 files are netCDF-4, so this is ``xr.open_datatree(path,
engine="h5netcdf")`` (lazy: fields are read when used).  Version 1 files have
no dimension scales; they are read whole (:func:`porefluid.results.files.read_result`)
and given the same dimensions and coordinates in memory, so both look alike.
"""

from __future__ import annotations

from pathlib import Path

from ..extras import MissingExtraError, require
from .files import _COORDINATES, _dimensions_of, read_result, stored_name, verify_result

__all__ = ["open_result", "MissingExtraError"]


def _require_xarray():
    # h5netcdf is the engine xarray needs for these files.
    return require(("xarray", "h5netcdf"), "xarray", "porefluid.open_result")


def open_result(path: str | Path):
    """Open a porefluid result as an :class:`xarray.DataTree` with named dimensions and coordinates.

    Parameters
    ----------
    path:
        A result file (``.h5``) of format version 1 or 2.

    Returns
    -------
    xarray.DataTree
        Groups ``impactor``, ``mesh``, ``fields``, ``probes``, ``summary`` and
        (version 2) ``scenario``; dimensions ``time``, ``snapshot_time``, ``z``,
        ``r``, ``probe``; SI units in every variable's ``units`` attribute.

    Raises
    ------
    MissingExtraError
        When xarray or h5netcdf is not installed.
    porefluid.results.files.ResultFileError
        (a ``ValueError``) When the file is not a porefluid result, or is
        incomplete or corrupt.
    """
    xr = _require_xarray()
    path = Path(path)
    # Checked as read_result checks (digest and marker; a version 1 file of porefluid 0.2.0 has
    # neither and is read as it is) before xarray reads it lazily.
    version = verify_result(path, allow_unsealed_version_1=True)
    if version >= 2:
        return xr.open_datatree(path, engine="h5netcdf")
    return _tree_of_version_1(xr, path)


def _tree_of_version_1(xr, path: Path):
    """A version 1 file's datasets, given the current layout's dimensions and coordinates in memory."""
    import h5py

    stored = read_result(path)
    data = stored.datasets
    sizes = {"time": len(data["time"]), "snapshot_time": len(data["fields/snapshot_time"]),
             "z": len(data["mesh/z"]), "r": len(data["mesh/r"]), "position_component": 2}
    if "probes/position" in data:
        sizes["probe"] = len(data["probes/position"])
    attributes = {}
    with h5py.File(path, "r") as f:
        for name in data:
            stored_attrs = f[stored_name(name, 1)].attrs
            attributes[name] = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in stored_attrs.items()}
            # Version 1 had no long_name: the dataset's name stands in for it.
            attributes[name].setdefault("long_name", name.rsplit("/", 1)[-1].replace("_", " "))

    def coordinate(dimension: str):
        if dimension == "probe":
            return ("probe", list(range(sizes["probe"])), {"units": "1", "long_name": "probe index"})
        source, units, long_name, extra = _COORDINATES[dimension]
        return (dimension, data[source], {"units": units, "long_name": long_name, **extra})

    groups: dict[str, dict] = {}
    for name, values in data.items():
        group, _, leaf = name.rpartition("/")
        if name in ("fields/snapshot_time", "mesh/r", "mesh/z", "mesh/r_faces", "mesh/z_faces", "time"):
            continue  # coordinates, added below
        dims = () if values.ndim == 0 else _dimensions_of(name, group, values.shape, sizes)
        if dims is None:
            raise ValueError(f"{path}: cannot place {name} of shape {values.shape} (not a version 1 layout)")
        groups.setdefault(group, {})[leaf] = xr.Variable(dims, values, attributes[name])
    groups.setdefault("mesh", {})
    tree = {}
    for group, variables in groups.items():
        used = {d for v in variables.values() for d in v.dims} - {"position_component"}
        if group == "mesh":
            used = {"r", "z", "r_faces", "z_faces"}
        coords = {d: coordinate(d) for d in sorted(used)}
        if group == "probes":
            for k, axis in enumerate(("r", "z")):
                coords[f"probe_{axis}"] = ("probe", data["probes/position"][:, k],
                                           {"units": "m", "long_name": f"{'radius' if k == 0 else 'height'} of the probe"})
        dataset = xr.Dataset(variables, coords=coords)
        tree["/" + group if group else "/"] = dataset
    root = tree.pop("/", xr.Dataset())
    root = root.assign_coords(time=coordinate("time")).assign_attrs(stored.attributes)
    return xr.DataTree.from_dict({"/": root, **tree})

