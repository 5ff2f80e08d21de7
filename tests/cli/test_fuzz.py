"""Fuzz the command line with generated scenario files and --set values (issue 10).

A fixed-seed generator (no dependency, the same cases on every machine)
makes :data:`N_CASES` invocations of ``porefluid run`` and ``porefluid info``:
scenario files mutated key by key (values in and out of range, of the wrong
type, NaN and infinities, names that are paths, sections replaced by values,
unknown keys), files that are not TOML or not UTF-8, ``--set`` values of every
shape, and ``-o`` paths that are folders, existing files or impossible names.
Each invocation must end with exit status 0, 1 or 2, print no traceback, and
leave the file system as a careful program would: nothing outside the chosen
folder, no existing file changed, no temporary file left, every new file a
verified result or the ParaView sidecar (``.xmf``, issue 11) of a new verified
result beside it.

The runs that are accepted stay tiny: the base scene is a 12 x 12-cell grid of
113 steps, and the memory limit of the feasibility check is lowered so that a
mutation to a fine grid is refused instead of run.
"""

from __future__ import annotations

import hashlib
import logging
import math
import random
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import porefluid.scenario.feasibility as feasibility
from porefluid.cli import main
from porefluid.results.files import verify_result
from porefluid.scenario.schema import SCHEMA

SEED = 20261215
N_CASES = 300

BASE = {
    "name": "fuzz",
    "description": "the paper's dense case on a coarse grid",
    "impactor": {"diameter": 0.0252, "density": 2520.0, "speed": 2.35, "motion": "coupled"},
    "grains": {"diameter": 170e-6, "density": 2500.0, "packing_fraction": 0.604,
               "critical_packing_fraction": 0.585, "permeability": 3.0e-11},
    "fluid": {"viscosity": 1.0e-3, "density": 1000.0, "compressibility": 4.5e-10},
    "domain": {"radius": 0.04, "depth": 0.04},
    "numerics": {"cell_size": 0.003, "growth_factor": 1.3, "max_steps": 400},
    "output": {"end_time": 3.0e-4, "snapshots": 2, "probes": [[0.0, -0.02]]},
}

#: Strings a user (or a careless script) could put anywhere.
STRINGS = ["", " ", "fuzz", "fuzz2", "x" * 300, "../../escape/viaset", "..", ".", "a/b", "a\\b", "nul\0byte", "new\nline", "tab\tbed", "caf\u00e9", "\u2603", "-rf", "--help", "nan", "1e3",
           "coupled", "constant_speed", "gaussian", "clip", "wall", "transient", "undrained", "true", "[1, 2]"]
#: Names that are valid identifiers (a new result each; each a run at most once: then it exists).
NEW_NAMES = ["fuzz_a", "fuzz_b", "fuzz.c", "fuzz-d", "fuzz=e"]
NUMBERS = [0, -1, 1, 2, 1e-300, 1e300, -1e300, 1e-12, 1e12, 0.5, -0.5, 10**20, 2**63, math.nan, math.inf, -math.inf,
           -0.0, 3.0e-4, 0.003, 1e-7]


