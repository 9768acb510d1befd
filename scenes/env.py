"""``make_env``: the walkway world as a dm_control ``composer.Environment`` (dm_env API)."""
from __future__ import annotations

from pathlib import Path

from dm_control import composer

from scenes.arena import SidewalkArena
from scenes.spec import SceneSpec, load_spec
from scenes.task import TaskConfig, WalkwayTask


def make_env(spec: SceneSpec | str | Path = "default", *, seed: int | None = None,
             task_config: TaskConfig = TaskConfig(), avatar_config=None,
             active_modules=None) -> composer.Environment:
    """Build the sidewalk world for one scene spec.

    Args:
      spec: a ``SceneSpec``, a preset name ("default" = the paper's setting) or a TOML path.
      seed: seeds the environment's random state (layouts, heading noise); ``None`` =
        fresh entropy.
      task_config: episode length, actions, reward values, optional egocentric image.
      avatar_config: an ``avatar.AvatarConfig`` (default: its defaults).
      active_modules: module names summed into G (default: ``task_config.active_modules``).

    Returns a ``composer.Environment``: discrete action (index into
    ``task_config.actions_deg``), reward G (Eq. 12), observations ``nearest_litter``,
    ``nearest_obstacle``, ``walkway`` (ground truth, (2,) each), ``module_rewards`` (3,),
    ``active_modules`` (3,), optional ``ego_image`` (H, W, 3) uint8. The task is
    ``env.task`` (``set_active``, ``module_rewards``, ``ground_truth``).
    """
    from avatar.walker import Avatar, AvatarConfig  # noqa: PLC0415

    spec = spec if isinstance(spec, SceneSpec) else load_spec(spec)
    avatar = Avatar(avatar_config or AvatarConfig())
    task = WalkwayTask(SidewalkArena(spec), avatar, task_config)
    if active_modules is not None:
        task.set_active(active_modules)
    return composer.Environment(task, random_state=seed, strip_singleton_obs_buffer_dim=True)
