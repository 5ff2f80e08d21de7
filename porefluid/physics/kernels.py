"""The shear-rate kernels the sphere carries (model.source_shape); no FiPy here.

The bed is sheared over a region of the size of the contact radius a, at a rate
of order U / a:  gammadot = N (|U| / a) g(r / a, z / a),  a = D f(delta / D),
g a dimensionless shape of peak 1 and N its normalisation
(:mod:`porefluid.numerics.shape_factor`).  Shapes:

* ``"hemisphere"``: g = 1 in the half ball r^2 + z^2 < a^2 (each cell's exact
  covered fraction, so the source moves smoothly with a);
* ``"gaussian"``: g = exp(-(r^2 + z^2) / a^2);
* ``"half_spheroid"``: g = 1 in the oblate half spheroid (r / (lambda a))^2 +
  (z / a)^2 < 1, lambda its lateral over its vertical semi-axis: the
  default preset's failure zone, as deep as Terzaghi's and as wide at the
  surface (:func:`porefluid.physics.presets.terzaghi_failure_reach`).  Its
  exact covered fractions are the half ball's on the grid with r divided by
  lambda: r dr scales by lambda^2 in a cell and in its covered part alike.

A kernel is evaluated on any tensor grid with ``r, z, r_faces, z_faces`` and
``n_cells`` (cells in FiPy order, i along r fastest).
"""

from __future__ import annotations

import numpy as np

from .geometry import ball_volume_fractions

SHAPES = ("gaussian", "half_spheroid", "hemisphere")


def kernel(shape: str, grid, contact_radius: float, depth: float = 0.0, aspect: float = 1.0) -> np.ndarray:
    """The dimensionless shape g at every cell (FiPy order).

    ``contact_radius`` a (m) sets its size (its vertical semi-axis); ``depth``
    (m, >= 0) puts its centre at z = -depth on the axis, and only the half below
    the centre is sheared (above it lies the sphere).  ``aspect`` is the half
    spheroid's lateral over vertical semi-axis (the other shapes are round).
    """
    if shape not in SHAPES:
        raise ValueError(f"unknown source shape {shape!r}; allowed: {', '.join(SHAPES)}")
    n_cells = grid.n_cells
    if contact_radius <= 0.0:
        return np.zeros(n_cells)
    if shape == "gaussian":
        # exp(-x^2) of the 1D factors, then an outer product: the tensor grid
        # makes this n_r + n_z exponentials instead of n_r * n_z.
        gr = np.exp(-(grid.r / contact_radius) ** 2)
        below = grid.z + depth
        gz = np.where(below <= 0.0, np.exp(-(below / contact_radius) ** 2), 0.0)
        return np.outer(gz, gr).ravel()
    return _half_spheroid_fraction(grid, contact_radius, depth, aspect if shape == "half_spheroid" else 1.0)


def _half_spheroid_fraction(grid, a: float, depth: float = 0.0, aspect: float = 1.0) -> np.ndarray:
    """Exact fraction of each cell's volume inside (r / (aspect a))^2 + ((z + depth) / a)^2 < 1, z < -depth.

    Exact (not sampled), so the source moves smoothly with a; sampling it
    would make the contact force jitter.  aspect = 1 is the half ball.
    """
    return ball_volume_fractions(np.asarray(grid.r_faces) / aspect, grid.z_faces, -depth, a, below=-depth).ravel()
