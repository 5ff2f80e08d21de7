"""The full simulation against the paper's reduced models (dense, C << 1), for ``porefluid scaling``.

With the paper's dynamics (:data:`PAPER_DYNAMICS`: gravity, lithostatic stress and drag off,
A alpha = 30), :func:`collapse_study` measures how far scenes of different D, V, kappa and eta lie
from the main-text ODE and from the refined model in t / t_m units, and :func:`scaling_study` sweeps
dphi and V to fit the exponents of delta_max, t_end and gamma_max against lambda dphi
(:func:`fit_exponents`).  :func:`write_outputs` writes the figure and the tables.

The scenes run through the sweep machinery (:func:`simulate_many`,
:func:`porefluid.studies.sweep.run_sweep`): in parallel, each result written to
``output/scaling/runs/`` under a content-hashed name and reused the next time it verifies, so the
study resumes after a Ctrl-C and redraws its figure in seconds.
"""

from __future__ import annotations

import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..physics.reduced import solve_main_text_model, solve_refined_model_dimensionless
from ..results.tables import write_csv
from ..scenario.schema import Scenario, as_identifier

logger = logging.getLogger(__name__)

#: The paper's dynamics: Newton's law with the pore-pressure force only.
PAPER_DYNAMICS = {"preset": "paper"}

#: Collapse scenes: (label, impactor diameter m, speed m/s, permeability m^2, viscosity Pa s, dphi).
COLLAPSE_SCENES = (
    ("paper dense case", 0.0252, 2.35, 3.0e-11, 1.0e-3, 0.019),
    ("small sphere, slow", 0.0165, 1.0, 3.0e-11, 1.0e-3, 0.030),
    ("500 um in UCON", 0.0252, 2.5, 1.8e-10, 10.5e-3, 0.016),
    ("fine grains, viscous", 0.0252, 1.0, 1.0e-11, 1.0e-2, 0.010),
)

#: Scaling sweep: packing excesses and speeds (paper's Fig. 3 and Fig. S2 range).
SWEEP_PACKING_EXCESS = (0.002, 0.005, 0.01, 0.02, 0.03)
SWEEP_SPEEDS = (1.0, 2.5, 5.3)

#: Columns of collapse.csv and sweep.csv.
COLLAPSE_COLUMNS = ("scene", "lambda_dphi", "C", "delta_max_over_D", "delta_max_over_Vtm", "t_end_over_tm",
                    "gamma_max_tm_over_V", "deviation_main_text", "deviation_refined")
SWEEP_COLUMNS = ("scene", "lambda_dphi", "delta_max_over_D", "delta_max_over_Vtm", "t_end_over_tm",
                 "gamma_max_tm_over_V")

#: Exponent fits use the scenes with delta_max / D below this (small penetration).
SMALL_PENETRATION_LIMIT = 0.12


@dataclass(frozen=True)
class ScalingPoint:
    """One simulated dense scene in the paper's scaled units."""

    label: str
    lambda_dphi: float
    collision_time: float
    relative_penetration: float      # delta_max / D
    max_penetration: float           # delta_max / (V t_m)
    stop_time: float                 # t_end / t_m
    max_deceleration: float          # gamma_max t_m / V
    compressibility_number: float
    scaled_time: np.ndarray          # t / t_m
    scaled_penetration: np.ndarray   # delta / (V t_m)


def scene(base: Scenario, diameter, speed, permeability, viscosity, packing_excess, label="",
          numerics=None) -> Scenario:
    """A dense scene of the base scenario with the paper's dynamics."""
    phi_c = base.grains.critical_packing_fraction
    return base.with_values(
        name=as_identifier(label) if label else base.name,  # the label has spaces; a name may not
        impactor={"diameter": diameter, "speed": speed, "motion": "coupled"},
        grains={"permeability": permeability, "packing_fraction": phi_c + packing_excess},
        fluid={"viscosity": viscosity},
        model=dict(PAPER_DYNAMICS),
        numerics=dict(numerics or {}),
        output={"snapshots": 0, "probes": [], "end_time": None},
    )


def point_of(stored, scenario: Scenario, label: str = "") -> ScalingPoint:
    """A stored run (:class:`~porefluid.results.files.StoredResult`) in t_m units."""
    attrs = stored.attributes
    V, D = scenario.impactor.speed, scenario.impactor.diameter
    t_m = float(attrs["numbers_collision_time"])
    s = stored.summary
    return ScalingPoint(
        label=label or scenario.name, lambda_dphi=float(attrs["numbers_lambda_dphi"]), collision_time=t_m,
        relative_penetration=s["max_penetration"] / D,
        max_penetration=s["max_penetration"] / (V * t_m), stop_time=s["stop_time"] / t_m,
        max_deceleration=s["max_deceleration"] * t_m / V,
        compressibility_number=float(attrs["numbers_compressibility_number"]),
        scaled_time=stored["time"] / t_m,
        scaled_penetration=stored["impactor/penetration"] / (V * t_m))


