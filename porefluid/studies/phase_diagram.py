"""The phase diagram of the paper's Fig. 4, with the literature studies and porefluid's own scenes.

P_f / P_grav (log) against dphi = phi0 - phi_c, with the paper's recipe (Methods, "Extension to
compressible interstitial fluids") computed through :func:`porefluid.scenario.resolve`, so that the
diagram and ``porefluid info`` cannot disagree.  A literature study is a bar over its speeds and gas
pressures (:func:`study_point`); a shipped scene a point, marked by its simulated behaviour when its
result exists (:func:`classify_motion`, :func:`simulated_behaviour`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ..physics.numbers import predicted_regime
from ..results.tables import write_csv
from ..scenario.loading import build_scenario
from ..scenario.resolve import resolve
from ..scenario.schema import SCHEMA, Scenario
from .literature import LiteratureStudy, load_literature_studies

__all__ = [
    "StudyPoint", "ScenePoint", "SimulatedBehaviour", "study_scenario", "study_point", "literature_points",
    "classify_motion", "simulated_behaviour", "scene_points", "plot_phase_diagram",
    "write_literature_csv", "write_scene_csv", "EXPECTED_MOTION", "DEFAULT_SCENES",
]

logger = logging.getLogger(__name__)

#: The sweep of shipped scenes that ``porefluid phase-diagram`` places on the diagram.
DEFAULT_SCENES = "scenarios/sweeps/phase_diagram.toml"
#: A "stopped" sphere stops within this many collision times t_m.
STOP_WITHIN_COLLISION_TIMES = 5.0
#: A "shallow crater" is no deeper than this many impactor diameters.
SHALLOW_PENETRATION = 1.0
#: A sphere still moving at this fraction of V at the end of the run "sank".
SINKING_SPEED_FRACTION = 0.25
#: Samples (log grid) over a study's range of speed, and of ambient pressure, for its bar.
RANGE_SAMPLES = 41
#: Lowest fluid density the scenario schema accepts (kg/m^3).
FLUID_DENSITY_FLOOR = SCHEMA["fluid"]["density"].low
#: The motion each predicted regime implies.
EXPECTED_MOTION = {"solid-like": "stopped", "fluid-like": "sank", "dry granular": "shallow crater"}


# --------------------------------------------------------------------------- literature
@dataclass(frozen=True)
class StudyPoint:
    """A literature study on the diagram."""

    key: str
    label: str
    packing_excess: float                 # nominal dphi
    packing_excess_range: tuple           # (min, max)
    ratio_range: tuple                    # (min, max) of P_f / P_grav over speeds and pressures
    compressibility_range: tuple          # (min, max) of C
    predicted_regimes: tuple              # regimes met over the range, sorted
    observed_behaviour: str               # from the literature file
    approximate_keys: tuple               # keys tagged approximate in the data file

    @property
    def ratio(self) -> float:
        """The bar's geometric centre."""
        return math.sqrt(self.ratio_range[0] * self.ratio_range[1])

    @property
    def agrees(self) -> bool:
        return self.observed_behaviour in self.predicted_regimes


def study_scenario(study: LiteratureStudy, speed: float, ambient_pressure: float | None = None,
                   packing_fraction: float | None = None) -> Scenario:
    """A validated :class:`Scenario` for one parameter set of a study (defaults for the model)."""
    phi0 = study.packing_fraction if packing_fraction is None else packing_fraction
    if study.is_gas:
        pressure = study.ambient_pressure_range[1] if ambient_pressure is None else ambient_pressure
        # A gas rarer than the schema's lowest fluid density (FLUID_DENSITY_FLOOR, read from
        # SCHEMA) is raised to it.  The gas density enters only Delta_rho = rho_p - rho_f, so the
        # change is below the floor over the grain density, < 1e-6 relative for any floor up to 1e-3.
        density = max(study.fluid_density, FLUID_DENSITY_FLOOR)
        fluid = {"viscosity": study.fluid_viscosity, "density": density, "ambient_pressure": pressure,
                 "heat_capacity_ratio": study.heat_capacity_ratio}
    else:
        fluid = {"viscosity": study.fluid_viscosity, "density": study.fluid_density,
                 "compressibility": study.compressibility()}
    data = {"name": study.key,
            "impactor": {"diameter": study.impactor_diameter, "density": study.impactor_density, "speed": speed},
            "grains": {"diameter": study.grain_diameter, "density": study.grain_density, "packing_fraction": phi0,
                       "critical_packing_fraction": study.critical_packing_fraction,
                       "permeability": study.permeability()},
            "fluid": fluid}
    return build_scenario(data, f"literature study {study.key}")


