"""Angles and the avatar ground frame, defined once (pure numpy).

The avatar ground frame: origin at the avatar's root projected on z = 0, x along its
heading, y to its left, z up; headings are yaw angles in the world, radians.
"""
from __future__ import annotations

import numpy as np


def wrap_angle(angle_rad):
    """Wrap radians (any shape) to (-pi, pi]: an object straight behind is at +pi.

    Values already inside come back bit-exact (bin edges stay edges). Returns a float for
    a scalar input, else an ndarray.
    """
    a = np.asarray(angle_rad, float)
    wrapped = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    wrapped = np.where(wrapped == -np.pi, np.pi, wrapped)
    out = np.where((a > -np.pi) & (a <= np.pi), a, wrapped)
    return float(out) if out.ndim == 0 else out


def yaw_matrix(heading_rad: float) -> np.ndarray:
    """(3, 3) world-from-ground rotation of a frame yawed by ``heading_rad`` about z."""
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def ground_to_world(xyz_ground, avatar_xy, heading_rad: float) -> np.ndarray:
    """(3,) world point of an avatar-ground-frame point (avatar at world xy (2,), yaw heading)."""
    p = np.asarray(xyz_ground, float)
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    return np.array([avatar_xy[0] + c * p[0] - s * p[1], avatar_xy[1] + s * p[0] + c * p[1], p[2]])


def pose_in_ground(pos_world, rot_world, avatar_xy, heading_rad: float):
    """A world pose (position (3,), rotation (3, 3)) expressed in the avatar ground frame."""
    ground_from_world = yaw_matrix(heading_rad).T
    offset = np.array([avatar_xy[0], avatar_xy[1], 0.0])
    return ground_from_world @ (np.asarray(pos_world) - offset), ground_from_world @ rot_world
