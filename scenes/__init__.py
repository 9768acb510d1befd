"""The world: procedural sidewalk layout, MJCF arena and props, the walkway task.

``make_env`` returns a dm_control ``composer.Environment``; ``scenes.gym_env`` holds the
Gymnasium adapter. ``scenes.layout`` is pure numpy (importing it loads no MuJoCo).
"""
import os

# Offscreen rendering on CPU machines: EGL, chosen before mujoco is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")


def make_env(*args, **kwargs):
    """See :func:`scenes.env.make_env` (imported lazily: ``scenes.layout`` stays numpy-only)."""
    from scenes.env import make_env as _make_env  # noqa: PLC0415

    return _make_env(*args, **kwargs)
