"""What the command-line verbs share: the usage error, the --quiet option, the printed rows."""

from __future__ import annotations

import argparse
import math
import sys

from ..physics.constants import STANDARD_GRAVITY


class UsageError(Exception):
    """Bad command-line input that is not a scenario problem (exit code 2)."""


def add_quiet_argument(parser) -> None:
    """``-q/--quiet`` on a verb; also accepted before the verb (``porefluid -q sweep ...``)."""
    parser.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="no progress bars and no line per scene; only the results")


def format_value(value: float, unit: str = "", digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    return f"{value:.{digits}g}{(' ' + unit) if unit else ''}"


def numbers_table(numbers) -> list[tuple[str, str]]:
    """The dimensionless numbers and predictions, as (label, value) rows."""
    g = STANDARD_GRAVITY
    rows = [
        ("packing excess dphi = phi0 - phi_c", format_value(numbers.packing_excess)),
        ("impact time tau_i = D/V", format_value(numbers.impact_time, "s")),
        ("diffusion time tau_d (L = D)", format_value(numbers.diffusion_time, "s")),
        ("diffusion time tau_d (L = a_max)", format_value(numbers.diffusion_time_contact, "s")),
        ("C = tau_d / tau_i (L = D)", format_value(numbers.compressibility_number)),
        ("C (L = a_max)", format_value(numbers.compressibility_number_contact)),
        ("lambda", format_value(numbers.impact_parameter)),
        ("lambda dphi", format_value(numbers.lambda_dphi)),
        ("t_m", format_value(numbers.collision_time, "s")),
        ("reduced model: delta_max", format_value(numbers.predicted_max_penetration, "m")),
        ("reduced model: t_end (U/V = 0.05)", format_value(numbers.predicted_stop_time, "s")),
        ("reduced model: gamma_max", f"{format_value(numbers.predicted_max_deceleration, 'm/s^2')} "
                                     f"({format_value(numbers.predicted_max_deceleration / g, 'g', 3)})"),
        ("Darcy pressure (eta/kappa)|dphi| V D", format_value(numbers.darcy_pressure, "Pa")),
        ("gas-state pressure |dphi|/(chi phi0 (1-phi0))", format_value(numbers.gas_state_pressure, "Pa")),
        ("predicted P_f (Darcy if C < 1, else gas state)", format_value(numbers.predicted_pore_pressure, "Pa")),
        ("P_grav = phi0 Delta_rho g D", format_value(numbers.gravity_pressure, "Pa")),
        ("P_f / P_grav", format_value(numbers.pressure_ratio)),
        ("predicted regime", numbers.regime),
        ("Darcy flux q = alpha |dphi| V", format_value(numbers.darcy_flux, "m/s")),
        ("particle Reynolds Re_p = rho_f q d / eta", format_value(numbers.particle_reynolds_number)),
        ("Forchheimer (1.75/150) Re_p / phi0", format_value(numbers.forchheimer_number)
         + ("  (> 1: Darcy's law fails)" if numbers.forchheimer_number > 1 else "")),
    ]
    return rows


def model_constants_table(medium) -> list[tuple[str, str]]:
    """The contact law's constants as the scene resolves them: alpha, and A at phi0 and at phi_c (with a friction
    angle A(beta), tan beta = tan beta0 + alpha dphi; without one, model.bearing_factor at both)."""
    return [
        ("dilatancy constant alpha", format_value(medium.dilatancy_constant)),
        ("bearing factor A at phi0", format_value(medium.bearing_factor)),
        ("bearing factor A0 at phi_c", format_value(medium.critical_bearing_factor)),
    ]


def print_rows(rows, stream=None) -> None:
    stream = stream or sys.stdout
    width = max(len(label) for label, _ in rows)
    for label, value in rows:
        print(f"  {label:<{width}}  {value}", file=stream)


def summary_rows(result) -> list[tuple[str, str]]:
    s, d, n = result.summary, result.diagnostics, result.numbers
    return [
        ("C", format_value(n.compressibility_number)),
        ("regime (predicted)", n.regime),
        ("max penetration", format_value(s["max_penetration"], "m")),
        ("max deceleration", f"{format_value(s['max_deceleration'], 'm/s^2')} ({format_value(s['max_deceleration'] / STANDARD_GRAVITY, 'g', 3)})"),
        ("stop time (U < 5% V)" if result.scenario.output.stop_speed_fraction == 0.05 else "stop time",
         format_value(s["stop_time"], "s")),
        ("peak pore pressure", format_value(s["peak_pressure"], "Pa")),
        ("peak contact pressure", format_value(s["peak_contact_pressure"], "Pa")),
        ("steps", str(d["n_steps"])),
        ("wall time", format_value(d["wall_time"], "s", 3)),
        ("stop reason", d["stop_reason"]),
    ] + _cavitation_rows(result) + [
        (f"probe r = {r:g} m, z = {z:g} m: peak", format_value(_signed_extreme(result.probe_pressure[:, k]), "Pa"))
         for k, (r, z) in enumerate(result.probe_positions)] + [
        ("warning", text) for text in filter(None, d.get("validity_warnings", "").split(" | "))]


def _cavitation_rows(result) -> list[tuple[str, str]]:
    """The cavity, when the run cavitated: how many cells at most, and its largest vapour volume."""
    cells = result.diagnostics.get("max_cavitating_cells", 0)
    if not cells:
        return []
    largest = format_value(float(result.trajectory["vapour_volume"].max()), "m^3")
    return [("cavitation", f"{cells} cells at most, vapour volume up to {largest}")]


def _signed_extreme(values) -> float:
    """The value of largest magnitude, with its sign."""
    return float(values[abs(values).argmax()]) if len(values) else math.nan
