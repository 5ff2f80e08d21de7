"""porefluid.numerics.cut_operator: the product, the factors in the reused ordering, the bounded cache."""

import numpy as np
import pytest

from porefluid.numerics.cut_operator import FACTOR_CACHE_SIZE, FACTOR_ENTRY_BYTES, factorize
from porefluid.numerics.problem import DiscreteProblem
from porefluid.scenario import load_scenario, resolve
from tests.paths import SCENARIOS

#: dense_water at D/32: the default model's cut operator.
DENSE = ["output.snapshots=0", "output.probes=[]", "numerics.cell_size=0.0007875"]


@pytest.fixture(scope="module")
def cut():
    return DiscreteProblem(resolve(load_scenario(SCENARIOS / "dense_water.toml", DENSE))).cut


def test_the_csr_product_is_the_stencil(cut):
    x = np.random.default_rng(1).standard_normal(cut.grid.n_cells)
    for k in (cut.member(0), cut.member(7), cut.exact(0.0031)):
        for weight in (0.0, 1.5e5):
            expected = cut.apply_stencil(k, weight, x)
            np.testing.assert_allclose(cut.apply(k, weight, x), expected, rtol=0,
                                       atol=1e-13 * np.abs(expected).max())


def test_a_factor_in_the_reused_ordering_solves_its_own_operator(cut):
    weight = 1.5e5
    rng = np.random.default_rng(2)
    cut.factor(cut.member(0), weight)  # the first factor fixes the ordering
    extra = np.abs(rng.standard_normal(cut.grid.n_cells)) * cut.diagonal(cut.member(9), weight)
    lu = cut.factor(cut.member(9), weight, extra, tag=5)
    assert lu.order is not None
    matrix = cut.matrix(cut.member(9), weight, extra)
    b = rng.standard_normal((cut.grid.n_cells, 2))
    x = cut.solve(lu, b)
    assert np.linalg.norm(matrix @ x - b) < 1e-10 * np.linalg.norm(b)
    np.testing.assert_allclose(cut.solve(lu, b[:, 0]), x[:, 0], rtol=1e-12, atol=1e-15 * np.abs(x).max())
    assert lu.nnz == factorize(matrix).nnz  # the same fill as its own minimum-degree ordering


def test_outdated_closure_factors_are_dropped_and_the_cache_is_bounded(cut):
    weight = 2.5e5
    for tag in (11, 12, 13):
        cut.factor(cut.member(2), weight, cut.diagonal(cut.member(2), weight), tag=tag)
    cut.drop_factors(before_tag=13)
    tags = {key[2] for key in cut._factors if key[1] == weight}
    assert tags == {13}
    for i in range(FACTOR_CACHE_SIZE + 3):
        cut.factor(cut.member(i), weight)
    assert len(cut._factors) == FACTOR_CACHE_SIZE
    largest = max(f.nnz for f in cut._factors.values())
    assert cut.factor_bytes <= FACTOR_CACHE_SIZE * largest * FACTOR_ENTRY_BYTES
    assert cut.peak_factor_bytes >= cut.factor_bytes
