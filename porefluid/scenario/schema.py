"""The scenario schema: every key's type, default, unit, range and meaning, in one place.

:data:`SCHEMA` is the single source of the defaults: the section dataclasses
(:class:`Impactor`, :class:`Grains`, ...) are generated from it, and so is the
key table of the README (:func:`key_table`, ``porefluid keys``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from dataclasses import dataclass
from typing import Any, Callable

__all__ = ["ScenarioError", "one_line", "Scenario", "SCHEMA", "Key", "REQUIRED", "MINIMAL_SCENARIO",
           "DENSEST_PACKING_FRACTION", "SECTIONS", "Impactor", "Grains", "Fluid", "Model", "Domain", "Numerics",
           "Output", "key_table", "cell_size_of", "core_size_of", "DEFAULT_CELLS_PER_DIAMETER",
           "DEFAULT_CORE_DIAMETERS", "MAX_NAME_LENGTH", "as_identifier", "scenario_digest"]

#: Highest packing fraction of equal spheres (face-centred cubic, pi / sqrt(18)):
#: the hard bound on phi0.  Random close packing (~0.64) is not one: real beds
#: can be partly crystallised or polydisperse.
DENSEST_PACKING_FRACTION = 0.7405


class ScenarioError(ValueError):
    """A scenario that cannot be run: bad key, missing key or impossible value."""

    def __init__(self, source: str, key: str, message: str):
        self.source = source
        self.key = key
        super().__init__(one_line(f"{source}: {key}: {message}"))


def one_line(text: str) -> str:
    """``text`` with its control characters escaped: an error message is one line, whatever it quotes."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


# --------------------------------------------------------------------------- schema
@dataclass(frozen=True)
class Key:
    """One scenario key: its type, default (``REQUIRED`` when none), range and unit."""

    kind: type | tuple
    default: Any
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    doc: str = ""
    check: Callable[[Any], str | None] | None = None

    def describe_range(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.low is None and self.high is None:
            return ""
        left = "(" if self.low_open else "["
        right = ")" if self.high_open else "]"
        low = "-inf" if self.low is None else f"{self.low:g}"
        high = "inf" if self.high is None else f"{self.high:g}"
        return f"{left}{low}, {high}{right}" + (f" {self.unit}" if self.unit else "")


#: numerics.cell_size when absent: D / DEFAULT_CELLS_PER_DIAMETER.
DEFAULT_CELLS_PER_DIAMETER = 96
#: numerics.core_size when absent: DEFAULT_CORE_DIAMETERS * D (the core holds a = D/2).
DEFAULT_CORE_DIAMETERS = 0.75


def cell_size_of(numerics, diameter: float) -> float:
    """numerics.cell_size, or its default D / 96, m."""
    return numerics.cell_size if numerics.cell_size is not None else diameter / DEFAULT_CELLS_PER_DIAMETER


def core_size_of(numerics, diameter: float) -> float:
    """numerics.core_size, or its default 0.75 D, m."""
    return numerics.core_size if numerics.core_size is not None else DEFAULT_CORE_DIAMETERS * diameter


REQUIRED = object()
OPTIONAL = None  # default None: absent means "derive it" (documented per key)


#: Longest scenario name: it names files, and the temporary name of a result adds about 30 bytes to it
#: (file names are limited to 255 bytes on the usual file systems).
MAX_NAME_LENGTH = 100
_NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.=+-]*")


def _identifier(value) -> str | None:
    """The scenario name names the default output file: an identifier, never a path."""
    if not value:
        return "must not be empty (it names the output file, output/<name>.h5)"
    if len(value) > MAX_NAME_LENGTH:
        return f"is {len(value)} characters long; allowed at most {MAX_NAME_LENGTH}"
    if not _NAME_PATTERN.fullmatch(value):
        return ("must be an identifier: ASCII letters, digits and _ . - = + only (no path separators, "
                "spaces or control characters), not starting with . - = or +")
    return None


