"""Dimensionless numbers, predicted scales and the predicted regime of a scene (paper, Fig. 4).

C = tau_d / tau_i with tau_d = eta chi L^2 / kappa (L = D, and L = a_max),
lambda dphi and the reduced model's predictions (dense scenes), the Darcy and
gas-state pressure estimates, P_grav = phi0 Delta_rho g D, and the regime
their ratio implies.  Nothing here solves a PDE.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from .constants import STANDARD_GRAVITY
from .contact import contact_radius
from .materials import Medium
from .reduced import (
    MAX_DECELERATION,
    MAX_PENETRATION,
    STOP_TIME,
    collision_time,
    impact_parameter,
)


@dataclass(frozen=True)
class SceneNumbers:
    """The numbers every scene reports (SI units; names as in DESIGN.md section 2)."""

    packing_excess: float            # dphi
    impact_time: float               # tau_i = D/V, s
    diffusion_time: float            # tau_d with L = D, s
    diffusion_time_contact: float    # tau_d with L = a_max, s
    compressibility_number: float    # C = tau_d / tau_i (L = D)
    compressibility_number_contact: float  # C with L = a_max
    impact_parameter: float          # lambda
    lambda_dphi: float               # lambda * dphi
    collision_time: float            # t_m (s); nan unless dense
    predicted_max_penetration: float   # (5/2)^(2/5) V t_m, m
    predicted_stop_time: float         # 2.857 t_m, s
    predicted_max_deceleration: float  # 0.601 V / t_m, m/s^2
    predicted_max_contact_radius: float  # a at the predicted delta_max (D/2 unless dense), m
    darcy_pressure: float            # (eta/kappa)|dphi| V D, Pa
    gas_state_pressure: float        # (1/chi)|dphi| / (phi0 (1 - phi0)), Pa
    predicted_pore_pressure: float   # Darcy if C < 1 else gas state, Pa
    gravity_pressure: float          # P_grav = phi0 Delta_rho g D, Pa
    pressure_ratio: float            # P_f / P_grav
    regime: str                      # solid-like, fluid-like or dry granular
    time_scale: float                # the scene's resolving time scale, s
    # Validity of Darcy's law (see :func:`darcy_validity`); nan when the grain diameter is not given.
    darcy_flux: float = math.nan                # q = alpha |dphi| V, m/s
    particle_reynolds_number: float = math.nan  # Re_p = rho_f q d / eta
    forchheimer_number: float = math.nan        # Ergun's inertial / viscous drag at q: (1.75/150) Re_p / phi0

    def as_dict(self) -> dict:
        return asdict(self)


def predicted_regime(packing_excess: float, pressure_ratio: float) -> str:
    """The paper's Fig. 4 reading: which response a scene should show."""
    if pressure_ratio < 1.0 or packing_excess == 0.0:
        return "dry granular"
    return "solid-like" if packing_excess > 0 else "fluid-like"


#: Ergun's constants (viscous 150, inertial 1.75) for the pressure drop through a packed bed.
ERGUN_VISCOUS, ERGUN_INERTIAL = 150.0, 1.75


def darcy_validity(medium: Medium, speed: float, grain_diameter: float) -> tuple[float, float, float]:
    """(q, Re_p, Fo): the Darcy flux the impact drives, and how far Darcy's law holds at it.

    The dilatancy source alpha gammadot dphi, with gammadot ~ U/a over a region
    of size a, drives through the surface a Darcy (superficial) flux
    q = (kappa/eta) |grad P| ~ (kappa/eta) |P_c| / a = alpha |dphi| V (paper,
    eq. 4).  That flux, not the sphere's speed, is the fluid's speed relative
    to the grains, so the particle Reynolds number is Re_p = rho_f q d / eta
    (rho_f V d / eta would call the paper's own dense scene, at 400, far out of
    Darcy's range).  The Forchheimer number is Ergun's ratio of the inertial to
    the viscous pressure drop at q,

        Fo = (1.75 rho_f q d) / (150 eta phi0) = (1.75 / 150) Re_p / phi0,

    so Darcy's law underestimates the drag by the fraction Fo; it fails
    (inertia dominates) where Fo > 1.  The paper's dense case has Re_p = 19,
    Fo = 0.37.
    """
    q = medium.dilatancy_constant * abs(medium.packing_excess) * speed
    reynolds = medium.fluid_density * q * grain_diameter / medium.viscosity
    forchheimer = ERGUN_INERTIAL / ERGUN_VISCOUS * reynolds / medium.packing_fraction
    return q, reynolds, forchheimer


def scene_numbers(medium: Medium, diameter: float, speed: float, impactor_density: float,
                  coupled: bool = True, grain_diameter: float = math.nan) -> SceneNumbers:
    """The :class:`SceneNumbers` of a sphere (diameter D, speed V, density rho_s) on a medium.

    ``coupled`` (the sphere obeys Newton's law) makes the collision time t_m
    the scene's time scale when it is shorter than D/V.  ``grain_diameter`` d
    gives the particle Reynolds and Forchheimer numbers (:func:`darcy_validity`).
    """
    D, V, rho_s = diameter, speed, impactor_density
    dphi = medium.packing_excess
    eta, kappa, chi = medium.viscosity, medium.permeability, medium.compressibility
    phi0 = medium.packing_fraction

    lam = impact_parameter(D, V, rho_s, kappa, eta, medium.critical_bearing_factor * medium.dilatancy_constant)
    impact_time = D / V
    if dphi > 0:
        t_m = collision_time(D, V, lam, dphi)
        delta_max = MAX_PENETRATION * V * t_m
        t_end = STOP_TIME * t_m
        gamma_max = MAX_DECELERATION * V / t_m
        a_max = float(contact_radius(delta_max, D))
    else:
        t_m = delta_max = t_end = gamma_max = math.nan
        a_max = D / 2.0
    tau_d = eta * chi * D ** 2 / kappa
    tau_d_contact = eta * chi * a_max ** 2 / kappa
    C = tau_d / impact_time
    darcy = eta / kappa * abs(dphi) * V * D
    gas = abs(dphi) / (chi * phi0 * (1.0 - phi0))
    p_f = darcy if C < 1.0 else gas
    p_grav = phi0 * medium.buoyant_density * STANDARD_GRAVITY * D
    ratio = p_f / p_grav
    time_scale = min(impact_time, t_m) if dphi > 0 and coupled else impact_time
    return SceneNumbers(
        packing_excess=dphi, impact_time=impact_time, diffusion_time=tau_d,
        diffusion_time_contact=tau_d_contact, compressibility_number=C,
        compressibility_number_contact=tau_d_contact / impact_time, impact_parameter=lam,
        lambda_dphi=lam * dphi, collision_time=t_m, predicted_max_penetration=delta_max,
        predicted_stop_time=t_end, predicted_max_deceleration=gamma_max,
        predicted_max_contact_radius=a_max, darcy_pressure=darcy, gas_state_pressure=gas,
        predicted_pore_pressure=p_f, gravity_pressure=p_grav, pressure_ratio=ratio,
        regime=predicted_regime(dphi, ratio), time_scale=time_scale,
        **dict(zip(("darcy_flux", "particle_reynolds_number", "forchheimer_number"),
                   darcy_validity(medium, V, grain_diameter))))
