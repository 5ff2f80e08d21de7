"""HDF5 result files: the schema, atomic writing and reading back.

Since ``format_version`` 2 a result is also a netCDF-4 file (the HDF5 data
model with dimension scales, CF-style attributes), so that
``xr.open_dataset(path, group="fields", engine="h5netcdf")`` and
``xr.open_datatree(path, engine="h5netcdf")`` give named dimensions and
coordinates as they are.  Layout (SI units; every variable has ``units`` and
``long_name``)::

    /                      attrs: format, format_version, Conventions, porefluid_version, fipy_version,
                                  created, scenario (the file's text), scenario_resolved (JSON),
                                  scenario_path, C, C_contact, regime, n_steps, wall_time,
                                  stop_reason, numbers_* (every SceneNumbers field), diagnostics_*
    /time                  (time)                    s    coordinate: n_steps + 1 accepted steps
    /impactor/time         (time)                    s    the same coordinate, so the group opens alone
    /impactor/penetration, velocity, acceleration, contact_radius, contact_pressure, time_step, ...  (time)
    /mesh/r, /mesh/z       (r), (z)                  m    cell centres; /mesh/r_faces, /mesh/z_faces
    /fields/snapshot_time  (snapshot_time)           s    coordinate (``fields/time`` in version 1)
    /fields/r, /fields/z   (r), (z)                  m    the cell centres again, as coordinates
    /fields/pressure       (snapshot_time, z, r)     Pa
    /fields/packing_fraction  the same dimensions, only when the packing evolves
    /fields/vapour_fraction   the same dimensions, only when the run cavitated: vapour per unit cell volume
    /probes/probe          (probe)                   1    probe index; probe_r, probe_z: where each is
    /probes/time           (time)                    s
    /probes/position       (probe, position_component)  m  (r, z) of each probe
    /probes/pressure       (time, probe)             Pa
    /summary/max_penetration, max_deceleration, stop_time, peak_pressure, ...   scalars
    /scenario/<section>    attrs: the resolved scenario, one attribute per key (and <key>_units)

Dimensions are attached by one generic rule per group
(:func:`attach_dimensions`): every dataset a later version adds to
``impactor/`` gets ``time``, every 3-D one in ``fields/`` gets
``(snapshot_time, z, r)``, and so on.  Version 1 files (no dimension scales,
``fields/time``) are still read (:func:`read_result` maps them onto the
current names).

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
reported as corrupt instead of read as a result.  A sealed file also starts
with an HDF5 user block (:data:`USER_BLOCK_SIZE` bytes that HDF5 skips) holding
the SHA-256 of all its other bytes, checked first, without HDF5: HDF5 itself
can hang on a damaged file.  The content digest is computed after
everything else (the dimension scales and ``/scenario`` groups included), so
it covers the final content; it is recomputed on reading only where the bytes
have no digest (a file whose user block another tool's rewrite lost): a match
of the bytes' digest is already a match of every byte written.  Files without
the two attributes: a sweep runs their scene again, whatever their version; the
readers still read a format version 1 file of porefluid 0.2.0, which predates
them (the rule is stated above :func:`verify_result`).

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
import sys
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
#: 2: netCDF-4 dimension scales, long_name, /scenario groups, fields/snapshot_time (was fields/time).
FORMAT_VERSION = 2
#: The versions :func:`read_result` reads.
READABLE_VERSIONS = (1, 2)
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
#: Bytes at the start of a sealed file that HDF5 ignores (its "user block"): they hold
#: :data:`FILE_DIGEST_TAG`, the SHA-256 of every byte after them and their count, checked before
#: HDF5 parses anything (:func:`_check_file_digest`).
USER_BLOCK_SIZE = 512
FILE_DIGEST_TAG = b"porefluid-file-sha256"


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
    "cavitating_cells": "1", "vapour_volume": "m^3", "contact_packing_fraction": "1",
}
#: long_name of each trajectory dataset (a dataset without one is named after its key).
_TRAJECTORY_NAMES = {
    "penetration": "penetration of the sphere",
    "velocity": "velocity of the sphere",
    "acceleration": "acceleration of the sphere",
    "contact_radius": "contact radius",
    "contact_pressure": "contact-averaged excess pore pressure",
    "pressure_force": "force of the pore pressure on the sphere",
    "time_step": "time step that ended at this time",
    "coupling_iterations": "coupling iterations of the step",
    "cavitating_cells": "cells held at the cavitation bound",
    "vapour_volume": "volume of vapour (or vacuum) in the pores",
    "contact_packing_fraction": "packing fraction of the grains at the sphere's leading surface",
}
_TRAJECTORY_DOCS = {
    "penetration": "depth delta of the sphere's lowest point below the free surface",
    "velocity": "U = d(delta)/dt, positive downward",
    "acceleration": "d2(delta)/dt2, positive downward (a deceleration is negative)",
    "contact_pressure": "excess pore pressure averaged over the sphere's leading surface (the contact disc r < a "
                        "with the flat punch)",
    "pressure_force": "the pore pressure's own force on the sphere's wetted surface, upward positive",
    "vapour_volume": "the pore volume the fluid leaves empty where its absolute pressure is held at the vapour "
                     "pressure (a gas: zero), summed over the grid; conserved with the fluid",
    "contact_packing_fraction": "phi averaged over the sphere's leading surface with the contact pressure's weights "
                                "(the initial packing when it is frozen): phi - phi_c is the dilatancy the grains "
                                "in contact have left",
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


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` still runs: neither gone nor a zombie (dead, its parent not told yet).

    A killed process stays a zombie until its parent (a shell, a test) reaps it, and ``os.kill(pid, 0)``
    succeeds on a zombie: on Linux its state in /proc says.  A sweep's fork-server workers need this
    (:func:`porefluid.studies.sweep._die_with_parent`): without it they outlived a SIGKILLed sweep by 1.3 s,
    until the server had shut its interpreter down and the kernel's signal reached them; with it, by 0.17 s
    (one scratch timing each, 2026-12-23).  A dead writer's temporary file is stale as soon as it is a zombie.
    """
    if pid == os.getpid():
        return True
    if sys.platform.startswith("linux"):
        try:
            with open(f"/proc/{pid}/stat", "rb") as handle:
                return handle.read().rsplit(b")", 1)[1].split()[0] not in (b"Z", b"X")
        except FileNotFoundError:
            return False
        except (OSError, IndexError):
            pass  # /proc unreadable here: whether the number is taken, below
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
                if process_alive(int(match.group("pid"))):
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
    """The HDF5 signature where the library looks for it: at 0, or after a user block of 512, 1024... bytes."""
    try:
        with open(path, "rb") as handle:
            for offset in (0, 512, 1024, 2048, 4096):
                handle.seek(offset)
                if handle.read(len(_HDF5_SIGNATURE)) == _HDF5_SIGNATURE:
                    return True
    except OSError:
        pass
    return False


