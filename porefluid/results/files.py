"""HDF5 result files: the schema, atomic writing and reading back.

Layout (every dataset has a ``units`` attribute; SI units)::

    /                      attrs: format, format_version, porefluid_version, fipy_version,
                                  created, scenario (the file's text), scenario_resolved (JSON),
                                  scenario_path, C, C_contact, regime, n_steps, wall_time,
                                  stop_reason, numbers_* (every SceneNumbers field), diagnostics_*
    /time                  (n_steps + 1,)          s
    /impactor/penetration, velocity, acceleration, contact_radius, contact_pressure, time_step
    /mesh/r, /mesh/z       cell centres (m);  /mesh/r_faces, /mesh/z_faces
    /fields/time           (n_snapshots,)           s
    /fields/pressure       (n_snapshots, n_z, n_r)  Pa
    /fields/packing_fraction  same shape, only when the packing evolves
    /probes/position       (n_probes, 2)            m  (r, z)
    /probes/pressure       (n_steps + 1, n_probes)  Pa
    /summary/max_penetration, max_deceleration, stop_time, peak_pressure, ...

A file is written under a temporary name in the same folder and renamed into
place only once it is complete and closed, so a crash or Ctrl-C never leaves
a corrupt or half-written file under the final name.
"""

from __future__ import annotations

import datetime
import json
import os
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from ..numerics.summary import Summary

FORMAT = "porefluid-impact"
FORMAT_VERSION = 1

_TRAJECTORY_UNITS = {
    "penetration": "m", "velocity": "m/s", "acceleration": "m/s^2", "contact_radius": "m",
    "contact_pressure": "Pa", "pressure_force": "N", "time_step": "s", "coupling_iterations": "1",
    "cavitating_cells": "1",
}
_TRAJECTORY_DOCS = {
    "penetration": "depth delta of the sphere's lowest point below the free surface",
    "velocity": "U = d(delta)/dt, positive downward",
    "acceleration": "d2(delta)/dt2, positive downward (a deceleration is negative)",
    "contact_pressure": "excess pore pressure averaged over the sphere's leading surface (the contact disc r < a "
                        "with the flat punch)",
    "pressure_force": "the pore pressure's own force on the sphere's wetted surface, upward positive",
}
@contextmanager
def atomic_path(final_path: str | Path):
    """Yield a temporary path beside ``final_path``; rename it into place on success only."""
    final_path = Path(final_path)
    final_path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{final_path.name}.", suffix=".partial", dir=final_path.parent)
    os.close(handle)
    try:
        yield Path(temporary)
        # mkstemp makes the file private (0600); give it the permissions of an
        # ordinary new file under the user's umask, as h5py would have.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        os.replace(temporary, final_path)
    except BaseException:
        # Ctrl-C included: whatever happened, nothing half-written stays behind.
        Path(temporary).unlink(missing_ok=True)
        raise


def _dataset(group, name, data, units, doc=None):
    data = data if isinstance(data, str) else np.asarray(data)  # h5py keeps a str as a variable-length string
    kwargs = ({"compression": "gzip", "compression_opts": 4, "shuffle": True}
              if not isinstance(data, str) and data.size > 1024 else {})
    ds = group.create_dataset(name, data=data, **kwargs)
    ds.attrs["units"] = units
    if doc:
        ds.attrs["description"] = doc
    return ds


def _attribute_value(value):
    if value is None:
        return "none"
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    return value


