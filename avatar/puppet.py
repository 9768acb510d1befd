"""The walker alone, to pose the skeleton of a recorded step that ran without MuJoCo.

``scenes.kinematic`` moves the avatar's root without a physics model; a recording still
wants the bodies (Rerun skeleton) and the eye position (gaze ray). ``SkeletonPuppet``
compiles the CMU humanoid once in an empty world (no scene, no props: ~1 ms a pose
instead of a scene recompile per episode) and poses it with the same
``Avatar.apply_pose`` the walkway scene uses, so its bodies are where the scene's would be.
"""
from __future__ import annotations

import numpy as np
from dm_control import composer, mjcf

from avatar.walker import Avatar, AvatarConfig


class SkeletonPuppet:
    """Pose the walker from a kinematic state; read body origins and the eye position."""

    def __init__(self, config: AvatarConfig = AvatarConfig()) -> None:
        self.avatar = Avatar(config)
        arena = composer.Arena()
        arena.add_free_entity(self.avatar.walker)
        self.physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
        bodies = self.avatar.walker.mjcf_model.find_all("body")
        self._body_ids = np.asarray(self.physics.bind(bodies).element_id)
        where = {int(b): i for i, b in enumerate(self._body_ids)}
        self.parents = np.array([where.get(int(p), -1) for p in
                                 self.physics.model.body_parentid[self._body_ids]])
        """(n_bodies,) index of each body's parent in ``pose``'s rows (-1: the root)."""

    def pose(self, *, xy, heading_rad: float, phase: float, amplitude: float,
             gaze_target=None) -> tuple[np.ndarray, np.ndarray]:
        """Body origins (n_bodies, 3) and eye camera position (3,), world metres, of the
        walker at root ``xy`` (2,) with internal heading, gait phase / amplitude and gaze
        target (world (3,), None = look ahead)."""
        self.avatar.set_state(self.physics, xy=xy, heading_rad=heading_rad, phase=phase,
                              amplitude=amplitude, gaze_target=gaze_target)
        return (self.physics.data.xpos[self._body_ids].copy(),
                self.avatar.head_xyz(self.physics))