# --------------------------------------------------------------------------- writing
@contextmanager
def _hdf5_image(path: Path):
    """An h5py file built in memory; written to ``path`` in one piece when the block ends without error.

    HDF5 writing to disk that meets ENOSPC leaves its file half-closed in the
    library, which then crashes the interpreter at exit; here HDF5 never
    touches the disk and a failed write is a plain ``OSError`` (issue 10).

    The file has a user block of :data:`USER_BLOCK_SIZE` bytes (the image the
    core driver returns starts after it): it receives the SHA-256 of the
    image, so that a damaged file is recognised before HDF5 reads it.  HDF5
    does not always survive reading one: a zeroed global heap (where the
    variable-length strings and the dimension-scale references of format
    version 2 live) made it loop for ever in ``H5HG__cache_heap_deserialize``.
    """
    f = h5py.File(f"porefluid-image-{uuid.uuid4().hex}.h5", "w", driver="core", backing_store=False,
                  userblock_size=USER_BLOCK_SIZE)
    try:
        yield f
        f.flush()
        image = f.id.get_file_image()
    finally:
        f.close()
    _write_image(path, _user_block(image) + image)


def _user_block(image: bytes) -> bytes:
    text = FILE_DIGEST_TAG + f" {hashlib.sha256(image).hexdigest()} {len(image)}\n".encode()
    return text + bytes(USER_BLOCK_SIZE - len(text))


