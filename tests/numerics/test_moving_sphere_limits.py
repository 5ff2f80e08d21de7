"""Limits of the default model (the moving sphere cut out of the operator, the dilatancy closure).

* C -> infinity, undrained: the packing update is the source, so chi (1 - phi0) P = ln(phi / phi0)
  in every bed cell at every step, with the sphere moving through the grid;
* C -> 0: the full transient solver against its quasi-static form;
* the contact normalisation with the extended sheared zone: at small penetration the
  contact-averaged pressure is the paper's scale -(eta/kappa) alpha dphi U a.
"""

from __future__ import annotations

import numpy as np
import pytest

from porefluid.numerics import Simulation
from porefluid.scenario import load_scenario
from tests.numerics.verification_helpers import FieldRecorder
from tests.paths import SCENARIOS


def run_scene(name, overrides):
    solver = Simulation(load_scenario(SCENARIOS / f"{name}.toml", list(overrides)))
    recorder = FieldRecorder()
    result = solver.run(trackers=[recorder])
    return solver, result, recorder


GAS_STATE = ["impactor.motion=constant_speed", "numerics.cell_size=0.0011", "fluid.ambient_pressure=1e-3",
             "output.snapshots=5", "numerics.pressure_model=undrained"]


@pytest.fixture(scope="module")
def undrained_gas():
    """glass170_air at P0 = 1 mPa (C = 2.8e7), default model, the sphere pushed at 3 m/s to delta = 0.4 D."""
    return run_scene("glass170_air", GAS_STATE + [f"output.end_time={0.4 * 0.0165 / 3.0!r}"])


def test_undrained_gas_state_law_holds_with_the_moving_sphere(undrained_gas):
    """chi (1 - phi0) P = ln(phi / phi0) in every cell the sphere does not cover, at every step."""
    solver, result, recorder = undrained_gas
    medium = solver.scene.medium
    pressure, packing = np.array(recorder.pressure), np.array(recorder.packing)
    law = np.log(packing / medium.packing_fraction) / medium.storage_coefficient
    scale = abs(medium.packing_excess / (medium.compressibility * medium.packing_fraction
                                         * (1 - medium.packing_fraction)))
    covered = np.array([solver.problem.geometry(d).cover.cells.ravel() >= 1.0
                        for d in result.trajectory["penetration"]])
    assert covered.shape == pressure.shape
    bed = ~covered
    # Solved iteratively (closure_tolerance 1e-7 on P): measured 2e-9 of the gas-state scale.
    np.testing.assert_allclose(pressure[bed], law[bed], rtol=0, atol=1e-6 * scale)
    assert np.count_nonzero(pressure) > 100 and np.abs(pressure).max() > 0.5 * scale


def test_transient_solver_at_tiny_compressibility_is_quasi_static():
    """dense_water, chi = 1e-13 1/Pa (C ~ 2e-7), constant speed: transient and quasi-static agree to ~C.

    Both iterations converge to the tolerances (numerics.iteration_error_share = 0): a share of the time error
    may leave 1e-4 of the contact pressure on a step after the ladder doubles, where each form's iteration stops
    at its own point, and the limit is the equation's, not the iteration's."""
    common = ["impactor.motion=constant_speed", "numerics.cell_size=0.0011", "fluid.compressibility=1e-13",
              "output.end_time=0.003", "output.snapshots=5", "output.probes=[]", "numerics.iteration_error_share=0"]
    runs = {model: run_scene("dense_water", common + [f"numerics.pressure_model={model}"])[1]
            for model in ("quasi_static", "transient")}
    quasi, transient = (runs[m].trajectory["contact_pressure"][1:] for m in ("quasi_static", "transient"))
    # Measured 8e-7: the storage term is ~ C relative to the flux, and the closure's tolerance 1e-7.
    np.testing.assert_allclose(transient, quasi, rtol=1e-5)


@pytest.mark.parametrize("shape, shallow_tolerance, tolerance", [("half_spheroid", 0.08, 0.12),
                                                                 ("hemisphere", 0.05, 0.05)])
def test_contact_pressure_is_the_paper_scale_at_small_penetration(shape, shallow_tolerance, tolerance):
    """Packing frozen, quasi-static, constant speed, delta <= 0.1 D: P_c / (-(eta/kappa) alpha dphi U a) ~ 1.

    N (1.5276 for the default's half spheroid 2.08 a deep and 6.04 a wide, 2.3460 for the half
    ball of radius 2.08 a) is normalised on the flat punch; the moving sphere's curved,
    impermeable cap departs from it at O(delta/D).  Measured at D/64: the half ball 0.98-1.04 up
    to delta = 0.1 D; the half spheroid 1.01-1.08 up to 0.05 D and 1.09 at 0.1 D.  At D/128 the
    half spheroid gives 1.00 at 0.01 D, 1.05 at 0.05 D and 1.10 at 0.1 D: the departure grows
    with the penetration, not with the cell size (a zone six contact radii wide holds more of its
    source near the cap's rim).  (With the packing evolving the ratio falls over the same run:
    the sheared grains dilate to phi_c, which is the default model's physics, not a
    normalisation.)  The ambient pressure is 10 bar: at 1 atm this run cavitates in 315 cells by
    delta = 0.1 D, and the bound, held inside the implicit step, lowers the ratio to 0.84 (the clip
    of the converged field gave 0.93): that is the cavitation's physics, not the normalisation's.
    """
    D, V = 0.0252, 2.35
    solver, result, _ = run_scene("dense_water", [
        "impactor.motion=constant_speed", f"numerics.cell_size={D / 64!r}", "numerics.pressure_model=quasi_static",
        "model.packing_evolution=false", "fluid.ambient_pressure=1e6", f'model.source_shape="{shape}"',
        "output.snapshots=0", "output.probes=[]", f"output.end_time={0.1 * D / V!r}"])
    assert result.diagnostics["max_cavitating_cells"] == 0
    m, tr = solver.scene.medium, result.trajectory
    paper = -(m.viscosity / m.permeability) * m.dilatancy_constant * m.packing_excess * tr["velocity"] * tr[
        "contact_radius"]
    resolved = tr["contact_radius"] >= 8 * solver.scene.numerics.cell_size
    assert resolved.sum() > 10
    ratio = tr["contact_pressure"][resolved] / paper[resolved]
    shallow = tr["penetration"][resolved] <= 0.05 * D
    assert shallow.sum() > 5 and np.all(np.abs(ratio[shallow] - 1.0) < shallow_tolerance), ratio[shallow]
    assert np.all(np.abs(ratio - 1.0) < tolerance), (ratio.min(), ratio.max())