def as_identifier(text: str) -> str:
    """``text`` made into a valid scenario name (for names that code derives from labels).

    Spaces become ``_``, commas go, any other character outside the identifier
    set becomes ``-``; the result is cut to :data:`MAX_NAME_LENGTH`.
    """
    text = text.replace(" ", "_").replace(",", "")
    text = re.sub(r"[^A-Za-z0-9_.=+-]+", "-", text).lstrip(".-=+") or "scene"
    return text[:MAX_NAME_LENGTH]


def _probe_list(value) -> str | None:
    if not isinstance(value, list) or not all(
            isinstance(p, list) and len(p) == 2 and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in p)
            for p in value):
        return "must be a list of [r, z] pairs in metres, e.g. [[0.0, -0.05]]"
    for r, z in value:
        # NaN passes every comparison below; an infinite one breaks the interpolation.
        if not (math.isfinite(r) and math.isfinite(z)):
            return f"probe [{r}, {z}] must have finite coordinates (metres)"
        if r < 0 or z > 0:
            return f"probe [{r}, {z}] is outside the bed: need r >= 0 and z <= 0 (z = 0 is the free surface, z points up)"
    return None


SCHEMA: dict[str, dict[str, Key]] = {
    "": {
        "name": Key(str, REQUIRED, check=_identifier,
                    doc="short identifier (letters, digits, _ . - = +); names the default output file"),
        "description": Key(str, "", doc="free text: what the scene is and where its numbers come from"),
    },
    "impactor": {
        "diameter": Key(float, REQUIRED, "m", 1e-4, 1.0, low_open=False, doc="sphere diameter D"),
        "density": Key(float, REQUIRED, "kg/m^3", 10.0, 3.0e4, doc="sphere density rho_s"),
        "speed": Key(float, REQUIRED, "m/s", 1e-3, 1.0e4, doc="speed V at first contact"),
        "motion": Key(str, "coupled", choices=("coupled", "constant_speed"),
                      doc="coupled: Newton's law with the pore-pressure force; constant_speed: prescribed U = V"),
    },
    "grains": {
        "diameter": Key(float, REQUIRED, "m", 1e-7, 1e-2, doc="grain diameter d"),
        "density": Key(float, REQUIRED, "kg/m^3", 100.0, 2.5e4, doc="grain material density rho_p"),
        "packing_fraction": Key(float, REQUIRED, "", 0.0, DENSEST_PACKING_FRACTION, low_open=True,
                                doc="initial packing fraction phi0"),
        "critical_packing_fraction": Key(float, REQUIRED, "", 0.0, DENSEST_PACKING_FRACTION, low_open=True,
                                         doc="critical-state packing fraction phi_c"),
        "permeability": Key(float, OPTIONAL, "m^2", 1e-20, 1e-6,
                            doc="Darcy permeability kappa; absent: Carman-Kozeni (1-phi0)^3 d^2/(180 phi0^2)"),
    },
    "fluid": {
        "viscosity": Key(float, REQUIRED, "Pa s", 1e-6, 1e4, low_open=True, doc="dynamic viscosity eta"),
        "density": Key(float, REQUIRED, "kg/m^3", 1e-6, 2.0e4, doc="fluid density rho_f (air at 36 Pa: 4e-4)"),
        "compressibility": Key(float, OPTIONAL, "1/Pa", 1e-13, 1.0,
                               doc="liquid compressibility chi (water 4.5e-10); give it, or heat_capacity_ratio for a gas"),
        "ambient_pressure": Key(float, 101325.0, "Pa", 1e-3, 1e9,
                                doc="absolute ambient pressure P0 above the bed"),
        "heat_capacity_ratio": Key(float, OPTIONAL, "", 1.0, 1.7,
                                   doc="gas only: gamma in chi = 1/(gamma P0)"),
        "vapour_pressure": Key(float, OPTIONAL, "Pa", 0.0, 1e8,
                               doc="liquid only: cavitation threshold of the absolute pressure (default 2339 Pa, water at 20 C)"),
    },
    "model": {
        "preset": Key(str, "default", choices=("default", "paper"),
                      doc="the model the other [model] keys default to: 'default', one model for every bed (moving "
                          "sphere, evolving packing, bearing, pore-pressure force, buoyancy, inertial drag; "
                          "constants from porefluid calibrate), or 'paper', the paper's main-text law exactly"),
        "dilatancy_constant": Key(float, OPTIONAL, "", 0.0, 100.0, low_open=True,
                                  doc="alpha in tan(psi) = alpha (phi - phi_eq) (default: the preset's; paper 2.5)"),
        "bearing_factor": Key(float, OPTIONAL, "", 0.0, 1e4, low_open=True,
                              doc="A, normal stress on the sphere over the grains' effective stress (paper: 12, "
                                  "A alpha = 30); ignored when friction_angle is set"),
        "friction_angle": Key(float, OPTIONAL, "degree", 0.0, 60.0, low_open=True, high_open=True,
                              doc="beta0 in degrees; A = A(beta) with tan(beta) = tan(beta0) + alpha dphi (Methods; "
                                  "default preset: 25, glass beads)"),
        "packing_evolution": Key(bool, OPTIONAL, doc="evolve phi by Reynolds dilatancy d ln(phi)/dt = -alpha gammadot "
                                                     "(phi - phi_eq) (default preset: true; paper: false, phi = phi0)"),
        "dilatancy_law": Key(str, OPTIONAL, choices=("critical_state", "viscous_number"),
                             doc="phi_eq = phi_c (critical_state, the paper) or phi_c / (1 + sqrt(I_v)), I_v = eta "
                                 "gammadot / sigma' (viscous_number, Boyer et al. 2011; default preset)"),
        "gravity": Key(bool, OPTIONAL, doc="weight of the sphere in Newton's law"),
        "lithostatic_stress": Key(bool, OPTIONAL, doc="the grains' effective stress includes the overburden "
                                                      "phi0 (rho_p - rho_f) g delta"),
        "drag": Key(bool, OPTIONAL, doc="inertial drag 0.5 C_d rho_mixture pi a^2 U^2 of the mixture"),
        "drag_coefficient": Key(float, OPTIONAL, "", 0.0, 10.0, doc="C_d of the drag term (default preset: from "
                                                                      "porefluid calibrate)"),
        "liquid_drag_coefficient": Key(float, OPTIONAL, "", 0.0, 10.0,
                                       doc="C_d once the pore pressure carries the grains' whole weight (liquefied "
                                           "bed); the drag coefficient moves linearly between it and "
                                           "drag_coefficient with the share of their geostatic stress the grains "
                                           "still carry (default preset: 0.5, a sphere in a Newtonian fluid at "
                                           "high Reynolds number; paper: none)"),
        "pore_pressure_force": Key(bool, OPTIONAL, doc="the pore pressure's own force on the sphere's wetted surface"),
        "buoyancy": Key(bool, OPTIONAL, doc="buoyancy rho_f g V_submerged of the interstitial fluid"),
        "geometry": Key(str, OPTIONAL, choices=("moving_sphere", "flat_punch"),
                        doc="the impermeable sphere moving through the bed (cells and faces it covers cut out "
                            "exactly), or the paper's contact disc on the undeformed surface"),
        "shear_zone_extent": Key(float, OPTIONAL, "", 0.5, 10.0,
                                 doc="radius of the sheared zone in contact radii, the half spheroid's depth "
                                     "(default preset: exp((pi/2) tan 25 deg) = 2.08, the depth of Terzaghi's "
                                     "failure zone; paper: 1)"),
        "shear_zone_lateral_extent": Key(float, OPTIONAL, "", 0.5, 20.0,
                                         doc="radius of the half-spheroid zone at its top, in contact radii "
                                             "(source_shape = 'half_spheroid' only; default preset: 6.04, "
                                             "the surface reach of Terzaghi's failure zone at 25 deg)"),
        "source_shape": Key(str, OPTIONAL, choices=("hemisphere", "half_spheroid", "gaussian"),
                            doc="shear-rate kernel under the contact: compact half ball; half spheroid as deep as "
                                "shear_zone_extent and as wide as shear_zone_lateral_extent (default preset); "
                                "or a Gaussian (see porefluid.physics.kernels; paper: hemisphere)"),
        "source_follows_sphere": Key(bool, OPTIONAL,
                                     doc="once delta > D/2 the kernel's centre follows the sphere's equator down "
                                         "(paper: false, the kernel stays at the surface)"),
        "cavitation": Key(str, "clip", choices=("clip", "error"),
                          doc="absolute pressure below the vapour pressure (liquid) or zero (gas): clip it there, or stop with an error"),
    },
    "domain": {
        "radius": Key(float, 0.09, "m", 1e-4, 100.0, doc="radius R of the bed (the paper's container is 18 cm wide)"),
        "depth": Key(float, 0.095, "m", 1e-4, 100.0, doc="depth H of the bed (9-10 cm in the paper)"),
        "far_field": Key(str, "wall", choices=("wall", "drained"),
                         doc="side and bottom: impermeable walls, or drained (P = 0) far field"),
    },
    "numerics": {
        "cell_size": Key(float, OPTIONAL, "m", 1e-7, 1.0, doc="cell size in the refined core (default D/96)"),
        "core_size": Key(float, OPTIONAL, "m", 1e-6, 100.0,
                         doc="extent of the uniform core in r and -z (default 0.75 D, which holds a = D/2)"),
        "growth_factor": Key(float, 1.08, "", 1.0, 1.5, doc="ratio of neighbouring cell sizes outside the core"),
        "path_cell_size": Key(float, OPTIONAL, "m", 1e-7, 1.0,
                              doc="largest vertical cell below the core down to path_depth, so a sinking sphere stays "
                                  "resolved as deep as it can go (default D/32 with the moving sphere, unbounded with "
                                  "the flat punch)"),
        "path_depth": Key(float, OPTIONAL, "m", 1e-6, 100.0,
                          doc="depth down to which path_cell_size holds (default: the deepest the sphere's tip can "
                              "reach by the end time, V t_end + g t_end^2/2, plus the core size)"),
        "sphere_lattice": Key(float, 0.5, "", 0.01, 4.0,
                              doc="moving sphere: the operator is factorised for positions on a lattice of this "
                                  "many core cells and interpolated linearly between neighbouring positions"),
        "closure_tolerance": Key(float, 1e-7, "", 1e-15, 1e-3,
                                 doc="relative tolerance of the pore pressure in the dilatancy closure's iterations "
                                     "(or iteration_error_share of the step's time error, where that is larger)"),
        "max_closure_iterations": Key(int, 60, "", 1, 10000, doc="iterations of the dilatancy closure per solve"),
        "time_step": Key(float, OPTIONAL, "s", 1e-12, 10.0,
                         doc="largest time step (default: the scene's time scale / 200, see porefluid.scenario.resolve)"),
        "initial_time_step_fraction": Key(float, 1.0 / 64.0, "", 1e-6, 1.0,
                                          doc="first step as a fraction of time_step; the step then doubles as the contact grows"),
        "ramp_fraction": Key(float, 0.25, "", 1e-3, 1.0, doc="step at most this fraction of the elapsed time (a ~ sqrt(t) early on)"),
        "time_order": Key(int, 2, choices=(1, 2), doc="1: backward Euler; 2: BDF2 (variable step)"),
        "pressure_model": Key(str, "transient", choices=("transient", "auto", "quasi_static", "undrained"),
                              doc="transient: the full compressible equation (default); quasi_static: drop "
                                  "chi(1-phi) dP/dt (C << 1); undrained: drop the Darcy flux (C >> 1); auto: "
                                  "quasi_static below auto_quasi_static_below, undrained above auto_undrained_above"),
        "auto_quasi_static_below": Key(float, 1e-3, "", 0.0, 1.0,
                                       doc="C under which 'auto' drops the storage term (error ~1e-4 at C = 1e-3, "
                                           "porefluid report accuracy)"),
        "auto_undrained_above": Key(float, 1e5, "", 1.0, 1e30,
                                    doc="C over which 'auto' drops the Darcy flux (contact-pressure error 4 % at "
                                        "C = 1e4, 17 % at 1e3: porefluid report accuracy)"),
        "linear_solver": Key(str, "auto", choices=("auto", "superlu", "qdldl"),
                             doc="direct solver of the pressure operator: superlu (scipy); qdldl (an L D L^T, "
                                 "pip install 'porefluid[fast]'); auto: qdldl when it is installed, else superlu"),
        "coupling_tolerance": Key(float, 1e-10, "", 1e-15, 1e-3,
                                  doc="relative tolerance on the sphere speed in the implicit coupling (or "
                                      "iteration_error_share of the step's time error, where that is larger)"),
        "iteration_error_share": Key(float, 0.1, "", 0.0, 1.0,
                                     doc="the iteration also stops once the error it leaves is below this share of "
                                         "the step's local time error (estimated from the predictor's distance, "
                                         "Milne's device; in the lattice's chord iteration, where every field "
                                         "starts from its own quadratic); 0: closure_tolerance and "
                                         "coupling_tolerance alone"),
        "max_coupling_iterations": Key(int, 30, "", 2, 1000, doc="iterations of the implicit sphere-pressure coupling per step"),
        "max_steps": Key(int, 200000, "", 1, 10**8, doc="hard cap on the number of steps"),
    },
    "output": {
        "end_time": Key(float, OPTIONAL, "s", 1e-9, 1e5,
                        doc="end of the run (default 6 t_m for a dense coupled scene, else 2 D/V)"),
        "stop_speed_fraction": Key(float, 0.05, "", 0.0, 1.0, high_open=True,
                                   doc="stop when U < this fraction of V (the paper's t_end uses 0.05); 0 disables"),
        "probes": Key(list, [], "m", check=_probe_list, doc="pore-pressure probes as [r, z] pairs"),
        "snapshots": Key(int, 20, "", 0, 100000, doc="number of stored pressure fields"),
    },
}