def _check_file_digest(path: Path) -> bool:
    """Check the bytes of a file against the digest in its user block, without HDF5.

    Returns False when the file has none (written before it existed, or not
    by porefluid); raises :class:`ResultFileError` when it is truncated or its
    bytes do not match.
    """
    try:
        with open(path, "rb") as handle:
            head = handle.read(USER_BLOCK_SIZE)
            if not head.startswith(FILE_DIGEST_TAG + b" "):
                return False
            try:
                _, hexdigest, size = head.split(b"\n", 1)[0].decode("ascii").split(" ")
                size = int(size)
            except ValueError:
                raise ResultFileError(path, "is corrupt: its file digest cannot be read") from None
            digest, n = hashlib.sha256(), 0
            for chunk in iter(lambda: handle.read(_WRITE_CHUNK), b""):
                digest.update(chunk)
                n += len(chunk)
    except OSError as exc:
        raise ResultFileError(path, f"cannot be read: {exc.strerror or exc}") from None
    if n < size:
        raise ResultFileError(path, f"is truncated: it has {USER_BLOCK_SIZE + n} of its "
                                    f"{USER_BLOCK_SIZE + size} bytes")
    if n != size or digest.hexdigest() != hexdigest:
        raise ResultFileError(path, "is corrupt: its content does not match its stored digest (of the file's bytes)")
    return True


def _write_image(path: Path, image: bytes) -> None:
    """Write a file's bytes and sync them (the chunks keep a kill mid-write realistic and testable)."""
    view = memoryview(image)
    with open(path, "wb") as handle:
        for start in range(0, len(view), _WRITE_CHUNK):
            handle.write(view[start:start + _WRITE_CHUNK])
        handle.flush()
        os.fsync(handle.fileno())


def _canonical(value, f=None) -> bytes:
    """Bytes that identify a value as h5py reads it back (dtype, shape and data)."""
    array = np.asarray(value)
    header = f"{array.dtype.str}{array.shape}".encode()
    if array.dtype.kind in "biufcV" and not array.dtype.hasobject:
        return header + np.ascontiguousarray(array).tobytes()
    # Strings (str, bytes) and anything holding objects: variable-length strings, and the object
    # references of the dimension scales (DIMENSION_LIST, REFERENCE_LIST), whose raw bytes are
    # Python pointers; a reference stands for the name of the object it points to.
    return header + repr(_plain(array.tolist(), f)).encode("utf-8", "backslashreplace")


def _plain(item, f):
    if isinstance(item, h5py.Reference):
        return ("reference", f[item].name if item and f is not None else None)
    if isinstance(item, np.ndarray):
        return _plain(item.tolist(), f)
    if isinstance(item, (list, tuple)):
        return [_plain(part, f) for part in item]
    return item


def _content_digest(f) -> str:
    """SHA-256 over every attribute and dataset of an open file, the integrity attributes excepted."""
    digest = hashlib.sha256()

    def add_attributes(obj, skip=()):
        for key in sorted(obj.attrs):
            if key not in skip:
                digest.update(b"\0attribute\0" + key.encode() + b"\0" + _canonical(obj.attrs[key], f))

    add_attributes(f, skip=(DIGEST_ATTRIBUTE, COMPLETE_ATTRIBUTE))
    names: list[str] = []
    f.visit(names.append)
    for name in sorted(names):
        obj = f[name]
        digest.update(b"\0object\0" + name.encode())
        add_attributes(obj)
        if isinstance(obj, h5py.Dataset):
            digest.update(b"\0data\0" + _canonical(obj[()], f))
    return "sha256:" + digest.hexdigest()


def _seal(f) -> None:
    """The last step of every write: the digest of the content, then the completion marker.

    A file without the marker was never finished; one whose digest does not
    match was damaged after it was written (:func:`verify_result`).
    """
    f.attrs[DIGEST_ATTRIBUTE] = _content_digest(f)
    f.attrs[COMPLETE_ATTRIBUTE] = 1


@contextmanager
def sealed_hdf5_image(path: str | Path):
    """An h5py file built in memory, sealed (:func:`_seal`) and written to ``path`` when the block ends.

    What :func:`write_result` does, for the other HDF5 files porefluid keeps
    (the reports' runs, :mod:`porefluid.reports.cache`); give it the temporary
    path of :func:`atomic_path`.  :func:`is_sealed` checks such a file.
    """
    with _hdf5_image(Path(path)) as f:
        yield f
        _seal(f)


