"""The two models a scene can run (``model.preset``), as the values of every model key they set.

* ``"paper"``: the paper's main-text law exactly (frozen packing, sigma = -A P_c,
  the flat punch at the surface, A alpha = 30 with alpha = 2.5), which the
  Fig. 3 collapse checks;
* ``"default"``: one model for every bed.  The sphere moves through the bed
  as an impermeable body with its sheared zone; the packing evolves towards
  phi_eq(I_v); the force on it is the grains' bearing stress, the pore
  pressure's own force, buoyancy and the mixture's inertial drag.

The default's constitutive constants are fixed once for glass beads by
``porefluid calibrate`` (:mod:`porefluid.studies.calibration`), which prints
them with their residuals; a key given in a scenario file wins over its preset.
"""

from __future__ import annotations

import math

PRESETS = ("default", "paper")

#: Critical-state friction angle of glass beads, degrees: the repose angle of
#: smooth glass beads (22-25 degrees) and the Methods' beta0 = 25 degrees; with
#: it, A(beta0) = 10.7 and the Katsuragi & Durian friction term k = A rho_g g pi D^2/4.
GLASS_BEAD_FRICTION_ANGLE = 25.0


def terzaghi_failure_depth(friction_angle_degrees: float) -> float:
    """Depth of the bearing-capacity failure zone under a rough footing, in half-widths: exp((pi/2) tan beta).

    Terzaghi's mechanism (active wedge, log-spiral fan r0 exp(theta tan beta),
    passive wedge) under a footing of width B = 2a reaches (1/2) exp((pi/2)
    tan beta) B below it: 2.08 a for beta = 25 degrees.  It sets the extent of
    the sheared zone the sphere carries, before any comparison with data.
    """
    return math.exp(0.5 * math.pi * math.tan(math.radians(friction_angle_degrees)))


def terzaghi_failure_reach(friction_angle_degrees: float) -> float:
    """Radius at the surface of the same failure zone, in half-widths: 1 + 2 r1 cos(pi/4 - beta/2).

    The fan about the footing's edge turns through 3 pi/4 - beta/2, from the
    active wedge's side (r0 = 1 / cos beta, at beta below the horizontal) to
    the passive Rankine wedge's (pi/4 - beta/2 below it, outwards), the angle
    in Terzaghi's N_q = exp(2 (3 pi/4 - beta/2) tan beta) / (2 cos^2(pi/4 + beta/2));
    there the spiral has r1 = r0 exp((3 pi/4 - beta/2) tan beta), and the
    passive wedge's base on the surface is 2 r1 cos(pi/4 - beta/2) long:
    6.04 a from the axis for beta = 25 degrees (1 + sqrt 2 for beta = 0).
    With the depth it sets the half spheroid the sphere shears
    (``source_shape = "half_spheroid"``).
    """
    beta = math.radians(friction_angle_degrees)
    fan_angle = 0.75 * math.pi - 0.5 * beta
    spiral_end = math.exp(fan_angle * math.tan(beta)) / math.cos(beta)
    return 1.0 + 2.0 * spiral_end * math.cos(0.25 * math.pi - 0.5 * beta)


#: The values each preset gives to the model keys a scenario leaves out.
PRESET_VALUES = {
    "paper": {
        "dilatancy_constant": 2.5, "bearing_factor": 12.0, "friction_angle": None,
        "packing_evolution": False, "dilatancy_law": "critical_state",
        "gravity": False, "lithostatic_stress": False, "drag": False, "drag_coefficient": 0.5,
        "liquid_drag_coefficient": None,
        "pore_pressure_force": False, "buoyancy": False, "geometry": "flat_punch",
        "source_follows_sphere": False, "shear_zone_extent": 1.0,
        "source_shape": "hemisphere", "shear_zone_lateral_extent": 1.0,
    },
    "default": {
        # alpha and C_d: porefluid calibrate (Fig. 3 collapse and the Uehara law); beta0 as above.
        "dilatancy_constant": 4.76, "bearing_factor": None, "friction_angle": GLASS_BEAD_FRICTION_ANGLE,
        "packing_evolution": True, "dilatancy_law": "viscous_number",
        "gravity": True, "lithostatic_stress": True, "drag": True, "drag_coefficient": 3.85,
        "liquid_drag_coefficient": 0.5,
        "pore_pressure_force": True, "buoyancy": True, "geometry": "moving_sphere",
        "source_follows_sphere": True, "shear_zone_extent": terzaghi_failure_depth(GLASS_BEAD_FRICTION_ANGLE),
        "source_shape": "half_spheroid", "shear_zone_lateral_extent": terzaghi_failure_reach(GLASS_BEAD_FRICTION_ANGLE),
    },
}
