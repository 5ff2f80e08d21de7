"""porefluid.numerics.summary: one Summary type, its units and meanings, read back from any mapping."""

import dataclasses
import math

import pytest

from porefluid.numerics.summary import Summary
from porefluid.studies.sweep import SUMMARY_COLUMNS

VALUES = dict(max_penetration=3.16e-3, max_deceleration=1471.0, stop_time=2.79e-3, peak_pressure=-3.1e4,
              min_pressure=-3.1e4, max_pressure=0.0, peak_contact_pressure=-1.93e4, final_speed=0.117,
              final_time=2.8e-3, stop_reason="stopped")


def test_fields_carry_si_units_and_a_description():
    units = {name: Summary.units(name) for name in Summary.names()}
    assert units == {"max_penetration": "m", "max_deceleration": "m/s^2", "stop_time": "s", "peak_pressure": "Pa",
                     "min_pressure": "Pa", "max_pressure": "Pa", "peak_contact_pressure": "Pa",
                     "final_speed": "m/s", "final_time": "s", "stop_reason": "1"}
    assert all(len(Summary.description(name)) > 10 for name in Summary.names())


def test_a_summary_reads_like_a_mapping():
    s = Summary(**VALUES)
    assert s["max_deceleration"] == 1471.0 and s.as_dict() == VALUES
    assert list(s.keys()) == list(VALUES) and dict(s.items()) == VALUES
    with pytest.raises(KeyError):
        s["max_speed"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.stop_time = 0.0


def test_an_older_file_missing_a_field_reads_as_nan():
    partial = {k: v for k, v in VALUES.items() if k != "peak_contact_pressure"}
    s = Summary.from_mapping(partial)
    assert math.isnan(s.peak_contact_pressure) and s.max_penetration == 3.16e-3
    # A file from before the stop reason was a summary field: the text field reads as empty.
    assert Summary.from_mapping({k: v for k, v in VALUES.items() if k != "stop_reason"}).stop_reason == ""


def test_the_sweep_table_takes_its_columns_from_the_summary():
    start = SUMMARY_COLUMNS.index(Summary.names()[0])
    assert SUMMARY_COLUMNS[start:start + len(Summary.names())] == Summary.names()