def is_sealed(path: str | Path) -> bool:
    """True when a file of :func:`sealed_hdf5_image` is intact: its bytes, then its marker and content digest."""
    path = Path(path)
    try:
        if not path.is_file() or not _check_file_digest(path):
            return False
        with h5py.File(path, "r") as f:
            if f.attrs.get(COMPLETE_ATTRIBUTE) != 1 or DIGEST_ATTRIBUTE not in f.attrs:
                return False
            stored = f.attrs[DIGEST_ATTRIBUTE]
            return _content_digest(f) == (stored.decode() if isinstance(stored, bytes) else str(stored))
    except (ResultFileError, OSError, RuntimeError, KeyError, ValueError):
        return False


def _dataset(group, name, data, units, long_name, doc=None):
    data = data if isinstance(data, str) else np.asarray(data)  # h5py keeps a str as a variable-length string
    kwargs = ({"compression": "gzip", "compression_opts": 4, "shuffle": True}
              if not isinstance(data, str) and data.size > 1024 else {})
    ds = group.create_dataset(name, data=data, **kwargs)
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name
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
            # Groups need CF 1.8; the attributes follow it where it has a word for them.
            f.attrs["Conventions"] = "CF-1.8"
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
                _dataset(impactor, key, trajectory[key], units, _TRAJECTORY_NAMES.get(key, key.replace("_", " ")),
                         _TRAJECTORY_DOCS.get(key))

            mesh = f.create_group("mesh")
            grid = result.grid
            _dataset(mesh, "r", grid.r, "m", "radius of the cell centres")
            _dataset(mesh, "z", grid.z, "m", "height of the cell centres", "z = 0 free surface, z up")
            _dataset(mesh, "r_faces", grid.r_faces, "m", "radius of the cell faces")
            _dataset(mesh, "z_faces", grid.z_faces, "m", "height of the cell faces")

            fields = f.create_group("fields")
            _dataset(fields, "snapshot_time", result.snapshot_times, "s", "time of the snapshot since first contact")
            _dataset(fields, "pressure", result.snapshot_pressure, "Pa", "excess pore pressure",
                     "relative to the hydrostatic (liquid) or ambient (gas) pressure")
            if result.snapshot_packing is not None:
                _dataset(fields, "packing_fraction", result.snapshot_packing, "1", "packing fraction of the grains")
            if result.snapshot_vapour is not None:
                _dataset(fields, "vapour_fraction", result.snapshot_vapour, "1", "vapour fraction of the bed",
                         "volume of vapour (a gas: vacuum) in the pores per unit cell volume, where the absolute "
                         "pressure is held at the vapour pressure (a gas: zero)")

            if len(result.probe_positions):
                probes = f.create_group("probes")
                _dataset(probes, "position", result.probe_positions, "m", "position (r, z) of the probe")
                _dataset(probes, "pressure", result.probe_pressure, "Pa", "excess pore pressure at the probe")

            summary = f.create_group("summary")
            for key, value in result.summary.items():
                _dataset(summary, key, value, Summary.units(key), key.replace("_", " "), Summary.description(key))

            attach_dimensions(f)
            write_scenario_groups(f, scenario)
            # Last, after every dataset, dimension scale and attribute: the digest covers the final content.
            _seal(f)
    return path


# --------------------------------------------------------------------------- netCDF-4 layout (version 2)
#: A dimension scale that is not a variable carries this NAME (the netCDF-4 convention,
#: followed by netCDF-C and h5netcdf), so readers show the dimension and no dataset.
_NOT_A_VARIABLE = "This is a netCDF dimension but not a netCDF variable."

#: Per group, the dimensions a dataset may have, tried in order; the first whose sizes
#: match the dataset's shape is attached.  Scalars need none.  Generic on purpose:
#: a dataset a later version adds to a group gets its dimensions without a new rule.
GROUP_DIMENSIONS = {
    "": (("time",),),
    "impactor": (("time",),),
    "mesh": (),  # its four datasets are their own coordinates
    "fields": (("snapshot_time", "z", "r"), ("snapshot_time",)),
    "probes": (("time", "probe"), ("probe",)),
    "summary": (),
}
#: Datasets whose dimensions no size rule could tell apart.
DATASET_DIMENSIONS = {"probes/position": ("probe", "position_component")}

