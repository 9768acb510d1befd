"""A Gymnasium adapter of the walkway environment (``scenes.make_env``).

Registered by ``import scenes`` as ``walter/Sidewalk-v0`` (default preset) and
``walter/Sidewalk-<preset>-v0``::

    import gymnasium, scenes
    env = gymnasium.make("walter/Sidewalk-v0")

``reset(seed=..., options={"active_modules": [...]})`` → (obs, info) (the active set
stays until changed again);
``step(action)`` → (obs, G, terminated=False, truncated at ``episode_steps``, info).

The observation is what the agent may see, every space bounded: ``litter_state``,
``obstacle_state``, ``walkway_state`` (``Discrete(441)``: the noiseless discretised ground
truth), ``active_modules`` (``MultiBinary(3)``, ``MODULES`` order) and, with
``TaskConfig.ego_image``, ``ego_image`` (``Box(0, 255, (H, W, 3), uint8)``). The spaces are
derived from the task's bounded dm_env specs. The individual module rewards and the
continuous ground truth are in ``info`` only (``WalkwayTask.evaluation``), for evaluation.
Stepping before ``reset()`` or after the episode was truncated raises
``gymnasium.error.ResetNeeded``.
"""
from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
from dm_env import specs
from gymnasium import spaces

from scenes.env import make_env
from scenes.task import TaskConfig


def space_from_spec(spec: specs.Array) -> spaces.Space:
    """The Gymnasium space of a bounded dm_env spec.

    Scalar integers → ``Discrete``; integer arrays bounded by 0 and 1 → ``MultiBinary``;
    anything else bounded → ``Box``. An unbounded spec raises ``TypeError``: every
    observation must declare its bounds.
    """
    if not isinstance(spec, specs.BoundedArray):
        raise TypeError(f"observation {spec.name!r}: {spec!r} has no bounds; declare a "
                        "specs.BoundedArray for it")
    low = np.broadcast_to(spec.minimum, spec.shape)
    high = np.broadcast_to(spec.maximum, spec.shape)
    if np.issubdtype(spec.dtype, np.integer) and spec.shape == ():
        return spaces.Discrete(int(high) - int(low) + 1, start=int(low))
    if np.issubdtype(spec.dtype, np.integer) and (low == 0).all() and (high == 1).all():
        return spaces.MultiBinary(spec.shape)
    return spaces.Box(low, high, spec.shape, spec.dtype)


def _as_space_value(value, space: spaces.Space):
    """An observation value in the exact type ``space`` holds (fresh, never a view)."""
    if isinstance(space, spaces.Discrete):
        return np.int64(value)
    return np.array(value, dtype=space.dtype)


class WalkwayGymEnv(gymnasium.Env):
    """Gymnasium view of the composer walkway environment."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, spec: str | Path = "default", *, task_config: TaskConfig = TaskConfig(),
                 avatar_config=None, render_mode: str | None = None) -> None:
        """Args: spec: a preset name or TOML path (see ``scenes.make_env``); task_config;
        avatar_config: an ``avatar.AvatarConfig``; render_mode: None or "rgb_array"
        (``render()`` then returns a (240, 320, 3) uint8 third-person view)."""
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}: must be None or 'rgb_array'")
        self.render_mode = render_mode
        self._env = make_env(spec, seed=0, task_config=task_config, avatar_config=avatar_config)
        self._seeded = False
        self._needs_reset = "step() before reset(): call reset() first"
        self.action_space = spaces.Discrete(len(task_config.actions_deg))
        self.observation_space = spaces.Dict({
            name: space_from_spec(s) for name, s in self._env.observation_spec().items()})

    @property
    def task(self):
        """The underlying ``WalkwayTask`` (set_active, evaluation, ground_truth)."""
        return self._env.task

    @property
    def dm_env(self):
        """The underlying ``composer.Environment``."""
        return self._env

    def _obs(self, timestep) -> dict:
        return {k: _as_space_value(v, self.observation_space[k])
                for k, v in timestep.observation.items()}

    def _info(self) -> dict:
        return self._env.task.evaluation(self._env.physics)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None or not self._seeded:
            self._env.random_state.seed(int(self.np_random.integers(0, 2**31 - 1)))
            self._seeded = True
        options = dict(options or {})
        if "active_modules" in options:
            self._env.task.set_active(options.pop("active_modules"))
        if options:
            raise ValueError(f"options={options!r}: unknown keys; allowed: active_modules")
        timestep = self._env.reset()
        self._needs_reset = None
        return self._obs(timestep), self._info()

    def step(self, action):
        if self._needs_reset is not None:
            raise gymnasium.error.ResetNeeded(self._needs_reset)
        if not self.action_space.contains(action):
            raise ValueError(f"action={action!r}: must be an integer in [0, {self.action_space.n - 1}]")
        timestep = self._env.step(int(action))
        truncated = bool(timestep.last())
        if truncated:
            self._needs_reset = (f"step() after the episode was truncated (after "
                                 f"{self._env.task.steps} steps): call reset() to start a new one")
        return self._obs(timestep), float(timestep.reward), False, truncated, self._info()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from avatar.camera import apply_fast_render_settings, render_third_person  # noqa: PLC0415

        apply_fast_render_settings(self._env.physics.model)
        return render_third_person(self._env.physics, self._env.task.avatar)

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None


__all__ = ["WalkwayGymEnv", "space_from_spec"]