#: The smallest valid scenario file: the required keys only (and a liquid's compressibility, which the
#: cross-key rules require), for the paper's Fig. 1 dense case with the Carman--Kozeni permeability.
#: Every other key takes its SCHEMA default.  The tests and the stability report derive their scenes
#: from it, so that a new required key is added in one place.
MINIMAL_SCENARIO = """
name = "minimal"
[impactor]
diameter = 0.0252
density = 2520.0
speed = 2.35
[grains]
diameter = 170e-6
density = 2500.0
packing_fraction = 0.604
critical_packing_fraction = 0.585
[fluid]
viscosity = 1.0e-3
density = 1000.0
compressibility = 4.5e-10
"""


# --------------------------------------------------------------------------- dataclasses
def _annotation(key: Key) -> str:
    names = {float: "float", int: "int", bool: "bool", str: "str", list: "tuple"}
    kind = names.get(key.kind, "object")
    return f"{kind} | None" if key.default is None else kind


def _section_class(section: str, namespace: dict | None = None):
    """A frozen dataclass whose fields are the section's keys, in SCHEMA order (no defaults: SCHEMA has them)."""
    keys = SCHEMA[section]
    cls = dataclasses.make_dataclass(
        section.capitalize(), [(name, _annotation(key)) for name, key in keys.items()],
        frozen=True, namespace=namespace or {})
    cls.__module__ = __name__
    lines = [f"The validated ``[{section}]`` section (SI units; see :data:`SCHEMA`)."]
    lines += [f"* ``{name}`` ({key.unit or '-'}): {key.doc}" for name, key in keys.items()]
    cls.__doc__ = "\n\n".join([lines[0], "\n".join(lines[1:])])
    return cls


