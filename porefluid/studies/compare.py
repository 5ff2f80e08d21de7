"""Side-by-side comparisons of scenes (``porefluid compare``): one table and one figure from result files.

:func:`comparison_rows` gives one row per result (C, the predicted regime, P_f / P_grav, penetration,
deceleration, stop time, peak pore pressure and the simulated motion of
:func:`porefluid.studies.phase_diagram.classify_motion`, SI units), :func:`format_table` its text,
:func:`plot_comparison` the overlaid trajectories, contact pressures, probe signals and one field
snapshot per scene.  The command (:mod:`porefluid.cli.compare`) runs or reads the scenes and prints.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Sequence

from ..physics.constants import STANDARD_GRAVITY
from ..results.tables import write_csv

__all__ = ["comparison_rows", "plot_comparison", "write_comparison_csv", "COLUMNS"]

logger = logging.getLogger(__name__)

#: Table columns: (key, header in the CSV, header on the terminal, SI -> terminal scale, format).
COLUMNS = (
    ("scene", "scene", "scene", None, "s"),
    ("C", "C", "C", 1.0, ".3g"),
    ("regime", "predicted_regime", "regime", None, "s"),
    ("pressure_ratio", "P_f_over_P_grav", "P_f/P_grav", 1.0, ".3g"),
    ("max_penetration", "max_penetration_m", "max pen. (mm)", 1e3, ".3g"),
    ("max_deceleration", "max_deceleration_m_s2", "max decel. (g)", 1.0 / STANDARD_GRAVITY, ".3g"),
    ("stop_time", "stop_time_s", "stop (ms)", 1e3, ".3g"),
    ("peak_pressure", "peak_pressure_Pa", "peak P (Pa)", 1.0, ".4g"),
    ("motion", "simulated_motion", "simulated motion", None, "s"),
)


def comparison_rows(results) -> list[dict]:
    """The table's rows from stored results (SI units; nan where a quantity does not apply)."""
    from .phase_diagram import simulated_behaviour

    rows = []
    for result in results:
        attrs, summary = result.attributes, result.summary
        rows.append({
            "scene": str(attrs.get("name", result.path.stem)),
            "file": str(result.path),
            "C": float(attrs["numbers_compressibility_number"]),
            "regime": str(attrs["numbers_regime"]),
            "pressure_ratio": float(attrs["numbers_pressure_ratio"]),
            "max_penetration": summary.get("max_penetration", math.nan),
            "max_deceleration": summary.get("max_deceleration", math.nan),
            "stop_time": summary.get("stop_time", math.nan),
            "peak_pressure": summary.get("peak_pressure", math.nan),
            "motion": simulated_behaviour(result).motion,
        })
    return rows


def _cell(value, scale, fmt) -> str:
    if scale is None:
        return str(value)
    if value is None or not math.isfinite(value):
        return "n/a"
    return format(value * scale, fmt)


def format_table(rows: Sequence[dict]) -> list[str]:
    """The table as aligned text lines (terminal units)."""
    header = [h for _, _, h, _, _ in COLUMNS]
    body = [[_cell(row[k], scale, fmt) for k, _, _, scale, fmt in COLUMNS] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in body)) if body else len(h) for i, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) if i in (0, 2, 8) else h.rjust(w) for i, (h, w) in enumerate(zip(header, widths)))]
    for r in body:
        lines.append("  ".join(c.ljust(w) if i in (0, 2, 8) else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))))
    return lines


def write_comparison_csv(rows: Sequence[dict], path: str | Path) -> Path:
    """The table in SI units (``nan`` where a quantity does not apply), written atomically."""
    renamed = [{csv_name: row[key] for key, csv_name, _, _, _ in COLUMNS} | {"file": row["file"]} for row in rows]
    return write_csv(path, [csv_name for _, csv_name, _, _, _ in COLUMNS] + ["file"], renamed)


def _draw_probes(ax, results) -> list:
    """Probe signals: a scene's colour, a probe's line style; returns one legend handle per probe depth."""
    from matplotlib.lines import Line2D

    styles = ("-", "--", ":", "-.")
    positions = []
    for index, result in enumerate(results):
        if "probes/pressure" not in result.datasets:
            continue
        colour = f"C{index % 10}"
        for k, (r, z) in enumerate(result["probes/position"]):
            ax.plot(result["time"] * 1e3, result["probes/pressure"][:, k] / 1e3, color=colour,
                    ls=styles[k % len(styles)], lw=1)
            if (k, r, z) not in positions:
                positions.append((k, r, z))
    ax.set_title("probe pore pressure (kPa)", fontsize=10)
    ax.set_xlabel("time since contact (ms)")
    ax.grid(alpha=0.3)
    return [Line2D([], [], color="0.3", ls=styles[k % len(styles)], lw=1,
                   label=f"probe r = {r * 1e3:.0f} mm, z = {z * 1e3:.0f} mm") for k, r, z in positions]


def _wrapped(text: str, width: int) -> str:
    """Lines of at most ``width`` characters, broken after underscores or ", " (never inside "t = 1.2 ms")."""
    import re

    lines, line = [], ""
    for token in re.split(r"(?<=_)|(?<=, )", text):
        if line and len(line) + len(token) > width:
            lines.append(line.rstrip())
            line = ""
        line += token
    return "\n".join(lines + [line.rstrip()])


def plot_comparison(results, path: str | Path, title: str = "") -> Path:
    """One figure: trajectory, contact-pressure and probe panels overlaid; a field per scene.

    The legends sit below the top row, outside the data: scenes by colour,
    probes by line style.
    """
    from ..results.figures import (
        draw_pressure_field,
        draw_trajectories,
        plt,
        save_figure,
    )

    n = len(results)
    fig = plt.figure(figsize=(max(17.0, 4.2 * n), 9.4), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=(1.1, 1.2))
    axes = top.subplots(1, 5)
    draw_trajectories(axes[:4], results, legend=False)
    probe_handles = _draw_probes(axes[4], results)
    scene_handles = [plt.Line2D([], [], color=f"C{k % 10}", lw=2,
                                label=str(r.attributes.get("name", r.path.stem))) for k, r in enumerate(results)]
    top.legend(handles=scene_handles + probe_handles, loc="outside lower center", fontsize=8,
               ncol=min(len(scene_handles) + len(probe_handles), 4), frameon=False)
    fields = bottom.subplots(1, n, squeeze=False)[0]
    for k, (ax, result) in enumerate(zip(fields, results)):
        mesh = draw_pressure_field(ax, result)
        # A short title in the scene's trajectory colour (draw_pressure_field's is long), wrapped to the panel.
        t_ms = ax.get_title().rsplit("t = ", 1)[-1]
        name = str(result.attributes.get("name", result.path.stem))
        ax.set_title(_wrapped(f"{name}, t = {t_ms}", 36), fontsize=9, color=f"C{k % 10}")
        bottom.colorbar(mesh, ax=ax, shrink=0.8, label="P (kPa)")
    if title:
        fig.suptitle(title, fontsize=11)
    return save_figure(fig, path, dpi=110)
