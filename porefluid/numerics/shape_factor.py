"""The normalisation N of a shear-rate kernel, computed from the discretised problem.

In the incompressible (C -> 0), small-penetration limit the pore pressure is
self-similar in the contact radius a:  P = (eta/kappa) alpha dphi N U a Pi(r/a, z/a)
with laplacian(Pi) = g (the kernel of :mod:`porefluid.physics.kernels`), Pi = 0
on the drained surface r > a and no flux under the contact, so that
N = -1 / <Pi>_contact makes the contact-averaged pressure the paper's
P_c = -(eta/kappa) alpha dphi U a.  ``porefluid shape-factor`` prints it.
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass

from ..extras import fastest_linear_solver
from ..physics.kernels import SHAPES, kernel
from .grid import build_grid
from .operator import DarcyOperator, contact_closed_fraction

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ShapeFactor:
    """The normalisation N of a kernel and how it was computed."""

    shape: str
    value: float
    cells_per_radius: int
    domain_extent: float  # domain radius = depth, in units of a
    contact_average: float  # <Pi> over the contact (dimensionless)


@functools.lru_cache(maxsize=None)
def shape_factor(shape: str = "gaussian", cells_per_radius: int = 64, domain_extent: float = 24.0,
                 extent: float = 1.0, aspect: float = 1.0) -> ShapeFactor:
    """N = -1/<Pi>_contact from the dimensionless problem (a = 1, unit mobility).

    The kernel has radius ``extent`` (in contact radii; the half spheroid's
    depth, its lateral semi-axis ``aspect`` times that).  The grid is uniform
    (``1 / cells_per_radius``) over twice the kernel's widest radius and
    stretched by 8 % a cell out to ``domain_extent`` radii, with impermeable
    side and bottom walls; the contact edge r = 1 falls on a face.
    """
    grid = build_grid(radius=domain_extent, depth=domain_extent, cell_size=1.0 / cells_per_radius,
                      core_size=2.0 * max(extent * max(aspect, 1.0), 1.0), growth_factor=1.08)
    operator = DarcyOperator(grid, mobility=1.0, storage=1.0, far_field="wall", linear_solver=fastest_linear_solver())
    g = kernel(shape, grid, extent, aspect=aspect)
    closed = contact_closed_fraction(grid.r_faces, 1.0)
    # K Pi = V * (-g): the source of laplacian(Pi) = g enters with a minus sign.
    pi = operator.solve(-grid.cell_volumes * g, 0.0, closed)
    average = operator.contact_average(pi, closed)
    value = -1.0 / average
    logger.info("shape factor of the %s kernel: N = %.6f (%d cells per a, domain %g a, aspect %g)",
                shape, value, cells_per_radius, domain_extent, aspect)
    return ShapeFactor(shape=shape, value=value, cells_per_radius=cells_per_radius,
                       domain_extent=domain_extent, contact_average=average)


#: Continuum shape factors: Richardson extrapolation (fitted order, 0.97 for both:
#: the drained/no-flux switch at the contact edge r = a makes the solution
#: singular there, so the discrete N converges at first order) of
#: :func:`shape_factor` at 32, 64 and 128 cells per radius.  Reproduce with
#: ``porefluid shape-factor --cells 32 64 128``; ``tests/test_source.py`` checks it.
REFERENCE_SHAPE_FACTORS = {"gaussian": 7.0010, "hemisphere": 5.7343}
#: The same for kernels of other extents (shape, extent in contact radii, aspect): the
#: half ball of Terzaghi's failure depth at 25 degrees (2.0802 a), from 64, 128
#: and 256 cells per radius (N = 2.3191, 2.3329, 2.3396; observed order 1.04;
#: ``porefluid shape-factor --extent 2.0802 --cells 64 128 256``), and the
#: default preset's half spheroid, as deep and 6.0439 a wide at the surface
#: (aspect 2.9054), from 32, 64 and 128 cells per radius (N = 1.4796, 1.5038,
#: 1.5159; observed order 1.01; 16 cells give 1.4424, before the asymptotic
#: range).  Reproduce with ``porefluid shape-factor --extent 2.0802
#: --lateral-extent 6.0439 --cells 32 64 128`` (six minutes, most at 128).
EXTENDED_SHAPE_FACTORS: dict[tuple[str, float, float], float] = {
    ("hemisphere", 2.080221454563924, 1.0): 2.3460,
    ("half_spheroid", 2.080221454563924, 2.90540891691833): 1.5276,
}


@functools.lru_cache(maxsize=None)
def reference_shape_factor(shape: str, extent: float = 1.0, aspect: float = 1.0) -> float:
    """The continuum normalisation N of a kernel of radius ``extent`` contact radii (``aspect``: :func:`shape_factor`).

    Tabulated for the shipped kernels (:data:`REFERENCE_SHAPE_FACTORS`,
    :data:`EXTENDED_SHAPE_FACTORS`); any other is computed on first use
    from 24 and 48 cells per contact radius, extrapolated at the observed
    first order (a second or two; 25 s for the default preset's wide half spheroid).
    """
    if shape not in SHAPES:
        raise ValueError(f"unknown source shape {shape!r}; allowed: {', '.join(SHAPES)}")
    shape, aspect = _canonical_kernel(shape, aspect)
    value = tabulated_shape_factor(shape, extent, aspect)
    if value is not None:
        return value
    coarse, fine = (shape_factor(shape, n, extent=extent, aspect=aspect).value for n in (24, 48))
    logger.info("shape factor of the %s kernel of extent %g, aspect %g computed: N = %.5f",
                shape, extent, aspect, 2 * fine - coarse)
    return 2.0 * fine - coarse


def _canonical_kernel(shape: str, aspect: float) -> tuple[str, float]:
    """(shape, aspect) with the round shapes at aspect 1 and a half spheroid of aspect 1 named the half ball."""
    if shape != "half_spheroid" or abs(aspect - 1.0) < 1e-12:
        return ("hemisphere" if shape == "half_spheroid" else shape), 1.0
    return shape, aspect


def tabulated_shape_factor(shape: str, extent: float, aspect: float = 1.0, tolerance: float = 1e-6) -> float | None:
    """The tabulated continuum N of a kernel, or None."""
    shape, aspect = _canonical_kernel(shape, aspect)
    if extent == 1.0 and aspect == 1.0:
        return REFERENCE_SHAPE_FACTORS[shape]
    return next((value for (known, radius, ratio), value in EXTENDED_SHAPE_FACTORS.items()
                 if known == shape and abs(radius - extent) < tolerance and abs(ratio - aspect) < tolerance), None)


def richardson_extrapolation(values, refinement: float = 2.0) -> tuple[float, float]:
    """(limit, observed order) from three values on grids refined by ``refinement``."""
    v0, v1, v2 = values
    order = math.log(abs((v1 - v0) / (v2 - v1))) / math.log(refinement)
    return v2 + (v2 - v1) / (refinement ** order - 1.0), order
