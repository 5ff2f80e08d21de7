"""porefluid.results.tables: the one CSV writer (atomic) and the text renderings."""

import csv
import math

import pytest

from porefluid.results import tables
from porefluid.results.tables import format_value, markdown_table, text_table, write_csv

COLUMNS = ["scene", "C", "peak_pressure", "stopped"]
ROWS = [{"scene": "dense", "C": 8.883e-4, "peak_pressure": -31056.574, "stopped": True},
        {"scene": "loose", "C": math.nan, "stopped": False, "ignored": 1.0}]


def test_csv_round_trip_with_significant_digits(tmp_path):
    path = write_csv(tmp_path / "t.csv", COLUMNS, ROWS, digits=3)
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == COLUMNS
    # Floats to 3 significant digits, NaN as nan, a missing cell empty, columns not asked for dropped.
    assert rows[1] == ["dense", "0.000888", "-3.11e+04", "True"]
    assert rows[2] == ["loose", "nan", "", "False"]


def test_csv_at_full_precision(tmp_path):
    path = write_csv(tmp_path / "t.csv", ["x"], [{"x": 0.1 + 0.2}, {"x": None}], digits=None)
    with open(path, newline="") as handle:
        values = [row["x"] for row in csv.DictReader(handle)]
    assert float(values[0]) == 0.1 + 0.2 and values[1] == ""


def test_csv_is_written_atomically(tmp_path, monkeypatch):
    """A failure while the table is written leaves the old file, and no partial file beside it."""
    path = tmp_path / "summary.csv"
    path.write_text("old\n")

    def failing_write(self, text, encoding=None):
        self.open("w").write(text[: len(text) // 2])  # half the table reaches the disk, then the crash
        raise KeyboardInterrupt

    monkeypatch.setattr(tables.Path, "write_text", failing_write)
    with pytest.raises(KeyboardInterrupt):
        write_csv(path, COLUMNS, ROWS)
    monkeypatch.undo()
    assert path.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.csv"]


def test_format_value():
    assert format_value(True) == "yes" and format_value(False) == "no"
    assert format_value(math.nan) == "n/a" and format_value(0.0) == "0"
    assert format_value(1471.159, 3) == "1.47e+03" and format_value(-0.0193, 2) == "-0.019"
    assert format_value("solid-like") == "solid-like" and format_value(643) == "643"


def test_markdown_and_text_tables():
    md = markdown_table(COLUMNS, ROWS).splitlines()
    assert md[0] == "| scene | C | peak_pressure | stopped |" and md[1] == "|---|---|---|---|"
    assert md[2] == "| dense | 0.000888 | -3.11e+04 | yes |" and md[3] == "| loose | n/a |  | no |"
    text = text_table(COLUMNS, ROWS).splitlines()
    assert len({len(line.rstrip()) for line in text[:2]}) == 1  # header and rule line up
    assert text[2].split() == ["dense", "0.000888", "-3.11e+04", "yes"]
    assert text[0].index("C") == text[2].index("0.000888")  # columns aligned
