"""porefluid.results.figures: what is drawn is the stored data, in the units the axes say."""

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from porefluid.physics.constants import STANDARD_GRAVITY
from porefluid.results.figures import (
    draw_pressure_field,
    draw_trajectories,
    plot_result,
    plot_trajectories,
    trajectory_axes,
)
from porefluid.results.files import StoredResult


def synthetic_result(name="dense", with_probes=True, coupled=True) -> StoredResult:
    """A stored result made by hand: 3 mm sinking over 3 ms, three snapshots, the middle one largest."""
    time = np.linspace(0.0, 3e-3, 31)
    r_faces, z_faces = np.linspace(0.0, 0.05, 11), np.linspace(-0.05, 0.0, 11)
    shape = np.outer(np.linspace(0.2, 1.0, 10), np.linspace(1.0, 0.1, 10))  # (z, r): largest at the top axis
    datasets = {"time": time, "impactor/penetration": 1e-3 * time / 1e-3, "impactor/velocity": 2.35 - 700 * time,
                "impactor/contact_pressure": -1.9e4 * np.sin(np.pi * time / 3e-3), "mesh/r_faces": r_faces,
                "mesh/z_faces": z_faces, "mesh/r": 0.5 * (r_faces[1:] + r_faces[:-1]),
                "mesh/z": 0.5 * (z_faces[1:] + z_faces[:-1]), "fields/snapshot_time": np.array([0.0, 1.5e-3, 3e-3]),
                "fields/pressure": np.array([0 * shape, -3.1e4 * shape, -1e3 * shape])}
    if coupled:
        datasets["impactor/acceleration"] = -1471.0 * np.sin(np.pi * time / 3e-3)
    if with_probes:
        datasets["probes/position"] = np.array([[0.0, -0.02]])
        datasets["probes/pressure"] = -2.4e3 * np.sin(np.pi * time / 3e-3)[:, None]
    resolved = {"impactor": {"diameter": 0.0252}}
    return StoredResult(path=Path(f"{name}.h5"), attributes={"name": name, "scenario_resolved": json.dumps(resolved)},
                        datasets=datasets)


def test_trajectory_panels_in_millimetres_g_and_kilopascals():
    result = synthetic_result()
    fig = plt.figure()
    axes = trajectory_axes(fig)
    draw_trajectories(axes, [result])
    np.testing.assert_allclose(axes[0].lines[0].get_xdata(), result["time"] * 1e3)
    np.testing.assert_allclose(axes[0].lines[0].get_ydata(), result["impactor/penetration"] * 1e3)
    np.testing.assert_allclose(axes[1].lines[0].get_ydata(), result["impactor/velocity"])
    # Deceleration in g, positive while braking.
    np.testing.assert_allclose(axes[2].lines[0].get_ydata(), 1471.0 / STANDARD_GRAVITY * np.sin(
        np.pi * result["time"] / 3e-3))
    np.testing.assert_allclose(axes[3].lines[0].get_ydata(), result["impactor/contact_pressure"] / 1e3)
    plt.close(fig)


def test_prescribed_motion_has_no_deceleration_curve():
    fig = plt.figure()
    axes = trajectory_axes(fig)
    draw_trajectories(axes, [synthetic_result(coupled=False)])
    assert len(axes[2].lines) == 0 and len(axes[0].lines) == 1
    plt.close(fig)


def test_pressure_field_shows_the_snapshot_of_largest_magnitude():
    result = synthetic_result()
    fig, ax = plt.subplots()
    mesh = draw_pressure_field(ax, result)
    np.testing.assert_allclose(np.asarray(mesh.get_array()).ravel(), (result["fields/pressure"][1] / 1e3).ravel())
    assert "t = 1.50 ms" in ax.get_title()
    # The sphere outline: its lowest point at the penetration of that time (1.5 mm), in mm.
    sphere = ax.lines[0]
    np.testing.assert_allclose(sphere.get_ydata().min(), -1.5, atol=1e-9)
    limits = mesh.get_clim()
    assert limits == (-31.0, 31.0)  # symmetric about zero: the sign of P reads off the colour
    plt.close(fig)


def test_figures_are_written(tmp_path):
    one = plot_result(synthetic_result(), tmp_path / "one.png")
    several = plot_trajectories([synthetic_result("a"), synthetic_result("b", with_probes=False)],
                                tmp_path / "sub" / "two.png")
    assert one.stat().st_size > 20_000 and several.stat().st_size > 10_000
