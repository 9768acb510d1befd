"""The render callback of rendered perception: turn the eye to a target, render, give the
camera pose in the avatar ground frame (what modules.vision expects)."""
from __future__ import annotations

import numpy as np

from modules.frames import ground_to_world, pose_in_ground


def camera_in_ground(ego, avatar, physics) -> tuple[np.ndarray, np.ndarray]:
    """EgoCamera pose (position (3,), R ground-from-camera (3, 3)) in the avatar ground frame."""
    return pose_in_ground(*ego.pose_world(), avatar.xy(physics), avatar.heading_rad(physics))


def make_render_fn(env, ego):
    """render_fn(name, target_ground_xyz) for modules.perception.core.Perception.step.

    env: a scenes.make_env environment (its task's avatar and physics); ego: an
    avatar.camera.EgoCamera bound to env.physics (make a new one after each env.reset(),
    the physics is recompiled). The callback points the head/eye at the target
    (avatar.look_at, world point) and returns (rgb (H, W, 3) uint8, intrinsics,
    cam_position (3,), cam_rot (3, 3)) with the pose in the avatar ground frame.
    """
    avatar = env.task.avatar

    def render_fn(name: str, target_ground_xyz: np.ndarray):
        del name
        physics = env.physics
        xy, heading = avatar.xy(physics), avatar.heading_rad(physics)
        avatar.look_at(physics, ground_to_world(target_ground_xyz, xy, heading))
        rgb = ego.render()
        pos, rot = pose_in_ground(*ego.pose_world(), xy, heading)
        return rgb, ego.intrinsics(), pos, rot

    return render_fn
