"""Issue 10, result files: corruption detected, a kill during the write, a full disk, stale temporary files.

A result counts only when it verifies (completion marker written last, SHA-256
digest of the content); a writer killed mid-write leaves only a temporary file,
which the next run into the folder removes; a full disk or an I/O error is an
``OSError`` naming the file, with the previous result intact and no crash.
"""

from __future__ import annotations

import errno
import os
import resource
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import pytest

from porefluid.cli import main
from porefluid.numerics import run_scenario
from porefluid.results import files
from porefluid.results.files import (
    OutputPathError,
    ResultFileError,
    ResultWriteError,
    is_complete_result,
    prepare_result_path,
    read_result,
    remove_stale_partials,
    verify_result,
    write_result,
)
from porefluid.scenario import load_scenario
from tests.paths import ROOT
from tests.reliability_helpers import DENSE, TINY, TINY_SET, assert_one_line_error


@pytest.fixture(scope="module")
def tiny_run():
    return run_scenario(load_scenario(DENSE, TINY_SET))


@pytest.fixture
def result_file(tiny_run, tmp_path):
    return write_result(tmp_path / "r.h5", tiny_run)


def damaged(path: Path, how: str) -> Path:
    data = bytearray(path.read_bytes())
    n = len(data)
    if how == "middle quarter zeroed":
        data[n // 4: n // 2] = bytes(n // 2 - n // 4)
    elif how == "last 4 KiB overwritten":
        data[-4096:] = b"\xff" * 4096
    elif how == "truncated":
        del data[n // 2:]
    elif how == "one byte flipped":
        # In the largest dataset's bytes (found by its offset), far from HDF5's own metadata.
        with h5py.File(path, "r") as f:
            offset = f["time"].id.get_offset()
        data[offset + 3] ^= 0x01
    path.write_bytes(bytes(data))
    return path


def test_a_written_result_verifies_and_reads_back(result_file):
    verify_result(result_file)
    assert is_complete_result(result_file)
    stored = read_result(result_file)
    assert stored.attributes["complete"] == 1
    assert stored.attributes["integrity_digest"].startswith("sha256:")


@pytest.mark.parametrize("how", ["middle quarter zeroed", "last 4 KiB overwritten", "truncated", "one byte flipped"])
def test_corruption_is_detected(result_file, how):
    damaged(result_file, how)
    with pytest.raises(ResultFileError) as info:
        verify_result(result_file)
    assert "\n" not in str(info.value)
    assert not is_complete_result(result_file)
    with pytest.raises(ResultFileError):
        read_result(result_file)


@pytest.mark.parametrize("how", ["middle quarter zeroed", "last 4 KiB overwritten", "truncated"])
def test_damage_is_found_before_hdf5_reads_the_file(result_file, how, monkeypatch):
    """HDF5 looped for ever on a zeroed global heap (a sweep's result, middle quarter zeroed): the bytes
    are checked against the digest in the user block first, and HDF5 never sees a damaged sealed file."""
    damaged(result_file, how)

    def no_hdf5(*args, **kwargs):
        raise AssertionError("HDF5 opened a damaged file")
    monkeypatch.setattr(files.h5py, "File", no_hdf5)
    with pytest.raises(ResultFileError, match="truncated" if how == "truncated" else "does not match"):
        verify_result(result_file)


def test_a_file_without_the_completion_marker_is_incomplete(tiny_run, tmp_path, monkeypatch):
    monkeypatch.setattr(files, "_seal", lambda f: None)  # as an interrupted (or a porefluid 0.2) writer
    path = write_result(tmp_path / "unsealed.h5", tiny_run)
    with pytest.raises(ResultFileError, match="incomplete: it has no completion marker"):
        verify_result(path)


def test_a_value_changed_after_writing_is_detected(result_file):
    with h5py.File(result_file, "r+") as f:
        f["summary/max_penetration"][()] = 1.0
    with pytest.raises(ResultFileError, match="does not match its stored digest"):
        verify_result(result_file)


@pytest.mark.parametrize("change", ["a dimension scale detached", "a scenario attribute changed"])
def test_the_digest_covers_the_netcdf_layout(result_file, change, monkeypatch):
    """The seal comes after the dimension scales and the /scenario groups (format version 2): they are covered.

    By both digests: the file's bytes (in the user block) and, with that check set aside, the
    content digest of the attributes and datasets.
    """
    with h5py.File(result_file, "r") as f:
        assert f.userblock_size == files.USER_BLOCK_SIZE
    assert result_file.read_bytes().startswith(files.FILE_DIGEST_TAG)
    with h5py.File(result_file, "r") as f:
        assert f.attrs["format_version"] == 2 and f["fields/pressure"].dims[2][0].name == "/fields/r"
    verify_result(result_file)
    with h5py.File(result_file, "r+") as f:
        if change == "a dimension scale detached":
            f["fields/pressure"].dims[2].detach_scale(f["fields/r"])
        else:
            f["scenario/impactor"].attrs["speed"] = 99.0
    with pytest.raises(ResultFileError, match="does not match its stored digest"):
        verify_result(result_file)
    monkeypatch.setattr(files, "_check_file_digest", lambda path: False)
    with pytest.raises(ResultFileError, match="content does not match its stored digest$"):
        verify_result(result_file)


def test_the_content_digest_is_recomputed_only_where_the_bytes_have_no_digest(result_file, monkeypatch):
    """A match of the bytes' SHA-256 is a match of every byte written, the content digest's attribute included:
    the content is not read back for it (most of the time of verifying a D/96 file).  A file whose user block
    lost the bytes' digest (HDF5 ignores the block, so it still opens) is judged on its content digest, which
    then must match what was written and catch a change."""
    calls = []
    content_digest = files._content_digest
    monkeypatch.setattr(files, "_content_digest", lambda f: calls.append(f.filename) or content_digest(f))
    verify_result(result_file)
    assert calls == []
    data = bytearray(result_file.read_bytes())
    data[:len(files.FILE_DIGEST_TAG)] = bytes(len(files.FILE_DIGEST_TAG))  # the tag gone: no bytes' digest
    result_file.write_bytes(bytes(data))
    verify_result(result_file)
    assert len(calls) == 1
    with h5py.File(result_file, "r+") as f:
        f["summary/max_penetration"][()] = 1.0
    with pytest.raises(ResultFileError, match="content does not match its stored digest$"):
        verify_result(result_file)


# --------------------------------------------------------------------------- kill during the write
WRITER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from porefluid.numerics import run_scenario
    from porefluid.results import files
    from porefluid.scenario import load_scenario

    scenario, target, flag = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3])
    result = run_scenario(load_scenario(scenario, sys.argv[4:]))

    def half_then_wait(path, image):
        # Half the bytes reach the temporary file; then the test kills this process.
        with open(path, "wb") as handle:
            handle.write(image[: len(image) // 2])
            handle.flush()
        flag.write_text("writing")
        time.sleep(120)

    files._write_image = half_then_wait
    files.write_result(target, result)
""")


def kill_while_writing(target: Path, tmp_path: Path) -> None:
    flag = tmp_path / "writing.flag"
    process = subprocess.Popen([sys.executable, "-c", WRITER, str(DENSE), str(target), str(flag), *TINY_SET],
                               env=dict(os.environ, PYTHONPATH=str(ROOT), FIPY_SOLVERS="scipy"),
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not flag.exists():
        assert process.poll() is None, process.stderr.read().decode()
        assert time.monotonic() < deadline, "the writer never reached the write"
        time.sleep(0.05)
    os.kill(process.pid, signal.SIGKILL)
    assert process.wait(timeout=30) == -signal.SIGKILL


def partials(folder: Path) -> list[Path]:
    return sorted(folder.glob(".*.partial"))


@pytest.mark.slow
def test_sigkill_during_the_write_leaves_nothing_under_the_final_name(tmp_path, capsys):
    folder = tmp_path / "out"
    folder.mkdir()
    kill_while_writing(folder / "killed.h5", tmp_path)
    assert not (folder / "killed.h5").exists()
    left = partials(folder)
    assert len(left) == 1 and left[0].stat().st_size > 0  # half a file, under its temporary name only
    # The next run into the folder removes it (its writer is dead) and writes its own result.
    assert main(["run", str(DENSE), *TINY, "-o", str(folder / "next.h5")]) == 0
    assert partials(folder) == []
    assert sorted(p.name for p in folder.iterdir()) == ["next.h5", "next.xmf"]  # the result and its ParaView sidecar


@pytest.mark.slow
def test_sigkill_while_overwriting_keeps_the_previous_result(result_file, tmp_path):
    before = result_file.read_bytes()
    kill_while_writing(result_file, tmp_path)
    assert result_file.read_bytes() == before
    verify_result(result_file)
    left = partials(result_file.parent)
    assert len(left) == 1
    assert remove_stale_partials(result_file.parent) == left
    assert partials(result_file.parent) == []


def test_stale_partials_are_removed_and_live_ones_kept(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".r.h5.{dead.pid}-abcd1234.partial"
    live = tmp_path / f".r.h5.{os.getpid()}-abcd1234.partial"  # a writer in this very process
    legacy_old = tmp_path / ".r.h5.abcd1234.partial"           # porefluid 0.2: no process id
    legacy_new = tmp_path / ".s.h5.efgh5678.partial"
    for path in (stale, live, legacy_old, legacy_new):
        path.write_bytes(b"half")
    an_hour_ago = time.time() - 2 * files.LEGACY_PARTIAL_AGE
    os.utime(legacy_old, (an_hour_ago, an_hour_ago))
    other = tmp_path / "keep.partial"  # not hidden: not one of ours
    other.write_bytes(b"x")
    assert sorted(remove_stale_partials(tmp_path)) == sorted([stale, legacy_old])
    assert live.exists() and legacy_new.exists() and other.exists()


# --------------------------------------------------------------------------- full disk
def test_a_failed_write_keeps_the_previous_result(result_file, tiny_run, monkeypatch):
    """ENOSPC injected half-way through the bytes: an OSError naming the file, nothing else changed."""
    before = result_file.read_bytes()

    def full_disk(path, image):
        with open(path, "wb") as handle:
            handle.write(image[: len(image) // 2])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(files, "_write_image", full_disk)
    with pytest.raises(ResultWriteError) as info:
        write_result(result_file, tiny_run)
    assert info.value.errno == errno.ENOSPC
    assert str(info.value) == f"{result_file}: cannot write it: No space left on device"
    assert result_file.read_bytes() == before
    assert partials(result_file.parent) == []


def test_a_full_disk_in_the_command_line_is_one_line_exit_1(tmp_path, monkeypatch, capsys):
    def full_disk(path, image):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(files, "_write_image", full_disk)
    assert main(["run", str(DENSE), *TINY, "-o", str(tmp_path / "r.h5")]) == 1
    assert_one_line_error(capsys.readouterr().err, f"error: {tmp_path / 'r.h5'}: cannot write it: No space left")
    assert list(tmp_path.iterdir()) == []


def _limit_file_size():
    # Files may not grow past 200 kB: a write beyond fails with EFBIG (SIGXFSZ ignored), as on a full disk.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))


FINE = ["--set", "numerics.cell_size=0.0005", "--set", "output.end_time=0.0004"]  # a 0.7 MB result


@pytest.mark.slow
def test_a_real_failed_write_is_no_crash(tmp_path):
    """A real write failure inside the process (RLIMIT_FSIZE): issue 10's segfault (exit 139) is gone."""
    previous = tmp_path / "r.h5"
    assert main(["run", str(DENSE), *TINY, "-o", str(previous)]) == 0
    before = previous.read_bytes()
    result = subprocess.run([sys.executable, "-m", "porefluid", "run", str(DENSE), *FINE, "-o", str(previous),
                             "--overwrite"], cwd=tmp_path, capture_output=True, text=True,
                            env=dict(os.environ, PYTHONPATH=str(ROOT), FIPY_SOLVERS="scipy"),
                            preexec_fn=_limit_file_size)
    assert result.returncode == 1, result.stderr
    assert_one_line_error(result.stderr, f"error: {previous}: cannot write it: File too large")
    assert previous.read_bytes() == before
    assert partials(tmp_path) == []


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("unshare") is None, reason="needs unshare (util-linux)")
def test_a_really_full_disk(tmp_path):
    """A 300 kB tmpfs in a private mount namespace: ENOSPC from the kernel, for run and sweep."""
    mount = tmp_path / "disk"
    mount.mkdir()
    probe = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c",
                            f"mount -t tmpfs -o size=300k tmpfs {mount}"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs in a user namespace: {probe.stderr.decode().strip()}")
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'base = "{DENSE.as_posix()}"\noutput = "{(mount / "sweep").as_posix()}"\n'
                     '[set]\n"numerics.cell_size" = 0.0005\n"output.end_time" = 0.0004\n'
                     '[vary]\n"impactor.speed" = [1.0, 2.0]\n')
    python = f"{sys.executable} -m porefluid"
    script = f"""
        mount -t tmpfs -o size=300k tmpfs {mount}
        {python} run {DENSE} {' '.join(TINY)} -o {mount}/r.h5 > /dev/null 2>&1 || exit 90
        sum_before=$(md5sum < {mount}/r.h5)
        {python} run {DENSE} {' '.join(FINE)} -o {mount}/r.h5 --overwrite 2> {tmp_path}/run.err
        echo "run=$?"
        [ "$sum_before" = "$(md5sum < {mount}/r.h5)" ] && echo "previous=intact"
        {python} sweep {sweep} -j 1 > {tmp_path}/sweep.out 2> {tmp_path}/sweep.err
        echo "sweep=$?"
        ls -A {mount} {mount}/sweep
    """
    done = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c", script],
                          capture_output=True, text=True, cwd=tmp_path,
                          env=dict(os.environ, PYTHONPATH=str(ROOT), FIPY_SOLVERS="scipy"))
    out = done.stdout
    assert "run=1" in out and "previous=intact" in out, (out, done.stderr)
    assert_one_line_error((tmp_path / "run.err").read_text(), "cannot write it: No space left on device")
    assert "sweep=1" in out, out  # a scene failed on the full disk; the sweep itself ended cleanly
    assert "Traceback" not in (tmp_path / "sweep.err").read_text()
    assert "No space left on device" in (tmp_path / "sweep.out").read_text()
    assert ".partial" not in out


# --------------------------------------------------------------------------- output paths (library)
def test_prepare_result_path(tmp_path):
    (tmp_path / "x.h5").write_text("text")
    with pytest.raises(OutputPathError) as info:
        prepare_result_path(tmp_path / "x.h5")
    assert info.value.exists
    with pytest.raises(OutputPathError, match="not an HDF5 file"):
        prepare_result_path(tmp_path / "x.h5", overwrite=True)
    assert prepare_result_path(tmp_path / "new" / "deeper" / "y.h5") == tmp_path / "new" / "deeper" / "y.h5"
    assert (tmp_path / "new" / "deeper").is_dir()
    assert list((tmp_path / "new" / "deeper").iterdir()) == []  # the write test left nothing