def toml_value(value) -> str:
    """A Python value as a TOML literal (strings escaped so that any character survives)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + "".join(c if c.isprintable() and c not in '"\\' else f"\\u{ord(c):04x}" for c in value) + '"'
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def toml_text(data: dict) -> str:
    lines = [f"{k} = {toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for section, table in data.items():
        if isinstance(table, dict):
            lines.append(f"\n[{section}]")
            lines += [f'"{k}" = {toml_value(v)}' if not k.isidentifier() else f"{k} = {toml_value(v)}"
                      for k, v in table.items()]
    return "\n".join(lines) + "\n"


def random_value(rng: random.Random, key=None):
    """A value for a key: often near the valid one, often not."""
    kind = rng.random()
    if key is not None and key.choices and kind < 0.3:
        return rng.choice(list(key.choices))
    if key is not None and key.kind is float and kind < 0.6:
        bounds = [b for b in (key.low, key.high) if b is not None]
        if bounds and rng.random() < 0.5:
            bound = rng.choice(bounds)
            return rng.choice([bound, bound * (1 + 1e-9) + 1e-300, bound * (1 - 1e-9) - 1e-300])
        return rng.choice(NUMBERS)
    if kind < 0.7:
        return rng.choice(NUMBERS)
    if kind < 0.85:
        return rng.choice(STRINGS)
    if kind < 0.9:
        return rng.choice([True, False])
    if kind < 0.95:
        return [rng.choice(NUMBERS) for _ in range(rng.randint(0, 3))]
    return {"x": rng.choice(NUMBERS)}


def mutate(rng: random.Random, data: dict, root: Path) -> None:
    sections = [s for s in SCHEMA if s]
    what = rng.random()
    if what < 0.45:  # a known key gets a new value
        section = rng.choice(sections)
        name = rng.choice(list(SCHEMA[section]))
        if section in ("numerics",) and name == "max_steps" and rng.random() < 0.7:
            value = rng.choice([1, 50, 400, 0, -5, 1.5, "many", 10**9])  # never a long valid run
        elif name == "probes":
            value = rng.choice([[], [[0.0, -0.02]], [[math.nan, -0.02]], [[0.0, math.inf]], [[1.0, 1.0]], [[-1, 0]],
                                [[0.0]], [["a", "b"]], 5, [[0.0, -0.02]] * 50])
        else:
            value = random_value(rng, SCHEMA[section][name])
        if not isinstance(data.get(section), dict):
            data[section] = {}
        data[section][name] = value
    elif what < 0.55:  # the name
        data["name"] = rng.choice(STRINGS + NEW_NAMES + [str(root / "outside" / "abs")])
    elif what < 0.65:  # a key goes
        section = rng.choice(sections)
        if isinstance(data.get(section), dict) and data[section]:
            data[section].pop(rng.choice(list(data[section])))
        else:
            data.pop(section, None)
    elif what < 0.75:  # a section becomes a value (issue 10: "domain = 5")
        data[rng.choice(sections)] = random_value(rng)
    elif what < 0.85:  # unknown keys and sections
        target = data.setdefault(rng.choice(sections), {})
        if isinstance(target, dict):
            target[rng.choice(["speed2", "Diameter", "unknown", "x.y"])] = random_value(rng)
        data[rng.choice(["extra", "Impactor", "impactor2"])] = {"a": 1}
    else:  # a top-level value of the wrong kind
        data[rng.choice(["name", "description", "impactor"])] = random_value(rng)


#: Values that once ran and gave nonsense or crashed deep inside (issue 10), for otherwise valid scenes.
NONSENSE = ["output.probes=[[nan, -0.02]]", "output.probes=[[0.0, -inf]]", "output.probes=[[1e300, -0.02]]",
            "numerics.time_step=10", "numerics.time_step=1e-3", "impactor.speed=10000", "impactor.density=10",
            "numerics.cell_size=0.0126", "output.end_time=1e-9", "domain.radius=0.0252", "fluid.viscosity=1e4",
            "grains.diameter=1e-2", "output.snapshots=0", "numerics.core_size=1e-6"]
#: Overrides that keep the scene valid and tiny: the accepted runs vary too.
VALID_OVERRIDES = {
    "impactor.speed": lambda rng: rng.uniform(0.5, 5.0), "impactor.density": lambda rng: rng.uniform(1000, 8000),
    "grains.packing_fraction": lambda rng: rng.uniform(0.57, 0.62),
    "model.dilatancy_constant": lambda rng: rng.uniform(0.5, 5.0),
    "output.snapshots": lambda rng: rng.randint(0, 4), "output.probes": lambda rng: "[]",
    "impactor.motion": lambda rng: rng.choice(["coupled", "constant_speed"]),
    "model.source_shape": lambda rng: rng.choice(["hemisphere", "half_spheroid", "gaussian"]),
    "model.packing_evolution": lambda rng: rng.choice(["true", "false"]),
    "model.drag": lambda rng: rng.choice(["true", "false"]),
    "numerics.time_order": lambda rng: rng.choice([1, 2]),
    "numerics.pressure_model": lambda rng: rng.choice(["transient", "auto", "quasi_static", "undrained"]),
}


def random_override(rng: random.Random, root: Path, valid: bool = False) -> str:
    if valid:
        key = rng.choice(list(VALID_OVERRIDES))
        return f"{key}={VALID_OVERRIDES[key](rng)}"
    sections = [s for s in SCHEMA if s]
    section = rng.choice(sections)
    key = rng.choice([f"{section}.{rng.choice(list(SCHEMA[section]))}", section, "name", "", ".", "a.b.c",
                      f"{section}.", "impactor.speed.x", "nosuch.key", " impactor.speed "])
    if rng.random() < 0.05:
        return rng.choice(["novalue", "=", "==", "impactor.speed", ""])
    value = rng.choice([
        repr(rng.choice(NUMBERS)).replace("inf", "inf"), "nan", "inf", "-inf", "1e999", "0x10", "1_000", "true",
        "[1, 2]", "[[0.0, -0.02]]", "[[nan, -0.02]]", "{a = 1}", '"quoted"', "'single'", "unterminated\"",
        "1\nimpactor.density = 5", "a\0b", rng.choice(STRINGS), rng.choice(NEW_NAMES),
        str(root / "outside" / "set"), "../../outside/x", "constant_speed", "gaussian", "-3", "--", ""])
    return f"{key}={value}"


def random_file(rng: random.Random, folder: Path, index: int, root: Path) -> Path:
    path = folder / f"case{index}.toml"
    kind = rng.random()
    if kind < 0.75:
        data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
        if rng.random() < 0.4:
            data["name"] = f"fuzz_{index}"  # a new result, unless a mutation below stops the run
        for _ in range(rng.randint(0, 3)):
            mutate(rng, data, root)
        path.write_text(toml_text(data), encoding="utf-8")
    elif kind < 0.8:
        path.write_bytes(bytes(rng.randrange(256) for _ in range(rng.randint(0, 400))))
    elif kind < 0.85:
        path.write_bytes(("# caf\u00e9\n" + toml_text(BASE)).encode("latin-1"))
    elif kind < 0.9:
        text = toml_text(BASE)
        path.write_text(text[: rng.randrange(len(text))], encoding="utf-8")
    elif kind < 0.95:
        path.write_text(rng.choice(["", "[", "= 1", "name = ", "[impactor]\n[impactor]\n", "a = [1, 'x']\n"
                                    "\ufeffname = 'bom'", "x = 1979-05-27T07:32:00Z"]), encoding="utf-8")
    else:
        return rng.choice([folder, Path("/dev/null"), folder / "missing.toml"])
    return path


def output_argument(rng: random.Random, chosen: Path, sentinels: dict) -> list[str]:
    if rng.random() < 0.7:
        return []
    target = rng.choice(["out/new.h5", "out/other.hdf5", str(sentinels["result"]), str(sentinels["notes"]),
                         "out", "x.txt", "notes.txt/x.h5", "a\0b.h5", "n" * 300 + ".h5", "deep/er/r.h5"])
    return ["-o", target]


def snapshot(root: Path) -> dict:
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_fuzz_the_command_line(tmp_path, monkeypatch, capsys, caplog):
    root = tmp_path
    chosen, outside, inputs = root / "chosen", root / "outside", root / "inputs"
    for folder in (chosen, outside, inputs):
        folder.mkdir()
    monkeypatch.chdir(chosen)
    # A mutation to a fine grid is refused (memory), not run: every accepted run stays tiny.
    monkeypatch.setattr(feasibility, "default_memory_limit", lambda: feasibility.BASE_MEMORY + 2 ** 25)
    caplog.set_level(logging.WARNING)

    (outside / "precious.txt").write_text("outside the chosen folder\n")
    base = inputs / "base.toml"
    base.write_text(toml_text(BASE), encoding="utf-8")
    assert main(["run", str(base)]) == 0  # output/fuzz.h5: the name every unmutated run would take
    sentinels = {"result": chosen / "output" / "fuzz.h5", "notes": chosen / "notes.txt"}
    sentinels["notes"].write_text("notes\n")
    existing = snapshot(root)
    capsys.readouterr()

    rng = random.Random(SEED)
    codes = {0: 0, 1: 0, 2: 0}
    start = time.perf_counter()
    for index in range(N_CASES):
        draw = rng.random()
        clean = draw < 0.3  # a valid scene with valid overrides, under a new name: it runs (but see below)
        if clean:
            scenario = inputs / f"case{index}.toml"
            scenario.write_text(toml_text(dict(BASE, name=f"clean_{index}")), encoding="utf-8")
        else:
            scenario = random_file(rng, inputs, index, root)
        argv = [rng.choice(["run", "run", "run", "info", "info"]), str(scenario)]
        for _ in range(rng.choice([0, 0, 1, 1, 2, 3])):
            override = random_override(rng, root, valid=clean)
            argv += [f"--set={override}"] if rng.random() < 0.8 else ["--set", override]
        if draw < 0.05:  # an otherwise valid run whose name may be a path (issue 10)
            name = rng.choice([str(outside / "abs"), "../outside/rel", "../../x", "a/b", "..", ".", "", "nul\0byte",
                               "x" * 300, "new\nline", "ok_name"])
            argv.append(f"--set=name={name}")
        elif draw < 0.15:  # or with one of issue 10's plausible nonsense values
            argv.append(f"--set={rng.choice(NONSENSE)}")
        if argv[0] == "run" and not clean:
            argv += output_argument(rng, chosen, sentinels)
        caplog.clear()
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own usage errors
            code = exc.code
        captured = capsys.readouterr()
        case = f"case {index}: {argv!r}\n{captured.err}"
        assert code in (0, 1, 2), case
        codes[code] += 1
        assert "Traceback" not in captured.err and "internal error" not in captured.err, case
        assert not [r for r in caplog.records if r.exc_info], case
        if code in (1, 2) and not captured.err.startswith("usage:"):
            errors = [line for line in captured.err.splitlines() if not line.startswith("WARNING ")]
            assert len(errors) == 1 and errors[0].startswith(("error: ", "run failed: ")), case

        # Nothing outside the chosen folder (and the inputs), no existing file changed, no temporary file.
        assert sorted(p.name for p in root.iterdir()) == ["chosen", "inputs", "outside"], case
        now = snapshot(root)
        for path, digest in existing.items():
            assert now.get(path) == digest, f"{case}\nchanged or removed: {path}"
        for path in now:
            if path not in existing and inputs not in path.parents:
                assert chosen in path.parents, f"{case}\nwritten outside the chosen folder: {path}"
                assert not path.name.endswith(".partial"), case
                if path.suffix == ".xmf":  # the sidecar of a new result, naming only that result's datasets
                    result = path.with_suffix(".h5") if path.with_suffix(".h5").exists() else path.with_suffix(".hdf5")
                    assert result not in existing, case
                    sources = {item.text.split(":")[0] for item in ET.parse(path).iter("DataItem")
                               if item.get("Format") == "HDF"}
                    assert sources == {result.name}, case
                    verify_result(result)
                else:
                    verify_result(path)  # a new file is a complete result, nothing else
        existing.update({p: d for p, d in now.items() if inputs in p.parents or p not in existing})
    elapsed = time.perf_counter() - start
    # Every kind of ending was reached; the time is in the report (target < 20 s on 2 shared cores).
    assert codes[0] > 5 and codes[2] > 100, codes
    print(f"\nfuzz: {N_CASES} cases in {elapsed:.1f} s, exit codes {codes}")
