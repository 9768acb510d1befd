"""A Gymnasium adapter of the walkway environment (``scenes.make_env``).

``reset(seed=..., options={"active_modules": [...]})`` → (obs, info);
``step(action)`` → (obs, G, terminated=False, truncated at episode_steps, info). The
individual module rewards and the ground truth are in ``info`` (evaluation only).
"""
from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
from gymnasium import spaces

from scenes.env import make_env
from modules.constants import MODULES
from scenes.task import TaskConfig


class WalkwayGymEnv(gymnasium.Env):
    """Gymnasium view of the composer walkway environment."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, spec: str | Path = "default", *, task_config: TaskConfig = TaskConfig(),
                 avatar_config=None, render_mode: str | None = None) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}: must be None or 'rgb_array'")
        self.render_mode = render_mode
        self._env = make_env(spec, seed=0, task_config=task_config, avatar_config=avatar_config)
        self._seeded = False
        self.action_space = spaces.Discrete(len(task_config.actions_deg))
        obs_spec = self._env.observation_spec()
        self.observation_space = spaces.Dict({
            name: (spaces.Box(0, 255, s.shape, np.uint8) if s.dtype == np.uint8
                   else spaces.Box(-np.inf, np.inf, s.shape, np.float64))
            for name, s in obs_spec.items()})

    @property
    def task(self):
        """The underlying ``WalkwayTask`` (set_active, module_rewards, ground_truth)."""
        return self._env.task

    @property
    def dm_env(self):
        """The underlying ``composer.Environment``."""
        return self._env

    def _obs(self, timestep) -> dict[str, np.ndarray]:
        return {k: (v if v.dtype == np.uint8 else np.asarray(v, dtype=np.float64))
                for k, v in timestep.observation.items()}

    def _info(self) -> dict:
        task = self._env.task
        truth = task.ground_truth(self._env.physics)
        return {"module_rewards": task.module_rewards, "active_modules": task.active_modules,
                "litter_remaining": int(task.litter_present.sum()), "step": task.steps,
                **{k: np.asarray(v) for k, v in truth.items()}}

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
        return self._obs(timestep), self._info()

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action={action!r}: must be an integer in [0, {self.action_space.n - 1}]")
        timestep = self._env.step(int(action))
        return (self._obs(timestep), float(timestep.reward), False, bool(timestep.last()),
                self._info())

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


__all__ = ["WalkwayGymEnv", "MODULES"]
