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
place only once it is complete, synced and closed, so a crash, Ctrl-C, a kill
or a full disk never leaves a corrupt or half-written file under the final
name (:func:`atomic_path`).  The temporary name, ``.<name>.<pid>-<random>.partial``,
carries the writer's process id: :func:`remove_stale_partials` deletes those
whose writer is gone, and every run and sweep calls it on its folder.

Integrity: the last attributes written (:func:`_seal`) are a SHA-256 digest of
every dataset and attribute (``integrity_digest``) and then the completion
marker ``complete = 1``.  :func:`verify_result` checks both; :func:`read_result`
and :func:`is_complete_result` (the sweeps' test for a finished scene) rely on it,
so a file damaged after it was written (zeroed blocks, an overwritten tail) is
reported as corrupt instead of read as a result.

The HDF5 file is built in memory and reaches the disk through ordinary
Python writes (:func:`_hdf5_image`): HDF5 that meets a full disk half-way
through a file keeps it open in the library and crashes the interpreter at
exit (a segmentation fault, issue 10), where a failed Python write is an
``OSError`` like any other.

Before a run, :func:`prepare_result_path` and :func:`prepare_output_folder`
check the output path (no NUL, a name the file system takes, the folder
creatable and writable, an existing file not replaced unless asked), so a bad
path is refused before any time is spent on the simulation.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import logging
import os
import re
import stat
import tempfile
import time
import uuid
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from ..numerics.summary import Summary
from ..scenario.schema import one_line

logger = logging.getLogger(__name__)

FORMAT = "porefluid-impact"
FORMAT_VERSION = 1
#: Suffixes a result file may have.
RESULT_SUFFIXES = (".h5", ".hdf5")
#: Root attributes written last by :func:`_seal`: the digest of the content, then the marker.
DIGEST_ATTRIBUTE = "integrity_digest"
COMPLETE_ATTRIBUTE = "complete"
#: Suffix of the temporary files of :func:`atomic_path`.
PARTIAL_SUFFIX = ".partial"
#: Bytes the temporary name adds to the final one: "." "." pid "-" 8 random ".partial".
PARTIAL_NAME_OVERHEAD = 32
#: Age after which a temporary file without a process id (written by porefluid <= 0.2) is stale, s.
LEGACY_PARTIAL_AGE = 3600.0
#: Bytes written per call when a file image goes to disk.
_WRITE_CHUNK = 2 ** 20
_PARTIAL_PATTERN = re.compile(r"\.(?P<pid>\d+)-[a-z0-9_]+" + re.escape(PARTIAL_SUFFIX) + "$")
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


class ResultFileError(ValueError):
    """A result file that cannot be used: missing, not a porefluid result, incomplete or corrupt."""

    def __init__(self, path, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(one_line(f"{path}: {problem}"))


class OutputPathError(ValueError):
    """An output path that cannot take a result (checked before any simulation)."""

    def __init__(self, path, problem: str, exists: bool = False):
        self.path = Path(path) if "\0" not in str(path) else path
        self.problem = problem
        self.exists = exists  # True when the only problem is an existing file that was not to be replaced
        super().__init__(one_line(f"{path}: {problem}"))


class ResultWriteError(OSError):
    """Writing a file failed (full disk, I/O error); the previous file under that name is intact."""

    def __str__(self) -> str:
        return one_line(f"{self.filename}: {self.strerror}")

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
    """Yield a temporary path beside ``final_path``; sync it and rename it into place on success only.

    The temporary name carries this process's id, so that
    :func:`remove_stale_partials` can tell a file being written from one
    whose writer was killed.  An ``OSError`` while writing becomes a
    :class:`ResultWriteError` naming ``final_path``; whatever was under that
    name before stays as it was.
    """
    final_path = Path(final_path)
    temporary = None
    try:
        final_path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(prefix=f".{final_path.name}.{os.getpid()}-", suffix=PARTIAL_SUFFIX,
                                             dir=final_path.parent)
        os.close(handle)
        yield Path(temporary)
        # mkstemp makes the file private (0600); give it the permissions of an
        # ordinary new file under the user's umask, as h5py would have.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        # On disk before the rename: a crash of the machine right after it
        # must not leave an empty file under the final name.
        _sync(temporary)
        os.replace(temporary, final_path)
        _sync(final_path.parent)
    except OSError as exc:
        if temporary is not None:
            Path(temporary).unlink(missing_ok=True)
        raise ResultWriteError(exc.errno, f"cannot write it: {exc.strerror or exc}", str(final_path)) from exc
    except BaseException:
        # Ctrl-C included: whatever happened, nothing half-written stays behind.
        if temporary is not None:
            Path(temporary).unlink(missing_ok=True)
        raise


def _sync(path) -> None:
    """fsync a file or a folder (a folder's entry for a renamed file); file systems that cannot are skipped."""
    try:
        handle = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(handle)
    except OSError as exc:
        if not Path(path).is_dir():  # a folder that cannot be synced is no error; a file is
            raise
        logger.debug("cannot sync folder %s: %s", path, exc)
    finally:
        os.close(handle)


def _process_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # somebody else's live process
        return True
    return True


def remove_stale_partials(folder: str | Path) -> list[Path]:
    """Delete the temporary files of :func:`atomic_path` in ``folder`` whose writer is gone.

    A writer killed (SIGKILL, out of memory, power) between creating its
    temporary file and renaming it leaves it behind; its name carries the
    writer's process id, and a file is removed only when that process no longer
    exists, so concurrent writers into the same folder are left alone.
    Temporary files of porefluid <= 0.2 (no process id) are removed once
    older than :data:`LEGACY_PARTIAL_AGE`.  Returns the files removed.
    """
    folder = Path(folder)
    removed = []
    try:
        entries = list(folder.iterdir())
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        name = entry.name
        if not (name.startswith(".") and name.endswith(PARTIAL_SUFFIX)):
            continue
        match = _PARTIAL_PATTERN.search(name)
        try:
            if match:
                if _process_alive(int(match.group("pid"))):
                    continue
            elif now - entry.lstat().st_mtime < LEGACY_PARTIAL_AGE:
                continue
            entry.unlink()
        except FileNotFoundError:
            continue  # its writer finished or another cleaner was faster
        except OSError as exc:
            logger.warning("cannot remove the stale temporary file %s: %s", entry, exc.strerror)
            continue
        logger.info("removed %s, left by an interrupted writer", entry)
        removed.append(entry)
    return removed


# --------------------------------------------------------------------------- output paths
def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return 255


def prepare_output_folder(folder: str | Path) -> Path:
    """Create ``folder`` if needed and check that files can be written into it.

    Raises :class:`OutputPathError` (one line) when a part of the path is a
    file, the folder cannot be created, or a test file cannot be written in
    it.  Also removes the stale temporary files of interrupted writers
    (:func:`remove_stale_partials`).
    """
    text = str(folder)
    if "\0" in text:
        raise OutputPathError(repr(text)[1:-1], "contains a NUL character")
    folder = Path(folder)
    for ancestor in (folder, *folder.parents):
        if os.path.exists(ancestor):  # (os.path: False, not an exception, for names too long)
            if not os.path.isdir(ancestor):
                raise OutputPathError(folder, f"cannot be created: {ancestor} is a file, not a folder")
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(folder, f"cannot be created: {exc.strerror}") from None
    try:
        handle, probe = tempfile.mkstemp(prefix=f".write-test.{os.getpid()}-", suffix=PARTIAL_SUFFIX, dir=folder)
        try:
            os.write(handle, b"porefluid")
        finally:
            os.close(handle)
            os.unlink(probe)
    except OSError as exc:
        raise OutputPathError(folder, f"is not writable: {exc.strerror}") from None
    remove_stale_partials(folder)
    return folder


def prepare_result_path(path: str | Path, overwrite: bool = False) -> Path:
    """Check a result path before the run that will write it; create its folder.

    Refused (:class:`OutputPathError`): a NUL character, a suffix other than
    .h5 / .hdf5, a name too long for the file system, an existing folder or
    special file, an unwritable or uncreatable folder, and an existing file
    unless ``overwrite`` (and then only an HDF5 file: anything else is never
    replaced).
    """
    text = str(path)
    if "\0" in text:
        raise OutputPathError(repr(text)[1:-1], "contains a NUL character")
    path = Path(path)
    if os.path.isdir(path):  # (os.path: False, not an exception, for a name too long)
        raise OutputPathError(path, "is a folder; give the result file's name")
    if path.suffix not in RESULT_SUFFIXES:
        raise OutputPathError(path, "the result file must end in " + " or ".join(RESULT_SUFFIXES))
    length = len(os.fsencode(path.name))
    if length + PARTIAL_NAME_OVERHEAD > 255:  # checked before creating any folder, then against the folder
        raise OutputPathError(path, f"the file name is {length} bytes; allowed at most {255 - PARTIAL_NAME_OVERHEAD}")
    folder = prepare_output_folder(path.parent)
    limit = _name_max(folder) - PARTIAL_NAME_OVERHEAD
    if length > limit:
        raise OutputPathError(path, f"the file name is {length} bytes; allowed at most {limit} here")
    if os.path.lexists(path):
        if not os.path.isfile(path):
            raise OutputPathError(path, "exists and is not a regular file; not replaced")
        if not overwrite:
            raise OutputPathError(path, "already exists; not replaced", exists=True)
        if not _starts_like_hdf5(path):
            raise OutputPathError(path, "exists and is not an HDF5 file; not replaced even when overwriting")
    return path


def _starts_like_hdf5(path: Path) -> bool:
    try:
        with open(path, "rb") as handle:
            return handle.read(len(_HDF5_SIGNATURE)) == _HDF5_SIGNATURE
    except OSError:
        return False


# --------------------------------------------------------------------------- writing
@contextmanager
def _hdf5_image(path: Path):
    """An h5py file built in memory; written to ``path`` in one piece when the block ends without error.

    HDF5 writing to disk that meets ENOSPC leaves its file half-closed in the
    library, which then crashes the interpreter at exit; here HDF5 never
    touches the disk and a failed write is a plain ``OSError`` (issue 10).
    """
    f = h5py.File(f"porefluid-image-{uuid.uuid4().hex}.h5", "w", driver="core", backing_store=False)
    try:
        yield f
        f.flush()
        image = f.id.get_file_image()
    finally:
        f.close()
    _write_image(path, image)


def _write_image(path: Path, image: bytes) -> None:
    """Write a file's bytes and sync them (the chunks keep a kill mid-write realistic and testable)."""
    view = memoryview(image)
    with open(path, "wb") as handle:
        for start in range(0, len(view), _WRITE_CHUNK):
            handle.write(view[start:start + _WRITE_CHUNK])
        handle.flush()
        os.fsync(handle.fileno())


def _canonical(value) -> bytes:
    """Bytes that identify a value as h5py reads it back (dtype, shape and data)."""
    array = np.asarray(value)
    header = f"{array.dtype.str}{array.shape}".encode()
    if array.dtype.kind in "biufcV":
        return header + np.ascontiguousarray(array).tobytes()
    # Strings (str, bytes) and object arrays (variable-length strings, references).
    return header + repr(array.tolist()).encode("utf-8", "backslashreplace")


def _content_digest(f) -> str:
    """SHA-256 over every attribute and dataset of an open file, the integrity attributes excepted."""
    digest = hashlib.sha256()

    def add_attributes(obj, skip=()):
        for key in sorted(obj.attrs):
            if key not in skip:
                digest.update(b"\0attribute\0" + key.encode() + b"\0" + _canonical(obj.attrs[key]))

    add_attributes(f, skip=(DIGEST_ATTRIBUTE, COMPLETE_ATTRIBUTE))
    names: list[str] = []
    f.visit(names.append)
    for name in sorted(names):
        obj = f[name]
        digest.update(b"\0object\0" + name.encode())
        add_attributes(obj)
        if isinstance(obj, h5py.Dataset):
            digest.update(b"\0data\0" + _canonical(obj[()]))
    return "sha256:" + digest.hexdigest()


def _seal(f) -> None:
    """The last step of every write: the digest of the content, then the completion marker.

    A file without the marker was never finished; one whose digest does not
    match was damaged after it was written (:func:`verify_result`).
    """
    f.attrs[DIGEST_ATTRIBUTE] = _content_digest(f)
    f.attrs[COMPLETE_ATTRIBUTE] = 1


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
        with _hdf5_image(temporary) as f:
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
            _seal(f)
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


def verify_result(path: str | Path) -> None:
    """Raise :class:`ResultFileError` unless ``path`` is a complete, intact porefluid result.

    Checks, in order: a regular file, readable by HDF5, with the porefluid
    format attribute, the completion marker written last by :func:`_seal`,
    and the stored digest equal to the one of the content read back.  Any
    error HDF5 raises while reading a damaged file is reported as corruption.
    """
    path = Path(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise ResultFileError(path, "no such file") from None
    except (OSError, ValueError) as exc:
        raise ResultFileError(path, f"cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
    if not stat.S_ISREG(info.st_mode):
        raise ResultFileError(path, "is not a regular file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ResultFileError(path, f"is not a readable HDF5 file (truncated, damaged or of another kind): {exc}") from None
    try:
        with f:
            if f.attrs.get("format") != FORMAT:
                raise ResultFileError(path, f"is not a porefluid result file (format attribute {f.attrs.get('format')!r})")
            if f.attrs.get(COMPLETE_ATTRIBUTE) != 1 or DIGEST_ATTRIBUTE not in f.attrs:
                raise ResultFileError(path, "is incomplete: it has no completion marker (its writing was interrupted, "
                                            "or porefluid <= 0.2 wrote it); run its scene again")
            stored = f.attrs[DIGEST_ATTRIBUTE]
            stored = stored.decode() if isinstance(stored, bytes) else str(stored)
            if _content_digest(f) != stored:
                raise ResultFileError(path, "is corrupt: its content does not match its stored digest")
    except ResultFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - whatever HDF5 raises on damaged metadata (RuntimeError, OSError, KeyError...)
        raise ResultFileError(path, f"is corrupt: {type(exc).__name__}: {exc}") from None


def read_result(path: str | Path) -> StoredResult:
    """Read a whole, verified result file (:func:`verify_result`); raises :class:`ResultFileError` otherwise."""
    path = Path(path)
    verify_result(path)
    datasets = {}
    try:
        with h5py.File(path, "r") as f:
            attributes = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}

            def visit(name, obj):
                if isinstance(obj, h5py.Dataset):
                    datasets[name] = obj[()]
            f.visititems(visit)
    except Exception as exc:  # noqa: BLE001 - changed between the check and the read
        raise ResultFileError(path, f"cannot be read: {type(exc).__name__}: {exc}") from None
    return StoredResult(path=path, attributes=attributes, datasets=datasets)


def is_complete_result(path: str | Path) -> bool:
    """True when ``path`` is a complete, intact porefluid result (:func:`verify_result`); sweeps skip those."""
    try:
        verify_result(path)
    except ResultFileError:
        return False
    return True
