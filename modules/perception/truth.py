"""Perception for the training loop: ``modules.perception.core.Perception`` or a stand-in.

The stand-in (``GroundTruthPerception``) discretises the task's ground truth directly —
privileged, noiseless, no gaze — and has the same methods as ``modules.perception.core.Perception``,
so the loop does not care which one it drives.
``make_perception`` returns the stand-in for ``--perception truth``.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from modules.constants import TRUTH_KEYS
from modules.discretize import object_state, walkway_state



@dataclasses.dataclass(frozen=True)
class StandInStep:
    """What one perception step did (the stand-in fixates nothing)."""

    fixated: str | None = None
    measurement: object = None
    target_world_xyz: np.ndarray | None = None


def module_state(name: str, value: np.ndarray) -> int:
    """Discrete state 0..440 of a module from its ground-truth (2,) value."""
    value = np.asarray(value, float)
    if name == "walkway":
        return int(walkway_state(value[0], value[1]))
    return int(object_state(value[0], value[1]))


def truth_from_observation(observation: dict) -> dict[str, np.ndarray]:
    """{module: (2,) ground truth} from a walkway env observation."""
    return {m: np.asarray(observation[k], float) for m, k in TRUTH_KEYS.items()}


class GroundTruthPerception:
    """Privileged stand-in: the module states are the discretised ground truth."""

    mode = "privileged"

    def __init__(self) -> None:
        self._active: tuple[str, ...] = ()
        self._truth: dict[str, np.ndarray] = {}

    def reset(self, active, truth) -> None:
        self._active = tuple(active)
        self._truth = {m: np.asarray(truth[m], float) for m in self._active}

    def step(self, q_tables, *, truth=None, render_fn=None, pose_world=None) -> StandInStep:
        del q_tables, render_fn, pose_world
        if truth is not None:
            self._truth = {m: np.asarray(truth[m], float) for m in self._active}
        return StandInStep()

    def predict_motion(self, turn_rad: float, forward_m: float) -> None:
        del turn_rad, forward_m  # the next step reads the truth again

    def states(self) -> dict[str, int]:
        return {m: module_state(m, v) for m, v in self._truth.items()}

    def beliefs(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {m: (v.copy(), np.zeros((2, 2))) for m, v in self._truth.items()}


def make_perception(mode: str, gaze: str, rng: np.random.Generator):
    """The perception of one episode for ``mode``.

    ``"truth"``: the stand-in (noiseless discretised ground truth, no gaze);
    ``"privileged"`` / ``"rendered"``: ``modules.perception.core.Perception``.
    """
    if mode == "truth":
        return GroundTruthPerception()
    from modules.perception.core import Perception, PerceptionConfig  # noqa: PLC0415

    return Perception(PerceptionConfig(mode=mode, gaze=gaze), rng=rng)
