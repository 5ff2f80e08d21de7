"""The axisymmetric grid: uniform under the impact, geometrically stretched outside.

r in [0, R], z in [-H, 0], z = 0 the free surface, z up.  FiPy's
``CylindricalGrid2D`` (x = r, y = z) has cell volumes r dr dz, without the
factor 2 pi: every integral that leaves this package is multiplied by 2 pi.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

# FiPy picks its solver suite at import time.  With petsc4py installed its
# default silently becomes PETSc GMRES+ILU, which fails on the stiff scenes;
# porefluid only uses FiPy to discretise, so pin the plain scipy suite.
os.environ.setdefault("FIPY_SOLVERS", "scipy")
import fipy  # noqa: E402

from ..scenario.spacing import graded_spacing  # noqa: E402  (the rule the feasibility estimate counts by)


@dataclass(frozen=True)
class AxisymmetricGrid:
    """A FiPy cylindrical mesh and the tensor-product geometry porefluid uses.

    ``r_faces``/``z_faces`` are the face coordinates (increasing), ``r``/``z``
    the cell centres; cell (i, j) with i along r and j along z is FiPy cell
    ``j * n_r + i``.
    """

    mesh: fipy.CylindricalGrid2D
    r_faces: np.ndarray
    z_faces: np.ndarray

    @property
    def r(self) -> np.ndarray:
        return 0.5 * (self.r_faces[1:] + self.r_faces[:-1])

    @property
    def z(self) -> np.ndarray:
        return 0.5 * (self.z_faces[1:] + self.z_faces[:-1])

    @property
    def n_r(self) -> int:
        return len(self.r_faces) - 1

    @property
    def n_z(self) -> int:
        return len(self.z_faces) - 1

    @property
    def n_cells(self) -> int:
        return self.n_r * self.n_z

    @property
    def cell_volumes(self) -> np.ndarray:
        """Cell volumes r dr dz (FiPy's, without 2 pi), m^3/rad."""
        return np.asarray(self.mesh.cellVolumes)

    @property
    def top_cells(self) -> np.ndarray:
        """Indices of the cells touching the free surface z = 0, in order of r."""
        return (self.n_z - 1) * self.n_r + np.arange(self.n_r)

    @property
    def top_face_areas(self) -> np.ndarray:
        """Areas r dr of the surface faces (without 2 pi), m^2/rad."""
        return 0.5 * (self.r_faces[1:] ** 2 - self.r_faces[:-1] ** 2)

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Flat arrays (r, z) of all cell centres in FiPy order."""
        rr, zz = np.meshgrid(self.r, self.z)
        return rr.ravel(), zz.ravel()

    def as_image(self, values: np.ndarray) -> np.ndarray:
        """Reshape a cell field to (n_z, n_r), row 0 the deepest."""
        return np.asarray(values).reshape(self.n_z, self.n_r)

    def interpolation_matrix(self, points) -> np.ndarray:
        """Bilinear weights (n_points, n_cells) of cell-centre values at points (r, z).

        Outside the hull of the cell centres the nearest centre line is used
        (the value is held constant to the boundary).
        """
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        weights = np.zeros((len(points), self.n_cells))
        r, z = self.r, self.z
        for k, (rp, zp) in enumerate(points):
            i, wr = _bracket(r, rp)
            j, wz = _bracket(z, zp)
            for di, w_r in ((0, 1.0 - wr), (1, wr)):
                for dj, w_z in ((0, 1.0 - wz), (1, wz)):
                    ii, jj = min(i + di, self.n_r - 1), min(j + dj, self.n_z - 1)
                    weights[k, jj * self.n_r + ii] += w_r * w_z
        return weights


def _bracket(centres: np.ndarray, x: float) -> tuple[int, float]:
    """Index i and weight w so that x ~ (1 - w) c[i] + w c[i + 1], clipped to the ends."""
    if x <= centres[0]:
        return 0, 0.0
    if x >= centres[-1]:
        return len(centres) - 1, 0.0
    i = int(np.searchsorted(centres, x) - 1)
    return i, float((x - centres[i]) / (centres[i + 1] - centres[i]))


def build_grid(radius: float, depth: float, cell_size: float, core_size: float,
               growth_factor: float, path_cell_size: float | None = None,
               path_depth: float | None = None) -> AxisymmetricGrid:
    """A graded cylindrical grid, fine (``cell_size``) in the core r, -z < ``core_size``.

    Below the core the vertical cells grow to ``path_cell_size`` at most (when
    given) down to ``path_depth`` (the bottom when None), so the path of a
    sinking sphere stays resolved as deep as it can go.
    """
    dr = graded_spacing(radius, cell_size, min(core_size, radius), growth_factor)
    dz_from_surface = graded_spacing(depth, cell_size, min(core_size, depth), growth_factor, path_cell_size,
                                     path_depth)
    dz = dz_from_surface[::-1]  # FiPy's y runs upward, from the bottom z = -H to the surface
    mesh = fipy.CylindricalGrid2D(dx=dr, dy=dz, origin=((0.0,), (-depth,)))
    r_faces = np.concatenate([[0.0], np.cumsum(dr)])
    z_faces = -depth + np.concatenate([[0.0], np.cumsum(dz)])
    z_faces[-1] = 0.0
    return AxisymmetricGrid(mesh=mesh, r_faces=r_faces, z_faces=z_faces)
