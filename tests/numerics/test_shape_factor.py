"""The normalisation N of the shear-rate kernels (porefluid.numerics.shape_factor).

N = -1 / <Pi>_contact is computed from the discretised dimensionless problem;
the contact edge r = a switches the surface from no flux to drained, a
mixed-boundary singularity (Pi ~ rho^(1/2) near the edge), so the discrete N
converges at first order only.  The continuum values
:data:`REFERENCE_SHAPE_FACTORS` are Richardson extrapolations of 32, 64 and
128 cells per radius; these tests recompute them, and hold the hemisphere's
against an independent finite-element value.
"""

from __future__ import annotations


import numpy as np
import pytest

from porefluid.numerics.shape_factor import (
    REFERENCE_SHAPE_FACTORS,
    richardson_extrapolation,
    shape_factor,
)
from tests.numerics.verification_helpers import (
    FINITE_ELEMENT_HEMISPHERE,
    independent_reference,
    observed_order,
)


def test_richardson_extrapolation_recovers_a_known_limit():
    limit, order = richardson_extrapolation([3.0 + 0.8 * h ** 1.3 for h in (0.4, 0.2, 0.1)])
    assert abs(order - 1.3) < 1e-12
    assert abs(limit - 3.0) < 1e-12


@pytest.fixture(scope="module")
def shape_factors():
    return {shape: {n: shape_factor(shape, n).value for n in (16, 32, 64, 128)} for shape in REFERENCE_SHAPE_FACTORS}


@pytest.mark.slow
@pytest.mark.parametrize("shape", sorted(REFERENCE_SHAPE_FACTORS))
def test_shape_factor_converges_at_first_order(shape_factors, shape):
    """|N(n) - N_ref| at 16..128 cells per radius: order ~1 (the mixed-BC edge singularity)."""
    values = shape_factors[shape]
    reference = independent_reference(shape)
    cells = sorted(values)
    errors = [abs(values[n] - reference) for n in cells]
    order = observed_order([1.0 / n for n in cells], errors)
    # Measured: hemisphere 0.290, 0.150, 0.076, 0.0387 (against the finite-element 5.7335, order 0.97);
    # Gaussian 0.370, 0.190, 0.097, 0.049 (order 0.97).  N(n) approaches from below: the discrete contact drains too well.
    assert 0.9 < order < 1.05, (order, errors)
    assert all(values[n] < reference for n in cells)
    assert errors[-1] / reference < 8e-3, errors


@pytest.mark.slow
@pytest.mark.parametrize("shape", sorted(REFERENCE_SHAPE_FACTORS))
def test_richardson_of_32_64_128_matches_the_reference(shape_factors, shape):
    """The shipped N_ref (5 digits) is the Richardson limit of 32/64/128 cells per radius.

    The tolerance 1e-4 is the table's rounding (5e-5) plus the spread of the
    extrapolation (its next-order term: the 16/32/64 triple is off by 3.6e-3,
    and halving h shrinks that by about 2^(1.5..2))."""
    values = shape_factors[shape]
    limit, order = richardson_extrapolation([values[32], values[64], values[128]])
    # Measured: hemisphere 5.734295 (order 0.966), Gaussian 7.001038 (order 0.975).
    assert 0.9 < order < 1.05, order
    np.testing.assert_allclose(limit, REFERENCE_SHAPE_FACTORS[shape], rtol=0, atol=1e-4)


@pytest.mark.slow
def test_shipped_hemisphere_factor_agrees_with_the_finite_element_solve(shape_factors):
    """N_ref = 5.7343 (Richardson of 32/64/128) against the independent 5.7332-5.7338.

    The extrapolation's own error is its next-order term: the 16/32/64 and 32/64/128 limits
    differ by 3.65e-3, and with that term falling at least as h^1.5 the finer limit is off by at
    most 3.65e-3 / (2^1.5 - 1) = 2.0e-3.  Allowed: that plus the finite-element band's half-width
    (3e-4).  Measured: 8e-4 from the band's middle, i.e. the shipped N is 1.4e-4 (relative) high."""
    values = shape_factors["hemisphere"]
    coarse, _ = richardson_extrapolation([values[16], values[32], values[64]])
    fine, _ = richardson_extrapolation([values[32], values[64], values[128]])
    extrapolation_error = abs(coarse - fine) / (2 ** 1.5 - 1)
    low, high = FINITE_ELEMENT_HEMISPHERE
    assert extrapolation_error < 2.5e-3, extrapolation_error
    distance = abs(REFERENCE_SHAPE_FACTORS["hemisphere"] - 0.5 * (low + high))
    assert distance <= 0.5 * (high - low) + extrapolation_error, (distance, extrapolation_error)


@pytest.mark.slow
def test_extended_kernel_factor_is_the_limit_of_the_computed_ones():
    """The default preset's kernel (radius 2.0802 a): 32 and 64 cells per radius approach the stored N.

    Measured 32, 64: 2.2830, 2.3191 (first order, from below); their first-order
    extrapolation 2.3552 overshoots the 64/128/256 limit 2.3460 by 0.4 % (the
    order is 1.04 at these resolutions).  N falls about as extent^-1.2 (5.73 at
    1 a), so 0.6 % catches a value stored for an extent 0.5 % off.
    """
    from porefluid.numerics.shape_factor import EXTENDED_SHAPE_FACTORS, reference_shape_factor
    from porefluid.physics.presets import GLASS_BEAD_FRICTION_ANGLE, terzaghi_failure_depth

    extent = terzaghi_failure_depth(GLASS_BEAD_FRICTION_ANGLE)
    stored = reference_shape_factor("hemisphere", extent)
    assert stored == EXTENDED_SHAPE_FACTORS[("hemisphere", extent, 1.0)]
    coarse, fine = (shape_factor("hemisphere", n, extent=extent).value for n in (32, 64))
    assert coarse < fine < stored
    assert abs(2.0 * fine - coarse - stored) / stored < 6e-3


@pytest.mark.slow
def test_the_default_half_spheroid_factor_is_the_limit_of_the_computed_ones():
    """The default preset's zone (2.0802 a deep, 6.0439 a wide): 24 and 48 cells per radius approach the stored N.

    Measured 16, 32, 64, 128: 1.4424, 1.4796, 1.5038, 1.5159 (porefluid.numerics.shape_factor); from below at first
    order, as the half ball's.  The zone's volume grows as its width squared, so N falls about as
    lateral^-1.5: 1 % catches a value stored for a width 0.7 % off.
    """
    from porefluid.numerics.shape_factor import EXTENDED_SHAPE_FACTORS, reference_shape_factor
    from porefluid.physics.presets import GLASS_BEAD_FRICTION_ANGLE, terzaghi_failure_depth, terzaghi_failure_reach

    extent = terzaghi_failure_depth(GLASS_BEAD_FRICTION_ANGLE)
    aspect = terzaghi_failure_reach(GLASS_BEAD_FRICTION_ANGLE) / extent
    stored = reference_shape_factor("half_spheroid", extent, aspect)
    assert stored == EXTENDED_SHAPE_FACTORS[("half_spheroid", extent, aspect)]
    # 24 and 48 (1.4646, 1.4966; first-order extrapolation 1.5286, 7e-4 off) cost half of 32 and 64.
    coarse, fine = (shape_factor("half_spheroid", n, extent=extent, aspect=aspect).value for n in (24, 48))
    assert coarse < fine < stored
    assert abs(2.0 * fine - coarse - stored) / stored < 1e-2
