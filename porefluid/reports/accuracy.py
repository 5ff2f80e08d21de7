"""``porefluid report accuracy``: what accuracy a run gives for the time it costs.

For a liquid scene (C << 1) and a gas scene (C ~ 0.1-1) :func:`accuracy_report` refines the cell size
and the time step on ladders, measures the error of :data:`METRICS` against a Richardson reference of
the two finest levels (:func:`richardson_reference`), fits the observed orders (:func:`observed_orders`),
and times the reduced pressure forms against the full equation; :func:`write_outputs` writes the tables
and the work-precision plot.

Each run is kept in ``<output-dir>/runs/`` and reused when the report runs again
(:mod:`porefluid.reports.cache`): an interrupted report resumes, and the tables and figure can be
redrawn without solving.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..results.tables import markdown_table, text_table, write_csv
from ..scenario.loading import load_scenario
from ..scenario.resolve import resolve
from ..scenario.schema import DEFAULT_CELLS_PER_DIAMETER, Scenario
from .cache import ReportRuns
from .measure import Measurement, SamplingWindow

logger = logging.getLogger(__name__)

#: Quantities compared: three summary values and two norms of the pressure.
#:
#: * ``pressure_field``: the relative L2 norm, weighted by the annulus volume 2 pi r dr dz, of the
#:   pore-pressure field at a fixed time (t_m for a dense coupled scene, near the peak deceleration;
#:   D / (2V) otherwise) over r < D, -D < z < 0, sampled on a uniform 48 x 48 grid by bilinear
#:   interpolation from each run's own cells and linear interpolation in time between the two steps
#:   around that time (:mod:`porefluid.reports.measure`);
#: * ``contact_pressure_history``: the relative root-mean-square difference of the contact-averaged
#:   pressure P_c(t) interpolated on 400 common times over [0, 0.95 min(t_final)].
METRICS = ("max_penetration", "max_deceleration", "peak_pressure", "pressure_field", "contact_pressure_history")
SCALAR_METRICS = METRICS[:3]

#: Formal orders used for the Richardson reference.
FORMAL_ORDER = {"space": 1.0, "time": 2.0}

#: Points of the common time grid of the contact-pressure histories.
HISTORY_POINTS = 400


@dataclass(frozen=True)
class AccuracyPlan:
    """Which resolutions to run.

    ``space_cells``: cells per impactor diameter, coarse to fine, ratio 2;
    ``time_factors``: multiples of the default time step, coarse to fine, ratio 2;
    ``time_cells``: cells per diameter of the time ladder; ``reduced_cells``:
    cells per diameter of the reduced-form comparison.
    """

    space_cells: tuple[int, ...]
    time_factors: tuple[float, ...]
    time_cells: int
    reduced_cells: int
    window_points: int = 48


#: ``--quick``: a few minutes in all (CI runs it).
QUICK_PLAN = AccuracyPlan(space_cells=(16, 32, 64, 128), time_factors=(4.0, 2.0, 1.0, 0.5), time_cells=24,
                          reduced_cells=48)
#: The full report (< 30 min on two cores).
FULL_PLAN = AccuracyPlan(space_cells=(24, 48, 96, 192), time_factors=(4.0, 2.0, 1.0, 0.5, 0.25), time_cells=48,
                         reduced_cells=96)



@dataclass
class StudyRow:
    """One run of a study with its relative errors (against the study's reference)."""

    scene: str
    compressibility_number: float
    study: str              # "space", "time" or "reduced"
    setting: str            # e.g. "D/48", "dt0*2", "quasi_static"
    measurement: Measurement
    errors: dict
    reference: str
    speed_up: float = math.nan  # reduced forms: transient wall time / reduced wall time

    def as_row(self) -> dict:
        m = self.measurement
        row = {"scene": self.scene, "C": self.compressibility_number, "study": self.study,
               "setting": self.setting, "cell_size_m": m.cell_size, "time_step_s": m.time_step,
               "pressure_model": m.pressure_model, "n_cells": m.n_cells, "n_steps": m.n_steps,
               "wall_time_s": m.wall_time}
        row.update({f"err_{k}": self.errors.get(k, math.nan) for k in METRICS})
        row["speed_up"] = self.speed_up
        row["reference"] = self.reference
        return row


@dataclass
class OrderRow:
    scene: str
    study: str
    metric: str
    order: float
    n_levels: int


@dataclass
class AccuracyReport:
    rows: list[StudyRow]
    orders: list[OrderRow]
    plan: AccuracyPlan
    defaults: list[dict]     # per scene: estimated error at the default numerics, and its cost

    def order(self, scene: str, study: str, metric: str) -> float:
        for o in self.orders:
            if (o.scene, o.study, o.metric) == (scene, study, metric):
                return o.order
        raise KeyError((scene, study, metric))

    def study_rows(self, scene: str, study: str) -> list[StudyRow]:
        return [r for r in self.rows if r.scene == scene and r.study == study]


# --------------------------------------------------------------------------- quantities
def field_time(scenario: Scenario) -> float:
    """Time of the compared field: t_m for a dense coupled scene, else D / (2 V)."""
    numbers = resolve(scenario).numbers
    if scenario.impactor.motion == "coupled" and math.isfinite(numbers.collision_time):
        return numbers.collision_time
    return 0.5 * numbers.impact_time


def _window(scenario: Scenario, plan: AccuracyPlan) -> SamplingWindow:
    return SamplingWindow(extent=scenario.impactor.diameter, n=plan.window_points)


def _history_times(measurements: list[Measurement]) -> np.ndarray:
    end = 0.95 * min(float(m.time[-1]) for m in measurements)
    return np.linspace(0.0, end, HISTORY_POINTS + 1)[1:]


def _quantities(m: Measurement, history_times: np.ndarray) -> dict:
    return {"max_penetration": m.max_penetration, "max_deceleration": m.max_deceleration,
            "peak_pressure": m.peak_pressure, "pressure_field": m.fields[0],
            "contact_pressure_history": np.interp(history_times, m.time, m.contact_pressure)}


def _norm(values: np.ndarray, weights: np.ndarray | None) -> float:
    if weights is None:
        return float(np.sqrt(np.mean(values ** 2)))
    return float(np.sqrt(np.sum(weights * values ** 2)))


def relative_errors(quantities: dict, reference: dict, window: SamplingWindow) -> dict:
    """Relative error of each metric: |q - q_ref| / |q_ref|, or the relative (weighted) L2 norm."""
    errors = {}
    for key in SCALAR_METRICS:
        ref = reference[key]
        errors[key] = abs(quantities[key] - ref) / abs(ref) if ref != 0 and math.isfinite(ref) else math.nan
    for key, weights in (("pressure_field", window.weights), ("contact_pressure_history", None)):
        ref = reference[key]
        scale = _norm(ref, weights)
        errors[key] = _norm(quantities[key] - ref, weights) / scale if scale > 0 else math.nan
    return errors


def richardson_reference(fine: dict, coarse: dict, ratio: float, order: float) -> dict:
    """q_fine + (q_fine - q_coarse) / (ratio^order - 1), for every metric (arrays point by point).

    The order is the scheme's formal one, 1 in space (the switch from drained to no-flux at the
    contact edge r = a makes the pressure singular there; the kernel normalisation converges at
    order 0.97) and 2 in time (BDF2), not a fitted one: the three-level estimate of an order is
    ill-conditioned when the differences change sign, which the peak values do (they pick up the
    grid-scale ripple of the contact pressure as the contact edge crosses cells).  A finer run was
    not used: it would cost 3-4 times the finest level and still carry a first-order error.
    """
    factor = 1.0 / (ratio ** order - 1.0)
    return {key: fine[key] + (fine[key] - coarse[key]) * factor for key in METRICS}


def observed_orders(steps: list[float], quantities: list[dict], reference: dict,
                    window: SamplingWindow) -> dict:
    """Slope of log|q_k - q_{k+1}| against log(step_k) over the ladder, for every metric.

    The successive differences do not use the reference, so the orders cannot be forced by the
    order :func:`richardson_reference` assumes.
    """
    orders = {}
    log_steps = np.log(np.asarray(steps[:-1], dtype=float))
    for key in METRICS:
        if key in SCALAR_METRICS:
            differences = [abs(a[key] - b[key]) for a, b in zip(quantities[:-1], quantities[1:])]
        else:
            weights = window.weights if key == "pressure_field" else None
            differences = [_norm(a[key] - b[key], weights) for a, b in zip(quantities[:-1], quantities[1:])]
        differences = np.asarray(differences)
        if len(differences) < 2 or not np.all(np.isfinite(differences)) or np.any(differences <= 0):
            orders[key] = math.nan
            continue
        orders[key] = float(np.polyfit(log_steps, np.log(differences), 1)[0])
    return orders


# --------------------------------------------------------------------------- studies
def _ladder(scene: str, C: float, study: str, scenarios: list[tuple[str, Scenario, float]],
            window: SamplingWindow, times: list[float],
            runs: ReportRuns | None = None) -> tuple[list[StudyRow], list[OrderRow]]:
    """Run a ladder (coarse to fine), extrapolate the reference, measure errors and orders."""
    runs = runs or ReportRuns()
    measurements = []
    for setting, scenario, _ in scenarios:
        logger.info("accuracy: %s %s %s", scene, study, setting)
        measurements.append(runs.measure(scenario, f"{scene} {setting}", window, times))
    steps = [step for _, _, step in scenarios]
    history = _history_times(measurements)
    quantities = [_quantities(m, history) for m in measurements]
    ratio = steps[-2] / steps[-1]
    reference = richardson_reference(quantities[-1], quantities[-2], ratio, FORMAL_ORDER[study])
    label = f"Richardson from {scenarios[-2][0]} and {scenarios[-1][0]}, order {FORMAL_ORDER[study]:g}"
    rows = [StudyRow(scene, C, study, setting, m, relative_errors(q, reference, window), label)
            for (setting, _, _), m, q in zip(scenarios, measurements, quantities)]
    orders = observed_orders(steps, quantities, reference, window)
    return rows, [OrderRow(scene, study, key, value, len(steps)) for key, value in orders.items()]


def space_study(base: Scenario, cells: tuple[int, ...], window: SamplingWindow, runs: ReportRuns | None = None):
    D = base.impactor.diameter
    ladder = [(f"D/{n}", base.with_values(numerics={"cell_size": D / n}), D / n) for n in cells]
    C = resolve(base).numbers.compressibility_number
    return _ladder(base.name, C, "space", ladder, window, [field_time(base)], runs)


def time_study(base: Scenario, factors: tuple[float, ...], cells: int, window: SamplingWindow,
               runs: ReportRuns | None = None):
    D = base.impactor.diameter
    coarse = base.with_values(numerics={"cell_size": D / cells})
    dt0 = resolve(coarse).numerics.max_time_step
    ramp0 = base.numerics.ramp_fraction
    ladder = []
    for f in factors:
        ramp = ramp0 * f
        if not 1e-3 <= ramp <= 1.0:
            raise ValueError(f"time factor {f:g} needs numerics.ramp_fraction = {ramp:g}, outside [0.001, 1]")
        scenario = coarse.with_values(numerics={"time_step": dt0 * f, "ramp_fraction": ramp})
        ladder.append((f"dt0*{f:g} (D/{cells})", scenario, dt0 * f))
    C = resolve(base).numbers.compressibility_number
    return _ladder(base.name, C, "time", ladder, window, [field_time(base)], runs)


def reduced_study(base: Scenario, model: str, cells: int, window: SamplingWindow,
                  runs: ReportRuns | None = None) -> list[StudyRow]:
    """A reduced pressure model against the transient one at the same numerics."""
    runs = runs or ReportRuns()
    D = base.impactor.diameter
    C = resolve(base).numbers.compressibility_number
    times = [field_time(base)]
    measured = {}
    for name in ("transient", model):
        scenario = base.with_values(numerics={"cell_size": D / cells, "pressure_model": name})
        logger.info("accuracy: %s reduced %s", base.name, name)
        measured[name] = runs.measure(scenario, f"{base.name} {name}", window, times)
    history = _history_times(list(measured.values()))
    reference = _quantities(measured["transient"], history)
    reduced = _quantities(measured[model], history)
    label = f"transient at D/{cells}"
    speed_up = measured["transient"].wall_time / measured[model].wall_time
    return [StudyRow(base.name, C, "reduced", f"transient (D/{cells})", measured["transient"],
                     relative_errors(reference, reference, window), label, 1.0),
            StudyRow(base.name, C, "reduced", f"{model} (D/{cells})", measured[model],
                     relative_errors(reduced, reference, window), label, speed_up)]


def reduced_scenes(liquid: Scenario, undrained: Scenario) -> list[tuple[Scenario, str]]:
    """The reduced-form comparisons: each scene as given and one a decade further from C = 1.

    The liquid's compressibility times 10 (C x 10) for "quasi_static", the gas
    pressure divided by 10 (C x 10) for "undrained", so the table shows how
    the error of each reduced form scales with C.
    """
    pairs = [(liquid, "quasi_static")]
    if not liquid.fluid.is_gas:
        pairs.append((liquid.with_values(name=f"{liquid.name}_chi_x10",
                                         fluid={"compressibility": 10.0 * liquid.fluid.compressibility}),
                      "quasi_static"))
    pairs.append((undrained, "undrained"))
    if undrained.fluid.is_gas:
        pairs.append((undrained.with_values(name=f"{undrained.name}_P0_div10",
                                            fluid={"ambient_pressure": 0.1 * undrained.fluid.ambient_pressure}),
                      "undrained"))
    return pairs


def _default_estimate(scene: str, space_rows: list[StudyRow], time_rows: list[StudyRow]) -> dict | None:
    """Error at the default numerics (D/96, dt0): space error at D/96 plus time error at dt0."""
    space = [r for r in space_rows if r.setting == f"D/{DEFAULT_CELLS_PER_DIAMETER}"]
    time_ = [r for r in time_rows if r.setting.startswith("dt0*1 ")]
    if not space or not time_:
        return None
    row = {"scene": scene, "C": space[0].compressibility_number, "setting": f"D/{DEFAULT_CELLS_PER_DIAMETER}, dt0",
           "n_cells": space[0].measurement.n_cells, "n_steps": space[0].measurement.n_steps,
           "wall_time_s": space[0].measurement.wall_time}
    for key in METRICS:
        row[f"err_{key}"] = space[0].errors[key] + time_[0].errors[key]
    return row


def planned_runs(liquid: Scenario, undrained: Scenario, plan: AccuracyPlan) -> int:
    """How many runs :func:`accuracy_report` makes (for a progress bar)."""
    return 2 * (len(plan.space_cells) + len(plan.time_factors)) + 2 * len(reduced_scenes(liquid, undrained))


def accuracy_report(liquid: Scenario, gas: Scenario, undrained: Scenario,
                    plan: AccuracyPlan = QUICK_PLAN, runs: ReportRuns | None = None) -> AccuracyReport:
    """Run every study of the report.

    * **space**: ``numerics.cell_size = D/n`` on a ladder of n (each level twice the previous),
      at the default time step;
    * **time**: ``numerics.time_step = f dt0`` (dt0 the scene's default) on a ladder of f, with
      ``numerics.ramp_fraction`` scaled by the same f so that every step of the controller, the
      start-up ramp included, is refined by f (refining only ``time_step`` leaves the ramp's steps,
      a quarter of the elapsed time, unchanged, and the error stalls there);
    * **reduced forms**: ``"quasi_static"`` against ``"transient"`` for the liquid scene and
      ``"undrained"`` against ``"transient"`` for a C >> 1 scene, at the same numerics: their error
      and the wall time they save, each also a decade further from C = 1 (liquid compressibility
      x 10, gas pressure / 10) to show how the error scales.

    Parameters
    ----------
    liquid:
        A C << 1 scene (space and time ladders, and quasi_static against transient).
    gas:
        A scene with C of order 0.1-1 (space and time ladders).
    undrained:
        A C >> 1 scene (undrained against transient).
    plan:
        The resolutions (:data:`QUICK_PLAN` or :data:`FULL_PLAN`).
    runs:
        Where the runs are kept and reused, and who hears of progress
        (:class:`~porefluid.reports.cache.ReportRuns`; default: nothing kept, no progress).
    """
    runs = runs or ReportRuns()
    runs.total = runs.total or planned_runs(liquid, undrained, plan)
    rows, orders, defaults = [], [], []
    for base in (liquid, gas):
        window = _window(base, plan)
        space_rows, space_orders = space_study(base, plan.space_cells, window, runs)
        time_rows, time_orders = time_study(base, plan.time_factors, plan.time_cells, window, runs)
        rows += space_rows + time_rows
        orders += space_orders + time_orders
        estimate = _default_estimate(base.name, space_rows, time_rows)
        if estimate:
            defaults.append(estimate)
    for scene, model in reduced_scenes(liquid, undrained):
        rows += reduced_study(scene, model, plan.reduced_cells, _window(scene, plan), runs)
    return AccuracyReport(rows=rows, orders=orders, plan=plan, defaults=defaults)


# --------------------------------------------------------------------------- output
TABLE_COLUMNS = ["scene", "C", "study", "setting", "n_cells", "n_steps", "wall_time_s",
                 *[f"err_{k}" for k in METRICS], "speed_up"]
CSV_COLUMNS = ["scene", "C", "study", "setting", "cell_size_m", "time_step_s", "pressure_model", "n_cells",
               "n_steps", "wall_time_s", *[f"err_{k}" for k in METRICS], "speed_up", "reference"]
ORDER_COLUMNS = ["scene", "study", *METRICS]
DEFAULT_COLUMNS = ["scene", "C", "setting", "n_cells", "n_steps", "wall_time_s", *[f"err_{k}" for k in METRICS]]


def order_rows(report: AccuracyReport) -> list[dict]:
    table = {}
    for o in report.orders:
        table.setdefault((o.scene, o.study), {"scene": o.scene, "study": o.study})[o.metric] = o.order
    return list(table.values())


def render_text(report: AccuracyReport) -> str:
    """The tables as fixed-width text, for the terminal."""
    parts = ["Relative errors against the reference of each study (space/time: Richardson extrapolation; "
             "reduced: the transient model at the same numerics)",
             text_table(TABLE_COLUMNS, [r.as_row() for r in report.rows]),
             "", "Observed orders (slopes of successive differences)",
             text_table(ORDER_COLUMNS, order_rows(report), digits=2)]
    if report.defaults:
        parts += ["", "Default numerics (D/96, dt0): estimated error = space error at D/96 + time error at dt0",
                  text_table(DEFAULT_COLUMNS, report.defaults)]
    return "\n".join(parts)


def write_outputs(report: AccuracyReport, directory: str | Path) -> dict[str, Path]:
    """accuracy.csv, accuracy_orders.csv, accuracy.md and accuracy.png under ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = {
        "csv": write_csv(directory / "accuracy.csv", CSV_COLUMNS, [r.as_row() for r in report.rows], digits=None),
        "orders_csv": write_csv(directory / "accuracy_orders.csv", ORDER_COLUMNS, order_rows(report), digits=None),
    }
    doc = (__doc__ or "").split("\n\n", 1)[1]
    md = ["# Accuracy report", "", f"Plan: space ladder D/{', D/'.join(str(n) for n in report.plan.space_cells)}; "
          f"time ladder dt0 x {', '.join(f'{f:g}' for f in report.plan.time_factors)} at D/{report.plan.time_cells}; "
          f"reduced forms at D/{report.plan.reduced_cells}.  Wall time = solver construction + time loop.", "",
          "## Errors", "", markdown_table(TABLE_COLUMNS, [r.as_row() for r in report.rows]), "",
          "## Observed orders", "", markdown_table(ORDER_COLUMNS, order_rows(report), digits=2), ""]
    if report.defaults:
        md += ["## At the default numerics (D/96, dt0)", "",
               "Estimated error = space error at D/96 (default step) + time error at dt0 (time ladder grid).", "",
               markdown_table(DEFAULT_COLUMNS, report.defaults), ""]
    md += ["## Method", "", doc.strip(), ""]
    path = directory / "accuracy.md"
    path.write_text("\n".join(md), encoding="utf-8")
    paths["markdown"] = path
    paths["figure"] = plot_work_precision(report, directory / "accuracy.png")
    return paths


def plot_work_precision(report: AccuracyReport, path: str | Path) -> Path:
    """Log-log error against wall time, one panel per metric, one line per scene and study."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    fig, grid = plt.subplots(2, 3, figsize=(13.0, 8.0), constrained_layout=True)
    axes, legend_axis = grid.ravel()[:len(METRICS)], grid.ravel()[-1]
    markers = {"space": "o-", "time": "s--"}
    scenes = sorted({r.scene for r in report.rows})
    colours = {scene: f"C{k}" for k, scene in enumerate(scenes)}
    for ax, key in zip(axes, METRICS):
        for scene in scenes:
            for study, style in markers.items():
                rows = report.study_rows(scene, study)
                x = [r.measurement.wall_time for r in rows]
                y = [r.errors[key] for r in rows]
                if rows:
                    ax.loglog(x, y, style, color=colours[scene], label=f"{scene} {study}")
            for r in report.study_rows(scene, "reduced"):
                if r.speed_up != 1.0 and r.errors[key] > 0:
                    ax.loglog([r.measurement.wall_time], [r.errors[key]], "*", ms=12, color=colours[scene],
                              label=f"{scene} {r.measurement.pressure_model}")
        ax.xaxis.set_minor_formatter(NullFormatter())  # decade labels only: minor ones overlap
        ax.set_title(key.replace("_", " "))
        ax.set_xlabel("wall time (s)")
        ax.grid(True, which="both", alpha=0.3)
    for ax in grid[:, 0]:
        ax.set_ylabel("relative error")
    handles, labels = axes[0].get_legend_handles_labels()
    for ax in axes[1:]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    legend_axis.axis("off")
    legend_axis.legend(handles, labels, loc="center", fontsize=9,
                       title="lines: ladders (coarse to fine); stars: reduced forms")
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def default_scenes(directory: str | Path = "scenarios") -> dict[str, Scenario]:
    """The shipped scenes the report uses: dense_water, glass170_air, powder50_air_vacuum."""
    directory = Path(directory)
    return {"liquid": load_scenario(directory / "dense_water.toml"),
            "gas": load_scenario(directory / "glass170_air.toml"),
            "undrained": load_scenario(directory / "powder50_air_vacuum.toml")}
