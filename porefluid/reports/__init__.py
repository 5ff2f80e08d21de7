"""Verification reports written under output/reports/ (``porefluid report accuracy|stability|iteration``).

* :mod:`porefluid.reports.accuracy`: errors against resolution and wall time
  (space and time ladders, Richardson references, observed orders, the reduced
  pressure models against the transient one), a work-precision plot;
* :mod:`porefluid.reports.stability`: a designed grid of extreme scenes, each
  judged on completion, finiteness, physical bounds, sign, oscillation and
  monotonicity, with the time step the controller chose;
* :mod:`porefluid.reports.iteration`: on the same scenes, the error the coupled
  iteration leaves (default numerics against a converged run) against the time
  error (the converged run against its half-step run).

The report modules return data (and its text) and write files; the command,
:mod:`porefluid.cli.reports`, prints.
"""

from __future__ import annotations

from pathlib import Path

#: Where the reports go unless ``--output-dir`` says otherwise.
DEFAULT_OUTPUT = Path("output") / "reports"

#: Cells per impactor diameter of the stability grid (the iteration report's too).
STABILITY_CELLS = {"quick": 16, "full": 32}
