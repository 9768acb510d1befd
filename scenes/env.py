"""The walkway world as a dm_control ``composer.Environment`` (dm_env API).

``make_env`` builds it from any scene spec; ``load`` is the suite-style entry point
(``dm_control.suite.load``) for a shipped preset and task options. Both import
dm_control and MuJoCo only when called, so ``import scenes`` stays light.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

from modules.errors import UserError
from scenes.spec import SceneSpec, load_spec, preset_names

if TYPE_CHECKING:
    from dm_control import composer

    from avatar.walker import AvatarConfig
    from scenes.task import TaskConfig


def make_env(spec: SceneSpec | str | Path = "default", *, seed: int | None = None,
             task_config: TaskConfig | None = None, avatar_config: AvatarConfig | None = None,
             active_modules: tuple[str, ...] | None = None) -> composer.Environment:
    """Build the sidewalk world for one scene spec.

    Args:
      spec: a ``SceneSpec``, a preset name ("default" = the paper's setting, see
        ``scenes.presets()``) or a TOML path.
      seed: seeds the environment's random state (layouts, heading noise); ``None`` =
        fresh entropy.
      task_config: a ``scenes.task.TaskConfig`` (episode length, actions, reward values,
        optional egocentric image); ``None`` = its defaults.
      avatar_config: an ``avatar.AvatarConfig``; ``None`` = its defaults.
      active_modules: module names summed into G (default: ``task_config.active_modules``).

    Returns a ``composer.Environment``. Action: an index into ``task_config.actions_deg``
    (a heading change); reward: G over the active modules (Eq. 12); discount 1 (episodes
    end only by truncation after ``episode_steps``). The observation holds only what the
    agent may see, every spec bounded: ``litter_state``, ``obstacle_state``,
    ``walkway_state`` (() int64 in 0..440, the noiseless discretised ground truth),
    ``active_modules`` ((3,) int8 0/1 in ``MODULES`` order) and, with
    ``task_config.ego_image``, ``ego_image`` ((H, W, 3) uint8). The per-module rewards and
    the continuous ground truth are evaluation-only and never in the timestep: read
    ``env.task.evaluation(env.physics)`` (or ``module_rewards``, ``ground_truth``,
    ``last_hits``, ``last_on_walkway``) after each step.

    Stepping after a LAST timestep follows the dm_env contract: composer starts a new
    episode (a fresh layout from the environment's random state), ignores that action
    and returns a FIRST timestep. Call ``env.reset()`` yourself to start episodes
    deliberately (the Gymnasium adapter instead raises ``ResetNeeded``).
    """
    from dm_control import composer  # noqa: PLC0415

    from avatar.walker import Avatar, AvatarConfig  # noqa: PLC0415
    from scenes.arena import SidewalkArena  # noqa: PLC0415
    from scenes.task import TaskConfig, WalkwayTask  # noqa: PLC0415

    spec = spec if isinstance(spec, SceneSpec) else load_spec(spec)
    avatar = Avatar(avatar_config or AvatarConfig())
    task = WalkwayTask(SidewalkArena(spec), avatar, task_config or TaskConfig())
    if active_modules is not None:
        task.set_active(active_modules)
    return composer.Environment(task, random_state=seed, strip_singleton_obs_buffer_dim=True)


def load(preset: str = "default", *, seed: int | None = None,
         avatar_config: AvatarConfig | None = None, active_modules: tuple[str, ...] | None = None,
         **task_options) -> composer.Environment:
    """The environment of a shipped preset, suite-style (like ``dm_control.suite.load``).

    Args:
      preset: the name of a shipped scene preset (``scenes.presets()``: ``assets/presets``).
      seed, avatar_config, active_modules: as for :func:`make_env`.
      **task_options: fields of ``scenes.task.TaskConfig`` (``episode_steps=50``,
        ``ego_image=True``, ``litter_reward=...``); the rest keep their defaults.

    Returns the ``composer.Environment`` of :func:`make_env`. Raises ``UserError`` for an
    unknown preset (listing the available ones), an unknown task option (listing the
    fields) or a bad option value. For a TOML file of your own use :func:`make_env`.
    """
    from scenes.task import TaskConfig  # noqa: PLC0415

    if preset not in preset_names():
        raise UserError(f"preset={preset!r}: unknown; available presets: "
                        f"{', '.join(preset_names())} (for a TOML file use scenes.make_env)")
    fields = [f.name for f in dataclasses.fields(TaskConfig)]
    unknown = sorted(set(task_options) - set(fields))
    if unknown:
        raise UserError(f"task option {unknown[0]}={task_options[unknown[0]]!r}: unknown; "
                        f"allowed: {', '.join(fields)}")
    try:
        task_config = TaskConfig(**task_options)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    return make_env(preset, seed=seed, task_config=task_config, avatar_config=avatar_config,
                    active_modules=active_modules)
