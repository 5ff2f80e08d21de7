"""Figures from result files (never from a live solver), drawn with Matplotlib's Agg backend.

Every function takes :class:`~porefluid.results.files.StoredResult` objects and
writes a PNG; nothing is shown on screen, so figures can be made headless.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..physics.constants import STANDARD_GRAVITY  # noqa: E402


def _label(result) -> str:
    return str(result.attributes.get("name", result.path.stem))


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Write a figure as PNG (creating its folder, atomically: a full disk leaves no half image) and free it."""
    from .files import atomic_path

    path = Path(path)
    try:
        with atomic_path(path) as temporary:
            fig.savefig(temporary, dpi=dpi, format="png")
    finally:
        plt.close(fig)
    return path


def trajectory_axes(fig, n_rows: int = 1, row: int = 0):
    """Four axes in a row: penetration, velocity, deceleration, contact pressure."""
    return [fig.add_subplot(n_rows, 4, 4 * row + k + 1) for k in range(4)]


def draw_trajectories(axes, results, legend: bool = True) -> None:
    """Penetration (mm), speed (m/s), deceleration (g) and contact pressure (kPa) against t (ms).

    ``legend=False`` leaves the scene legend to the caller (a figure-wide one).
    """
    for k, result in enumerate(results):
        t = result["time"] * 1e3
        label = _label(result)
        # Each result's colour given, not left to the axes' cycles: the same in every panel even
        # when one panel has no curve for it (prescribed motion: no deceleration).
        colour = f"C{k % 10}"
        axes[0].plot(t, result["impactor/penetration"] * 1e3, label=label, color=colour)
        axes[1].plot(t, result["impactor/velocity"], label=label, color=colour)
        if "impactor/acceleration" in result.datasets:
            axes[2].plot(t, -result["impactor/acceleration"] / STANDARD_GRAVITY, label=label, color=colour)
        axes[3].plot(t, result["impactor/contact_pressure"] / 1e3, label=label, color=colour)
    titles = ("penetration (mm)", "speed (m/s)", "deceleration (g)", "contact pore pressure (kPa)")
    for ax, title in zip(axes, titles):
        ax.set_xlabel("time since contact (ms)")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    if not any("impactor/acceleration" in r.datasets for r in results):
        # Prescribed motion: no dynamics was solved; say so rather than leave the panel blank.
        axes[2].text(0.5, 0.5, "prescribed motion:\nno dynamics solved", transform=axes[2].transAxes,
                     ha="center", va="center", fontsize=10, color="0.4")
    if legend:
        axes[0].legend(fontsize=8)


def plot_trajectories(results, path: str | Path) -> Path:
    """One row of trajectory panels for several results, overlaid."""
    fig = plt.figure(figsize=(16, 3.8))
    draw_trajectories(trajectory_axes(fig), results)
    fig.tight_layout()
    return save_figure(fig, path)


def largest_snapshot(result) -> int:
    """Index of the snapshot with the largest |P| anywhere."""
    fields = result["fields/pressure"]
    return int(np.argmax(np.abs(fields).reshape(len(fields), -1).max(axis=1)))


def _sphere_at(result, time: float) -> tuple[float, float]:
    """(diameter, height of the centre) of the sphere at ``time``, m (tip at z = -delta)."""
    diameter = float(result.scenario_resolved["impactor"]["diameter"])
    penetration = float(np.interp(time, result["time"], result["impactor/penetration"]))
    return diameter, diameter / 2.0 - penetration


def _field_window(result, time: float, extent: float | None) -> tuple[float, float, float]:
    """(r_max, z_min, z_max) of a field panel: 2 D around the impact, deeper when the sphere is."""
    diameter, centre = _sphere_at(result, time)
    extent = extent or 2.0 * diameter
    bottom = float(result["mesh/z_faces"][0])
    # Follow a sinking sphere down (with a quarter diameter below its tip), never below the bed.
    z_min = max(min(-extent, centre - 0.75 * diameter), bottom)
    return extent, z_min, max(diameter / 2.0, centre + 0.6 * diameter)


def draw_sphere(ax, result, time: float, z_min: float, colour: str = "k") -> None:
    """The sphere's outline at ``time`` (mm axes); if it is below the panel, an arrow says where."""
    diameter, centre = _sphere_at(result, time)
    theta = np.linspace(-np.pi / 2, np.pi / 2, 100)
    ax.plot(1e3 * diameter / 2 * np.cos(theta), 1e3 * (centre + diameter / 2 * np.sin(theta)), "-", color=colour,
            lw=1)
    tip = centre - diameter / 2.0
    if tip < z_min:
        ax.annotate(f"sphere tip at z = {tip * 1e3:.0f} mm", xy=(0.0, z_min * 1e3), xycoords="data",
                    xytext=(8, 14), textcoords="offset points", fontsize=8,
                    arrowprops={"arrowstyle": "->", "lw": 1})


