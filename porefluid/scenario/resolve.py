"""A scene resolved once: the medium, the numbers and every numerical default, from a scenario.

:func:`resolve` is the only place where a scenario's derived values are
computed (Carman--Kozeni permeability, chi of a gas, A(beta), C and the
regime, the cell size D/96, the time step, the end time, which form of the
pressure equation runs); everything downstream takes the :class:`Scene`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from ..extras import MissingExtraError, fastest_linear_solver
from ..physics.constants import STANDARD_GRAVITY, WATER_VAPOUR_PRESSURE
from ..physics.contact import bearing_capacity_factor, dilatant_friction_angle
from ..physics.materials import Medium, carman_kozeny_permeability, gas_compressibility
from ..physics.numbers import SceneNumbers, scene_numbers
from ..physics.presets import PRESET_VALUES
from .schema import Scenario, ScenarioError, cell_size_of, core_size_of

__all__ = ["Scene", "ResolvedModel", "ResolvedNumerics", "resolve", "resolve_model", "medium_of",
           "pressure_model_of", "DEFAULT_STEPS_PER_TIME_SCALE", "DEFAULT_PATH_CELLS_PER_DIAMETER"]

#: Steps per scene time scale in the default time-step choice.
DEFAULT_STEPS_PER_TIME_SCALE = 200
#: numerics.path_cell_size with the moving sphere when absent: D / 32.
DEFAULT_PATH_CELLS_PER_DIAMETER = 32


@dataclass(frozen=True)
class ResolvedModel:
    """The model a scene runs: every [model] key with the preset's value where the scenario left it out."""

    preset: str
    dilatancy_constant: float
    bearing_factor: float | None
    friction_angle: float | None
    packing_evolution: bool
    dilatancy_law: str
    gravity: bool
    lithostatic_stress: bool
    drag: bool
    drag_coefficient: float
    liquid_drag_coefficient: float | None
    pore_pressure_force: bool
    buoyancy: bool
    geometry: str
    shear_zone_extent: float
    source_shape: str
    shear_zone_lateral_extent: float
    source_follows_sphere: bool
    cavitation: str

    @property
    def moving_sphere(self) -> bool:
        return self.geometry == "moving_sphere"

    @property
    def shear_zone_aspect(self) -> float:
        """The zone's lateral over vertical semi-axis: 1 but for the half spheroid."""
        return self.shear_zone_lateral_extent / self.shear_zone_extent if self.source_shape == "half_spheroid" else 1.0

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def resolve_model(scenario: Scenario) -> ResolvedModel:
    """Fill the [model] keys the scenario left out from its preset."""
    given = scenario.model
    preset = PRESET_VALUES[given.preset]
    values = {}
    for name in (f.name for f in dataclasses.fields(ResolvedModel)):
        value = getattr(given, name)
        values[name] = preset[name] if value is None and name in preset else value
    # A bearing factor given in the scenario replaces the preset's friction angle (they are alternatives).
    if given.bearing_factor is not None and given.friction_angle is None:
        values["friction_angle"] = None
    if values["friction_angle"] is None and values["bearing_factor"] is None:
        values["bearing_factor"] = PRESET_VALUES["paper"]["bearing_factor"]
    return ResolvedModel(**values)


@dataclass(frozen=True)
class ResolvedNumerics:
    """The numerics a scene runs with, every default filled in (SI units)."""

    cell_size: float              # m, in the uniform core
    core_size: float              # m
    growth_factor: float
    path_cell_size: float | None  # m, largest vertical cell below the core (None: unbounded)
    path_depth: float | None      # m, depth down to which path_cell_size holds (None: the bottom)
    sphere_lattice: float         # lattice of sphere positions, in core cells
    closure_tolerance: float
    max_closure_iterations: int
    max_time_step: float          # s
    initial_time_step_fraction: float
    ramp_fraction: float
    time_order: int
    end_time: float               # s
    pressure_model: str           # the form that runs: transient, quasi_static or undrained
    pressure_model_reason: str    # why (the user's choice, or the 'auto' rule and C)
    linear_solver: str            # the direct solver that runs: superlu or qdldl
    coupling_tolerance: float
    iteration_error_share: float  # of the step's local time error, the iteration may leave
    max_coupling_iterations: int
    max_steps: int
    stop_speed: float             # m/s; 0 disables the stop rule