Impactor = _section_class("impactor")
Grains = _section_class("grains")
Fluid = _section_class("fluid", {"is_gas": property(lambda self: self.heat_capacity_ratio is not None,
                                                     doc="True for a gas (chi = 1/(gamma P0))")})
Model = _section_class("model")
Domain = _section_class("domain")
Numerics = _section_class("numerics")
Output = _section_class("output")

#: Section name -> its dataclass.
SECTIONS = {"impactor": Impactor, "grains": Grains, "fluid": Fluid, "model": Model,
            "domain": Domain, "numerics": Numerics, "output": Output}


@dataclass(frozen=True)
class Scenario:
    """A fully validated impact scene (SI units): one instance of every section."""

    name: str
    description: str
    impactor: Impactor
    grains: Grains
    fluid: Fluid
    model: Model
    domain: Domain
    numerics: Numerics
    output: Output
    source_text: str = ""
    source_path: str = "<string>"

    def to_dict(self) -> dict:
        """The resolved parameters as plain data (what a result file records)."""
        data = dataclasses.asdict(self)
        data.pop("source_text")
        data.pop("source_path")
        data["output"]["probes"] = [list(p) for p in self.output.probes]
        return data

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    def with_values(self, **sections) -> "Scenario":
        """A copy with some keys replaced: ``with_values(impactor={"speed": 3.0})``.

        The copy is validated again, so a sweep cannot build an impossible scene.
        """
        from .loading import build_scenario

        data = self.to_dict()
        for section, values in sections.items():
            if section in ("name", "description"):
                data[section] = values
                continue
            data[section].update(values)
        return build_scenario(data, self.source_path, self.source_text)


