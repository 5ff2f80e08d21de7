"""The cell sizes along r or z that the numerics keys make: a uniform core, then geometric growth.

One rule for the grid that runs (:func:`porefluid.numerics.grid.build_grid`) and for the
feasibility estimate that counts its cells before anything is built
(:func:`porefluid.scenario.feasibility.estimate`), so the two cannot drift apart.
Plain numpy: the scenario layer does not import FiPy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["graded_spacing"]


def graded_spacing(length: float, cell_size: float, core_size: float, growth_factor: float,
                   max_cell_size: float | None = None, capped_length: float | None = None) -> np.ndarray:
    """Cell sizes covering [0, length]: uniform ``cell_size`` up to ``core_size``, then growing.

    The core holds a whole number of cells (so a face sits exactly at
    ``core_size``); outside it each cell is ``growth_factor`` times the
    previous one, up to ``max_cell_size`` when given for the cells that start
    within ``capped_length`` (all of them when it is None); beyond it they grow
    again.  The last cell (or two, under the cap) is adjusted so the sizes add
    up to ``length``.
    """
    n_core = max(1, int(round(core_size / cell_size)))
    core = np.full(n_core, core_size / n_core)
    sizes = []  # outside the core (the core stays an array: the estimate counts grids too fine to build)
    remaining = length - core_size
    h = core[-1]
    while remaining > 1e-12 * length:
        capped = max_cell_size is not None and (capped_length is None or length - remaining < capped_length)
        h = min(h * growth_factor, max(max_cell_size, h)) if capped else h * growth_factor
        if h >= remaining or remaining - h < 0.5 * h * growth_factor:
            if capped and remaining > max(max_cell_size, core[-1]):
                # The cap holds for the last cells too: split the remainder in two.
                sizes.extend([0.5 * remaining, 0.5 * remaining])
            else:
                sizes.append(remaining)
            break
        sizes.append(h)
        remaining -= h
    return np.concatenate([core, sizes])