def study_sweep(jobs, output_dir: str | Path, name: str = "scaling"):
    """The (scenario, label) jobs as a sweep whose results live in ``output_dir``."""
    from .sweep import sweep_of_scenes

    return sweep_of_scenes(list(jobs), output_dir, name)


def points_of(sweep) -> list[ScalingPoint]:
    """The sweep's stored results as points, in scene order.

    Raises
    ------
    SimulationError
        Naming the scenes without a complete result (failed or not run).
    """
    from ..numerics import SimulationError
    from ..results.files import read_complete_result

    stored = [read_complete_result(scene.result_path) for scene in sweep.scenes]
    missing = [scene.label for scene, result in zip(sweep.scenes, stored) if result is None]
    if missing:
        raise SimulationError(f"scaling: no complete result for {', '.join(missing)} (see {sweep.summary_path})")
    return [point_of(result, scene.scenario, scene.label) for result, scene in zip(stored, sweep.scenes)]


def simulate_many(scenarios_and_labels, workers: int | None = None, output_dir: str | Path | None = None,
                  **run_options) -> list[ScalingPoint]:
    """Run scenes through a sweep (complete results in ``output_dir`` reused), points in input order.

    ``output_dir`` None: a temporary folder, nothing kept.  ``run_options`` go
    to :func:`porefluid.studies.sweep.run_sweep` (``force``, ``report``,
    ``progress``, ``executor``).
    """
    from .sweep import run_sweep

    jobs = list(scenarios_and_labels)
    with tempfile.TemporaryDirectory(prefix="porefluid-scaling-") as scratch:
        sweep = study_sweep(jobs, output_dir if output_dir is not None else scratch)
        run_sweep(sweep, max_workers=workers, **run_options)
        return points_of(sweep)


def trajectory_deviation(point: ScalingPoint, reference) -> float:
    """Largest |delta_sim - delta_ref| / delta~_max(ref) over 0 <= t/t_m <= the simulated end."""
    t_end = point.scaled_time[-1]
    inside = reference.time <= t_end
    simulated = np.interp(reference.time[inside], point.scaled_time, point.scaled_penetration)
    return float(np.max(np.abs(simulated - reference.penetration[inside])) / reference.max_penetration)


def collapse_jobs(base: Scenario, numerics=None) -> list[tuple[Scenario, str]]:
    """Study 1's scenes: (scenario, label) for each of :data:`COLLAPSE_SCENES`."""
    return [(scene(base, D, V, k, eta, dphi, label, numerics), label) for label, D, V, k, eta, dphi in COLLAPSE_SCENES]


def collapse_rows(points) -> list[dict]:
    """Each collapse point's deviation from the main-text ODE and from the refined model.

    The main-text ODE assumes a^2 = D delta; the solver uses the full a = D f(delta/D), so its
    distance to the main-text curve grows with delta_max / D, while its distance to the refined
    model (contact function cubed, A = A0, at the scene's lambda dphi) measures the field solver
    alone: the discretisation and the O(C) compressibility.
    """
    main = solve_main_text_model(end_time=4.0, n_points=4001)
    rows = []
    for point in points:
        refined = solve_refined_model_dimensionless(point.lambda_dphi, end_time=4.0, n_points=4001)
        rows.append({"point": point,
                     "deviation_main_text": trajectory_deviation(point, main),
                     "deviation_refined": trajectory_deviation(point, refined),
                     "refined": refined})
    return rows


def collapse_study(base: Scenario, numerics=None, workers=None, output_dir=None, **run_options) -> list[dict]:
    """Study 1: each scene's deviation from the main-text ODE and from the refined model."""
    return collapse_rows(simulate_many(collapse_jobs(base, numerics), workers, output_dir, **run_options))


def paper_axes(points) -> dict[str, np.ndarray]:
    """The paper's Fig. 3(b) quantities: delta_max / D, V t_end / D and gamma_max D / V^2.

    With (V t_m / D) = (lambda dphi)^(-2/5) they follow from the scaled ones;
    the reduced model predicts 1.4427, 2.8561 and 0.60126 times
    (lambda dphi)^(-2/5), (lambda dphi)^(-2/5) and (lambda dphi)^(+2/5).
    """
    lam = np.array([p.lambda_dphi for p in points])
    return {
        "max_penetration": np.array([p.relative_penetration for p in points]),
        "stop_time": np.array([p.stop_time for p in points]) * lam ** -0.4,
        "max_deceleration": np.array([p.max_deceleration for p in points]) * lam ** 0.4,
    }


def fit_exponents(points, limit: float | None = SMALL_PENETRATION_LIMIT) -> dict:
    """Slopes of the paper's axes against lambda dphi (np.polyfit on logs).

    Only scenes with delta_max / D below ``limit`` enter (``None``: all).
    """
    chosen = [p for p in points if limit is None or p.relative_penetration < limit]
    if len(chosen) < 3:
        raise ValueError(f"only {len(chosen)} scenes with delta_max/D < {limit}: need 3 for a fit")
    x = np.log([p.lambda_dphi for p in chosen])
    fits = {key: float(np.polyfit(x, np.log(values), 1)[0]) for key, values in paper_axes(chosen).items()}
    fits["n_scenes"] = len(chosen)
    return fits


