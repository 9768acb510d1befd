"""The avatar: dm_control's CMU humanoid walking kinematically, and its cameras.

``avatar.walker`` (``Avatar``, ``AvatarConfig``, ``StepInfo``), ``avatar.gait`` (pure
gait-phase -> joint angles), ``avatar.camera`` (``EgoCamera``, third-person and top-down
renders, fast render settings), ``avatar.floor_scene`` (a floor + props test world).
"""
import os

# Only EGL works for offscreen rendering on the project's machines (DESIGN.md); must be
# chosen before dm_control / mujoco pick a GL backend. An explicit MUJOCO_GL wins.
os.environ.setdefault("MUJOCO_GL", "egl")

from avatar.walker import Avatar, AvatarConfig, StepInfo  # noqa: E402

__all__ = ["Avatar", "AvatarConfig", "StepInfo"]
