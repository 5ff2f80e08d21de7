"""Scenario validation: every class of bad input is one clear error naming file, key and range."""

import dataclasses
import tomllib

import pytest

from porefluid.scenario.loading import load_scenario, parse_override, parse_scenario
from porefluid.scenario.schema import MINIMAL_SCENARIO, REQUIRED, SCHEMA, ScenarioError

MINIMAL = MINIMAL_SCENARIO


def parse(overrides=()):
    return parse_scenario(MINIMAL, "minimal.toml", overrides)


def test_the_minimal_scenario_holds_the_required_keys_only():
    """The shared minimal file is the schema's REQUIRED keys, plus a liquid's compressibility (cross-key rule)."""
    data = tomllib.loads(MINIMAL)
    given = {f"{section}.{key}" for section, table in data.items() if isinstance(table, dict) for key in table}
    given |= {key for key, value in data.items() if not isinstance(value, dict)}
    required = {f"{section}.{key}" if section else key
                for section, keys in SCHEMA.items() for key, spec in keys.items() if spec.default is REQUIRED}
    assert given == required | {"fluid.compressibility"}


def test_minimal_file_gets_defaults_for_every_other_section():
    s = parse()
    assert s.numerics.time_order == 2
    assert s.domain.radius == SCHEMA["domain"]["radius"].default
    assert s.grains.permeability is None  # Carman-Kozeni
    assert s.output.probes == ()


@pytest.mark.parametrize("override, key, fragment", [
    ("grains.packing_fraction=1.2", "grains.packing_fraction", "(0, 0.7405]"),
    ("grains.packing_fraction=0.0", "grains.packing_fraction", "(0, 0.7405]"),
    ("grains.packing_fraction=0.75", "grains.packing_fraction", "(0, 0.7405]"),   # above the densest packing
    ("fluid.viscosity=-1e-3", "fluid.viscosity", "(1e-06, 10000]"),
    ("fluid.viscosity=0.0", "fluid.viscosity", "(1e-06, 10000]"),
    ("impactor.diameter=25.2", "impactor.diameter", "[0.0001, 1] m"),              # millimetres given as metres
    ("grains.diameter=170.0", "grains.diameter", "[1e-07, 0.01] m"),               # micrometres given as metres
    ("impactor.speed='fast'", "impactor.speed", "must be a number"),
    ("impactor.motion='teleport'", "impactor.motion", "'coupled', 'constant_speed'"),
    ("model.packing_evolution=1", "model.packing_evolution", "true or false"),
    ("numerics.time_order=3", "numerics.time_order", "1, 2"),
    ("impactor.colour='red'", "impactor.colour", "is not a known key"),
    ("output.probes=[[0.0, 0.01]]", "output.probes", "outside the bed"),
    ("output.probes=[[0.5, -0.01]]", "output.probes", "outside the domain"),
    ("fluid.heat_capacity_ratio=1.4", "fluid.heat_capacity_ratio", "cannot be given with fluid.compressibility"),
    ("grains.density=900.0", "grains.density", "must exceed fluid.density"),
    ("domain.radius=0.01", "domain.radius", "at least the impactor diameter"),
    ("numerics.cell_size=1e-6", "numerics.cell_size", "at most 2000"),
])
def test_bad_values_name_file_key_value_and_range(override, key, fragment):
    with pytest.raises(ScenarioError) as error:
        parse([override])
    message = str(error.value)
    assert message.startswith("minimal.toml: " + key)
    assert fragment in message
    assert "\n" not in message


def test_missing_required_key_is_named():
    text = MINIMAL.replace("speed = 2.35\n", "")
    with pytest.raises(ScenarioError, match=r"minimal.toml: impactor.speed: is required"):
        parse_scenario(text, "minimal.toml")


def test_liquid_needs_a_compressibility_and_gas_a_heat_capacity_ratio():
    text = MINIMAL.replace("compressibility = 4.5e-10\n", "")
    with pytest.raises(ScenarioError, match="fluid.compressibility: is required for a liquid"):
        parse_scenario(text, "x.toml")
    gas = parse_scenario(text + "heat_capacity_ratio = 1.4\n", "x.toml")
    assert gas.fluid.is_gas


def test_unknown_section_and_syntax_error():
    with pytest.raises(ScenarioError, match="x.toml: solver: is not a known section"):
        parse_scenario(MINIMAL + "[solver]\nx = 1\n", "x.toml")
    with pytest.raises(ScenarioError, match="x.toml: <syntax>: is not valid TOML"):
        parse_scenario(MINIMAL + "[model\n", "x.toml")


def test_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="cannot be read"):
        load_scenario(tmp_path / "absent.toml")


def test_overrides_are_toml_literals():
    assert parse_override("impactor.speed=3") == ("impactor.speed", 3)
    assert parse_override("model.source_shape=gaussian") == ("model.source_shape", "gaussian")
    assert parse_override("output.probes=[[0.0, -0.05]]") == ("output.probes", [[0.0, -0.05]])
    s = parse(["impactor.speed=3", "model.packing_evolution=true"])
    assert s.impactor.speed == 3.0 and s.model.packing_evolution is True


def test_with_values_revalidates_and_is_a_copy():
    s = parse()
    faster = s.with_values(impactor={"speed": 4.8})
    assert faster.impactor.speed == 4.8 and s.impactor.speed == 2.35
    with pytest.raises(ScenarioError, match="grains.packing_fraction"):
        s.with_values(grains={"packing_fraction": 0.9})
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.impactor.speed = 1.0


def test_every_shipped_scenario_is_valid(scenario_dir):
    files = sorted(scenario_dir.glob("*.toml"))
    assert len(files) >= 8
    for path in files:
        scenario = load_scenario(path)
        assert scenario.description, f"{path.name} has no description"


# --------------------------------------------------------------------------- issue 10
@pytest.mark.parametrize("name", ["../../escape/viaset", "/abs/path", "", "a b", "a\0b", ".hidden", "-opt",
                                  "x" * 101, "caf\u00e9"])
def test_the_name_is_an_identifier(name):
    with pytest.raises(ScenarioError) as info:
        parse([("name", name)])
    assert info.value.key == "name" and "\n" not in str(info.value)


@pytest.mark.parametrize("name", ["dense_water", "a.b-c", "speed=1.5_phi=+0.02", "x" * 100])
def test_valid_names(name):
    assert parse([("name", name)]).name == name


def test_names_made_from_labels_are_identifiers():
    from porefluid.scenario.schema import as_identifier

    for label in ("stability_C~1e-9: chi min, d 1.3 mm, V 0.6", "paper dense case", "../x", "", "=" * 300):
        name = as_identifier(label)
        assert parse([("name", name)]).name == name


def test_a_section_given_as_a_value_names_the_section():
    with pytest.raises(ScenarioError, match=r"grains: must be a \[grains\] table, not 5"):
        parse(["grains=5"])
    with pytest.raises(ScenarioError, match=r"grains: must be a \[grains\] table"):
        parse(["grains=5", "grains.diameter=1e-4"])


def test_one_override_is_one_value():
    with pytest.raises(ScenarioError, match="single TOML value"):
        parse_override("impactor.speed=1\nimpactor.density=5")
    assert parse_override("output.probes=[[0.0, -0.05]]") == ("output.probes", [[0.0, -0.05]])
    assert parse_override("impactor.motion=constant_speed") == ("impactor.motion", "constant_speed")
