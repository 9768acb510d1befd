"""The avatar: dm_control's CMU humanoid walking kinematically, and its cameras.

``avatar.walker`` (``Avatar``, ``AvatarConfig``, ``StepInfo``), ``avatar.gait`` (pure
gait-phase -> joint angles), ``avatar.kinematics`` (pure root motion, ``AvatarConfig``),
``avatar.puppet`` (the walker alone, posing recorded skeletons), ``avatar.camera`` (``EgoCamera``, third-person and top-down
renders, fast render settings), ``avatar.floor_scene`` (a floor + props test world).
"""
import os

# Only EGL works for offscreen rendering on the project's machines (DESIGN.md); must be
# chosen before dm_control / mujoco pick a GL backend. An explicit MUJOCO_GL wins.
os.environ.setdefault("MUJOCO_GL", "egl")

__all__ = ["Avatar", "AvatarConfig", "StepInfo"]


def __getattr__(name: str):
    """``avatar.Avatar`` etc., imported on first use: ``avatar.kinematics`` stays MuJoCo-free."""
    if name in __all__:
        from avatar import walker  # noqa: PLC0415

        return getattr(walker, name)
    raise AttributeError(f"module 'avatar' has no attribute {name!r}")