def write_result(path: str | Path, result) -> Path:
    """Write a :class:`~porefluid.numerics.SimulationResult` to ``path`` atomically."""
    import fipy  # only for its version string

    path = Path(path)
    scenario = result.scenario
    with atomic_path(path) as temporary:
        with h5py.File(temporary, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["porefluid_version"] = __version__
            f.attrs["fipy_version"] = fipy.__version__
            f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
            f.attrs["name"] = scenario.name
            f.attrs["scenario"] = scenario.source_text
            f.attrs["scenario_path"] = scenario.source_path
            f.attrs["scenario_resolved"] = scenario.to_json()
            numbers = result.numbers.as_dict()
            f.attrs["C"] = numbers["compressibility_number"]
            f.attrs["C_contact"] = numbers["compressibility_number_contact"]
            f.attrs["regime"] = numbers["regime"]
            f.attrs["n_steps"] = result.diagnostics["n_steps"]
            f.attrs["wall_time"] = result.diagnostics["wall_time"]
            f.attrs["stop_reason"] = result.diagnostics["stop_reason"]
            f.attrs["motion"] = scenario.impactor.motion
            for key, value in numbers.items():
                f.attrs[f"numbers_{key}"] = _attribute_value(value)
            for key, value in result.diagnostics.items():
                f.attrs[f"diagnostics_{key}"] = _attribute_value(value)

            trajectory = result.trajectory
            _dataset(f, "time", trajectory["time"], "s", "time since first contact")
            impactor = f.create_group("impactor")
            for key, units in _TRAJECTORY_UNITS.items():
                if key == "acceleration" and not result.motion_is_coupled:
                    continue  # prescribed motion: no dynamics, nothing to store
                _dataset(impactor, key, trajectory[key], units, _TRAJECTORY_DOCS.get(key))

            mesh = f.create_group("mesh")
            grid = result.grid
            _dataset(mesh, "r", grid.r, "m", "cell-centre radii")
            _dataset(mesh, "z", grid.z, "m", "cell-centre heights (z = 0 free surface, z up)")
            _dataset(mesh, "r_faces", grid.r_faces, "m")
            _dataset(mesh, "z_faces", grid.z_faces, "m")

            fields = f.create_group("fields")
            _dataset(fields, "time", result.snapshot_times, "s")
            _dataset(fields, "pressure", result.snapshot_pressure, "Pa", "excess pore pressure (time, z, r)")
            if result.snapshot_packing is not None:
                _dataset(fields, "packing_fraction", result.snapshot_packing, "1")

            if len(result.probe_positions):
                probes = f.create_group("probes")
                _dataset(probes, "position", result.probe_positions, "m", "(r, z) of each probe")
                _dataset(probes, "pressure", result.probe_pressure, "Pa", "(time, probe)")

            summary = f.create_group("summary")
            for key, value in result.summary.items():
                _dataset(summary, key, value, Summary.units(key), Summary.description(key))
    return path


@dataclass(frozen=True)
class StoredResult:
    """A result file read back into memory (SI units)."""

    path: Path
    attributes: dict
    datasets: dict

    @property
    def scenario_resolved(self) -> dict:
        return json.loads(self.attributes["scenario_resolved"])

    def __getitem__(self, key: str):
        return self.datasets[key]

    def get(self, key, default=None):
        return self.datasets.get(key, default)

    @property
    def summary(self) -> dict:
        """The summary datasets: numbers as floats, text (the stop reason) as str."""
        values = {}
        for key, value in self.datasets.items():
            if key.startswith("summary/"):
                if isinstance(value, bytes):
                    value = value.decode()
                values[key.split("/", 1)[1]] = value if isinstance(value, str) else float(value)
        return values


def read_result(path: str | Path) -> StoredResult:
    """Read a whole result file; raises ``ValueError`` if it is not a porefluid result."""
    path = Path(path)
    datasets = {}
    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{path}: not a porefluid result file (format attribute {f.attrs.get('format')!r})")
        attributes = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                datasets[name] = obj[()]
        f.visititems(visit)
    return StoredResult(path=path, attributes=attributes, datasets=datasets)


def is_complete_result(path: str | Path) -> bool:
    """True when ``path`` is a readable porefluid result (used by sweeps to skip done scenes)."""
    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get("format") == FORMAT and "summary" in f
    except (OSError, KeyError):
        return False
