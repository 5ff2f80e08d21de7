"""Reading scenario files: TOML text, ``--set`` overrides, validation into a :class:`Scenario`.

Layers: defaults in :data:`~porefluid.scenario.schema.SCHEMA`, then the file,
then ``--set section.key=value``.  Every problem is a one-line
:class:`ScenarioError` naming the file, the key, the value and the allowed range.
"""

from __future__ import annotations

import math
import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from .schema import (
    REQUIRED,
    SCHEMA,
    SECTIONS,
    Key,
    Scenario,
    ScenarioError,
    cell_size_of,
    core_size_of,
)

__all__ = ["load_scenario", "parse_scenario", "build_scenario", "apply_overrides", "parse_override",
           "read_text_file", "MAX_FILE_BYTES"]

#: Largest scenario or sweep file read (bytes): the shipped ones are 2-4 kB.
MAX_FILE_BYTES = 2 ** 20


def _check_value(source: str, dotted: str, key: Key, value):
    if key.kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(source, dotted, f"= {value!r} must be a number in {key.unit or 'SI units'}")
        value = float(value)
        if not math.isfinite(value):
            raise ScenarioError(source, dotted, f"= {value!r} must be finite; allowed {key.describe_range()}")
    elif key.kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(source, dotted, f"= {value!r} must be a whole number; allowed {key.describe_range()}")
    elif key.kind is bool:
        if not isinstance(value, bool):
            raise ScenarioError(source, dotted, f"= {value!r} must be true or false")
    elif key.kind is str:
        if not isinstance(value, str):
            raise ScenarioError(source, dotted, f"= {value!r} must be a string")
    if key.choices and value not in key.choices:
        raise ScenarioError(source, dotted, f"= {value!r} is not allowed; allowed: {key.describe_range()}")
    if key.low is not None or key.high is not None:
        too_low = key.low is not None and (value <= key.low if key.low_open else value < key.low)
        too_high = key.high is not None and (value >= key.high if key.high_open else value > key.high)
        if too_low or too_high:
            raise ScenarioError(source, dotted, f"= {value!r} is out of range; allowed {key.describe_range()}")
    if key.check is not None:
        problem = key.check(value)
        if problem:
            raise ScenarioError(source, dotted, f"= {value!r}: {problem}")
    return value


def build_scenario(data: dict, source: str = "<data>", text: str = "") -> Scenario:
    """Validate raw scenario data (a TOML table) into a :class:`Scenario`."""
    if not isinstance(data, dict):
        raise ScenarioError(source, "<file>", "is not a TOML table")
    unknown_sections = [k for k, v in data.items() if isinstance(v, dict) and k not in SCHEMA]
    if unknown_sections:
        raise ScenarioError(source, unknown_sections[0],
                            "is not a known section; allowed: " + ", ".join(s for s in SCHEMA if s))
    for name, value in data.items():
        # "domain = 5" (or --set grains=5) names a section, not a top-level key.
        if name in SCHEMA and name and not isinstance(value, dict):
            raise ScenarioError(source, name, f"must be a [{name}] table, not {value!r}")
    resolved: dict[str, dict] = {}
    for section, keys in SCHEMA.items():
        given = data if section == "" else data.get(section, {})
        if section and not isinstance(given, dict):
            raise ScenarioError(source, section, "must be a [section] table")
        for name in given:
            if section == "" and isinstance(given[name], dict):
                continue
            if name not in keys:
                dotted = f"{section}.{name}" if section else name
                raise ScenarioError(source, dotted, "is not a known key; allowed: " + ", ".join(keys))
        values = {}
        for name, key in keys.items():
            dotted = f"{section}.{name}" if section else name
            if name in given and given[name] is not None:
                values[name] = _check_value(source, dotted, key, given[name])
            elif key.default is REQUIRED:
                raise ScenarioError(source, dotted, f"is required ({key.doc}; {key.describe_range()})".replace("; )", ")"))
            else:
                values[name] = key.default
        resolved[section] = values

    top = resolved.pop("")
    resolved["output"]["probes"] = tuple(tuple(float(c) for c in p) for p in resolved["output"]["probes"])
    sections = {name: cls(**resolved[name]) for name, cls in SECTIONS.items()}
    scenario = Scenario(name=top["name"], description=top["description"], source_text=text,
                        source_path=source, **sections)
    _check_consistency(scenario)
    return scenario


