"""``porefluid report``: the verb's parsing and its errors before anything is written."""

import argparse

import pytest

from porefluid.cli import reports as report_command
from porefluid.scenario import ScenarioError


def run_report_verb(argv) -> int:
    """The ``report`` verb as porefluid.cli runs it (sub-parser from porefluid.cli.reports.add_command)."""
    parser = argparse.ArgumentParser(prog="porefluid")
    report_command.add_command(parser.add_subparsers(dest="command", required=True), "report")
    args = parser.parse_args(["report", *argv])
    return args.handler(args)


def test_report_verb_rejects_an_unknown_kind(capsys):
    with pytest.raises(SystemExit) as info:
        run_report_verb(["speed"])
    assert info.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_report_verb_missing_scenario_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError) as info:
        run_report_verb(["accuracy", "--quick", "--liquid", str(tmp_path / "missing.toml"),
                         "--output-dir", str(tmp_path)])
    assert "cannot be read" in str(info.value)
    assert not any(tmp_path.iterdir())  # nothing written before the inputs are read
