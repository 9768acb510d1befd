"""The foveal window: what a fixation can measure (pure numpy).

A fixation measures only what lies near the line of sight: the angle between the ray
from the eye to a point and the line of sight (the ray from the eye to the gaze target)
must be at most the window's radius ``fovea_deg``. Points are in the avatar ground frame
(x along the heading, y left, z up, metres); object points are their centres
(``OBJECT_CENTRE_Z_M`` above the ground). In privileged mode the eye sits at
``eye_height_m`` above the root (no head); in rendered mode the window is centred on the
camera's optical axis (modules/vision/objects.py applies the same test to detections).

Of the objects of the fixated module's class inside the window (and inside the module's
field, |bearing| <= field), the nearest is measured: the module state is the nearest
object, so if a nearer one than the tracked target shows up in the window it has become
the module's object.
"""
from __future__ import annotations

import math

import numpy as np

OBJECT_CENTRE_Z_M = 0.25
"""Height of an object's centre (cylinders of height 0.5 m): where the eye looks."""


def angle_from_line_of_sight(eye_xyz, target_xyz, points_xyz) -> np.ndarray:
    """(k,) angle in radians between eye->target and eye->each of points (k, 3)."""
    eye = np.asarray(eye_xyz, float)
    axis = np.asarray(target_xyz, float) - eye
    axis = axis / max(np.linalg.norm(axis), 1e-9)
    rays = np.asarray(points_xyz, float).reshape(-1, 3) - eye
    norms = np.maximum(np.linalg.norm(rays, axis=1), 1e-9)
    return np.arccos(np.clip(rays @ axis / norms, -1.0, 1.0))


def polar_to_points(polar: np.ndarray, z_m: float = OBJECT_CENTRE_Z_M) -> np.ndarray:
    """(k, 3) ground-frame points of (k, 2) (distance_m, angle_rad) at height z_m."""
    polar = np.asarray(polar, float).reshape(-1, 2)
    return np.column_stack([polar[:, 0] * np.cos(polar[:, 1]), polar[:, 0] * np.sin(polar[:, 1]),
                            np.full(len(polar), float(z_m))])


def foveal_nearest(polar: np.ndarray, target_xyz, *, eye_height_m: float, fovea_rad: float,
                   field_rad: float = np.pi) -> int:
    """Index into ``polar`` (k, 2) (distance_m, angle_rad) of the nearest object inside the
    foveal window around ``target_xyz`` (3,) and inside |angle| <= field_rad; -1 if none.

    Inside the window: the cosine of the angle between eye->target and eye->object centre
    is >= cos(fovea_rad) (``angle_from_line_of_sight`` <= fovea_rad, without the arccos;
    one function for the scalar and the batched perception, so both select alike)."""
    polar = np.asarray(polar, float).reshape(-1, 2)
    idx = np.flatnonzero(np.abs(polar[:, 1]) <= field_rad)
    if not len(idx):
        return -1
    d, a = polar[idx, 0], polar[idx, 1]
    ax, ay, az = (float(target_xyz[0]), float(target_xyz[1]),
                  float(target_xyz[2]) - eye_height_m)
    norm = max(math.sqrt(ax * ax + ay * ay + az * az), 1e-9)
    rx, ry, rz = d * np.cos(a), d * np.sin(a), OBJECT_CENTRE_Z_M - eye_height_m
    dot = rx * ax + ry * ay + rz * az
    inside = dot >= math.cos(fovea_rad) * norm * np.maximum(np.sqrt(rx * rx + ry * ry + rz * rz),
                                                            1e-9)
    if not inside.any():
        return -1
    hit = idx[inside]
    return int(hit[np.argmin(polar[hit, 0])])


def field_coverage(fovea_rad: float, field_rad: float) -> float:
    """Fraction of the module's field of bearings (2 field_rad wide) that one fixation
    inspects (2 fovea_rad wide): how much of the unverified area it clears
    (modules/perception/tracking.py, identity)."""
    return float(min(1.0, fovea_rad / field_rad))
