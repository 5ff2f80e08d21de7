"""porefluid.cli.progress: bars only on a terminal, a line per finished scene otherwise, --quiet silences both.

(The hand-made bar these replace was tested the same way in tests/cli/test_common.py: a log
file gets no carriage returns.)
"""

import io
import sys

from porefluid.cli.progress import MultiProgress, SceneBar, bars_wanted


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_the_scene_bar_draws_only_on_a_terminal(monkeypatch):
    piped = io.StringIO()
    monkeypatch.setattr(sys, "stderr", piped)
    bar = SceneBar("dense", quiet=False)
    bar(0.5)
    bar(1.0)
    bar.close()
    assert piped.getvalue() == ""  # a log file gets no carriage returns
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    bar = SceneBar("dense", quiet=False)
    bar(0.5)
    assert bar._bar.n == 50
    bar(0.4)  # never backwards
    bar(1.0)
    assert bar._bar.n == 100
    bar.close()
    drawn = terminal.getvalue()
    assert drawn.startswith("\rdense") and "%|" in drawn  # tqdm draws (and redraws, rate-limited) in place
    quiet = Terminal()
    monkeypatch.setattr(sys, "stderr", quiet)
    bar = SceneBar("dense", quiet=True)
    bar(0.5)
    bar.close()
    assert quiet.getvalue() == ""


def test_bars_wanted():
    assert bars_wanted(False, Terminal()) and not bars_wanted(True, Terminal())
    assert not bars_wanted(False, io.StringIO())


def test_not_on_a_terminal_a_line_per_finished_scene(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    display = MultiProgress("sweep", 2)
    assert not display.enabled
    display.advance("a", "scene a", 0.5)  # no bar to draw
    display.finish("a", "  [1/2] done     scene a", 1)
    display.finish("b", "  [2/2] failed   scene b", 2)
    display.close()
    assert capsys.readouterr().out.splitlines() == ["  [1/2] done     scene a", "  [2/2] failed   scene b"]
    quiet = MultiProgress("sweep", 1, quiet=True)
    quiet.finish("a", "  [1/1] done     scene a", 1)
    quiet.close()
    assert capsys.readouterr().out == ""


def test_on_a_terminal_a_bar_per_running_scene(monkeypatch, capsys):
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    display = MultiProgress("sweep", 2)
    assert display.enabled
    display.advance("a", "scene a", 0.6)
    display.advance("a", "scene a", 0.1)  # retried: the bar starts over
    assert display._bars["a"].n == 10
    display.finish("a", "  [1/2] done     scene a", 1)
    display.advance("a", "scene a", 0.9)  # a late message of a finished scene: ignored
    assert "a" not in display._bars
    display.close()
    assert "scene a" in terminal.getvalue()
    assert "  [1/2] done     scene a" in capsys.readouterr().out
