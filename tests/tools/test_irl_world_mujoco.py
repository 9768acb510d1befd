"""The pure root motion of modules.irl.kinematics reproduces the MuJoCo walkway task: same
ground truth, same pick-ups, hits and rewards, step for step (heading noise off in both)."""
import math

import numpy as np

from avatar.walker import AvatarConfig
from modules.constants import ACTIONS_DEG, MODULES
from modules.irl import kinematics as kin
from scenes import make_env


def _toward(angle_rad: float) -> int:
    return int(np.argmin(np.abs(np.radians(ACTIONS_DEG) - angle_rad)))


def test_pure_kinematics_match_the_mujoco_task_step_for_step():
    env = make_env("default", seed=3, avatar_config=AvatarConfig(heading_noise_var_deg2=0.0))
    try:
        env.reset()
        task, physics = env.task, env.physics
        layout = task.arena.layout
        worlds = kin.Worlds.from_layouts([layout])
        xy = np.asarray(layout.start_xy, float).reshape(1, 1, 2)
        heading = np.array([[layout.start_heading]])
        present = worlds.litter_valid[:, None, :].copy()
        rewards = task.config
        picked = hit = 0
        for t in range(120):
            truth = kin.ground_truth(worlds, xy, heading, present)
            mj = task.ground_truth(physics)
            for m, key in (("litter", "nearest_litter"), ("obstacle", "nearest_obstacle"),
                           ("walkway", "walkway")):
                np.testing.assert_allclose([v[0, 0] for v in truth[m]], mj[key], atol=1e-9, err_msg=f"{m} t={t}")
            target = truth["litter"] if t < 60 else truth["obstacle"]  # seek litter, then obstacles
            action = _toward(target[1][0, 0])
            out = kin.step(worlds, xy, heading, present, np.full((1, 1), ACTIONS_DEG[action]), np.zeros((1, 1)))
            env.step(np.int64(action))
            expected = {"litter": rewards.litter_reward * out.rewards["litter"][0, 0],
                        "obstacle": rewards.obstacle_reward * out.rewards["obstacle"][0, 0],
                        "walkway": rewards.walkway_reward * out.rewards["walkway"][0, 0]}
            for m in MODULES:
                assert task.module_rewards[m] == expected[m], (m, t)
            np.testing.assert_array_equal(out.litter_present[0, 0, :len(layout.litter_xy)], task.litter_present)
            np.testing.assert_allclose(out.xy[0, 0], task.avatar.xy(physics), atol=1e-9)
            assert math.isclose(out.heading[0, 0], task.avatar.heading_rad(physics), abs_tol=1e-12)
            picked += int(out.rewards["litter"][0, 0])
            hit += int(out.rewards["obstacle"][0, 0] == 0)
            xy, heading, present = out.xy, out.heading, out.litter_present
        assert picked >= 2 and hit >= 1  # the comparison covered pick-ups and hits
    finally:
        env.close()
