"""The discrete problem of one scene: grid, operator, sheared zone, contact law and bounds."""

from __future__ import annotations

import math
import time

import numpy as np

from ..physics.constants import STANDARD_GRAVITY
from ..physics.contact import ContactLaw, contact_radius
from ..physics.geometry import ball_volume_fractions
from ..physics.kernels import kernel
from ..scenario.resolve import Scene
from .body import SNAP, BodyCover, disc_cover, sphere_cover
from .cut_operator import CutOperator
from .grid import AxisymmetricGrid, build_grid
from .operator import DarcyOperator
from .shape_factor import reference_shape_factor


class DiscreteProblem:
    """Everything a step needs that does not change during a run (SI units).

    Built once from a :class:`~porefluid.scenario.resolve.Scene`: the graded
    grid, the operator (FiPy-assembled once), the sheared zone and its
    normalisation N, the contact law, the sphere's weight and the lowest excess
    pressure each cell's fluid sustains.

    The operator is the paper's disc with its exact Woodbury update
    (:class:`~porefluid.numerics.operator.DarcyOperator`) when the flat punch
    runs with a pressure-independent source; otherwise the operator with the
    sphere's cover cut out (:class:`~porefluid.numerics.cut_operator.CutOperator`),
    which can also carry the dilatancy closure's diagonal.
    """

    def __init__(self, scene: Scene):
        self.scene = scene
        sc, medium, num, model = scene.scenario, scene.medium, scene.numerics, scene.model
        dom = sc.domain
        self.model = model
        self.grid: AxisymmetricGrid = build_grid(dom.radius, dom.depth, num.cell_size, num.core_size,
                                                 num.growth_factor, num.path_cell_size, num.path_depth)
        self.moving_sphere = model.moving_sphere
        #: The packing evolves towards a phi_eq that depends on the pore pressure.
        self.pressure_dependent_source = model.packing_evolution and model.dilatancy_law == "viscous_number"
        if self.moving_sphere or self.pressure_dependent_source:
            self.cut = CutOperator(self.grid, medium.mobility, medium.storage_coefficient, dom.far_field,
                                   lambda penetration: self.geometry(penetration).cover,
                                   num.sphere_lattice * num.cell_size, num.linear_solver)
            self.disc = None
        else:
            self.disc = DarcyOperator(self.grid, medium.mobility, medium.storage_coefficient, dom.far_field,
                                      num.linear_solver)
            self.cut = None
        self.shape = model.source_shape
        self.extent = model.shear_zone_extent
        #: The zone's lateral over vertical semi-axis (1: round).
        self.aspect = model.shear_zone_aspect
        self.shape_factor = reference_shape_factor(self.shape, self.extent, self.aspect)
        self.contact_law = ContactLaw(
            bearing_factor=medium.bearing_factor,
            lithostatic_gradient=medium.lithostatic_gradient if model.lithostatic_stress else 0.0,
            drag_coefficient=model.drag_coefficient if model.drag else 0.0,
            liquid_drag_coefficient=model.liquid_drag_coefficient,
            mixture_density=medium.mixture_density,
            pore_pressure_force=model.pore_pressure_force,
            fluid_density=medium.fluid_density if model.buoyancy else 0.0)
        self.gravity = STANDARD_GRAVITY if model.gravity else 0.0
        _, z_cells = self.grid.cell_centres()
        self.cell_depth = -z_cells
        # An array for gases too (their bound does not depend on depth).
        self.minimum_pressure = np.broadcast_to(medium.minimum_excess_pressure(self.cell_depth),
                                                z_cells.shape).copy()
        #: The grains' geostatic effective stress phi0 Delta_rho g depth, Pa (the closure's sigma' at P = 0).
        self.geostatic_stress = medium.lithostatic_gradient * self.cell_depth
        #: rho_p d^2: times gammadot^2, the grains' collisional stress (Pa).
        self.collisional_density = medium.grain_density * sc.grains.diameter ** 2
        self.log_initial_packing = math.log(medium.packing_fraction)
        self.bottom_depth = dom.depth
        self._geometries: dict[int, Geometry] = {}
        self._geometry_resolution = 1e-6 * num.cell_size
        #: Where a step's time goes besides the solves and factorisations (the operator's counters), s:
        #: the sphere's cover and zone (:meth:`geometry`), and the dilatancy closure (``Source``).
        self.geometry_time = 0.0
        self.closure_time = 0.0

    @property
    def operator(self):
        """The operator in use (for its counters: factorisations, solves, times)."""
        return self.cut if self.cut is not None else self.disc

    def geometry(self, penetration: float) -> "Geometry":
        """The sphere's cover and sheared zone at a penetration (the last few are cached).

        Penetrations are taken on a grid of 1e-6 core cells: the trial speeds of
        one step move the sphere by less, and the geometry by a relative 1e-6.
        """
        key = self._geometry_key(penetration)
        cached = self._geometries.get(key)
        if cached is None:
            start = time.perf_counter()
            cached = self._geometry(key * self._geometry_resolution)
            self.geometry_time += time.perf_counter() - start
            self._geometries[key] = cached
            while len(self._geometries) > 6:
                self._geometries.pop(next(iter(self._geometries)))
        return cached

    def _geometry_key(self, penetration: float) -> int:
        """The penetration's index on the grid of 1e-6 core cells :meth:`geometry` computes at."""
        return round(penetration / self._geometry_resolution)

    def contact_radius_at(self, penetration: float) -> float:
        """The contact radius :meth:`geometry` would give (at its penetration grid), without its cover and zone."""
        return float(contact_radius(self._geometry_key(penetration) * self._geometry_resolution, self.scene.diameter))

    def _geometry(self, penetration: float) -> "Geometry":
        diameter = self.scene.diameter
        radius = 0.5 * diameter
        a = float(contact_radius(penetration, diameter))
        depth = max(penetration - radius, 0.0) if self.model.source_follows_sphere else 0.0
        zone_radius = self.extent * a
        # Only a block of cells near the sphere is touched: r below the larger of
        # R and the zone's radius, z from the deeper of the tip and the zone's
        # bottom up to the surface (one cell of margin each way).
        r_faces, z_faces = self.grid.r_faces, self.grid.z_faces
        # The Gaussian has no edge: its block reaches 5 of its radii (exp(-25) = 1e-11 is left out).
        kernel_reach = zone_radius * (5.0 if self.shape == "gaussian" else 1.0)
        lateral_reach = kernel_reach * self.aspect
        reach = max(radius, lateral_reach) if self.moving_sphere else lateral_reach
        i1 = min(int(np.searchsorted(r_faces, reach, side="right")) + 1, self.grid.n_r)
        bottom = -max(penetration, depth + kernel_reach)
        j0 = max(int(np.searchsorted(z_faces, bottom, side="left")) - 2, 0)
        block_r, block_z = r_faces[:i1 + 1], z_faces[j0:]
        # The sphere itself reaches r = R and z = -delta only: its cover is computed on that smaller block (the
        # zone's is up to 6 times wider and, at first contact, tens of times deeper), exactly zero beyond.
        i_sphere = min(int(np.searchsorted(r_faces, radius, side="right")) + 1, i1) if self.moving_sphere else i1
        j_sphere = max(int(np.searchsorted(z_faces, -penetration, side="left")) - 2, j0) if self.moving_sphere else j0
        sphere_z = z_faces[j_sphere:]
        cover_function = sphere_cover if self.moving_sphere else disc_cover
        block = cover_function(r_faces[:i_sphere + 1], sphere_z, diameter, penetration)
        cover = _embed_cover(block, self.grid.n_z, self.grid.n_r, j_sphere, i_sphere)
        zone = np.zeros((self.grid.n_z, self.grid.n_r))
        if a > 0.0:
            block_grid = _FaceGrid(block_r, block_z)
            part = kernel(self.shape, block_grid, zone_radius, depth, self.aspect).reshape(len(block_z) - 1, i1)
            if self.moving_sphere:
                # The sphere below the contact plane is not sheared bed.  It lies inside a compact zone at
                # least a wide and deep, so its exact fraction is subtracted.
                sphere_part = part[j_sphere - j0:, :i_sphere]
                if self.shape != "gaussian":
                    inside = ball_volume_fractions(r_faces[:i_sphere + 1], sphere_z, radius - penetration, radius,
                                                   below=-depth)
                    np.maximum(sphere_part - inside, 0.0, out=sphere_part)
                else:
                    sphere_part *= 1.0 - block.cells
            zone[j0:, :i1] = np.where(part < SNAP, 0.0, part)
        return Geometry(penetration=penetration, contact_radius=a, cover=cover, zone=zone.ravel(),
                        cover_first_row=j_sphere, zone_first_row=j0)


