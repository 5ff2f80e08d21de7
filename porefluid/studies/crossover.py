"""The Darcy-to-gas crossover through C = tau_d / tau_i (``porefluid crossover``).

The paper switches its pore-pressure estimate at C = 1 between Darcy, P_D = (eta/kappa)|dphi| V D, and
the gas state, P_g = (1/chi)|dphi| / (phi0 (1 - phi0)) (Methods; Fig. 4).  A sweep of one impact over
many decades of C resolves the crossover: :func:`analyse_crossover` finds the plateau of |P|max / P_D
for C -> 0 and of |P|max / P_g for C -> infinity, and where the crossover sits.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

__all__ = ["CrossoverPoint", "CrossoverAnalysis", "crossover_points", "analyse_crossover",
           "gas_state_limit_ratio", "plot_crossover", "write_crossover_csv", "DEFAULT_SWEEP"]

logger = logging.getLogger(__name__)

#: The sweep ``porefluid crossover`` runs when no file is given (relative to the repository root).
DEFAULT_SWEEP = "scenarios/sweeps/crossover.toml"
#: Points on each side whose ratio defines a plateau.
PLATEAU_POINTS = 3
#: Relative departure from a plateau that bounds the crossover band.
BAND_DEPARTURE = 0.10


@dataclass(frozen=True)
class CrossoverPoint:
    """One scene of the sweep (SI units)."""

    label: str
    compressibility_number: float   # C = tau_d / tau_i, L = D
    peak_pressure: float            # |P| max over the field and the run, Pa
    darcy_pressure: float           # (eta/kappa)|dphi| V D, Pa
    gas_state_pressure: float       # (1/chi)|dphi| / (phi0 (1 - phi0)), Pa
    packing_fraction: float
    critical_packing_fraction: float
    paper_estimate: float           # the paper's switched P_f (numbers.predicted_pore_pressure), Pa

    @property
    def darcy_ratio(self) -> float:
        return self.peak_pressure / self.darcy_pressure

    @property
    def gas_state_ratio(self) -> float:
        return self.peak_pressure / self.gas_state_pressure


@dataclass(frozen=True)
class CrossoverAnalysis:
    """Plateaus and the position of the crossover."""

    points: tuple                       # CrossoverPoint, sorted by C
    darcy_constant: float               # k_D: mean ratio to P_D at the PLATEAU_POINTS smallest C
    darcy_spread: float                 # (max - min) / mean of those ratios
    gas_state_constant: float           # k_g: mean ratio to P_g at the PLATEAU_POINTS largest C
    gas_state_spread: float
    gas_state_limit: float              # phi0 |ln(phi_c/phi0)| / |dphi|, the undrained value of k_g
    crossover_number: float             # C_x: where k_D P_D = k_g P_g
    darcy_band_edge: float              # C_D: |P|max = (1 - BAND_DEPARTURE) k_D P_D
    gas_state_band_edge: float          # C_g: |P|max = (1 - BAND_DEPARTURE) k_g P_g

    @property
    def compressibility_numbers(self) -> np.ndarray:
        return np.array([p.compressibility_number for p in self.points])


def gas_state_limit_ratio(packing_fraction: float, critical_packing_fraction: float) -> float:
    """k_g of the undrained limit with the packing relaxed to phi_c: phi0 |ln(phi_c/phi0)| / |dphi|.

    From chi (1 - phi0) P = ln(phi/phi0) (the solver's undrained law, exact for
    its packing update) at phi = phi_c, divided by the paper's gas-state scale.
    """
    dphi = packing_fraction - critical_packing_fraction
    return packing_fraction * abs(math.log(critical_packing_fraction / packing_fraction)) / abs(dphi)


def crossover_points(results) -> list[CrossoverPoint]:
    """Points from stored results (:class:`~porefluid.results.files.StoredResult`), sorted by C."""
    points = []
    for result in results:
        attrs = result.attributes
        resolved = result.scenario_resolved
        points.append(CrossoverPoint(
            label=str(attrs.get("name", result.path.stem)),
            compressibility_number=float(attrs["numbers_compressibility_number"]),
            peak_pressure=abs(float(result.summary["peak_pressure"])),
            darcy_pressure=float(attrs["numbers_darcy_pressure"]),
            gas_state_pressure=float(attrs["numbers_gas_state_pressure"]),
            packing_fraction=float(resolved["grains"]["packing_fraction"]),
            critical_packing_fraction=float(resolved["grains"]["critical_packing_fraction"]),
            paper_estimate=float(attrs["numbers_predicted_pore_pressure"])))
    return sorted(points, key=lambda p: p.compressibility_number)


def _log_crossing(x: np.ndarray, y: np.ndarray, level: float) -> float:
    """First x (log-interpolated) where y crosses ``level``; nan if it never does."""
    for k in range(len(x) - 1):
        y0, y1 = y[k] - level, y[k + 1] - level
        if y0 == 0.0:
            return float(x[k])
        if y0 * y1 < 0.0:
            w = y0 / (y0 - y1)
            return float(math.exp(math.log(x[k]) + w * (math.log(x[k + 1]) - math.log(x[k]))))
    return math.nan


def _plateau(values: Sequence[float]) -> tuple[float, float]:
    values = np.asarray(values, dtype=float)
    mean = float(values.mean())
    return mean, float((values.max() - values.min()) / mean)


def analyse_crossover(points: Sequence[CrossoverPoint], plateau_points: int = PLATEAU_POINTS) -> CrossoverAnalysis:
    """Plateau constants on both sides and where the crossover sits.

    * k_D = lim_{C->0} |P|max / P_D, a number of the source shape and of the packing relaxation;
    * k_g = lim_{C->inf} |P|max / P_g.  With the packing evolving to phi_c and no drainage,
      chi (1 - phi0) P = ln(phi/phi0) exactly, so k_g = phi0 |ln(phi_c/phi0)| / |dphi|
      (1.0295 for phi0 = 0.62, phi_c = 0.585: :func:`gas_state_limit_ratio`);
    * C_x, where the asymptotes k_D P_D and k_g P_g meet: P_g / P_D = 1/(C phi0 (1 - phi0)) for
      L = D, so C_x = (k_g/k_D) / (phi0 (1 - phi0)) for a sweep of the gas pressure;
    * the band from C_D (the peak 10 % below the Darcy plateau) to C_g (10 % below the gas-state one).

    Raises
    ------
    ValueError
        With fewer than 2 * ``plateau_points`` points, or points that do not
        share one packing (phi0, phi_c), since then k_g has no single limit.
    """
    points = sorted(points, key=lambda p: p.compressibility_number)
    if len(points) < 2 * plateau_points:
        raise ValueError(f"a crossover needs at least {2 * plateau_points} scenes, got {len(points)}")
    packings = {(p.packing_fraction, p.critical_packing_fraction) for p in points}
    if len(packings) != 1:
        raise ValueError(f"the scenes must share phi0 and phi_c (got {sorted(packings)})")
    C = np.array([p.compressibility_number for p in points])
    darcy = np.array([p.darcy_ratio for p in points])
    gas = np.array([p.gas_state_ratio for p in points])
    k_d, spread_d = _plateau(darcy[:plateau_points])
    k_g, spread_g = _plateau(gas[-plateau_points:])
    # log(k_D P_D) - log(k_g P_g) grows with C (P_g ~ 1/C); its zero is C_x.
    gap = np.log(k_d * np.array([p.darcy_pressure for p in points])) - \
        np.log(k_g * np.array([p.gas_state_pressure for p in points]))
    phi0, phi_c = packings.pop()
    return CrossoverAnalysis(
        points=tuple(points), darcy_constant=k_d, darcy_spread=spread_d, gas_state_constant=k_g,
        gas_state_spread=spread_g, gas_state_limit=gas_state_limit_ratio(phi0, phi_c),
        crossover_number=_log_crossing(C, gap, 0.0),
        darcy_band_edge=_log_crossing(C, darcy / k_d, 1.0 - BAND_DEPARTURE),
        gas_state_band_edge=_log_crossing(C[::-1], gas[::-1] / k_g, 1.0 - BAND_DEPARTURE))


# --------------------------------------------------------------------------- outputs
CROSSOVER_COLUMNS = ("scene", "C", "peak_pressure_Pa", "darcy_pressure_Pa", "gas_state_pressure_Pa",
                     "paper_estimate_Pa", "peak_over_darcy", "peak_over_gas_state", "peak_over_paper")


def write_crossover_csv(analysis: CrossoverAnalysis, path: str | Path) -> Path:
    """One row per scene; the constants go in ``<stem>_constants.csv`` beside it."""
    from ..results.tables import write_csv

    path = Path(path)
    rows = [dict(zip(CROSSOVER_COLUMNS, (
        p.label, p.compressibility_number, p.peak_pressure, p.darcy_pressure, p.gas_state_pressure,
        p.paper_estimate, p.darcy_ratio, p.gas_state_ratio, p.peak_pressure / p.paper_estimate)))
        for p in analysis.points]
    write_csv(path, CROSSOVER_COLUMNS, rows)
    constants = [dict(zip(("quantity", "value", "meaning"), row)) for row in constant_rows(analysis)]
    write_csv(path.with_name(path.stem + "_constants.csv"), ("quantity", "value", "meaning"), constants)
    return path


def constant_rows(analysis: CrossoverAnalysis) -> list[tuple[str, float, str]]:
    """(name, value, meaning) of the crossover's numbers, for tables."""
    a = analysis
    n = PLATEAU_POINTS
    return [
        ("k_D", a.darcy_constant, f"peak / Darcy estimate, mean of the {n} smallest C"),
        ("k_D_spread", a.darcy_spread, "(max - min) / mean of those ratios"),
        ("k_g", a.gas_state_constant, f"peak / gas-state estimate, mean of the {n} largest C"),
        ("k_g_spread", a.gas_state_spread, "(max - min) / mean of those ratios"),
        ("k_g_undrained", a.gas_state_limit, "phi0 |ln(phi_c/phi0)| / |dphi| (exact undrained limit)"),
        ("C_x", a.crossover_number, "C where k_D P_D = k_g P_g (the asymptotes meet)"),
        ("C_D", a.darcy_band_edge, f"C where the peak is {BAND_DEPARTURE:.0%} below k_D P_D"),
        ("C_g", a.gas_state_band_edge, f"C where the peak is {BAND_DEPARTURE:.0%} below k_g P_g"),
        ("C_min", float(a.compressibility_numbers.min()), "smallest C of the sweep"),
        ("C_max", float(a.compressibility_numbers.max()), "largest C of the sweep"),
    ]