def _check_consistency(s: Scenario) -> None:
    """Cross-key rules that no single range can express."""
    src = s.source_path
    f = s.fluid
    if f.compressibility is None and f.heat_capacity_ratio is None:
        raise ScenarioError(src, "fluid.compressibility",
                            "is required for a liquid (or give fluid.heat_capacity_ratio for a gas, chi = 1/(gamma P0))")
    if f.compressibility is not None and f.heat_capacity_ratio is not None:
        raise ScenarioError(src, "fluid.heat_capacity_ratio",
                            "cannot be given with fluid.compressibility: a liquid has chi, a gas has gamma and P0")
    if f.is_gas and f.vapour_pressure is not None:
        raise ScenarioError(src, "fluid.vapour_pressure", "applies to a liquid only; a gas is bounded by zero absolute pressure")
    if f.vapour_pressure is not None and f.vapour_pressure >= f.ambient_pressure:
        raise ScenarioError(src, "fluid.vapour_pressure",
                            f"= {f.vapour_pressure!r} must be below fluid.ambient_pressure = {f.ambient_pressure!r} Pa")
    if s.grains.density <= f.density:
        raise ScenarioError(src, "grains.density",
                            f"= {s.grains.density!r} must exceed fluid.density = {f.density!r} kg/m^3 (a settled, non-buoyant bed)")
    d = s.domain
    D = s.impactor.diameter
    if d.radius < D or d.depth < D:
        raise ScenarioError(src, "domain.radius" if d.radius < D else "domain.depth",
                            f"= {min(d.radius, d.depth)!r} must be at least the impactor diameter {D!r} m")
    n = s.numerics
    core = core_size_of(n, D)
    if core > min(d.radius, d.depth):
        raise ScenarioError(src, "numerics.core_size",
                            f"= {core!r} must fit in the domain (radius {d.radius!r} m, depth {d.depth!r} m)")
    h = cell_size_of(n, D)
    if h > core:
        raise ScenarioError(src, "numerics.cell_size", f"= {h!r} must not exceed numerics.core_size = {core!r} m")
    if core / h > 2000:
        raise ScenarioError(src, "numerics.cell_size",
                            f"= {h!r} gives {core / h:.0f} cells across the core; allowed at most 2000 (memory)")
    for r, z in s.output.probes:
        if r > d.radius or -z > d.depth:
            raise ScenarioError(src, "output.probes", f"probe [{r}, {z}] lies outside the domain "
                                f"(0 <= r <= {d.radius}, -{d.depth} <= z <= 0)")


# --------------------------------------------------------------------------- loading
def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``section.key=value``; the value is read as a TOML literal (bare words as strings)."""
    if "=" not in text:
        raise ScenarioError("--set", text, "must look like section.key=value")
    dotted, raw = (part.strip() for part in text.split("=", 1))
    try:
        parsed = tomllib.loads(f"v = {raw}")
    except tomllib.TOMLDecodeError:
        parsed = {"v": raw}
    if list(parsed) != ["v"]:
        # "1\nother = 2" parses as two keys: a value smuggling in more of a file.
        raise ScenarioError("--set", dotted, f"= {raw!r} must be a single TOML value")
    return dotted, parsed["v"]


def apply_overrides(data: dict, overrides, source: str = "--set") -> dict:
    """Apply ``section.key=value`` strings (or pairs) to a raw scenario table, in place."""
    for item in overrides or ():
        dotted, value = parse_override(item) if isinstance(item, str) else item
        parts = dotted.split(".")
        if len(parts) == 1:
            data[parts[0]] = value
        elif len(parts) == 2:
            if parts[0] not in SCHEMA or not parts[0]:
                raise ScenarioError(source, dotted, "is not a known section; allowed: " + ", ".join(s for s in SCHEMA if s))
            if not isinstance(data.setdefault(parts[0], {}), dict):
                raise ScenarioError(source, parts[0], f"must be a [{parts[0]}] table, not {data[parts[0]]!r}")
            data[parts[0]][parts[1]] = value
        else:
            raise ScenarioError(source, dotted, "must be section.key")
    return data


def parse_scenario(text: str, source: str = "<string>", overrides=()) -> Scenario:
    """Validate scenario TOML text (plus overrides) into a :class:`Scenario`."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, "<syntax>", f"is not valid TOML: {exc}") from None
    apply_overrides(data, overrides, source=source)
    return build_scenario(data, source, text)


def read_text_file(path: str | Path, what: str = "scenario file") -> str:
    """The UTF-8 text of a scenario or sweep file, or a one-line :class:`ScenarioError`.

    Only a regular file is read (a FIFO would block for ever, ``/dev/zero``
    would fill the memory), and at most :data:`MAX_FILE_BYTES` of it.
    """
    source = str(path)
    try:
        info = os.stat(path)
    except ValueError:  # an embedded NUL: no file can have that name
        raise ScenarioError(source, "<file>", "cannot be read: the path contains a NUL character") from None
    except OSError as exc:
        raise ScenarioError(source, "<file>", f"cannot be read: {exc.strerror}") from None
    if stat.S_ISDIR(info.st_mode):
        raise ScenarioError(source, "<file>", f"is a folder, not a {what}")
    if not stat.S_ISREG(info.st_mode):
        raise ScenarioError(source, "<file>", f"is not a regular file (a FIFO, device or socket); give a {what} (.toml)")
    if info.st_size > MAX_FILE_BYTES:
        raise ScenarioError(source, "<file>", f"is {info.st_size} bytes; a {what} has at most {MAX_FILE_BYTES} bytes")
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(source, "<file>", f"cannot be read: {exc.strerror}") from None
    if len(data) > MAX_FILE_BYTES:  # it grew since the stat
        raise ScenarioError(source, "<file>", f"is more than {MAX_FILE_BYTES} bytes; a {what} has at most that")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(source, "<file>", f"is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}): "
                            f"save it as UTF-8 (TOML files are UTF-8)") from None


def load_scenario(path: str | Path, overrides=()) -> Scenario:
    """Read and validate a scenario file."""
    return parse_scenario(read_text_file(path), str(path), overrides)
