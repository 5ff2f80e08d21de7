"""Scenario overrides shared by the numerics tests that need a whole run in a few seconds."""

from __future__ import annotations

#: dense_water on 1.5 mm cells (D/16) with a faster-growing grid, no snapshots and no probes: about a second a run,
#: with the start-up ramp, the lattice and the contact all exercised.
COARSE = ["numerics.cell_size=0.0015", "numerics.growth_factor=1.2", "output.snapshots=0", "output.probes=[]"]