def draw_field(ax, result, name: str, snapshot: int, extent: float | None = None, title: str = ""):
    """A snapshot field on the real (r, z) grid with the sphere; pressure in kPa, symmetric colours."""
    values = result[f"fields/{name}"][snapshot]
    t_snap = float(result["fields/snapshot_time"][snapshot])
    r, z = result["mesh/r_faces"], result["mesh/z_faces"]
    r_max, z_min, z_max = _field_window(result, t_snap, extent)
    if name == "pressure":
        values = values / 1e3
        limit = float(np.max(np.abs(values))) or 1.0
        mesh = ax.pcolormesh(r * 1e3, z * 1e3, values, cmap="RdBu_r", vmin=-limit, vmax=limit, shading="flat")
    else:
        mesh = ax.pcolormesh(r * 1e3, z * 1e3, values, cmap="viridis", shading="flat")
    # Black shows on the pressure map's white background, white on viridis' dark end.
    draw_sphere(ax, result, t_snap, z_min, "k" if name == "pressure" else "w")
    ax.set_xlim(0, r_max * 1e3)
    ax.set_ylim(z_min * 1e3, z_max * 1e3)
    ax.set_aspect("equal")
    ax.set_xlabel("r (mm)")
    ax.set_ylabel("z (mm)")
    what = "P (kPa)" if name == "pressure" else "packing fraction"
    ax.set_title(title or f"{_label(result)}: {what} at t = {t_snap * 1e3:.2f} ms", fontsize=9)
    return mesh


def draw_pressure_field(ax, result, snapshot: int | None = None, extent: float | None = None):
    """Pressure field (kPa) at a snapshot (default: the one of largest |P|), sphere drawn."""
    snapshot = largest_snapshot(result) if snapshot is None else snapshot
    return draw_field(ax, result, "pressure", snapshot, extent)


def draw_axis_profiles(ax, result) -> None:
    """P (kPa) on the axis (the first cell column) against depth, one line per snapshot, coloured by time."""
    fields, times = result["fields/pressure"], result["fields/snapshot_time"]
    z = result["mesh/z"] * 1e3
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, max(len(times), 1)))
    for k, (field, t) in enumerate(zip(fields, times)):
        ax.plot(field[:, 0] / 1e3, z, color=colours[k], lw=1, label=f"{t * 1e3:.2f} ms" if k in (0, len(times) - 1)
                else None)
    ax.axvline(0.0, color="k", lw=0.6)
    if len(times):
        # The same depth as the field panels: below it the profiles only decay.
        ax.set_ylim(1e3 * _field_window(result, float(times[-1]), None)[1], 0.0)
    ax.set_xlabel("P on the axis (kPa)")
    ax.set_ylabel("z (mm)")
    ax.set_title("pore pressure on the axis, each snapshot", fontsize=10)
    ax.grid(alpha=0.3)
    if len(times):
        ax.legend(fontsize=8, title="snapshot time", title_fontsize=8, loc="lower right")


def _draw_probes_or_contact(ax, result) -> None:
    if "probes/pressure" in result.datasets:
        for k, (r, z) in enumerate(result["probes/position"]):
            ax.plot(result["time"] * 1e3, result["probes/pressure"][:, k] / 1e3,
                    label=f"r = {r * 1e3:.0f} mm, z = {z * 1e3:.0f} mm")
        ax.legend(fontsize=8)
        ax.set_title("probe pore pressure (kPa)", fontsize=10)
    else:
        # No probes: the contact radius, which sets the size of the disturbance.
        ax.plot(result["time"] * 1e3, result["impactor/contact_radius"] * 1e3)
        ax.set_title("contact radius a (mm)", fontsize=10)
    ax.set_xlabel("time since contact (ms)")
    ax.grid(alpha=0.3)


def plot_result(result, path: str | Path) -> Path:
    """The full picture of one run: trajectory panels, probe signals, two fields and the axis profiles.

    Bottom row: probe signals (or the contact radius), the pressure field at
    its largest |P|, the packing fraction at the last snapshot when the
    packing evolves (else the pressure at the last snapshot), and P on the
    axis against depth at every snapshot.
    """
    fig = plt.figure(figsize=(17, 8.2), layout="constrained")
    grid = fig.add_gridspec(2, 4)
    axes = [fig.add_subplot(grid[0, k]) for k in range(4)]
    draw_trajectories(axes, [result])
    _draw_probes_or_contact(fig.add_subplot(grid[1, 0]), result)
    if "fields/pressure" in result.datasets and len(result["fields/snapshot_time"]):
        last = len(result["fields/snapshot_time"]) - 1
        ax = fig.add_subplot(grid[1, 1])
        fig.colorbar(draw_pressure_field(ax, result), ax=ax, shrink=0.85)
        ax = fig.add_subplot(grid[1, 2])
        name = "packing_fraction" if "fields/packing_fraction" in result.datasets else "pressure"
        fig.colorbar(draw_field(ax, result, name, last), ax=ax, shrink=0.85)
        draw_axis_profiles(fig.add_subplot(grid[1, 3]), result)
    else:  # output.snapshots = 0: a trajectory-only run; say so where the fields would be
        ax = fig.add_subplot(grid[1, 1:])
        ax.text(0.5, 0.5, "no pressure field stored\n(output.snapshots = 0)", ha="center", va="center",
                transform=ax.transAxes)
        ax.set_axis_off()
    return save_figure(fig, path, dpi=110)
