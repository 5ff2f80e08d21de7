"""porefluid.reports.measure: the field sampler and interpolation the accuracy report measures with."""

import math

import numpy as np

from porefluid.numerics.grid import build_grid
from porefluid.numerics.trackers import StepState
from porefluid.reports.measure import (
    FieldSampler,
    SamplingWindow,
    linear_interpolation_matrix,
)


def test_linear_interpolation_matrix_is_exact_for_linear_functions():
    centres = np.array([0.1, 0.3, 0.7, 1.5, 3.1])
    points = np.array([0.1, 0.2, 0.69, 1.0, 3.1])
    weights = linear_interpolation_matrix(centres, points)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(weights @ (2.0 * centres - 1.0), 2.0 * points - 1.0, rtol=0, atol=1e-14)
    # Beyond the ends the value is held, as porefluid.mesh does.
    outside = linear_interpolation_matrix(centres, np.array([0.0, 4.0]))
    np.testing.assert_allclose(outside @ centres, [0.1, 3.1], rtol=0, atol=1e-15)


def _state(time, pressure):
    return StepState(step=0, time=time, time_step=0.0, penetration=0.0, speed=0.0, acceleration=0.0,
                     contact_radius=0.0, contact_pressure=0.0, pressure=pressure, log_packing_fraction=None,
                     coupling_iterations=0, cavitating_cells=0)


def test_field_sampler_is_exact_for_fields_bilinear_in_space_and_linear_in_time():
    grid = build_grid(0.05, 0.05, 0.002, 0.02, 1.1)
    r, z = grid.cell_centres()
    window = SamplingWindow(extent=0.02, n=10)
    sampler = FieldSampler(grid, window, times=[0.35, 2.0])

    def field(t):
        return (1.0 + 3.0 * t) * (2.0 + 50.0 * r) * (1.0 - 30.0 * z)

    sampler.start(_state(0.0, field(0.0)))
    for t in (0.25, 0.5, 1.0):
        sampler.handle(_state(t, field(t)))
    rr, zz = np.meshgrid(window.r, window.z)
    expected = (1.0 + 3.0 * 0.35) * (2.0 + 50.0 * rr) * (1.0 - 30.0 * zz)
    np.testing.assert_allclose(sampler.fields[0], expected, rtol=1e-12)
    assert np.all(np.isnan(sampler.fields[1]))  # a time the run never reached
    np.testing.assert_allclose(window.weights.sum(), math.pi * 0.02 ** 3, rtol=1e-12)  # volume of the window