@dataclass(frozen=True)
class Scene:
    """A validated scenario with everything derived from it (built by :func:`resolve`)."""

    scenario: Scenario
    model: ResolvedModel
    medium: Medium
    numbers: SceneNumbers
    numerics: ResolvedNumerics

    @property
    def name(self) -> str:
        return self.scenario.name

    @property
    def diameter(self) -> float:
        return self.scenario.impactor.diameter

    @property
    def impact_speed(self) -> float:
        return self.scenario.impactor.speed

    @property
    def coupled(self) -> bool:
        """True when the sphere obeys Newton's law (else its speed is prescribed)."""
        return self.scenario.impactor.motion == "coupled"

    @property
    def mass(self) -> float:
        """m = rho_s pi D^3 / 6, kg."""
        imp = self.scenario.impactor
        return imp.density * math.pi * imp.diameter ** 3 / 6.0


def medium_of(scenario: Scenario, model: ResolvedModel | None = None) -> Medium:
    """The :class:`Medium` of a scenario: permeability, chi, A(beta), bounds."""
    g, f = scenario.grains, scenario.fluid
    m = model if model is not None else resolve_model(scenario)
    kappa = g.permeability if g.permeability is not None else carman_kozeny_permeability(g.diameter, g.packing_fraction)
    if f.is_gas:
        chi = gas_compressibility(f.ambient_pressure, f.heat_capacity_ratio)
        vapour = 0.0
    else:
        chi = f.compressibility
        vapour = WATER_VAPOUR_PRESSURE if f.vapour_pressure is None else f.vapour_pressure
        vapour = min(vapour, f.ambient_pressure)
    dphi = g.packing_fraction - g.critical_packing_fraction
    if m.friction_angle is not None:
        beta0 = math.radians(m.friction_angle)
        a0 = bearing_capacity_factor(beta0)
        a = bearing_capacity_factor(dilatant_friction_angle(beta0, m.dilatancy_constant, dphi))
    else:
        a = a0 = m.bearing_factor
    return Medium(permeability=kappa, viscosity=f.viscosity, compressibility=chi,
                  packing_fraction=g.packing_fraction, critical_packing_fraction=g.critical_packing_fraction,
                  grain_density=g.density, fluid_density=f.density, ambient_pressure=f.ambient_pressure,
                  is_gas=f.is_gas, vapour_pressure=vapour, dilatancy_constant=m.dilatancy_constant,
                  bearing_factor=a, critical_bearing_factor=a0)


def pressure_model_of(numerics, compressibility_number: float) -> tuple[str, str]:
    """(form, reason): the form of the pressure equation a scene integrates, and why.

    ``numerics.pressure_model = "auto"`` drops the storage term below
    ``auto_quasi_static_below`` and the Darcy flux above ``auto_undrained_above``.
    """
    chosen = numerics.pressure_model
    if chosen != "auto":
        return chosen, f"numerics.pressure_model = {chosen!r}"
    C = compressibility_number
    if C < numerics.auto_quasi_static_below:
        return "quasi_static", f"auto: C = {C:.3g} < {numerics.auto_quasi_static_below:g}"
    if C > numerics.auto_undrained_above:
        return "undrained", f"auto: C = {C:.3g} > {numerics.auto_undrained_above:g}"
    return "transient", (f"auto: {numerics.auto_quasi_static_below:g} <= C = {C:.3g} "
                         f"<= {numerics.auto_undrained_above:g}")


def _end_time(scenario: Scenario, numbers: SceneNumbers) -> float:
    """output.end_time, or 6 t_m for a dense coupled scene (it stops near 2.86 t_m), else 2 D/V."""
    if scenario.output.end_time is not None:
        return scenario.output.end_time
    if numbers.packing_excess > 0 and scenario.impactor.motion == "coupled":
        return min(6.0 * numbers.collision_time, 2.0 * numbers.impact_time)
    return 2.0 * numbers.impact_time


