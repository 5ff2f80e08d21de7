"""The two presets: 'paper' is the paper's main-text law exactly, 'default' the one model for every bed."""

import dataclasses
import math

import numpy as np
import pytest

from porefluid.physics.contact import ContactLaw, bearing_capacity_factor
from porefluid.physics.presets import (GLASS_BEAD_FRICTION_ANGLE, PRESET_VALUES, terzaghi_failure_depth,
                                      terzaghi_failure_reach)
from porefluid.scenario.loading import parse_scenario
from porefluid.scenario.resolve import ResolvedModel, resolve_model
from porefluid.scenario.schema import MINIMAL_SCENARIO


def _model(**model_keys) -> ResolvedModel:
    overrides = [f"model.{key}={value!r}".replace("'", '"') if isinstance(value, str)
                 else f"model.{key}={str(value).lower() if isinstance(value, bool) else value}"
                 for key, value in model_keys.items()]
    return resolve_model(parse_scenario(MINIMAL_SCENARIO, "test", overrides))


def test_terzaghi_failure_depth():
    """exp((pi/2) tan beta): 1 for a frictionless soil, 2.0802 for glass beads (25 degrees)."""
    assert terzaghi_failure_depth(0.0) == 1.0
    assert terzaghi_failure_depth(25.0) == pytest.approx(2.0802, abs=5e-5)


def terzaghi_mechanism_outline(beta: float, points: int = 200001):
    """The lower boundary of Terzaghi's failure zone under a rough strip footing of half-width 1, traced.

    In (x, depth) about the footing's edge (1, 0): the active wedge's side runs to the apex on the axis at
    beta below the horizontal, so the log spiral r0 exp(theta tan beta), r0 = 1/cos beta, starts at the
    angle pi - beta and turns down and outwards until it meets the passive Rankine wedge, whose sides lie
    at pi/4 - beta/2 below the horizontal; the wedge is isosceles, with its base on the surface.  The fan's
    end is found from the passive side's direction, not from the closed form under test.
    """
    end_angle = 0.25 * math.pi - 0.5 * beta
    theta = np.linspace(0.0, math.pi - beta - end_angle, points)
    radius = np.exp(theta * math.tan(beta)) / math.cos(beta)
    angle = math.pi - beta - theta
    x, depth = 1.0 + radius * np.cos(angle), radius * np.sin(angle)
    surface_end = 1.0 + 2.0 * (x[-1] - 1.0)  # the isosceles wedge's far corner
    return x, depth, surface_end


@pytest.mark.parametrize("degrees", [0.0, 25.0, 35.0])
def test_terzaghi_zone_is_the_mechanisms_depth_and_surface_reach(degrees):
    """The traced spiral's deepest point is exp((pi/2) tan beta); the passive wedge meets the surface at the reach."""
    x, depth, surface_end = terzaghi_mechanism_outline(math.radians(degrees))
    assert depth.max() == pytest.approx(terzaghi_failure_depth(degrees), rel=1e-8)
    assert terzaghi_failure_reach(degrees) == pytest.approx(surface_end, rel=1e-12)


def test_terzaghi_failure_reach_values():
    """6.0439 half-widths for glass beads; 1 + sqrt(2) for a frictionless soil (a circular fan, 45-degree wedge)."""
    assert terzaghi_failure_reach(25.0) == pytest.approx(6.0439, abs=5e-5)
    assert terzaghi_failure_reach(0.0) == pytest.approx(1.0 + math.sqrt(2.0), rel=1e-12)


def test_every_model_key_has_a_value_in_every_preset():
    """A preset leaves no model key undecided (source_shape and cavitation have schema defaults)."""
    for preset in PRESET_VALUES:
        model = _model(preset=preset)
        for field in dataclasses.fields(model):
            if field.name not in ("bearing_factor", "friction_angle", "liquid_drag_coefficient"):
                assert getattr(model, field.name) is not None, (preset, field.name)


def test_paper_preset_is_the_main_text_law():
    """Frozen packing, sigma = -A P_c with A alpha = 30, no gravity, overburden, drag or fluid force."""
    model = _model(preset="paper")
    assert model.bearing_factor * model.dilatancy_constant == pytest.approx(30.0)
    assert not (model.packing_evolution or model.gravity or model.lithostatic_stress or model.drag
                or model.pore_pressure_force or model.buoyancy or model.source_follows_sphere)
    assert model.geometry == "flat_punch" and model.dilatancy_law == "critical_state"
    assert model.shear_zone_extent == 1.0 and model.friction_angle is None


def test_default_preset_is_the_moving_sphere_model():
    model = _model()
    assert model.preset == "default"
    assert model.geometry == "moving_sphere" and model.dilatancy_law == "viscous_number"
    assert model.packing_evolution and model.gravity and model.lithostatic_stress and model.drag
    assert model.pore_pressure_force and model.buoyancy and model.source_follows_sphere
    assert model.friction_angle == GLASS_BEAD_FRICTION_ANGLE
    assert model.shear_zone_extent == pytest.approx(terzaghi_failure_depth(GLASS_BEAD_FRICTION_ANGLE))
    # The literature ranges: alpha ~ 4 (the paper's estimate), A(beta0) ~ 5-10 before dilatancy.
    assert 1.0 <= model.dilatancy_constant <= 10.0
    assert 5.0 <= bearing_capacity_factor(math.radians(model.friction_angle)) <= 11.0


def test_a_scenario_key_wins_over_its_preset():
    model = _model(preset="paper", packing_evolution=True, dilatancy_constant=3.0)
    assert model.packing_evolution and model.dilatancy_constant == 3.0
    # A bearing factor given explicitly replaces the default preset's friction angle.
    model = _model(bearing_factor=7.0)
    assert model.bearing_factor == 7.0 and model.friction_angle is None


def test_drag_coefficient_follows_the_grains_share_of_the_load():
    """C_d runs linearly from the liquid's value (grains unloaded) to the granular one (grains loaded)."""
    law = ContactLaw(bearing_factor=10.0, drag_coefficient=4.0, mixture_density=2000.0, liquid_drag_coefficient=0.5)
    radius, speed = 0.01, 2.0
    dynamic = 0.5 * 2000.0 * math.pi * radius ** 2 * speed ** 2

    def drag(share):
        return law.force(0.01, speed, radius, 0.0, effective_stress=0.0, contact_fraction=share)

    assert drag(1.0) == pytest.approx(4.0 * dynamic, rel=1e-12)
    assert drag(0.0) == pytest.approx(0.5 * dynamic, rel=1e-12)
    assert drag(0.5) == pytest.approx(2.25 * dynamic, rel=1e-12)
    # Out-of-range shares (a suction above the geostatic stress, a pressure above it) are clipped.
    assert drag(3.0) == drag(1.0) and drag(-1.0) == drag(0.0)
    # Without a liquid coefficient the drag is the constant granular one (the law before the change).
    constant = dataclasses.replace(law, liquid_drag_coefficient=None)
    assert constant.force(0.01, speed, radius, 0.0, effective_stress=0.0, contact_fraction=0.0) == drag(1.0)