def _log_samples(low: float, high: float, n: int) -> np.ndarray:
    return np.array([low]) if low == high else np.geomspace(low, high, n)


def study_point(study: LiteratureStudy, samples: int = RANGE_SAMPLES) -> StudyPoint:
    """The study's bar: P_f / P_grav over its speeds and pressures at the nominal dphi.

    Sampled on a log grid of its impact speeds and (gas) ambient pressures.  The recipe's
    estimate jumps at C = 1 (the gas-state value there is 1/(phi0 (1 - phi0)) ~ 4 times the
    Darcy value), so an extreme of the bar can sit on the switch, inside the (V, P0) box: the
    points just either side of C = 1 are added to the grid.  C grows as V and as 1/P0.  On the
    diagram the point sits at the bar's geometric centre, the horizontal bar is the study's
    dphi range (its uncertainty, as in the paper); filled symbols C < 1 over the whole range,
    open C > 1, half-filled when the range crosses C = 1.
    """
    v_low, v_high = study.impact_speed_range
    speeds = list(_log_samples(v_low, v_high, samples))
    if study.is_gas:
        p_low, p_high = study.ambient_pressure_range
        pressures = list(_log_samples(p_low, p_high, samples))
    else:
        p_low = p_high = None
        pressures = [None]

    def numbers_at(speed, pressure):
        return resolve(study_scenario(study, float(speed), pressure)).numbers

    grid = [(v, p) for v in speeds for p in pressures]
    switch = []
    for v, p in grid:
        c = numbers_at(v, p).compressibility_number
        for side in (1.0 - 1e-9, 1.0 + 1e-9):
            if v_low <= v / c * side <= v_high:          # C = 1 at this pressure
                switch.append((v / c * side, p))
            if p is not None and p_low <= p * c * side <= p_high:  # C = 1 at this speed
                switch.append((v, p * c * side))
    ratios, numbers_c, regimes = [], [], set()
    for v, p in grid + switch:
        numbers = numbers_at(v, p)
        ratios.append(numbers.pressure_ratio)
        numbers_c.append(numbers.compressibility_number)
        regimes.add(numbers.regime)
    approximate = tuple(k for k, tag in study.confidence.items() if tag.startswith("approximate"))
    return StudyPoint(
        key=study.key, label=study.label, packing_excess=study.packing_excess,
        packing_excess_range=tuple(study.packing_excess_range),
        ratio_range=(float(min(ratios)), float(max(ratios))),
        compressibility_range=(float(min(numbers_c)), float(max(numbers_c))),
        predicted_regimes=tuple(sorted(regimes)), observed_behaviour=study.observed_behaviour,
        approximate_keys=approximate)


def literature_points(studies: Sequence[LiteratureStudy] | None = None) -> list[StudyPoint]:
    """Every study of the literature file on the diagram."""
    studies = load_literature_studies() if studies is None else studies
    return [study_point(s) for s in studies]


# --------------------------------------------------------------------------- simulated behaviour
@dataclass(frozen=True)
class SimulatedBehaviour:
    """What a run showed: its motion (:func:`classify_motion`) and the regime of its own pressure.

    The pressure regime is the paper's rule applied to the simulation's ratio |P_c|max / P_grav,
    P_c the contact-averaged pore pressure (what acts on the sphere), instead of the estimate
    P_f / P_grav.
    """

    motion: str                       # stopped, shallow crater, sank, undecided or prescribed
    pressure_regime: str              # predicted_regime(dphi, |P_c|max / P_grav)
    contact_pressure_ratio: float     # |P_c|max / P_grav
    penetration_over_diameter: float  # delta_max / D
    stop_over_collision_time: float   # t_stop / t_m (nan: did not stop, or no t_m)


