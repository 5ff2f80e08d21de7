"""A dry bed resists as sand does: final depths against the Uehara law (issue 8, item 4).

d = (0.14 / mu) (rho_b / rho_g)^(1/2) D^(2/3) H^(1/3), H = V^2 / (2 g) + d
(Uehara et al., PRL 90, 194301, 2003; Ambroso et al., PRE 71, 051305, 2005),
mu the tangent of the bed's friction angle, rho_g its bulk density phi0 rho_p.

The drag coefficient C_d was fitted once (``porefluid calibrate``) on the
five spheres of :data:`porefluid.studies.calibration.DRY_IMPACTS`; the
spheres here are not among them, so these are predictions.  The tolerance is
the issue's 30 %, about the scatter of the law's own data around it.
"""

import math

import pytest

from porefluid.numerics import run_scenario
from porefluid.physics.contact import dilatant_friction_angle
from porefluid.physics.presets import PRESET_VALUES
from porefluid.scenario import load_scenario, resolve
from porefluid.studies.calibration import DRY_IMPACTS, DRY_PREDICTIONS, dry_scenario, uehara_depth, uehara_reference
from tests.paths import SCENARIOS

UEHARA_TOLERANCE = 0.30

HELD_OUT = DRY_PREDICTIONS  # (D, rho_b, V) inside Uehara et al.'s ranges, outside the calibration set


def test_held_out_spheres_are_not_the_calibration_set():
    calibration = {(i.diameter, i.density, i.speed) for i in DRY_IMPACTS}
    assert not calibration & {(i.diameter, i.density, i.speed) for i in HELD_OUT}


@pytest.mark.slow
@pytest.mark.parametrize("impact", HELD_OUT, ids=lambda i: i.label)
def test_dry_bed_final_depth_follows_the_uehara_law(impact):
    """Measured at D/32 (the calibration's resolution; ``porefluid calibrate --predictions``): +2.9 %, +9.3 %, -3.5 %."""
    drag = PRESET_VALUES["default"]["drag_coefficient"]
    result = run_scenario(dry_scenario(impact, drag, 32))
    assert result.diagnostics["stop_reason"] == "stopped"
    expected = uehara_reference(impact)
    depth = result.summary["max_penetration"]
    assert abs(depth / expected - 1.0) < UEHARA_TOLERANCE, (depth, expected)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["glass170_air_low_pressure", "powder50_air_vacuum"])
def test_shipped_dry_scenes_stop_near_the_uehara_depth(name):
    """The dry scenes: the gas carries little of the grains' weight, and the sphere stops at Uehara's depth.

    mu is the bed's own friction, tan(beta) = tan(beta0) + alpha max(dphi, 0)
    (the law the bearing factor uses): the dense glass beads (phi0 = 0.62)
    are stronger than a bed at the critical state, the loose powder is not.
    With mu = tan(beta0) for both, the glass beads' reference would be 19.4 mm.
    """
    diameter = load_scenario(SCENARIOS / f"{name}.toml").impactor.diameter
    scene = resolve(load_scenario(SCENARIOS / f"{name}.toml",
                                  ["output.end_time=0.2", f"numerics.cell_size={diameter / 32}"]))
    result = run_scenario(scene.scenario)
    assert result.diagnostics["stop_reason"] == "stopped"
    grains, impactor, model = scene.scenario.grains, scene.scenario.impactor, scene.model
    beta = dilatant_friction_angle(math.radians(model.friction_angle), model.dilatancy_constant,
                                   grains.packing_fraction - grains.critical_packing_fraction)
    expected = uehara_depth(impactor.diameter, impactor.density, impactor.speed,
                            grains.packing_fraction * grains.density, math.tan(beta))
    depth = result.summary["max_penetration"]
    assert depth < scene.scenario.domain.depth
    assert abs(depth / expected - 1.0) < UEHARA_TOLERANCE, (depth, expected)