#: Length of the hexadecimal digest of :func:`scenario_digest` (in result file names).
DIGEST_LENGTH = 10


def scenario_digest(scenario: Scenario) -> str:
    """Stable digest of everything that determines a scene's result (name and description excluded).

    What names a sweep's result files and a report's kept runs, so that any change of a value
    that changes the result changes the file.
    """
    data = scenario.to_dict()
    data.pop("name", None)
    data.pop("description", None)
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode("utf-8")).hexdigest()[:DIGEST_LENGTH]


# --------------------------------------------------------------------------- documentation
def _value_text(value) -> str:
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.4g}"
    return repr(value) if isinstance(value, str) else str(value)


def _default_text(key: Key, dotted: str = "") -> str:
    from ..physics.presets import PRESET_VALUES  # the presets give the [model] keys a scenario leaves out

    section, _, name = dotted.partition(".")
    if key.default is None and section == "model" and name in PRESET_VALUES["default"]:
        default, paper = PRESET_VALUES["default"][name], PRESET_VALUES["paper"][name]
        return f"preset: {_value_text(default)} (paper: {_value_text(paper)})"
    if key.default is REQUIRED:
        return "required"
    if key.default is None:
        return "derived"
    return _value_text(key.default) if not isinstance(key.default, float) else f"{key.default:g}"


def key_table() -> list[str]:
    """The scenario keys as Markdown table lines: key, unit, default, allowed values, meaning."""
    lines = ["| key | unit | default | allowed | meaning |", "|---|---|---|---|---|"]
    for section, keys in SCHEMA.items():
        for name, key in keys.items():
            dotted = f"{section}.{name}" if section else name
            allowed = key.describe_range()
            if key.unit and allowed.endswith(" " + key.unit):
                allowed = allowed[: -len(key.unit) - 1]
            doc = key.doc.replace("|", "\\|")
            lines.append(f"| `{dotted}` | {key.unit or ''} | {_default_text(key, dotted)} | {allowed} | {doc} |")
    return lines
