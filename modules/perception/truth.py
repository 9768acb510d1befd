"""The ``truth`` perception mode: the discretised noiseless ground truth, no gaze.

A stand-in for perception (privileged and noiseless) that implements the same
``modules.perception.PerceptionModel`` protocol as ``modules.perception.core.Perception``,
so the episode loop does not care which one it drives.
"""
from __future__ import annotations

import numpy as np

from modules.constants import TRUTH_KEYS
from modules.discretize import module_state  # noqa: F401  (also imported from here)
from modules.perception.core import PerceptionStep


def truth_from_observation(observation: dict) -> dict[str, np.ndarray]:
    """{module: (2,) ground truth} from a dict with the ``TRUTH_KEYS`` entries."""
    return {m: np.asarray(observation[k], float) for m, k in TRUTH_KEYS.items()}


class GroundTruthPerception:
    """``truth`` mode: the module states are the discretised ground truth (no gaze)."""

    mode = "truth"
    renders = False

    def __init__(self) -> None:
        self.active: tuple[str, ...] = ()
        self._truth: dict[str, np.ndarray] = {}

    def reset(self, active, truth) -> None:
        self.active = tuple(active)
        self._truth = {m: np.asarray(truth[m], float) for m in self.active}

    def step(self, q_tables, *, truth=None, render_fn=None, pose_world=None) -> PerceptionStep:
        del q_tables, render_fn, pose_world
        if truth is not None:
            self._truth = {m: np.asarray(truth[m], float) for m in self.active}
        return PerceptionStep()

    def predict_motion(self, turn_rad: float, forward_m: float) -> None:
        del turn_rad, forward_m  # the next step reads the truth again

    def states(self) -> dict[str, int]:
        return {m: module_state(m, v) for m, v in self._truth.items()}

    def beliefs(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {m: (v.copy(), np.zeros((2, 2))) for m, v in self._truth.items()}