def classify_motion(*, coupled: bool, diameter: float, speed: float, max_penetration: float,
                    stop_time: float, final_speed: float, collision_time: float) -> str:
    """The motion class of a run, what a camera would see, from its trajectory summary.

    SI units; a nan ``stop_time`` means the speed never fell below ``output.stop_speed_fraction`` V.

    * ``stopped``: it stopped within ``STOP_WITHIN_COLLISION_TIMES`` = 5 t_m (the reduced model
      stops at 2.86 t_m); only dense scenes have t_m;
    * ``shallow crater``: it stopped within the run, but later than 5 t_m (or, with no t_m, at
      any time), no deeper than ``SHALLOW_PENETRATION`` = 1 D (the sphere is not buried);
    * ``sank``: it went deeper than 1 D (stopped or not), or was still moving at
      ``SINKING_SPEED_FRACTION`` = 25 % of V or more at the end of the run;
    * ``undecided``: shallow and slow but not stopped: the run is too short to tell;
    * ``prescribed``: constant-speed motion has no behaviour to classify.

    Expected (:data:`EXPECTED_MOTION`): solid-like -> stopped, fluid-like -> sank, dry granular ->
    shallow crater.
    """
    if not coupled:
        return "prescribed"
    stopped = math.isfinite(stop_time)
    if stopped and math.isfinite(collision_time) and stop_time <= STOP_WITHIN_COLLISION_TIMES * collision_time:
        return "stopped"
    if max_penetration > SHALLOW_PENETRATION * diameter:
        return "sank"
    if stopped:
        return "shallow crater"
    return "sank" if abs(final_speed) >= SINKING_SPEED_FRACTION * speed else "undecided"


def simulated_behaviour(result) -> SimulatedBehaviour:
    """Classify a stored result (:class:`~porefluid.results.files.StoredResult`)."""
    attrs, summary = result.attributes, result.summary
    resolved = result.scenario_resolved
    diameter = float(resolved["impactor"]["diameter"])
    t_m = float(attrs["numbers_collision_time"])
    stop = float(summary.get("stop_time", math.nan))
    p_grav = float(attrs["numbers_gravity_pressure"])
    dphi = float(attrs["numbers_packing_excess"])
    ratio = abs(float(summary["peak_contact_pressure"])) / p_grav
    motion = classify_motion(coupled=resolved["impactor"]["motion"] == "coupled", diameter=diameter,
                             speed=float(resolved["impactor"]["speed"]),
                             max_penetration=float(summary["max_penetration"]), stop_time=stop,
                             final_speed=float(summary["final_speed"]), collision_time=t_m)
    return SimulatedBehaviour(
        motion=motion, pressure_regime=predicted_regime(dphi, ratio), contact_pressure_ratio=ratio,
        penetration_over_diameter=float(summary["max_penetration"]) / diameter,
        stop_over_collision_time=stop / t_m if math.isfinite(stop) and math.isfinite(t_m) else math.nan)


# --------------------------------------------------------------------------- scenes
@dataclass(frozen=True)
class ScenePoint:
    """A porefluid scene on the diagram: predicted, and simulated when its result exists."""

    name: str
    packing_excess: float
    compressibility_number: float
    pressure_ratio: float             # predicted P_f / P_grav
    regime: str                       # predicted regime
    result_path: Path | None          # None: not simulated (yet)
    behaviour: SimulatedBehaviour | None

    @property
    def expected_motion(self) -> str:
        return EXPECTED_MOTION[self.regime]

    @property
    def motion_agrees(self) -> bool | None:
        if self.behaviour is None or self.behaviour.motion in ("prescribed", "undecided"):
            return None
        return self.behaviour.motion == self.expected_motion

    @property
    def pressure_agrees(self) -> bool | None:
        return None if self.behaviour is None else self.behaviour.pressure_regime == self.regime


def scene_points(sweep) -> list[ScenePoint]:
    """Predicted points of a sweep's scenes; simulated behaviour where a complete result exists."""
    from ..results.files import read_complete_result

    points = []
    for scene in sweep.scenes:
        numbers = resolve(scene.scenario).numbers
        path, behaviour = None, None
        stored = read_complete_result(scene.result_path)  # (None: missing or damaged, a predicted point alone)
        if stored is not None:
            path, behaviour = scene.result_path, simulated_behaviour(stored)
        points.append(ScenePoint(name=scene.label, packing_excess=numbers.packing_excess,
                                 compressibility_number=numbers.compressibility_number,
                                 pressure_ratio=numbers.pressure_ratio, regime=numbers.regime,
                                 result_path=path, behaviour=behaviour))
    return points


# --------------------------------------------------------------------------- tables
LITERATURE_COLUMNS = ("study", "dphi", "dphi_min", "dphi_max", "P_f_over_P_grav_min", "P_f_over_P_grav_max",
                      "C_min", "C_max", "predicted_regimes", "observed_behaviour", "agrees", "approximate_inputs",
                      "label")


def write_literature_csv(points: Sequence[StudyPoint], path: str | Path) -> Path:
    rows = [dict(zip(LITERATURE_COLUMNS, (
        p.key, p.packing_excess, *p.packing_excess_range, *p.ratio_range, *p.compressibility_range,
        "/".join(p.predicted_regimes), p.observed_behaviour, "yes" if p.agrees else "NO",
        " ".join(p.approximate_keys), p.label))) for p in points]
    return write_csv(path, LITERATURE_COLUMNS, rows, digits=4)


