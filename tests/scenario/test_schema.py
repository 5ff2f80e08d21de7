"""porefluid.scenario.schema: the dataclasses are generated from SCHEMA, and so is the key table."""

import dataclasses
import re

import pytest

from porefluid.scenario.schema import SCHEMA, SECTIONS, Key, cell_size_of, core_size_of, key_table


def test_sections_are_the_schema_sections():
    assert list(SECTIONS) == [s for s in SCHEMA if s]


@pytest.mark.parametrize("section", [s for s in SCHEMA if s])
def test_generated_fields_are_the_schema_keys_in_order(section):
    cls = SECTIONS[section]
    assert [f.name for f in dataclasses.fields(cls)] == list(SCHEMA[section])
    assert cls.__dataclass_params__.frozen
    # No default in the dataclass: SCHEMA holds them, so a default cannot be written twice.
    assert all(f.default is dataclasses.MISSING for f in dataclasses.fields(cls))
    for name, key in SCHEMA[section].items():
        assert f"``{name}``" in cls.__doc__ and key.doc in cls.__doc__


def test_key_table_has_one_row_per_key():
    lines = key_table()
    assert lines[:2] == ["| key | unit | default | allowed | meaning |", "|---|---|---|---|---|"]
    rows = lines[2:]
    keys = [f"{s}.{k}" if s else k for s, table in SCHEMA.items() for k in table]
    assert [re.match(r"\| `([^`]+)` \|", row).group(1) for row in rows] == keys
    for row in rows:
        # Five cells: any '|' inside a meaning is escaped.
        assert len(re.split(r"(?<!\\)\|", row)) == 7, row


def test_key_table_cells():
    rows = {re.match(r"\| `([^`]+)` \|", row).group(1): [c.strip() for c in re.split(r"(?<!\\)\|", row)[1:-1]]
            for row in key_table()[2:]}
    assert rows["impactor.diameter"][1:4] == ["m", "required", "[0.0001, 1]"]   # the unit is not repeated
    assert rows["grains.permeability"][2] == "derived"
    assert rows["model.gravity"][2] == "preset: true (paper: false)" and rows["model.drag"][2] == rows["model.gravity"][2]
    assert rows["model.dilatancy_constant"][2] == "preset: 4.76 (paper: 2.5)"
    assert rows["model.bearing_factor"][2] == "preset: none (paper: 12)"
    assert rows["numerics.time_order"][2:4] == ["2", "one of 1, 2"]
    assert rows["model.source_shape"][2] == "preset: 'half_spheroid' (paper: 'hemisphere')"
    assert rows["fluid.viscosity"][3] == "(1e-06, 10000]"
    assert all(rows[k][2] == "required" for k in ("name", "grains.packing_fraction"))


def test_describe_range():
    assert Key(float, 1.0, "m", 0.0, 1.0, low_open=True).describe_range() == "(0, 1] m"
    assert Key(float, 1.0, "", None, 2.0, high_open=True).describe_range() == "[-inf, 2)"
    assert Key(str, "a", choices=("a", "b")).describe_range() == "one of 'a', 'b'"
    assert Key(bool, True).describe_range() == ""


def test_cell_and_core_defaults():
    numerics = SECTIONS["numerics"](**{k: v.default for k, v in SCHEMA["numerics"].items()})
    # D/96 and 0.75 D when absent.
    assert cell_size_of(numerics, 0.096) == pytest.approx(0.001, rel=1e-14)
    assert core_size_of(numerics, 0.1) == pytest.approx(0.075, rel=1e-14)
    chosen = dataclasses.replace(numerics, cell_size=0.002, core_size=0.05)
    assert (cell_size_of(chosen, 0.096), core_size_of(chosen, 0.1)) == (0.002, 0.05)
