"""The render callback handed to ``Perception.step`` in rendered mode.

``make_render_fn(env, ego)`` returns ``render_fn(name, target_ground_xyz)`` that points the
avatar's gaze at the target (avatar ground frame: origin = root projected on z = 0,
x = heading, y = left, z up; ``None`` = look ahead), renders the egocentric frame and
returns ``(rgb (H, W, 3) uint8, intrinsics dict, cam_pos (3,), cam_R (3, 3))`` with the
camera pose in the avatar ground frame (``cam_R`` ground-from-camera, MuJoCo camera axes).
The gaze helper's ``tools.gaze_render.make_render_fn`` is used when it exists.
"""
from __future__ import annotations

import importlib.util
import math

import numpy as np


def _rot_z(yaw_rad: float) -> np.ndarray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def ground_to_world(physics, avatar, p_ground: np.ndarray) -> np.ndarray:
    """(3,) world point of a point in the avatar ground frame."""
    xy = avatar.xy(physics)
    return _rot_z(avatar.heading_rad(physics)) @ np.asarray(p_ground, float) + np.r_[xy, 0.0]


def world_pose_to_ground(physics, avatar, pos: np.ndarray, rot: np.ndarray):
    """Camera (pos (3,), R (3, 3) world-from-camera) in the avatar ground frame."""
    r_gw = _rot_z(avatar.heading_rad(physics)).T
    xy = avatar.xy(physics)
    return r_gw @ (np.asarray(pos, float) - np.r_[xy, 0.0]), r_gw @ np.asarray(rot, float)


def make_render_fn(env, ego):
    """``render_fn(name, target_ground_xyz)`` for ``env`` (a walkway env) and its EgoCamera."""
    if importlib.util.find_spec("tools.gaze_render") is not None:
        from tools.gaze_render import make_render_fn as theirs  # noqa: PLC0415

        return theirs(env, ego)
    avatar = env.task.avatar
    intrinsics = ego.intrinsics()

    def render_fn(name, target_ground_xyz=None):
        del name
        physics = env.physics
        if target_ground_xyz is None:
            avatar.look_ahead(physics)
        else:
            avatar.look_at(physics, ground_to_world(physics, avatar, target_ground_xyz))
        rgb = ego.render()
        pos, rot = world_pose_to_ground(physics, avatar, *ego.pose_world())
        return rgb, intrinsics, pos, rot

    return render_fn
