"""The result of one visual routine on one frame: a 2-D measurement with covariance."""
from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True, kw_only=True)
class Measurement:
    """One routine's output for one frame (input to the module's Kalman filter).

    value: (2,) float. Litter/obstacle: (distance_m, angle_rad) of the nearest object in
        the avatar ground frame (angle positive = left). Walkway: (offset_m, heading_rad)
        (offset positive = avatar left of the centre line, heading positive = turned left).
    covariance: (2, 2) float, in the units of value (m^2, rad^2, m*rad).
    seen: False when the routine found nothing; then value is NaN and covariance is
        diag(inf) — a Kalman filter should skip its update.
    ground_xy: (2,) ground-frame position of the object's centre (objects only), else None.
    flags: qualifiers such as "border_left", "border_right", "border_bottom" (object cut
        by that image border), "top_rim" (estimated from the top face), "merged" (blob
        wider than one object), "depth" (used the depth image), "one_edge" (walkway).
    extras: routine-specific diagnostics for drawing (pixel points, fitted lines, ...).
    """
    value: np.ndarray
    covariance: np.ndarray
    seen: bool
    ground_xy: np.ndarray | None = None
    flags: frozenset = frozenset()
    extras: dict = dataclasses.field(default_factory=dict)

    @classmethod
    def not_seen(cls, **extras) -> "Measurement":
        """The "nothing found" measurement: NaN value, infinite diagonal covariance."""
        return cls(value=np.full(2, np.nan), covariance=np.diag([np.inf, np.inf]),
                   seen=False, extras=dict(extras))
