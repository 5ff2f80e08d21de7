"""The package's layering: imports point down the data flow, no cycle, and only the command line prints.

Parsed with ast, so lazy imports inside functions count too.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from tests.paths import ROOT

PACKAGE = ROOT / "porefluid"
#: Each layer may import only the layers before it (studies and reports are peers of one rank).
RANK = {"physics": 0, "scenario": 1, "numerics": 2, "results": 3, "studies": 4, "reports": 4, "cli": 5}
MODULES = sorted(p for p in PACKAGE.rglob("*.py") if p.parent != PACKAGE)


def layer_of(path: Path) -> str:
    return path.relative_to(PACKAGE).parts[0]


def imported_layers(path: Path, package: Path = PACKAGE) -> set[tuple[str, int]]:
    """(layer, line) of every porefluid subpackage the module imports, relative or absolute."""
    package_parts = ("porefluid",) + path.relative_to(package).parent.parts
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package_parts[:len(package_parts) - (node.level - 1)]
                parts = base + tuple(node.module.split(".") if node.module else ())
            else:
                parts = tuple((node.module or "").split("."))
            names = [parts + (alias.name,) for alias in node.names] if len(parts) == 1 else [parts]
        elif isinstance(node, ast.Import):
            names = [tuple(alias.name.split(".")) for alias in node.names]
        else:
            continue
        for name in names:
            if name[0] == "porefluid" and len(name) > 1 and name[1] in RANK:
                found.add((name[1], node.lineno))
    return found


def test_every_module_is_in_a_layer():
    assert MODULES and {layer_of(p) for p in MODULES} == set(RANK)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_point_down(path):
    layer = layer_of(path)
    upward = sorted((other, line) for other, line in imported_layers(path)
                    if other != layer and RANK[other] >= RANK[layer])
    assert not upward, f"{path.relative_to(ROOT)} imports {upward} (a {layer} module may use only " \
                       f"{sorted(k for k, v in RANK.items() if v < RANK[layer])})"


def test_the_rule_sees_relative_lazy_and_absolute_imports(tmp_path):
    """The parser itself, on a fake physics module that breaks the rule three ways."""
    fake = tmp_path / "porefluid" / "physics" / "fake.py"
    fake.parent.mkdir(parents=True)
    fake.write_text("from ..numerics import grid\nfrom . import contact\n\n\ndef f():\n"
                    "    from porefluid.cli import main\n\n\nimport porefluid.results.files\n")
    found = imported_layers(fake, tmp_path / "porefluid")
    assert found == {("numerics", 1), ("physics", 2), ("cli", 6), ("results", 9)}


@pytest.mark.parametrize("path", [p for p in MODULES if layer_of(p) != "cli"],
                         ids=lambda p: str(p.relative_to(PACKAGE)))
def test_only_the_command_line_prints(path):
    calls = [node.lineno for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
             if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print"]
    assert not calls, f"{path.relative_to(ROOT)} prints at lines {calls}: log or return text instead"


#: Modules whose tests live beside the code they drive, with a string that shows the test file uses them:
#: the command-line verbs of a study are tested with the study, the operator by the analytic verification,
#: the xarray view with the netCDF layout it reads.
COVERED_ELSEWHERE = {
    "cli/compare.py": {"studies/test_compare.py": 'main(["compare"'},
    "cli/crossover.py": {"studies/test_crossover.py": 'main(["crossover"'},
    "cli/phase_diagram.py": {"studies/test_phase_diagram.py": '"phase-diagram"'},
    "cli/sweep.py": {"studies/test_sweep.py": 'main(["sweep"'},
    "results/xarray_view.py": {"results/test_netcdf.py": "open_result("},
    "numerics/operator.py": {"numerics/test_verification_diffusion.py": "DarcyOperator(",
                             "numerics/test_verification_poisson.py": "DarcyOperator(",
                             "numerics/test_verification_limits.py": "DarcyOperator("},
}


@pytest.mark.parametrize("path", [p for p in MODULES if p.name != "__init__.py"],
                         ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_module_has_a_test_file(path):
    """tests/ mirrors the package: tests/<layer>/test_<module>.py, or the files that drive it."""
    relative = path.relative_to(PACKAGE).as_posix()
    mirrored = ROOT / "tests" / path.relative_to(PACKAGE).parent / f"test_{path.name}"
    if relative in COVERED_ELSEWHERE:
        for test_file, marker in COVERED_ELSEWHERE[relative].items():
            assert marker in (ROOT / "tests" / test_file).read_text(encoding="utf-8"), (relative, test_file)
    else:
        assert mirrored.is_file(), f"no {mirrored.relative_to(ROOT)} for {relative}"


def test_the_command_line_and_the_result_files_load_without_fipy():
    """FiPy and SciPy's sparse solvers (most of a second) load with the first run, not with the parser.

    ``porefluid --help``, a bad input's one-line error, and a sweep's parent process (which only loads the
    scenes, hands them to the workers and reads their result files back) need neither: the parent of
    ``porefluid sweep -j 2`` then reaches its pool about half a second sooner (the workers' fork server
    imports the numerics itself).  ``porefluid.numerics`` gives its names on first use.
    """
    code = ("import sys, porefluid.cli.main, porefluid.studies.sweep, porefluid.results.files; "
            "print(sorted(m for m in ('fipy', 'porefluid.numerics.controller', 'scipy.sparse.linalg') "
            "if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert loaded.stdout.strip() == "[]"
    from porefluid import numerics
    from porefluid.numerics.controller import Simulation

    assert numerics.Simulation is Simulation and "run_scenario" in dir(numerics)
    with pytest.raises(AttributeError, match="no attribute 'simulation'"):
        numerics.simulation  # noqa: B018 - the lookup is the test
