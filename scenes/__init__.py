"""The world: procedural sidewalk layout, MJCF arena and props, the walkway task.

* ``scenes.make_env(spec, ...)`` → a dm_control ``composer.Environment`` (dm_env API) for
  any scene spec; ``scenes.load(preset, **task_options)`` is its suite-style twin for the
  shipped presets (``scenes.presets()``).
* ``import scenes`` registers the Gymnasium adapter (``scenes.gym_env.WalkwayGymEnv``):
  ``gymnasium.make("walter/Sidewalk-v0")`` is the default preset and
  ``gymnasium.make("walter/Sidewalk-<preset>-v0")`` each other one (``GYM_IDS``). The
  registration names an entry-point string, so importing ``scenes`` loads neither MuJoCo
  nor dm_control (``scenes.layout`` is pure numpy); they load when an env is made.

Observations hold only what the agent may see (module states, the active set, the
optional egocentric image); the per-module rewards and the ground truth are
evaluation-only (``task.evaluation(physics)``; ``info`` in Gymnasium). See
``scenes.task``.
"""
import os
import re

# Offscreen rendering on CPU machines: EGL, chosen before mujoco is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

from scenes.env import load, make_env  # noqa: E402
from scenes.spec import preset_names as presets  # noqa: E402

GYM_ENTRY_POINT = "scenes.gym_env:WalkwayGymEnv"


def gym_id(preset: str) -> str:
    """The Gymnasium id of a preset: ``walter/Sidewalk-v0`` for "default", else
    ``walter/Sidewalk-<preset>-v0``."""
    return "walter/Sidewalk-v0" if preset == "default" else f"walter/Sidewalk-{preset}-v0"


# Presets whose name cannot be part of a Gymnasium id (e.g. a space in it) get none.
GYM_IDS: dict[str, str] = {p: gym_id(p) for p in presets() if re.fullmatch(r"[\w.]+(-[\w.]+)*", p)}
"""Preset name -> its registered Gymnasium id."""


def _register_gymnasium_ids() -> None:
    import gymnasium  # noqa: PLC0415

    for preset, env_id in GYM_IDS.items():
        if env_id not in gymnasium.registry:  # a re-import must not warn about overriding
            gymnasium.register(env_id, entry_point=GYM_ENTRY_POINT, kwargs={"spec": preset})


_register_gymnasium_ids()

__all__ = ["GYM_IDS", "gym_id", "load", "make_env", "presets"]
