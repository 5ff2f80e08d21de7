"""A ball on an axisymmetric tensor grid: the exact fractions of cells and faces it covers.

The ball (radius R, centre on the axis at height z_c) meets a cell
[r0, r1] x [z0, z1] in a volume (per radian) of
(1/2) integral (clip(R^2 - (z - z_c)^2, r0^2, r1^2) - r0^2) dz, which is
integrated in closed form, so every fraction is exact and continuous in z_c.
Arrays are (n_z, n_r) for cells, with faces r_faces and z_faces increasing.
"""

from __future__ import annotations

import numpy as np


def _covered_integral(s, radius_squared, low, high):
    """G(s) = integral_0^s (clip(R^2 - t^2, low, high) - low) dt, odd in s (arrays broadcast).

    Written as an integral of the excess over ``low`` so that a cell the ball
    misses gets exactly zero (no cancellation of two equal large terms).
    """
    # (np.maximum and np.minimum rather than np.clip: the same values at a third of the call's overhead)
    s_high = np.sqrt(np.maximum(radius_squared - high, 0.0))  # |t| below this: clip at high
    s_low = np.sqrt(np.maximum(radius_squared - low, 0.0))    # |t| above this: nothing covered
    u = np.abs(s)
    middle = np.minimum(np.maximum(u, s_high), s_low)
    # integral of R^2 - low - t^2 from s_high to middle, factorised against cancellation.
    arc = (middle - s_high) * (radius_squared - low - (middle * middle + middle * s_high + s_high * s_high) / 3.0)
    return np.sign(s) * ((high - low) * np.minimum(u, s_high) + arc)


def ball_volume_fractions(r_faces, z_faces, centre_z: float, radius: float, below: float | None = None) -> np.ndarray:
    """Fraction of each cell's volume (r dr dz) inside the ball of ``radius`` centred at (0, centre_z).

    With ``below``, only the part of the ball under the plane z = below counts.
    Returns an (n_z, n_r) array.
    """
    r0, r1 = np.asarray(r_faces[:-1])[None, :], np.asarray(r_faces[1:])[None, :]
    faces = np.asarray(z_faces)[:, None]
    if below is not None:
        # Only the part under z = below: each face clipped there (a cell wholly above it covers nothing).
        faces = np.minimum(faces, below)
    low, high = r0 * r0, r1 * r1
    # G once at every face and differenced: a cell's top face is the next one's bottom, and the integral at
    # each face is the same number either way (half the work of evaluating it at both faces of every cell).
    integral = _covered_integral(faces - centre_z, radius * radius, low, high)
    covered = integral[1:] - integral[:-1]
    full = (high - low) * (np.asarray(z_faces[1:]) - np.asarray(z_faces[:-1]))[:, None]
    return np.minimum(np.maximum(covered / full, 0.0), 1.0)


def radial_face_fractions(r_faces, z_faces, centre_z: float, radius: float) -> np.ndarray:
    """Covered fraction of the faces r = r_faces[i] (cylinder segments), (n_z, n_r + 1)."""
    r = np.asarray(r_faces)[None, :]
    half_height = np.sqrt(np.maximum(radius * radius - r * r, 0.0))
    z0, z1 = np.asarray(z_faces[:-1])[:, None], np.asarray(z_faces[1:])[:, None]
    inside = np.maximum(np.minimum(z1, centre_z + half_height) - np.maximum(z0, centre_z - half_height), 0.0)
    return inside / (z1 - z0)


def axial_face_fractions(r_faces, z_faces, centre_z: float, radius: float) -> np.ndarray:
    """Covered fraction of the faces z = z_faces[j] (annuli), (n_z + 1, n_r)."""
    z = np.asarray(z_faces)[:, None]
    chord_squared = np.maximum(radius * radius - (z - centre_z) ** 2, 0.0)
    r0, r1 = np.asarray(r_faces[:-1])[None, :], np.asarray(r_faces[1:])[None, :]
    low, high = r0 * r0, r1 * r1
    return (np.minimum(np.maximum(chord_squared, low), high) - low) / (high - low)