#: Coordinate variables: dimension -> (the dataset it copies, units, long_name, extra attributes).
_COORDINATES = {
    "time": ("time", "s", "time since first contact", {}),
    "snapshot_time": ("fields/snapshot_time", "s", "time of the snapshot since first contact", {}),
    "r": ("mesh/r", "m", "radius of the cell centres", {}),
    "z": ("mesh/z", "m", "height of the cell centres", {"positive": "up"}),
    "r_faces": ("mesh/r_faces", "m", "radius of the cell faces", {}),
    "z_faces": ("mesh/z_faces", "m", "height of the cell faces", {"positive": "up"}),
}


def _make_coordinate(group, dimension: str, sizes: dict):
    """The coordinate variable of ``dimension`` in ``group`` (a copy where the group lacks it)."""
    if dimension in group:
        ds = group[dimension]
    elif dimension == "probe":
        ds = group.create_dataset("probe", data=np.arange(sizes["probe"], dtype=np.int32))
        ds.attrs["units"] = "1"
        ds.attrs["long_name"] = "probe index"
    elif dimension == "position_component":
        # A dimension without values: 0 is r, 1 is z (said in probes/position's comment).
        ds = group.create_dataset(dimension, data=np.zeros(2, dtype=np.int8))
        ds.make_scale(f"{_NOT_A_VARIABLE}{2:10d}")
        # Not a variable to netCDF readers; the units keep "every dataset has units" true in h5py.
        ds.attrs["units"] = "1"
        ds.attrs["long_name"] = "component of a probe position: 0 r, 1 z"
        return ds
    else:
        source = group.file[_COORDINATES[dimension][0]]
        kwargs = {"compression": "gzip", "compression_opts": 4, "shuffle": True} if source.size > 1024 else {}
        ds = group.create_dataset(dimension, data=source[()], **kwargs)
    if not ds.is_scale:
        ds.make_scale(dimension)
    if dimension in _COORDINATES:
        _, units, long_name, extra = _COORDINATES[dimension]
        ds.attrs["units"] = units
        ds.attrs["long_name"] = long_name
        for key, value in extra.items():
            ds.attrs[key] = value
    return ds


def _dimension_sizes(f) -> dict:
    sizes = {"time": f["time"].shape[0], "snapshot_time": f["fields/snapshot_time"].shape[0],
             "z": f["mesh/z"].shape[0], "r": f["mesh/r"].shape[0], "position_component": 2}
    if "probes/position" in f:
        sizes["probe"] = f["probes/position"].shape[0]
    return sizes


def _dimensions_of(name: str, group_name: str, shape: tuple, sizes: dict) -> tuple | None:
    if name in DATASET_DIMENSIONS:
        return DATASET_DIMENSIONS[name]
    for dims in GROUP_DIMENSIONS[group_name]:
        if len(dims) == len(shape) and all(sizes.get(d) == n for d, n in zip(dims, shape)):
            return dims
    return None


def attach_dimensions(f: h5py.File) -> None:
    """Give every dataset of a result netCDF-4 dimensions, by :data:`GROUP_DIMENSIONS`.

    Each group gets the coordinate variables of the dimensions its datasets
    use (copies of ``/time`` and ``/mesh/r``, ``/mesh/z``): netCDF lets a
    variable use only the dimensions of its own group and its parents, and
    with the copies ``xr.open_dataset(path, group=G)`` has its coordinates.
    ``xr.open_datatree`` sees that a child's copy equals the root's and keeps
    one.

    Raises
    ------
    ValueError
        For a dataset that no rule fits (a new dataset in a new shape: add a
        rule, or readers would see anonymous "phony" dimensions).
    """
    sizes = _dimension_sizes(f)
    _make_coordinate(f, "time", sizes)
    mesh = f["mesh"]
    for name in ("r", "z", "r_faces", "z_faces"):
        _make_coordinate(mesh, name, sizes)
    groups = {"": f, **{name: item for name, item in f.items() if isinstance(item, h5py.Group)}}
    for group_name, group in groups.items():
        if group_name not in GROUP_DIMENSIONS:
            continue  # the /scenario groups hold attributes only
        for name, ds in list(group.items()):
            if not isinstance(ds, h5py.Dataset) or ds.is_scale or ds.ndim == 0:
                continue
            full = f"{group_name}/{name}" if group_name else name
            dims = _dimensions_of(full, group_name, ds.shape, sizes)
            if dims is None:
                raise ValueError(f"results/files.py: no dimensions for {full} of shape {ds.shape} "
                                 f"(rules for {group_name or 'the root'}: {GROUP_DIMENSIONS[group_name]})")
            for axis, dimension in enumerate(dims):
                ds.dims[axis].attach_scale(_make_coordinate(group, dimension, sizes))
    if "probes" in f:
        probes = f["probes"]
        # Where each probe sits, as auxiliary coordinates along "probe" (CF "coordinates").
        for k, axis in enumerate(("r", "z")):
            ds = probes.create_dataset(f"probe_{axis}", data=probes["position"][:, k])
            ds.dims[0].attach_scale(probes["probe"])
            ds.attrs["units"] = "m"
            ds.attrs["long_name"] = f"{'radius' if axis == 'r' else 'height'} of the probe"
        probes["pressure"].attrs["coordinates"] = "probe_r probe_z"
        probes["position"].attrs["comment"] = "position_component 0 is r, 1 is z"


