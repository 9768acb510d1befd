"""The walkway's shared vocabulary, defined once (pure Python; imported by every package).

The world (``scenes``), the body (``avatar``), the brain (``modules``) and the tools all
speak of the same three modules, the same five heading changes and the same 21 × 21
state grids; each of those is written here and nowhere else.
"""
from __future__ import annotations

MODULES: tuple[str, ...] = ("litter", "obstacle", "walkway")
"""The visuomotor modules, in the canonical order of every table ``[module, state, action]``."""
ACTIONS_DEG: tuple[float, ...] = (-15.0, -7.5, 0.0, 7.5, 15.0)
"""Heading change of each discrete action, degrees (negative = turn right)."""
N_ACTIONS: int = len(ACTIONS_DEG)
N_BINS: int = 21
"""Bins per state dimension (log distance × angle, or offset × heading)."""
N_STATES: int = N_BINS * N_BINS
"""States per module (441)."""
DEFAULT_REWARDS: dict[str, float] = {"litter": 4.0, "obstacle": 1.0, "walkway": 0.8}
"""The paper's rewards: litter per object picked up, obstacle per step without a hit,
walkway per step on it. Read-only by convention: copy before changing."""
TRUTH_KEYS: dict[str, str] = {"litter": "nearest_litter", "obstacle": "nearest_obstacle",
                              "walkway": "walkway"}
"""Module name -> key of ``WalkwayTask.ground_truth`` (evaluation only)."""
OBJECT_TRUTH_KEYS: dict[str, str] = {"litter": "litter_objects", "obstacle": "obstacle_objects"}
"""Object module -> key of the per-class truth array in ``EpisodeRunner.truth()``: (k, 2)
float (distance_m, angle_rad) of every present object of that class, egocentric
(``scenes.layout.egocentric_objects``; evaluation only: the source of privileged foveal
measurements, which measure only the objects inside the foveal window)."""


def check_modules(modules, field: str = "modules") -> tuple[str, ...]:
    """Validate module names; returns them as a tuple in canonical order.

    Raises ``ValueError`` naming ``field`` when a name is unknown or repeated.
    """
    modules = tuple(modules)
    bad = [m for m in modules if m not in MODULES]
    if bad or len(set(modules)) != len(modules):
        raise ValueError(f"{field}={modules!r}: must be distinct names from {MODULES}")
    return tuple(m for m in MODULES if m in modules)