def _path_depth(scenario: Scenario, end_time: float) -> float | None:
    """numerics.path_depth, or the deepest the sphere's tip can reach by the end time plus the core size.

    The bed's force resists the sphere's motion (:meth:`porefluid.physics.contact.ContactLaw.force`), so
    its tip reaches at most V t + g t^2 / 2 by time t (free fall from the impact speed; V t exactly at a
    prescribed speed); the core's depth below that holds the sphere's zone as the core holds it at the
    surface.  A dense scene, stopped by its end time, so has path cells a few centimetres deep
    (dense_water: to 29 mm, where its bed is 95 mm deep); a scene that can sink keeps them to the bottom.
    The run warns if the tip ever passes the bound (:class:`porefluid.numerics.controller.Simulation`).
    None: the whole bed.
    """
    if scenario.numerics.path_depth is not None:
        return scenario.numerics.path_depth
    speed = scenario.impactor.speed
    reach = speed * end_time if scenario.impactor.motion == "constant_speed" else \
        speed * end_time + 0.5 * STANDARD_GRAVITY * end_time ** 2
    depth = reach + core_size_of(scenario.numerics, scenario.impactor.diameter)
    return depth if depth < scenario.domain.depth else None


def _max_time_step(scenario: Scenario, numbers: SceneNumbers) -> float:
    """numerics.time_step, or the scene's time scale / 200."""
    if scenario.numerics.time_step is not None:
        return scenario.numerics.time_step
    return numbers.time_scale / DEFAULT_STEPS_PER_TIME_SCALE


def _linear_solver(scenario: Scenario) -> str:
    """numerics.linear_solver resolved: 'auto' is the fastest installed; an explicit one must be installed."""
    try:
        return fastest_linear_solver(scenario.numerics.linear_solver)
    except MissingExtraError as exc:
        raise ScenarioError(scenario.source_path, "numerics.linear_solver",
                            f"{exc}; allowed without it: 'auto', 'superlu'") from None


def resolve(scenario: Scenario) -> Scene:
    """Derive everything a run needs from a validated scenario, once."""
    model = resolve_model(scenario)
    medium = medium_of(scenario, model)
    imp, num = scenario.impactor, scenario.numerics
    coupled = imp.motion == "coupled"
    numbers = scene_numbers(medium, imp.diameter, imp.speed, imp.density, coupled, scenario.grains.diameter)
    pressure_form, reason = pressure_model_of(num, numbers.compressibility_number)
    end_time = _end_time(scenario, numbers)
    numerics = ResolvedNumerics(
        cell_size=cell_size_of(num, imp.diameter), core_size=core_size_of(num, imp.diameter),
        growth_factor=num.growth_factor,
        path_cell_size=(num.path_cell_size if num.path_cell_size is not None else
                        imp.diameter / DEFAULT_PATH_CELLS_PER_DIAMETER if model.moving_sphere else None),
        path_depth=_path_depth(scenario, end_time),
        sphere_lattice=num.sphere_lattice, closure_tolerance=num.closure_tolerance,
        max_closure_iterations=num.max_closure_iterations, max_time_step=_max_time_step(scenario, numbers),
        initial_time_step_fraction=num.initial_time_step_fraction, ramp_fraction=num.ramp_fraction,
        time_order=num.time_order, end_time=end_time,
        pressure_model=pressure_form, pressure_model_reason=reason, linear_solver=_linear_solver(scenario),
        coupling_tolerance=num.coupling_tolerance, iteration_error_share=num.iteration_error_share,
        max_coupling_iterations=num.max_coupling_iterations, max_steps=num.max_steps,
        stop_speed=scenario.output.stop_speed_fraction * imp.speed if coupled else 0.0)
    return Scene(scenario=scenario, model=model, medium=medium, numbers=numbers, numerics=numerics)
