"""Root motion of the kinematic avatar — pure numpy, no MuJoCo, vectorised over runs.

One decision step (``advance_root``): the heading turns by the command plus N(0, var)
noise at the start of the step, then the root walks ``speed_m_s * step_s`` metres in a
straight line along the new heading, sampled at ``path_substeps + 1`` points, while the
gait phase advances ``step_s / stride_period_s`` cycles. ``avatar.walker.Avatar.step``
and the MuJoCo-free world (``scenes.kinematic``) both call it, so the two agree bit for bit.

``body_heading`` is the heading MuJoCo reports for that internal heading: the walker's
root orientation is the yaw quaternion times ``UPRIGHT_QUAT``, normalised, turned into a
rotation matrix, and ``Avatar.heading_rad`` reads it back with ``atan2``. That round trip
moves the last bit of about one heading in five; the function replays it in plain IEEE
arithmetic (the operations of ``mju_mulQuat`` and ``mju_quat2Mat``), so ground truth
computed without MuJoCo is bit-identical to the physics' (tests/avatar/test_kinematics.py).

Frames: world z up, heading 0 = +x, counter-clockwise positive, radians.
"""
from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from modules.frames import wrap_angle

@dataclasses.dataclass(frozen=True, kw_only=True)
class AvatarConfig:
    """How the avatar walks and looks."""

    speed_m_s: float = 1.3
    """Walking speed along the heading, metres per second."""
    step_s: float = 0.3
    """Duration of one decision step, seconds."""
    heading_noise_var_deg2: float = 1.0
    """Variance of the Gaussian noise added to each heading change, deg^2."""
    ego_pitch_deg: float = -20.0
    """Default gaze pitch of the egocentric camera (negative = looking down), degrees."""
    stride_period_s: float = 1.1
    """Duration of one gait cycle (two steps), seconds."""
    path_substeps: int = 10
    """Number of sub-intervals of the root path returned per decision step."""
    body_radius_m: float = 0.25
    """Radius of the avatar's ground footprint used for intersections, metres."""
    head_follow_fraction: float = 0.5
    """Fraction of a gaze shift done by turning the head (the eye camera does the rest)."""

    def __post_init__(self) -> None:
        positive = ("speed_m_s", "step_s", "stride_period_s", "body_radius_m")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r}: must be a finite number > 0")
        if not (math.isfinite(self.heading_noise_var_deg2) and self.heading_noise_var_deg2 >= 0):
            raise ValueError(
                f"heading_noise_var_deg2={self.heading_noise_var_deg2!r}: must be finite and >= 0")
        if not -89.0 <= self.ego_pitch_deg <= 89.0:
            raise ValueError(f"ego_pitch_deg={self.ego_pitch_deg!r}: must be in [-89, 89]")
        if self.path_substeps < 1:
            raise ValueError(f"path_substeps={self.path_substeps!r}: must be an integer >= 1")
        if not 0.0 <= self.head_follow_fraction <= 1.0:
            raise ValueError(
                f"head_follow_fraction={self.head_follow_fraction!r}: must be in [0, 1]")


UPRIGHT_QUAT = np.array([0.859, 1.0, 1.0, 0.859]) / np.linalg.norm([0.859, 1.0, 1.0, 0.859])
"""Root quaternion (w, x, y, z) that stands the CMU humanoid upright facing +x."""


@functools.lru_cache(maxsize=8)
def path_fractions(path_substeps: int) -> np.ndarray:
    """(path_substeps + 1, 1) fractions 0..1 of a step at which the root path is sampled
    (read-only, cached)."""
    fractions = np.linspace(0.0, 1.0, int(path_substeps) + 1)[:, None]
    fractions.setflags(write=False)
    return fractions


def advance_root(xy: np.ndarray, heading_rad: np.ndarray, phase: np.ndarray,
                 change_deg: np.ndarray, config) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One decision step of B avatars (``config``: an ``avatar.kinematics.AvatarConfig``).

    Args: xy (B, 2) root ground positions, m; heading_rad (B,) internal headings;
    phase (B,) gait phases in [0, 1); change_deg (B,) applied heading changes (command
    plus noise), degrees, left positive.
    Returns: new headings (B,) wrapped to (-pi, pi], path (B, path_substeps + 1, 2) from
    the old position to the new one, new gait phases (B,).
    """
    heading = wrap_angle(np.asarray(heading_rad, float) + np.radians(change_deg))
    heading = np.atleast_1d(heading)
    direction = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    stride_m = config.speed_m_s * config.step_s
    path = (np.asarray(xy, float)[:, None, :]
            + path_fractions(config.path_substeps)[None] * stride_m * direction[:, None, :])
    new_phase = (np.asarray(phase, float) + config.step_s / config.stride_period_s) % 1.0
    return heading, path, new_phase


_UPRIGHT = tuple(float(u) for u in UPRIGHT_QUAT)


def body_heading(heading_rad) -> np.ndarray:
    """(B,) headings MuJoCo reports (``Avatar.heading_rad``) for internal headings (B,)."""
    h = np.atleast_1d(np.asarray(heading_rad, float))
    half = h / 2
    c, s = np.cos(half), np.sin(half)
    u0, u1, u2, u3 = _UPRIGHT
    quat = np.empty((len(h), 4))   # (cos, 0, 0, sin) x UPRIGHT_QUAT, its zero terms dropped
    quat[:, 0] = c * u0 - s * u3
    quat[:, 1] = c * u1 - s * u2
    quat[:, 2] = c * u2 + s * u1
    quat[:, 3] = c * u3 + s * u0
    quat /= np.sqrt(np.vecdot(quat, quat))[:, None]  # = np.linalg.norm of each row
    q0, q1, q2, q3 = quat.T
    forward_z = 2 * (q2 * q3 - q0 * q1)   # rotation-matrix element [1, 2]
    forward_x = 2 * (q1 * q3 + q0 * q2)   # element [0, 2]
    # math.atan2 (the C library's), as Avatar.heading_rad; numpy's SIMD arctan2 differs
    return np.array([math.atan2(z, x) for z, x in zip(forward_z.tolist(), forward_x.tolist())])
