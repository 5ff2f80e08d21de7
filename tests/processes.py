"""A command line run as a terminal runs it, then interrupted by a real Ctrl-C (sweep and report tests)."""

import os
import signal
import subprocess
import sys
import time


def interrupt_when(arguments, ready, wait: float = 300.0) -> tuple[int, str]:
    """Run ``python -m porefluid *arguments`` in its own process group, send SIGINT to the whole group once
    ``ready()`` is true (or the command ended, or ``wait`` s passed), and return (exit code, its output).

    The child starts with Ctrl-C's default disposition, as under a terminal, even when this test run ignores
    SIGINT (a background job of a non-interactive shell does, and a child inherits an ignored signal but not a
    handler): started with `pytest &` a sweep ignored the SIGINT and ran to the end.
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        process = subprocess.Popen([sys.executable, "-m", "porefluid", *arguments], stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True, start_new_session=True)
    finally:
        signal.signal(signal.SIGINT, previous)
    deadline = time.monotonic() + wait
    while not ready() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGINT)
    text, _ = process.communicate(timeout=120)  # a guard against a hang, not a measurement
    return process.returncode, text