def _flag(value: bool | None) -> str:
    return "n/a" if value is None else ("yes" if value else "NO")


def scene_row(p: ScenePoint) -> dict:
    b = p.behaviour
    return {
        "scene": p.name, "dphi": p.packing_excess, "C": p.compressibility_number,
        "P_f_over_P_grav": p.pressure_ratio, "predicted_regime": p.regime, "expected_motion": p.expected_motion,
        "simulated_motion": b.motion if b else "not run",
        "motion_agrees": _flag(p.motion_agrees),
        "simulated_Pc_over_P_grav": b.contact_pressure_ratio if b else math.nan,
        "simulated_pressure_regime": b.pressure_regime if b else "not run",
        "pressure_agrees": _flag(p.pressure_agrees),
        "max_penetration_over_D": b.penetration_over_diameter if b else math.nan,
        "stop_time_over_t_m": b.stop_over_collision_time if b else math.nan,
        "result": str(p.result_path) if p.result_path else "",
    }


def write_scene_csv(points: Sequence[ScenePoint], path: str | Path) -> Path:
    rows = [scene_row(p) for p in points]
    return write_csv(path, list(rows[0]) if rows else [], rows, digits=4)


# --------------------------------------------------------------------------- figure
_MOTION_MARKERS = {"stopped": "s", "sank": "v", "shallow crater": "o", "undecided": "P", "prescribed": "D",
                   "not run": "X"}


def plot_phase_diagram(studies: Sequence[StudyPoint], scenes: Sequence[ScenePoint], path: str | Path) -> Path:
    """The diagram: regime regions, literature bars, and the scenes (predicted and simulated)."""
    from ..results.figures import plt, save_figure

    fig, ax = plt.subplots(figsize=(11, 7.5))
    x_values = [v for s in studies for v in s.packing_excess_range] + [p.packing_excess for p in scenes]
    x_low = min(-0.05, min(x_values) - 0.02)
    x_high = max(0.05, max(x_values) + 0.02)
    y_values = [v for s in studies for v in s.ratio_range] + [p.pressure_ratio for p in scenes] + \
        [p.behaviour.contact_pressure_ratio for p in scenes if p.behaviour and p.behaviour.contact_pressure_ratio > 0]
    y_low = min(1e-3, min(y_values) / 3)
    y_high = max(1e5, max(y_values) * 3)
    ax.axvspan(0.0, x_high, ymin=0, ymax=1, color="#dbe8f7", zorder=0)
    ax.axvspan(x_low, 0.0, color="#f9e0cf", zorder=0)
    ax.fill_between([x_low, x_high], y_low, 1.0, color="#e6e6e6", zorder=0.5)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.text(0.6 * x_high, 3e3, "solid-like", fontsize=12, color="#1f4e8c", ha="center")
    ax.text(0.6 * x_low, 3e3, "fluid-like\n(quicksand)", fontsize=12, color="#9c4a12", ha="center")
    ax.text(0.5 * (x_low + x_high), 3e-2, "dry granular", fontsize=12, color="0.35", ha="center")

    for k, s in enumerate(studies):
        colour = f"C{k % 10}"
        low_c, high_c = s.compressibility_range
        fill = "full" if high_c < 1.0 else ("none" if low_c > 1.0 else "left")
        y = s.ratio
        ax.errorbar([s.packing_excess], [y],
                    xerr=[[s.packing_excess - s.packing_excess_range[0]], [s.packing_excess_range[1] - s.packing_excess]],
                    yerr=[[y - s.ratio_range[0]], [s.ratio_range[1] - y]],
                    fmt="o", ms=8, color=colour, fillstyle=fill, mfc=colour if fill != "none" else "white",
                    capsize=3, lw=1.2, zorder=3,
                    label=f"{s.key} ({s.observed_behaviour}{'' if s.agrees else ', NOT predicted'})")

    for p in scenes:
        motion = p.behaviour.motion if p.behaviour else "not run"
        agrees = p.motion_agrees
        edge = "k" if agrees in (None, True) else "red"
        ax.scatter([p.packing_excess], [p.pressure_ratio], marker=_MOTION_MARKERS[motion], s=90,
                   facecolor="white" if motion == "not run" else "0.2", edgecolor=edge, linewidths=1.8, zorder=5)
        if p.behaviour and p.behaviour.contact_pressure_ratio > 0:
            simulated = p.behaviour.contact_pressure_ratio
            ax.plot([p.packing_excess] * 2, [p.pressure_ratio, simulated], color="0.2", lw=0.8, ls=":", zorder=4)
            ax.scatter([p.packing_excess], [simulated], marker="_", s=120, color="0.2", zorder=5)
    # Legend entries for the scene markers (one per motion class present).
    for motion, marker in _MOTION_MARKERS.items():
        if any((p.behaviour.motion if p.behaviour else "not run") == motion for p in scenes):
            ax.scatter([], [], marker=marker, s=70, facecolor="0.2" if motion != "not run" else "white",
                       edgecolor="k", label=f"porefluid scene, simulated: {motion}")
    if any(p.behaviour for p in scenes):
        ax.scatter([], [], marker="_", s=120, color="0.2", label="simulated |P_c|max / P_grav (dotted link)")
        ax.scatter([], [], marker="s", s=70, facecolor="0.2", edgecolor="red", linewidths=1.8,
                   label="motion disagrees with the predicted regime")
    ax.set_yscale("log")
    ax.set_xlim(x_low, x_high)
    ax.set_ylim(y_low, y_high)
    ax.set_xlabel(r"$\Delta\phi = \phi_0 - \phi_c$")
    ax.set_ylabel(r"$P_f / P_{grav}$  (Darcy if $C < 1$, gas state if $C > 1$)")
    ax.set_title("Impact regimes (after Jerome, Vandenberghe & Forterre 2016, Fig. 4); literature inputs approximate",
                 fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3, which="major")
    fig.tight_layout()
    place_labels(ax, [(p.packing_excess, p.pressure_ratio) for p in scenes], [p.name for p in scenes],
                 ["red" if p.motion_agrees is False else "k" for p in scenes], avoid_y=(1.0,),
                 avoid_points=[(st.packing_excess, st.ratio) for st in studies])
    return save_figure(fig, path)


