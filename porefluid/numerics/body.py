"""The sphere on the grid: which part of each cell and face it covers, exactly, at a position.

The sphere (radius R, centre on the axis at z_c = R - delta) is cut out of the
bed: a cell keeps the fraction of its volume outside it, a face the fraction
of its area outside it (:mod:`porefluid.physics.geometry`), so the discrete
operator moves continuously with delta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..physics.contact import contact_radius
from ..physics.geometry import axial_face_fractions, ball_volume_fractions, radial_face_fractions


#: Cover fractions within this of 0 or 1 are round-off of the closed forms, and taken as 0 or 1.
SNAP = 1e-10


def _snap(fraction: np.ndarray) -> np.ndarray:
    """Round-off fractions set to exactly 0 or 1, so that a cell the sphere only grazes cannot flicker."""
    fraction = np.array(fraction)
    fraction[fraction < SNAP] = 0.0
    fraction[fraction > 1.0 - SNAP] = 1.0
    return fraction


@dataclass(frozen=True)
class BodyCover:
    """What the sphere covers at one position: closed fractions of cells and faces, and its surface.

    ``cells`` (n_z, n_r) volume fractions; ``radial`` (n_z, n_r + 1) and
    ``axial`` (n_z + 1, n_r) face fractions; ``projected`` (n_z, n_r): per
    cell, the area (r dr, without 2 pi) of the sphere's surface inside it
    projected on the horizontal, positive where the surface faces down (the
    leading side), negative where it faces up (the wake).
    """

    cells: np.ndarray
    radial: np.ndarray
    axial: np.ndarray
    projected: np.ndarray


def sphere_cover(r_faces, z_faces, diameter: float, penetration: float) -> BodyCover:
    """The cover of a sphere of ``diameter`` whose lowest point is ``penetration`` below z = 0."""
    radius = 0.5 * diameter
    centre_z = radius - penetration
    cells = _snap(ball_volume_fractions(r_faces, z_faces, centre_z, radius))
    radial = _snap(radial_face_fractions(r_faces, z_faces, centre_z, radius))
    axial = _snap(axial_face_fractions(r_faces, z_faces, centre_z, radius))
    # The body part of a cell is closed: the sphere's surface inside the cell
    # projects on the horizontal as (covered area of its top face) - (covered
    # area of its bottom face) (divergence theorem on the covered part).
    annulus = 0.5 * (np.asarray(r_faces[1:]) ** 2 - np.asarray(r_faces[:-1]) ** 2)[None, :]
    projected = (axial[1:] - axial[:-1]) * annulus
    return BodyCover(cells=cells, radial=radial, axial=axial, projected=projected)


def disc_cover(r_faces, z_faces, diameter: float, penetration: float) -> BodyCover:
    """The paper's flat punch: only the contact disc r < a on the surface z = 0 is covered."""
    r_faces, z_faces = np.asarray(r_faces), np.asarray(z_faces)
    n_r, n_z = len(r_faces) - 1, len(z_faces) - 1
    a = float(contact_radius(penetration, diameter))
    inner, outer = r_faces[:-1], r_faces[1:]
    closed = (np.clip(a, inner, outer) ** 2 - inner ** 2) / (outer ** 2 - inner ** 2)
    axial = np.zeros((n_z + 1, n_r))
    axial[-1] = closed
    projected = np.zeros((n_z, n_r))
    projected[-1] = closed * 0.5 * (outer ** 2 - inner ** 2)
    return BodyCover(cells=np.zeros((n_z, n_r)), radial=np.zeros((n_z, n_r + 1)), axial=axial, projected=projected)