def write_scenario_groups(f: h5py.File, scenario) -> None:
    """The resolved scenario as attributes of ``/scenario/<section>``: one per key, its unit beside it.

    The same values as the root's ``scenario_resolved`` JSON, for readers that
    would rather not parse it (``tree["scenario/impactor"].attrs["diameter"]``).
    A key left to its default (``None`` in the scenario) is the string "none".
    """
    from ..scenario.schema import SCHEMA

    data = scenario.to_dict()
    top = f.create_group("scenario")
    top.attrs["name"] = data["name"]
    top.attrs["description"] = data["description"]
    for section, keys in SCHEMA.items():
        if not section:
            continue  # name and description: the group's own attributes above
        group = top.create_group(section)
        for key, value in data.get(section, {}).items():
            if isinstance(value, (list, tuple)):
                # Probes: an (n, 2) array; an empty list stays an empty float array.
                value = np.asarray(value, dtype=float).reshape(-1, 2) if key == "probes" else np.asarray(value)
            group.attrs[key] = _attribute_value(value)
            unit = keys[key].unit if key in keys else ""
            if unit:
                group.attrs[f"{key}_units"] = unit


@dataclass(frozen=True)
class StoredResult:
    """A result file read back into memory (SI units), under the current format's dataset names."""

    path: Path
    attributes: dict
    datasets: dict

    @property
    def format_version(self) -> int:
        return int(self.attributes.get("format_version", 1))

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


#: Version 1 dataset name -> its current name (what :func:`read_result` presents).
_RENAMED_SINCE_VERSION_1 = {"fields/time": "fields/snapshot_time"}


def stored_name(name: str, format_version: int) -> str:
    """Where the dataset known today as ``name`` sits in a file of ``format_version``."""
    if format_version == 1:
        return {new: old for old, new in _RENAMED_SINCE_VERSION_1.items()}.get(name, name)
    return name


def _read_datasets(f: h5py.File, format_version: int) -> dict:
    """Every dataset, by its current name (dimension-only scales, which hold no data, left out)."""
    datasets = {}

    def visit(name, obj):
        if not isinstance(obj, h5py.Dataset):
            return
        label = obj.attrs.get("NAME", b"")
        if isinstance(label, bytes) and label.startswith(_NOT_A_VARIABLE.encode()):
            return
        if format_version == 1:
            name = _RENAMED_SINCE_VERSION_1.get(name, name)
        datasets[name] = obj[()]
    f.visititems(visit)
    return datasets