class Geometry:
    """The sphere at one penetration: its cover of the grid and the sheared zone's volume fraction per cell.

    The cover is zero below row ``cover_first_row`` and the zone below ``zone_first_row`` (the blocks
    :meth:`DiscreteProblem.geometry` computes them on reach down no further), so their nonzero cells are found
    in the rows above (:meth:`nonzero_cells`), not over the whole grid.
    """

    __slots__ = ("penetration", "contact_radius", "cover", "zone", "derived", "cover_first_row", "zone_first_row")

    def __init__(self, penetration: float, contact_radius: float, cover: BodyCover, zone: np.ndarray,
                 cover_first_row: int = 0, zone_first_row: int = 0):
        self.penetration = penetration
        self.contact_radius = contact_radius
        self.cover = cover
        self.zone = zone
        #: The first row (from the bottom) of the rows outside which the cover and the zone are zero.
        self.cover_first_row, self.zone_first_row = cover_first_row, zone_first_row
        #: What the step computes from this geometry at every trial state (index sets, masks), kept with it.
        self.derived: dict = {}

    @staticmethod
    def nonzero_cells(values: np.ndarray, first_row: int) -> np.ndarray:
        """np.flatnonzero of a per-cell (n_z, n_r) array that is zero below ``first_row``.

        The rows from ``first_row`` up are contiguous, and a test against zero is a faster scan than
        np.flatnonzero's of a float array: a fifth of its time on the sphere's surface, two thirds on the zone.
        """
        return np.flatnonzero(values[first_row:].ravel() != 0.0) + first_row * values.shape[1]


class _FaceGrid:
    """The few attributes :func:`porefluid.physics.kernels.kernel` reads, for a block of the grid."""

    def __init__(self, r_faces, z_faces):
        self.r_faces, self.z_faces = r_faces, z_faces
        self.r = 0.5 * (r_faces[1:] + r_faces[:-1])
        self.z = 0.5 * (z_faces[1:] + z_faces[:-1])
        self.n_cells = (len(r_faces) - 1) * (len(z_faces) - 1)


def _embed_cover(block: BodyCover, n_z: int, n_r: int, j0: int, i1: int) -> BodyCover:
    """A block's cover placed in full-grid arrays (zero outside the block)."""
    cells = np.zeros((n_z, n_r))
    cells[j0:, :i1] = block.cells
    radial = np.zeros((n_z, n_r + 1))
    radial[j0:, :i1 + 1] = block.radial
    axial = np.zeros((n_z + 1, n_r))
    axial[j0:, :i1] = block.axial
    projected = np.zeros((n_z, n_r))
    projected[j0:, :i1] = block.projected
    return BodyCover(cells=cells, radial=radial, axial=axial, projected=projected)
