"""The sphere's contact geometry and the bed's force on it (no FiPy here).

delta is the depth of the sphere's lowest point below the free surface
(positive down), U = d(delta)/dt, a = D f(delta/D) the contact radius with
f(x) = sqrt(x - x^2) for x < 1/2 and 1/2 beyond (Methods).  Newton's law,
z down for the sphere, with every term of :class:`ContactLaw` switchable::

    m d2(delta)/dt2 = m g - A pi a^2 max(sigma_grav - P_c, 0) - F_P - rho_f g V_sub
                      - (1/2) C_d rho_mix pi a^2 U |U|

sigma_grav = phi0 Delta_rho g delta (the overburden at the tip), P_c the pore
pressure averaged over the sphere's leading surface, F_P the pore pressure's
own force on the wetted surface, V_sub the volume below the free surface.
With only the first term and sigma_grav = 0 it is the paper's law -A P_c.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .constants import STANDARD_GRAVITY


def contact_function(relative_penetration):
    """The Methods' contact function f(x) = sqrt(x - x^2) for x < 1/2, else 1/2.

    Works on scalars and arrays; negative x (no contact yet) gives 0.
    """
    if isinstance(relative_penetration, (float, int)):
        # (the step asks for one value at a time, a few times a step: the same arithmetic without numpy's
        # array round trip, 1 us instead of 20)
        x = max(float(relative_penetration), 0.0)
        return math.sqrt(max(x - x * x, 0.0)) if x < 0.5 else 0.5
    x = np.clip(np.asarray(relative_penetration, dtype=float), 0.0, None)
    value = np.where(x < 0.5, np.sqrt(np.clip(x - x * x, 0.0, None)), 0.5)
    return value if value.ndim else float(value)


def contact_radius(penetration, diameter):
    """Contact radius a = D f(delta / D) of a sphere of diameter D (m)."""
    if isinstance(penetration, (float, int)):
        return diameter * contact_function(float(penetration) / diameter)
    return diameter * contact_function(np.asarray(penetration) / diameter)


def bearing_capacity_factor(friction_angle: float) -> float:
    """Soil-mechanics bearing factor A(beta) = (1 + sin b)/(1 - sin b) exp(pi tan b).

    ``friction_angle`` in radians (Methods, "Refined impact model").
    """
    s = math.sin(friction_angle)
    return (1.0 + s) / (1.0 - s) * math.exp(math.pi * math.tan(friction_angle))


def dilatant_friction_angle(critical_friction_angle: float, dilatancy_constant: float,
                            packing_excess: float) -> float:
    """Peak friction angle with dilatancy: tan(beta) = tan(beta0) + alpha max(dphi, 0) (rad).

    A dense bed (dphi > 0) must dilate to shear and resists above its
    critical-state friction (the Methods' refined model); a loose one has no
    peak: it compacts to the critical state within a strain of about 1/alpha,
    far less than a penetration's, so its strength is beta0 (Bolton,
    Geotechnique 36, 65, 1986: the dilatancy index is taken as 0 below the
    critical state).
    """
    return math.atan(math.tan(critical_friction_angle) + dilatancy_constant * max(packing_excess, 0.0))


def submerged_volume(penetration: float, diameter: float) -> float:
    """Volume of the sphere below the free surface (a cap of height min(delta, D)), m^3."""
    height = min(max(penetration, 0.0), diameter)
    return math.pi * height * height * (1.5 * diameter - height) / 3.0


@dataclass(frozen=True)
class ContactLaw:
    """The bed's force on the sphere, N, positive when it resists sinking.

    Parameters
    ----------
    bearing_factor:
        A: the normal stress on the sphere over the grains' effective stress.
    lithostatic_gradient:
        phi0 (rho_p - rho_f) g, Pa/m (0: no overburden in the effective stress).
    drag_coefficient:
        C_d of the inertial drag (1/2) C_d rho_mixture pi a^2 U |U| (0: none) while the grains carry
        their weight; it falls to ``liquid_drag_coefficient`` as the pore pressure takes it over.
    mixture_density:
        rho_mixture = phi0 rho_p + (1 - phi0) rho_f, kg/m^3.
    pore_pressure_force:
        Include the pore pressure's own force on the wetted surface.
    fluid_density:
        rho_f of the buoyancy rho_f g V_sub (0: none).
    """

    bearing_factor: float
    lithostatic_gradient: float = 0.0
    drag_coefficient: float = 0.0
    mixture_density: float = 0.0
    pore_pressure_force: bool = False
    fluid_density: float = 0.0
    liquid_drag_coefficient: float | None = None

    def grain_contact_stress(self, penetration: float, contact_pressure: float) -> float:
        """A max(sigma_grav - P_c, 0), Pa: what the grains push back with.

        A positive pore pressure carries the grains' weight (liquefaction); a
        negative one presses them together (the paper's transient solidification).
        """
        lithostatic = self.lithostatic_gradient * max(penetration, 0.0)
        return self.bearing_factor * max(lithostatic - contact_pressure, 0.0)

    def force(self, penetration: float, speed: float, contact_radius_value: float, contact_pressure: float,
              pressure_force: float = 0.0, diameter: float = 0.0, effective_stress: float | None = None,
              contact_fraction: float = 1.0) -> float:
        """The resisting force for a state, N.

        ``pressure_force`` is F_P, ``diameter`` D (for V_sub); ``effective_stress``,
        when given, is the grains' effective stress averaged over the leading
        surface, max(sigma_geostatic(z) - P, 0) (the moving sphere), in place of
        max(sigma_grav(delta) - P_c, 0) at the tip (the flat punch);
        ``contact_fraction`` in [0, 1], the share of their geostatic stress the
        grains still carry there (1 dry or dense, 0 liquefied), sets the inertial
        drag between the granular and the liquid coefficient (Katsuragi & Durian,
        PRE 87, 052208, 2013: the inertial drag grows with the internal friction).
        """
        area = math.pi * contact_radius_value ** 2
        if effective_stress is None:
            force = area * self.grain_contact_stress(penetration, contact_pressure)
        else:
            force = area * self.bearing_factor * effective_stress
        if self.pore_pressure_force:
            force += pressure_force
        if self.fluid_density > 0.0:
            force += self.fluid_density * STANDARD_GRAVITY * submerged_volume(penetration, diameter)
        if self.drag_coefficient > 0.0:
            coefficient = self.drag_coefficient
            if self.liquid_drag_coefficient is not None:
                coefficient = self.liquid_drag_coefficient + (self.drag_coefficient - self.liquid_drag_coefficient) \
                    * min(max(contact_fraction, 0.0), 1.0)
            force += 0.5 * coefficient * self.mixture_density * area * speed * abs(speed)
        return force
