"""Reynolds dilatancy: how a sheared packing dilates or compacts, and where it stops (no FiPy).

The packing fraction relaxes towards an equilibrium value at a rate set by
the shear (Roux & Radjai 1998; Pailha & Pouliquen, JFM 633, 115, 2009):

    d ln(phi)/dt = -alpha gammadot (phi - phi_eq)            (tan psi = alpha (phi - phi_eq))

Two equilibria (``model.dilatancy_law``):

* ``"critical_state"``: phi_eq = phi_c, the paper's law (eq. 1);
* ``"viscous_number"``: phi_eq = phi_c / (1 + sqrt(I)), I = eta gammadot / p_g
  (Boyer, Guazzelli & Pouliquen, PRL 107, 188301, 2011), with p_g the stress
  the grains carry: their effective stress sigma' = sigma_geostatic + q - P (q the
  sphere's bearing stress in its sheared zone, :func:`sphere_bearing_stress`), and
  at least what sheared grains carry out of contact, s = rho_p d^2 gammadot^2 +
  eta gammadot (collisional, as in D-Claw's N = eta gammadot / (rho_p d^2
  gammadot^2 + sigma'), and viscous).
  Where sigma' >> eta gammadot it is the critical-state law; where the pore
  pressure carries the grains (sigma' -> 0) phi_eq falls, so the grains out of
  contact stop compacting and a loose bed's pore pressure cannot exceed what
  its grains carry: their weight and the sphere's.

sigma' enters smoothly: p_g = s + s log(1 + exp(sigma'/s)), which is
sigma' + s beyond a few s and never below s.
"""

from __future__ import annotations

import numpy as np

LAWS = ("critical_state", "viscous_number")


def sphere_bearing_stress(immersed_weight: float, contact_radius: float) -> float:
    """q = W' / (pi a^2), Pa: the sphere's immersed weight W' = (m - rho_f V_sub) g on its contact area.

    The sheared zone is the bearing-capacity failure zone under the sphere, and
    the grains in it carry the sphere's load as well as their own weight
    (Terzaghi, Theoretical Soil Mechanics, 1943, ch. VIII): at rest the stress
    the sphere puts on them is its immersed weight over its contact area,
    taken uniform over the zone.  The dynamic part of the load (m times the
    deceleration) is left out: with it the loose sphere of Fig. 1 stopped at
    1 D in 33 ms instead of sinking (README, the loose case).  Zero before
    contact and for a sphere lighter than the fluid it displaces.
    """
    if contact_radius <= 0.0:
        return 0.0
    return max(immersed_weight, 0.0) / (np.pi * contact_radius * contact_radius)


def grain_stress(effective_stress, collisional_stress):
    """(p_g, d p_g / d sigma'): the stress the grains carry, smooth in sigma' and at least the collisional one."""
    s = np.maximum(collisional_stress, 1e-300)
    x = effective_stress / s
    # softplus and its slope from one exponential, exp(-|x|) <= 1, so finite for any x:
    # log(1 + e^x) = max(x, 0) + log(1 + e^-|x|), and the sigmoid 1 / (1 + e^-x) or e^x / (1 + e^x).
    decay = np.exp(-np.abs(x))
    softplus = np.maximum(x, 0.0) + np.log1p(decay)
    sigmoid = np.where(x >= 0.0, 1.0, decay) / (1.0 + decay)
    return s * (1.0 + softplus), sigmoid


def equilibrium_packing(critical_packing_fraction: float, viscosity: float, shear_rate, stress):
    """phi_eq = phi_c / (1 + sqrt(eta gammadot / p_g)) for a grain stress p_g > 0 (Pa)."""
    return equilibrium_packing_and_slope(critical_packing_fraction, viscosity, shear_rate, stress)[0]


def equilibrium_packing_and_slope(critical_packing_fraction: float, viscosity: float, shear_rate, stress):
    """(phi_eq, d phi_eq / d p_g in 1/Pa, >= 0), from one square root (the closure needs both at every state)."""
    root = np.sqrt(viscosity * shear_rate / stress)
    one_plus_root = 1.0 + root
    return (critical_packing_fraction / one_plus_root,
            critical_packing_fraction * 0.5 * root / (stress * one_plus_root ** 2))
