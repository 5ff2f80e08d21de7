"""Progress on the terminal (tqdm): one bar per running scene and one overall, or plain lines.

The library reports progress through callbacks only (a run's
``progress(fraction)``, a sweep's ``progress(scene, fraction)`` and
``report(outcome, finished, total)``, the reports' equivalents); this module
turns them into what a person sees:

* on a terminal (stderr is a TTY): an overall bar (scenes done of all) and one
  bar per scene while it runs, each a fraction of its simulated time; a line
  per finished scene is printed above the bars;
* not on a terminal (a log file, a pipe, CI): no bars, only the line per
  finished scene, so logs stay readable;
* ``--quiet``: neither; the command's own results (tables, file names) still print.

tqdm is a core dependency (setup.cfg says why).
"""

from __future__ import annotations

import sys
from contextlib import contextmanager

from tqdm import tqdm

#: Longest scene label shown in front of a bar (characters).
LABEL_WIDTH = 34
_BAR_FORMAT = "{desc:<%d} {percentage:3.0f}%%|{bar}| {elapsed}" % LABEL_WIDTH


def _short(label: str) -> str:
    return label if len(label) <= LABEL_WIDTH else label[: LABEL_WIDTH - 1] + "…"


def bars_wanted(quiet: bool, stream=None) -> bool:
    """Bars only on a terminal, and not with --quiet."""
    stream = stream or sys.stderr
    return not quiet and hasattr(stream, "isatty") and stream.isatty()


class SceneBar:
    """The bar of one run (``porefluid run``): ``bar(fraction)`` is the solver's progress callback."""

    def __init__(self, label: str, quiet: bool = False):
        self._bar = tqdm(total=100, desc=_short(label), bar_format=_BAR_FORMAT, file=sys.stderr,
                         disable=not bars_wanted(quiet), leave=False, dynamic_ncols=True)

    def __call__(self, fraction: float) -> None:
        target = int(round(100 * min(max(fraction, 0.0), 1.0)))
        if target > self._bar.n:
            self._bar.update(target - self._bar.n)

    def close(self) -> None:
        self._bar.close()


class MultiProgress:
    """An overall bar over ``total`` items and a bar per running item, for sweeps and reports.

    Items are keyed by a name; :meth:`advance` may come for an item that has
    already finished (a late message from a worker): it is ignored.
    """

    def __init__(self, title: str, total: int, quiet: bool = False, unit: str = "scene"):
        self.quiet = quiet
        self.enabled = bars_wanted(quiet)
        self._overall = tqdm(total=total, desc=_short(title), unit=unit, file=sys.stderr, disable=not self.enabled,
                             position=0, dynamic_ncols=True,
                             bar_format="{desc:<%d} {n_fmt}/{total_fmt} %ss|{bar}| {elapsed}<{remaining}"
                                        % (LABEL_WIDTH, unit))
        self._bars: dict[str, tqdm] = {}
        self._slots: dict[str, int] = {}
        self._finished: set[str] = set()

    def advance(self, key: str, label: str, fraction: float) -> None:
        """Item ``key`` is ``fraction`` done (0 when it starts, again if it is retried)."""
        if not self.enabled or key in self._finished:
            return
        bar = self._bars.get(key)
        if bar is None:
            slot = min(set(range(1, len(self._slots) + 2)) - set(self._slots.values()))
            self._slots[key] = slot
            bar = self._bars[key] = tqdm(total=100, desc=_short(label), bar_format=_BAR_FORMAT, file=sys.stderr,
                                         position=slot, leave=False, dynamic_ncols=True)
        target = int(round(100 * min(max(fraction, 0.0), 1.0)))
        if target < bar.n:  # a retried scene starts over
            bar.reset(total=100)
        if target > bar.n:
            bar.update(target - bar.n)

    def finish(self, key: str, line: str, finished: int | None = None) -> None:
        """Item ``key`` is done: drop its bar, count it, print ``line`` (not with --quiet)."""
        self._finished.add(key)
        bar = self._bars.pop(key, None)
        self._slots.pop(key, None)
        if bar is not None:
            bar.close()
        if finished is not None:
            self._overall.update(max(finished - self._overall.n, 0))
        else:
            self._overall.update(1)
        if not self.quiet:
            if self.enabled:
                tqdm.write(line, file=sys.stdout)
            else:
                print(line, flush=True)

    def close(self) -> None:
        for bar in self._bars.values():
            bar.close()
        self._bars.clear()
        self._overall.close()


@contextmanager
def multi_progress(title: str, total: int, quiet: bool = False, unit: str = "scene"):
    display = MultiProgress(title, total, quiet, unit)
    try:
        yield display
    finally:
        display.close()