def scaling_jobs(base: Scenario, numerics=None, packing_excesses=SWEEP_PACKING_EXCESS,
                 speeds=SWEEP_SPEEDS) -> list[tuple[Scenario, str]]:
    """Study 2's scenes: the dphi x V sweep on the base medium (the paper's Fig. 3 and Fig. S2 range)."""
    D = base.impactor.diameter
    kappa = base.grains.permeability
    eta = base.fluid.viscosity
    return [(scene(base, D, V, kappa, eta, dphi, f"dphi={dphi:g} V={V:g}", numerics), f"dphi={dphi:g} V={V:g}")
            for dphi in packing_excesses for V in speeds]


def scaling_study(base: Scenario, numerics=None, workers=None,
                  packing_excesses=SWEEP_PACKING_EXCESS, speeds=SWEEP_SPEEDS, output_dir=None,
                  **run_options) -> list[ScalingPoint]:
    """Study 2: the dphi x V sweep on the base medium (the paper's Fig. 3 and Fig. S2 range).

    The exponents are fitted over the scenes where the small-penetration assumption holds
    (delta_max / D below :data:`SMALL_PENETRATION_LIMIT`) and over all of them, to show where it
    stops holding.
    """
    return simulate_many(scaling_jobs(base, numerics, packing_excesses, speeds), workers, output_dir,
                         **run_options)


def write_outputs(collapse_rows, sweep_points, folder: Path) -> dict:
    """Figures and CSV tables under ``folder``; returns the fitted exponents."""
    from ..results.figures import plt, save_figure

    folder.mkdir(parents=True, exist_ok=True)
    main = solve_main_text_model(end_time=4.0, n_points=4001)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    ax = axes[0]
    ax.plot(main.time, main.penetration, "k--", lw=2, label="main-text ODE")
    for row in collapse_rows:
        p = row["point"]
        line, = ax.plot(p.scaled_time, p.scaled_penetration,
                        label=f"{p.label} (λΔφ = {p.lambda_dphi:.0f}, δmax/D = {p.relative_penetration:.3f})")
        ax.plot(row["refined"].time, row["refined"].penetration, ":", color=line.get_color())
    ax.set_xlim(0, 4)
    ax.set_xlabel("t / t_m")
    ax.set_ylabel("δ / (V t_m)")
    ax.set_title("simulation (solid), refined model (dotted), main-text ODE (dashed)", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)

    ax = axes[1]
    lam = np.array([p.lambda_dphi for p in sweep_points])
    small = np.array([p.relative_penetration < SMALL_PENETRATION_LIMIT for p in sweep_points])
    axes_values = paper_axes(sweep_points)
    quantities = {"δmax/D": axes_values["max_penetration"], "V t_end/D": axes_values["stop_time"],
                  "γmax D/V²": axes_values["max_deceleration"]}
    for (name, values), marker in zip(quantities.items(), "osd"):
        ax.loglog(lam[small], values[small], marker, label=name + " (δmax/D < %.2f)" % SMALL_PENETRATION_LIMIT)
        ax.loglog(lam[~small], values[~small], marker, mfc="none", color=ax.lines[-1].get_color())
    x = np.geomspace(lam.min(), lam.max(), 50)
    for constant, exponent in ((1.4427, -0.4), (2.8561, -0.4), (0.60126, 0.4)):
        ax.loglog(x, constant * x ** exponent, "k--", lw=1)
    ax.set_xlabel("λ Δφ")
    ax.set_ylabel("δmax/D,  V t_end/D,  γmax D/V²")
    ax.set_title("scaling laws (dashed: reduced model); open: large penetration", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    save_figure(fig, folder / "scaling.png")

    write_csv(folder / "collapse.csv", COLLAPSE_COLUMNS, [{
        "scene": row["point"].label, "lambda_dphi": row["point"].lambda_dphi,
        "C": row["point"].compressibility_number, "delta_max_over_D": row["point"].relative_penetration,
        "delta_max_over_Vtm": row["point"].max_penetration, "t_end_over_tm": row["point"].stop_time,
        "gamma_max_tm_over_V": row["point"].max_deceleration, "deviation_main_text": row["deviation_main_text"],
        "deviation_refined": row["deviation_refined"]} for row in collapse_rows], digits=5)
    write_csv(folder / "sweep.csv", SWEEP_COLUMNS, [{
        "scene": p.label, "lambda_dphi": p.lambda_dphi, "delta_max_over_D": p.relative_penetration,
        "delta_max_over_Vtm": p.max_penetration, "t_end_over_tm": p.stop_time,
        "gamma_max_tm_over_V": p.max_deceleration} for p in sweep_points], digits=5)
    return {"small_penetration": fit_exponents(sweep_points), "all": fit_exponents(sweep_points, None)}
