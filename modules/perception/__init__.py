"""Perception of the modules: trackers (Kalman filters), gaze schedulers (Eq. 11) and the
measurement sources, behind one protocol (``PerceptionModel``) and one registry (``MODES``).

    from modules.perception import PerceptionConfig, make_perception
    perception = make_perception(PerceptionConfig(mode="privileged"), rng)

Pure: no MuJoCo (rendering is the caller's callback); OpenCV only when rendered mode
first measures an image.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np

from modules.perception.core import Perception, PerceptionConfig, PerceptionStep, RenderFn
from modules.perception.truth import GroundTruthPerception


class PerceptionModel(Protocol):
    """What the episode loop drives each decision step (DESIGN.md loop, steps 1-4)."""

    mode: str
    """The registry name of this mode."""
    renders: bool
    """True if ``step`` needs a ``render_fn`` (rendered mode); else it needs ``truth``."""
    active: tuple[str, ...]

    def reset(self, active, truth: Mapping[str, np.ndarray] | None = None) -> None:
        """Start an episode with the active modules (canonical order)."""

    def step(self, q_tables: Mapping[str, np.ndarray], *, truth=None,
             render_fn: RenderFn | None = None, pose_world=None) -> PerceptionStep:
        """Gaze, look, see, fuse for one decision step."""

    def predict_motion(self, turn_rad: float, forward_m: float) -> None:
        """After the avatar moved: propagate beliefs with the efference copy."""

    def states(self) -> dict[str, int]:
        """{module: state 0..440} of every active module."""

    def beliefs(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """{module: (mean (2,), covariance (2, 2))}."""


MODES = {
    "truth": lambda config, rng: GroundTruthPerception(),
    "privileged": lambda config, rng: Perception(config, rng=rng),
    "rendered": lambda config, rng: Perception(config, rng=rng),
}
"""Perception-mode registry: name -> factory(PerceptionConfig, rng) -> PerceptionModel."""


def make_perception(config: PerceptionConfig, rng: np.random.Generator) -> PerceptionModel:
    """The perception of one episode for ``config.mode`` (``MODES``)."""
    return MODES[config.mode](config, rng)


__all__ = ["MODES", "GroundTruthPerception", "Perception", "PerceptionConfig", "PerceptionModel",
           "PerceptionStep", "make_perception"]