# One rule for files without the integrity attributes (the completion marker and the digest):
#
# * a sweep (and everything that decides whether to run a scene again: is_complete_result,
#   result_state, scaling, the summary table) counts only a file that verifies: a file without
#   the marker, whatever its format version, was interrupted or predates the marker, and cannot be
#   told from a damaged one, so its scene runs again (and its new file is a sealed version 2 one);
# * a reader (read_result, open_result, plot, compare, export) also reads a format_version 1 file
#   that has neither attribute: porefluid 0.2.0 wrote those before integrity digests existed (the
#   reference file tests/results/data/format_v1.h5 is one), and they stay readable.  A version 1
#   file that has either attribute, and every version 2 file, must verify.
#
# verify_result(path) is the sweeps' rule; verify_result(path, allow_unsealed_version_1=True) the
# readers'.
def verify_result(path: str | Path, allow_unsealed_version_1: bool = False) -> int:
    """Raise :class:`ResultFileError` unless ``path`` is a complete, intact porefluid result.

    Checks, in order: a regular file, whose bytes match the digest in its
    user block when it has one (:func:`_check_file_digest`), readable by HDF5, with the porefluid
    format attribute and a format version this code reads
    (:data:`READABLE_VERSIONS`), the completion marker written last by
    :func:`_seal`, and the stored digest equal to the one of the content read
    back (recomputed only where the file has no digest of its bytes, which
    covers the content too).  Any error HDF5 raises while reading a damaged file is reported as
    corruption.  ``allow_unsealed_version_1``: a format version 1 file with
    neither the marker nor the digest passes (what the readers accept, see the
    rule above).  Returns the file's format version.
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
    # The bytes first (without HDF5, which can hang on a damaged file), when the file has their
    # digest: every file of this format does; version 1 files and foreign ones do not.
    bytes_verified = _check_file_digest(path)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ResultFileError(path, f"is not a readable HDF5 file (truncated, damaged or of another kind): {exc}") from None
    try:
        with f:
            if f.attrs.get("format") != FORMAT:
                raise ResultFileError(path, f"is not a porefluid result file (format attribute {f.attrs.get('format')!r})")
            version = int(f.attrs.get("format_version", 1))
            if version not in READABLE_VERSIONS:
                raise ResultFileError(path, f"format_version {version} is newer than this porefluid reads "
                                            f"({', '.join(map(str, READABLE_VERSIONS))}); upgrade porefluid")
            sealed = COMPLETE_ATTRIBUTE in f.attrs or DIGEST_ATTRIBUTE in f.attrs
            if version == 1 and not sealed and allow_unsealed_version_1:
                logger.debug("%s: format version 1 without an integrity digest (porefluid 0.2.0): read unverified",
                             path)
                return version
            if f.attrs.get(COMPLETE_ATTRIBUTE) != 1 or DIGEST_ATTRIBUTE not in f.attrs:
                raise ResultFileError(path, "is incomplete: it has no completion marker (its writing was interrupted, "
                                            "or porefluid <= 0.2 wrote it); run its scene again")
            if bytes_verified:
                # Every byte is the one written, and the content digest was computed from that content as
                # the last thing before the bytes were taken: recomputing it cannot fail, and reading every
                # attribute and dataset back for it cost 88 of the 92 ms that verifying dense_water's 1.6 MB
                # result took (4.2 ms without it; scratch timing, best of 30, 2026-12-24).
                return version
            stored = f.attrs[DIGEST_ATTRIBUTE]
            stored = stored.decode() if isinstance(stored, bytes) else str(stored)
            if _content_digest(f) != stored:
                raise ResultFileError(path, "is corrupt: its content does not match its stored digest")
            return version
    except ResultFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - whatever HDF5 raises on damaged metadata (RuntimeError, OSError, KeyError...)
        raise ResultFileError(path, f"is corrupt: {type(exc).__name__}: {exc}") from None


def read_result(path: str | Path, strict: bool = False) -> StoredResult:
    """Read a whole result file (format version 1 or 2), by the current format's dataset names.

    The file is verified first (:func:`verify_result` with the readers' rule: a
    version 1 file of porefluid 0.2.0, which has no digest, is read as it is;
    ``strict``: with the sweeps' rule, which refuses it, in the same pass).

    Raises
    ------
    ResultFileError
        (a ``ValueError``) If it is missing, not a porefluid result, of a
        format version this code does not know, incomplete or corrupt.
    """
    path = Path(path)
    version = verify_result(path, allow_unsealed_version_1=not strict)
    try:
        with h5py.File(path, "r") as f:
            attributes = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
            datasets = _read_datasets(f, version)
    except Exception as exc:  # noqa: BLE001 - changed between the check and the read
        raise ResultFileError(path, f"cannot be read: {type(exc).__name__}: {exc}") from None
    return StoredResult(path=path, attributes=attributes, datasets=datasets)


def read_complete_result(path: str | Path) -> StoredResult | None:
    """The result at ``path`` read with the sweeps' rule (:func:`is_complete_result`'s), verified once; None
    where there is no complete one (missing, unfinished, damaged, or an unsealed version 1 file)."""
    try:
        return read_result(path, strict=True)
    except ResultFileError:
        return None


def is_complete_result(path: str | Path) -> bool:
    """True when ``path`` is a complete, intact porefluid result (:func:`verify_result`); sweeps skip those."""
    try:
        verify_result(path)
    except ResultFileError:
        return False
    return True
