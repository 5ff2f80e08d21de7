"""Reference solutions and small drivers shared by the verification tests.

Nothing here discretises the pressure equation: the tests drive the package's
own :class:`porefluid.numerics.operator.DarcyOperator` (``step`` and ``solve``) on grids
from :func:`porefluid.numerics.grid.build_grid`.  This module only holds

* the analytic solutions of /work/shared/notes/analytic-solutions.md, written
  in porefluid's coordinates (z points up, the free surface is z = 0, the bed
  is z < 0; a point at depth h sits at z = -h);
* exact boundary data (the flux of an exact solution through the impermeable
  side and bottom walls), passed to the operator as a source in the wall cells;
* a time-stepping driver that calls ``DarcyOperator.step`` with
  :func:`porefluid.numerics.timestepping.bdf_coefficients`, as the solver's loop does;
* the observed order of convergence, ``np.polyfit(log h, log error, 1)``.

Sign convention of the package: s dP/dt = div(m grad P) + S, so a Poisson
problem laplacian(P) = f with unit mobility has the package source S = -f.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import erf

from porefluid.numerics.grid import AxisymmetricGrid, build_grid
from porefluid.numerics.shape_factor import REFERENCE_SHAPE_FACTORS
from porefluid.numerics.timestepping import bdf_coefficients

# --------------------------------------------------------------------------- independent values

#: The hemisphere's continuum N from an independent finite-element solve of the same problem
#: (laplacian(Pi) = g, Pi = 0 on the drained surface r > a, no flux under the contact; issue 7):
#: 5.7332 to 5.7338 over its refinements.  There is none for the Gaussian kernel: its checks can
#: only use the shipped extrapolation.
FINITE_ELEMENT_HEMISPHERE = (5.7332, 5.7338)


def independent_reference(shape: str) -> float:
    """The finite-element N where there is one (the middle of its band), else the shipped value."""
    if shape == "hemisphere":
        return 0.5 * sum(FINITE_ELEMENT_HEMISPHERE)
    return REFERENCE_SHAPE_FACTORS[shape]


# --------------------------------------------------------------------------- grids


def uniform_grid(radius: float, depth: float, cell_size: float) -> AxisymmetricGrid:
    """A uniform grid (growth_factor 1.0, the core covering the whole domain)."""
    return build_grid(radius, depth, cell_size, max(radius, depth), 1.0)


def column_grid(depth: float, cell_size: float) -> AxisymmetricGrid:
    """A one-cell-wide cylinder: the impermeable side wall makes the problem 1D in z."""
    return build_grid(cell_size, depth, cell_size, depth, 1.0)


def observed_order(sizes, errors) -> float:
    """Slope of log(error) against log(h) (least squares over all resolutions)."""
    return float(np.polyfit(np.log(np.asarray(sizes, float)), np.log(np.asarray(errors, float)), 1)[0])


# --------------------------------------------------------------------------- time stepping


def integrate(operator, initial: np.ndarray, times, order: int, source=None, closed_fraction=None,
              model: str = "transient", record=None):
    """March ``operator.step`` through the given times (times[0] is the initial time).

    Parameters
    ----------
    source:
        None, an array (constant S per unit volume, 1/s times the pressure unit), or a
        callable ``source(t)`` evaluated at the new time level, as BDF requires.
    record:
        Optional ``record(t, pressure)`` called after every step.

    Returns the pressure at the last time.  The first step is backward Euler
    (no history), then BDF2 with the variable-step coefficients, exactly as
    :class:`porefluid.numerics.Simulation` does.
    """
    grid = operator.grid
    closed = np.zeros(grid.n_r) if closed_fraction is None else closed_fraction
    times = np.asarray(times, dtype=float)
    pressure, previous = np.array(initial, dtype=float), None
    dt_previous = None
    for k in range(1, len(times)):
        dt = times[k] - times[k - 1]
        ratio = None if (dt_previous is None or order == 1) else dt / dt_previous
        coefficients = bdf_coefficients(order, ratio)
        if source is None:
            s = np.zeros(grid.n_cells)
        elif callable(source):
            s = source(times[k])
        else:
            s = source
        new = operator.step(model, coefficients, dt, pressure, previous, s, closed)
        previous, pressure, dt_previous = pressure, new, dt
        if record is not None:
            record(times[k], pressure)
    return pressure


def doubling_times(first_step: float, end_time: float, steps_per_level: int = 4) -> np.ndarray:
    """Times from 0 with a step that doubles every ``steps_per_level`` steps (ratio 2 < 1 + sqrt 2).

    The last step is cut to land on ``end_time``.
    """
    times = [0.0]
    dt = first_step
    while times[-1] < end_time * (1 - 1e-12):
        for _ in range(steps_per_level):
            times.append(min(times[-1] + dt, end_time))
            if times[-1] >= end_time:
                break
        dt *= 2.0
    return np.array(times)


# --------------------------------------------------------------------------- exact boundary data


def complex_step_gradient(function, r, z, step: float = 1e-30):
    """(dP/dr, dP/dz) of an analytic function P(r, z) by the complex-step derivative (exact to round-off)."""
    r = np.asarray(r, dtype=float)
    z = np.asarray(z, dtype=float)
    d_r = np.imag(function(r + 1j * step, z + 0j)) / step
    d_z = np.imag(function(r + 0j, z + 1j * step)) / step
    return d_r, d_z


_GAUSS_POINTS, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(4)


def wall_flux(grid: AxisymmetricGrid, function, mobility: float = 1.0) -> np.ndarray:
    """Outward flux m dP/dn integrated over each wall face (r = R and z = -H), summed per cell.

    For a cell touching an impermeable wall the finite-volume balance of the
    exact solution reads K P = V S + B; adding B / V to the source imposes the
    exact Neumann data.  FiPy's face areas omit 2 pi, as do the cell volumes.
    """
    flux = np.zeros(grid.n_cells)
    n_r = grid.n_r
    # Right wall r = R: area element R dz; 4-point Gauss-Legendre on every face at once.
    radius = grid.r_faces[-1]
    z0, z1 = grid.z_faces[:-1, None], grid.z_faces[1:, None]
    zq = 0.5 * (z0 + z1) + 0.5 * (z1 - z0) * _GAUSS_POINTS
    d_r, _ = complex_step_gradient(function, np.full_like(zq, radius), zq)
    flux[np.arange(grid.n_z) * n_r + n_r - 1] += mobility * radius * 0.5 * (z1 - z0)[:, 0] * (d_r @ _GAUSS_WEIGHTS)
    # Bottom wall z = -H: outward normal -z, area element r dr.
    r0, r1 = grid.r_faces[:-1, None], grid.r_faces[1:, None]
    rq = 0.5 * (r0 + r1) + 0.5 * (r1 - r0) * _GAUSS_POINTS
    _, d_z = complex_step_gradient(function, rq, np.full_like(rq, grid.z_faces[0]))
    flux[:n_r] += mobility * 0.5 * (r1 - r0)[:, 0] * ((rq * -d_z) @ _GAUSS_WEIGHTS)
    return flux


def far_boundary_extreme(grid: AxisymmetricGrid, function) -> float:
    """max |P| over the side and bottom walls (sampled finely), for the maximum-principle bound."""
    z = np.linspace(grid.z_faces[0], 0.0, 2001)
    r = np.linspace(0.0, grid.r_faces[-1], 2001)
    side = np.abs(np.real(function(np.full_like(z, grid.r_faces[-1]), z)))
    bottom = np.abs(np.real(function(r, np.full_like(r, grid.z_faces[0]))))
    return float(max(side.max(), bottom.max()))


def axisymmetric_laplacian(function, r, z, step: float = 1e-3):
    """(1/r) d_r(r d_r P) + d_zz P by 4th-order central differences (to check the references)."""
    def along_r(k):
        return function(r + k * step, z)

    def along_z(k):
        return function(r, z + k * step)

    def second_derivative(f):
        return (-f(-2) + 16 * f(-1) - 30 * f(0) + 16 * f(1) - f(2)) / (12 * step ** 2)

    first_r = (along_r(-2) - 8 * along_r(-1) + 8 * along_r(1) - along_r(2)) / (12 * step)
    return second_derivative(along_r) + first_r / r + second_derivative(along_z)


# --------------------------------------------------------------------------- 1D references


def erf_half_line(depth, time, diffusivity, initial_pressure=1.0):
    """4.2(e): P = P0 erf(depth / (2 sqrt(D t))), drained surface, uniform P0 at t = 0."""
    return initial_pressure * erf(np.asarray(depth) / (2.0 * math.sqrt(diffusivity * time)))


def terzaghi_pressure(relative_depth, time_factor, n_terms: int = 2000):
    """4.3: P / P0 at zeta = depth / H and T_v = c_v t / H^2 (drained top, impermeable base)."""
    zeta = np.asarray(relative_depth, dtype=float)[..., None]
    m = np.arange(n_terms)
    big_m = math.pi * (2 * m + 1) / 2.0
    return np.sum(2.0 / big_m * np.sin(big_m * zeta) * np.exp(-big_m ** 2 * time_factor), axis=-1)


def terzaghi_consolidation(time_factor, n_terms: int = 2000) -> float:
    """4.3: degree of consolidation U(T_v) = 1 - sum 2/M^2 exp(-M^2 T_v)."""
    m = np.arange(n_terms)
    big_m = math.pi * (2 * m + 1) / 2.0
    return float(1.0 - np.sum(2.0 / big_m ** 2 * np.exp(-big_m ** 2 * time_factor)))


# --------------------------------------------------------------------------- axisymmetric references


def _distances(r, z, source_depth):
    """rho_1 to the point (0, -h) and rho_2 to its image (0, +h)."""
    rho_1 = np.sqrt(r * r + (z + source_depth) ** 2)
    rho_2 = np.sqrt(r * r + (z - source_depth) ** 2)
    return rho_1, rho_2


def gaussian_density(s, width):
    """g_sigma(s) = (2 pi sigma^2)^(-3/2) exp(-s^2 / (2 sigma^2))."""
    return (2.0 * math.pi * width ** 2) ** -1.5 * np.exp(-s * s / (2.0 * width ** 2))


def odd_gaussian_source(r, z, strength, width, source_depth):
    """4.1(c): f = q [g(rho_1) - g(rho_2)], the right side of laplacian(P) = f."""
    rho_1, rho_2 = _distances(r, z, source_depth)
    return strength * (gaussian_density(rho_1, width) - gaussian_density(rho_2, width))


def odd_gaussian_poisson(r, z, strength, width, source_depth):
    """4.1(c): P = -(q / 4 pi) [erf(rho_1 / sqrt2 sigma) / rho_1 - erf(rho_2 / sqrt2 sigma) / rho_2]."""
    rho_1, rho_2 = _distances(r, z, source_depth)
    s = math.sqrt(2.0) * width
    return -(strength / (4.0 * math.pi)) * (erf(rho_1 / s) / rho_1 - erf(rho_2 / s) / rho_2)


def manufactured_pressure(r, z, length):
    """4.1(d): P = z exp(-(r^2 + z^2) / l^2), zero on the surface z = 0."""
    return z * np.exp(-(r * r + z * z) / length ** 2)


def manufactured_laplacian(r, z, length):
    """4.1(d): laplacian(P) = z exp(-(r^2+z^2)/l^2) [4 (r^2+z^2)/l^4 - 10/l^2]."""
    s2 = r * r + z * z
    return z * np.exp(-s2 / length ** 2) * (4.0 * s2 / length ** 4 - 10.0 / length ** 2)


def gaussian_diffusion(r, z, time, amplitude, width, source_depth, diffusivity):
    """4.2(c): A (s0^2/st^2)^(3/2) [exp(-rho_1^2/2st^2) - exp(-rho_2^2/2st^2)], st^2 = s0^2 + 2 D t."""
    rho_1, rho_2 = _distances(r, z, source_depth)
    var = width ** 2 + 2.0 * diffusivity * time
    return amplitude * (width ** 2 / var) ** 1.5 * (np.exp(-rho_1 ** 2 / (2 * var)) - np.exp(-rho_2 ** 2 / (2 * var)))


def continuous_gaussian_source(r, z, time, strength, width, source_depth, diffusivity):
    """dP/dt = D laplacian(P) + q [g(rho_1) - g(rho_2)] H(t), P = 0 at t = 0 and on z = 0.

    Time integral of the spreading Gaussian (4.2(c) with sigma^2 + 2 D tau):
    P = q/(4 pi D) sum_k +-[erf(rho_k/(sqrt2 sigma)) - erf(rho_k/(sqrt2 sigma_t))]/rho_k,
    sigma_t^2 = sigma^2 + 2 D t.  As t -> infinity it tends to the steady image
    solution 4.1(c) of D laplacian(P) = -q g_odd, the gap decaying as t^(-3/2).
    """
    rho_1, rho_2 = _distances(r, z, source_depth)
    s0 = math.sqrt(2.0) * width
    st = np.sqrt(2.0 * (width ** 2 + 2.0 * diffusivity * time))
    term_1 = (erf(rho_1 / s0) - erf(rho_1 / st)) / rho_1
    term_2 = (erf(rho_2 / s0) - erf(rho_2 / st)) / rho_2
    return strength / (4.0 * math.pi * diffusivity) * (term_1 - term_2)


# --------------------------------------------------------------------------- solver runs


class FieldRecorder:
    """A :class:`porefluid.numerics.trackers.Tracker` that keeps every step's time, contact data and field."""

    def __init__(self):
        self.time, self.contact_pressure, self.contact_radius, self.cavitating = [], [], [], []
        self.pressure, self.packing = [], []

    def _record(self, state):
        self.time.append(state.time)
        self.contact_pressure.append(state.contact_pressure)
        self.contact_radius.append(state.contact_radius)
        self.cavitating.append(state.cavitating_cells)
        self.pressure.append(state.pressure.copy())
        self.packing.append(None if state.packing_fraction is None else state.packing_fraction.copy())

    start = handle = _record

    def finish(self, state):
        pass
