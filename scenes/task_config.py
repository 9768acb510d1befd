"""``TaskConfig``: episode, action and reward settings of the walkway task — pure (no
MuJoCo), so the MuJoCo-free worlds (``scenes.kinematic``, ``tools.experiments.irl_world``)
take the same config as ``scenes.task.WalkwayTask``, which re-exports it."""
from __future__ import annotations

import dataclasses
import math

from modules.constants import ACTIONS_DEG, DEFAULT_REWARDS, MODULES, check_modules


@dataclasses.dataclass(frozen=True, kw_only=True)
class TaskConfig:
    """Episode, action and reward settings of :class:`WalkwayTask`."""

    episode_steps: int = 325
    """Decision steps per episode (truncation, discount stays 1)."""
    actions_deg: tuple[float, ...] = ACTIONS_DEG
    """Heading change of each discrete action, degrees, negative = turn right."""
    active_modules: tuple[str, ...] = MODULES
    """Modules whose rewards are summed into G at the start (change with set_active)."""
    litter_reward: float = DEFAULT_REWARDS["litter"]
    """Reward for each litter object intersected (the object is then removed)."""
    obstacle_reward: float = DEFAULT_REWARDS["obstacle"]
    """Reward for each step that intersects no obstacle (0 while intersecting)."""
    walkway_reward: float = DEFAULT_REWARDS["walkway"]
    """Reward for each step that ends on the walkway."""
    object_field_deg: float = 50.0
    """The nearest-litter / nearest-obstacle ground truth ignores objects more than this
    many degrees off the heading (50 = the paper's state, 180 = all)."""
    ego_image: bool = False
    """Add the egocentric RGB image (observation "ego_image") — costs one render a step."""
    image_width: int = 128
    """Egocentric image width, pixels."""
    image_height: int = 96
    """Egocentric image height, pixels."""

    def __post_init__(self) -> None:
        if self.episode_steps < 1:
            raise ValueError(f"episode_steps={self.episode_steps!r}: must be an integer >= 1")
        if not self.actions_deg or not all(math.isfinite(a) for a in self.actions_deg):
            raise ValueError(f"actions_deg={self.actions_deg!r}: must be finite numbers")
        check_modules(self.active_modules, "active_modules")
        for name in ("litter_reward", "obstacle_reward", "walkway_reward"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name}={getattr(self, name)!r}: must be finite")
        if not 0 < self.object_field_deg <= 180:
            raise ValueError(f"object_field_deg={self.object_field_deg!r}: must be in (0, 180]")
        if self.image_width < 8 or self.image_height < 8:
            raise ValueError(f"image_width, image_height = {self.image_width}, "
                             f"{self.image_height}: must be >= 8")