#: Where a scene's label may go, tried in order: offsets (points) and alignment.
_LABEL_OFFSETS = ((7, 4, "left", "bottom"), (7, -4, "left", "top"), (-7, 4, "right", "bottom"),
                  (-7, -4, "right", "top"), (0, 9, "center", "bottom"), (0, -9, "center", "top"),
                  (7, 12, "left", "bottom"), (-7, -12, "right", "top"), (7, -14, "left", "top"),
                  (-7, 14, "right", "bottom"))


def place_labels(ax, points, names, colours, avoid_y=(), avoid_points=(), marker_radius: float = 7.0) -> None:
    """Label each point where its text overlaps no marker (the points' own and ``avoid_points``),
    no other label, no line y in ``avoid_y`` and stays inside the axes: the first free place of
    :data:`_LABEL_OFFSETS` (greedy, in order).

    Where none is free the first is used; the figure must have its final size
    and layout (call after ``tight_layout``), since the test is done in pixels.
    """
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    to_pixels = ax.transData.transform
    scale = fig.dpi / 72.0
    markers = [to_pixels(point) for point in list(points) + list(avoid_points)]
    lines = [to_pixels((ax.get_xlim()[0], y))[1] for y in avoid_y]
    frame = ax.get_window_extent(renderer)
    taken = []

    def free(box) -> bool:
        if box.x0 < frame.x0 or box.x1 > frame.x1 or box.y0 < frame.y0 or box.y1 > frame.y1:
            return False
        pad = marker_radius * scale
        if any(box.x0 - pad < x < box.x1 + pad and box.y0 - pad < y < box.y1 + pad for x, y in markers):
            return False
        if any(box.y0 - 1 < y < box.y1 + 1 for y in lines):
            return False
        return not any(box.overlaps(other) for other in taken)

    for point, name, colour in zip(points, names, colours):
        label = None
        for dx, dy, ha, va in _LABEL_OFFSETS:
            label = ax.annotate(name, point, xytext=(dx, dy), textcoords="offset points", ha=ha, va=va,
                                fontsize=7, color=colour, zorder=6)
            box = label.get_window_extent(renderer)
            if free(box):
                break
            label.remove()
            label = None
        if label is None:
            dx, dy, ha, va = _LABEL_OFFSETS[0]
            label = ax.annotate(name, point, xytext=(dx, dy), textcoords="offset points", ha=ha, va=va,
                                fontsize=7, color=colour, zorder=6)
        taken.append(label.get_window_extent(renderer).expanded(1.05, 1.1))
