"""What the reliability tests share: a scene that runs in a tenth of a second, process inspection."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from tests.paths import ROOT, SCENARIOS

DENSE = SCENARIOS / "dense_water.toml"
#: --set values that make the dense scene run in about 0.1 s (113 steps on 17 x 21 cells).
TINY_SET = ["numerics.cell_size=0.002", "numerics.growth_factor=1.3", "output.end_time=0.0004",
            "output.snapshots=2"]
#: The same as --set arguments.
TINY = [arg for value in TINY_SET for arg in ("--set", value)]


def run_cli(*args, cwd, env=None, **kwargs) -> subprocess.CompletedProcess:
    """``python -m porefluid ARGS`` in ``cwd`` (the package from this checkout)."""
    environment = dict(os.environ)
    environment.pop("POREFLUID_DEBUG", None)  # the tests ask for tracebacks themselves
    environment.update(PYTHONPATH=str(ROOT), FIPY_SOLVERS="scipy", **(env or {}))
    return subprocess.run([sys.executable, "-m", "porefluid", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, env=environment, **kwargs)


def assert_one_line_error(stderr: str, *words: str) -> str:
    """stderr is exactly one line (the warnings of the logger aside), no traceback; returns that line."""
    assert "Traceback" not in stderr, stderr
    lines = [line for line in stderr.strip().splitlines() if not line.startswith("WARNING ")]
    assert len(lines) == 1, stderr
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


def process_state(pid: int) -> str | None:
    """The state letter of a process (R, S, D, Z...), or None when it no longer exists."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text.rsplit(")", 1)[1].split()[0]


def cpu_seconds(pid: int) -> float:
    """User and system CPU time a process has used, s (0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def alive(pid: int) -> bool:
    """True while a process exists and is not a zombie (a dead child its new parent has not reaped yet)."""
    return process_state(pid) not in (None, "Z", "X")


def sweep_workers(parent: int) -> list[int]:
    """The process ids of a sweep's pool workers: the children of ``parent`` running multiprocessing's
    spawn_main, or the children of its fork server (porefluid.studies.sweep.worker_context), itself a child of
    ``parent`` running multiprocessing.forkserver (its forked workers have the same command line)."""
    processes = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            command = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        if fields[0] not in ("Z", "X"):
            processes[int(entry.name)] = (int(fields[1]), command)
    servers = {pid for pid, (ppid, command) in processes.items()
               if ppid == parent and b"multiprocessing.forkserver" in command}
    return sorted(pid for pid, (ppid, command) in processes.items()
                  if (ppid == parent and b"spawn_main" in command) or ppid in servers)
