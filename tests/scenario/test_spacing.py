"""porefluid.scenario.spacing: the graded cell sizes the grid is built on and the feasibility estimate counts."""

import numpy as np

from porefluid.scenario.spacing import graded_spacing


def test_graded_spacing_is_uniform_in_the_core_then_grows():
    sizes = graded_spacing(0.09, 0.0005, 0.0189, 1.08)
    np.testing.assert_allclose(sizes.sum(), 0.09, rtol=1e-14)
    n_core = round(0.0189 / 0.0005)  # 38 cells: a face sits exactly at the core's edge
    np.testing.assert_allclose(sizes[:n_core], 0.0189 / n_core, rtol=1e-14)
    np.testing.assert_allclose(np.cumsum(sizes)[n_core - 1], 0.0189, rtol=1e-14)
    outside = sizes[n_core - 1:-1]
    np.testing.assert_allclose(outside[1:] / outside[:-1], 1.08, rtol=1e-12)
    # The last cell absorbs the remainder: between half the next size and 1.5 times it (no sliver).
    planned = sizes[-2] * 1.08
    assert 0.5 * planned <= sizes[-1] < planned * (1 + 0.5 * 1.08)


def test_the_cap_holds_down_to_the_capped_length_then_the_cells_grow_again():
    core, cap, capped_length = 0.0189, 0.0008, 0.04
    sizes = graded_spacing(0.095, 0.0002625, core, 1.08, cap, capped_length)
    np.testing.assert_allclose(sizes.sum(), 0.095, rtol=1e-14)
    starts = np.concatenate([[0.0], np.cumsum(sizes)[:-1]])
    below_core = starts >= core - 1e-12
    within = below_core & (starts < capped_length)
    assert np.all(sizes[within] <= cap * (1 + 1e-12))
    np.testing.assert_allclose(sizes[within][-5:], cap, rtol=1e-12)  # reached the cap before the capped length
    beyond = sizes[starts >= capped_length][:-1]
    np.testing.assert_allclose(beyond[1:] / beyond[:-1], 1.08, rtol=1e-12)  # then grows as outside any cap
    assert beyond.max() > 2 * cap
    # Without a capped length the cap holds to the bottom; a capped length at the core means no cap.
    assert graded_spacing(0.095, 0.0002625, core, 1.08, cap)[1:-2].max() <= cap * (1 + 1e-12)
    np.testing.assert_array_equal(graded_spacing(0.095, 0.0002625, core, 1.08, cap, core),
                                  graded_spacing(0.095, 0.0002625, core, 1.08))


def test_uniform_grid_without_growth():
    sizes = graded_spacing(0.01, 0.001, 0.01, 1.0)
    np.testing.assert_allclose(sizes, 0.001, rtol=1e-12)
    assert len(sizes) == 10