def plot_crossover(analysis: CrossoverAnalysis, path: str | Path, title: str = "") -> Path:
    """Two panels: the two ratios against C, and the peak pressure with the estimates."""
    from ..results.figures import plt, save_figure

    a = analysis
    C = a.compressibility_numbers
    peak = np.array([p.peak_pressure for p in a.points])
    darcy = np.array([p.darcy_pressure for p in a.points])
    gas = np.array([p.gas_state_pressure for p in a.points])
    paper = np.array([p.paper_estimate for p in a.points])

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 6.2))
    ax1.loglog(C, peak / darcy, "o-", color="C0", label=r"$|P|_{max}$ / Darcy $(\eta/\kappa)|\Delta\phi| V D$")
    ax1.loglog(C, peak / gas, "s-", color="C3",
               label=r"$|P|_{max}$ / gas state $|\Delta\phi| / (\chi \phi_0 (1-\phi_0))$")
    ax1.loglog(C, peak / paper, "^:", color="0.4", ms=4, label=r"$|P|_{max}$ / paper's switched estimate")
    ax1.axhline(a.darcy_constant, color="C0", ls="--", lw=0.8)
    ax1.axhline(a.gas_state_constant, color="C3", ls="--", lw=0.8)
    ax1.text(C[0], a.darcy_constant * 1.15, f"$k_D$ = {a.darcy_constant:.3f}", color="C0", fontsize=9)
    ax1.text(C[-1], a.gas_state_constant * 1.15, f"$k_g$ = {a.gas_state_constant:.3f}", color="C3",
             fontsize=9, ha="right")
    for ax in (ax1, ax2):
        if math.isfinite(a.darcy_band_edge) and math.isfinite(a.gas_state_band_edge):
            ax.axvspan(a.darcy_band_edge, a.gas_state_band_edge, color="0.9", zorder=0,
                       label=f"crossover band ({BAND_DEPARTURE:.0%} off both plateaus)")
        if math.isfinite(a.crossover_number):
            ax.axvline(a.crossover_number, color="k", lw=1, label=f"$C_x$ = {a.crossover_number:.3g}")
        ax.axvline(1.0, color="k", ls=":", lw=1, label="C = 1 (the paper's switch)")
        ax.set_xlabel(r"$C = \tau_d / \tau_i$ ($L = D$)")
        ax.grid(alpha=0.3, which="both")
    # Far from its own side each ratio only shows the other estimate's trend: cut there.
    ax1.set_ylim(1e-3, 5.0)
    ax1.set_ylabel("ratio")
    ax1.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    ax1.set_title("peak pore pressure over the two estimates", fontsize=10)

    ax2.loglog(C, peak, "ko-", label=r"simulated $|P|_{max}$")
    ax2.loglog(C, a.darcy_constant * darcy, "--", color="C0", label=r"$k_D \times$ Darcy")
    ax2.loglog(C, a.gas_state_constant * gas, "--", color="C3", label=r"$k_g \times$ gas state")
    ax2.loglog(C, paper, ":", color="0.4", label="paper's estimate (switch at C = 1)")
    ax2.set_ylim(float(peak.min()) / 3, float(paper.max()) * 3)
    ax2.set_ylabel("pore pressure (Pa)")
    ax2.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    ax2.set_title("peak pore pressure and the asymptotes", fontsize=10)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)
