"""walter irl's world (tools.experiments.irl_world: the fast path's KinematicWalkway with
unit rewards, posed and stepped the way the module-model sampler and the synthetic walkers
do it) reproduces the MuJoCo walkway task: same ground truth, same pick-ups, hits and
rewards, step for step (heading noise off in both)."""
import math

import numpy as np

from avatar.walker import AvatarConfig
from modules.constants import ACTIONS_DEG, MODULES
from scenes import make_env
from tools.experiments import irl_world


def _toward(angle_rad: float) -> int:
    return int(np.argmin(np.abs(np.radians(ACTIONS_DEG) - angle_rad)))


def test_the_irl_world_matches_the_mujoco_task_step_for_step():
    env = make_env("default", seed=3, avatar_config=AvatarConfig(heading_noise_var_deg2=0.0))
    try:
        env.reset()
        task, physics = env.task, env.physics
        layout = task.arena.layout
        world = irl_world.make_world(irl_world.scene_spec("default"), task.config.object_field_deg)
        world.start([layout], [MODULES])
        rewards = task.config
        picked = hit = 0
        for t in range(120):
            if t % 10 == 5:   # re-posed where it stands, as the sampler poses: no change
                world.set_pose(world.xy, world.heading, world.litter_present)
            truth = world.truth()[0]
            mj = task.ground_truth(physics)
            for i, key in enumerate(("nearest_litter", "nearest_obstacle", "walkway")):
                np.testing.assert_allclose(truth[i], mj[key], atol=1e-9, err_msg=f"{key} t={t}")
            target = truth[0] if t < 60 else truth[1]  # seek litter, then obstacles
            action = _toward(target[1])
            out = world.step([action], np.zeros(1))
            env.step(np.int64(action))
            expected = {"litter": rewards.litter_reward * out.rewards[0, 0],
                        "obstacle": rewards.obstacle_reward * out.rewards[0, 1],
                        "walkway": rewards.walkway_reward * out.rewards[0, 2]}
            for m in MODULES:
                assert task.module_rewards[m] == expected[m], (m, t)
            np.testing.assert_array_equal(world.litter_present[0, :len(layout.litter_xy)],
                                          task.litter_present)
            np.testing.assert_allclose(world.xy[0], task.avatar.xy(physics), atol=1e-9)
            assert math.isclose(world.pose()[1][0], task.avatar.heading_rad(physics), abs_tol=1e-12)
            picked += int(out.rewards[0, 0])
            hit += int(out.rewards[0, 1] == 0)
        assert picked >= 2 and hit >= 1  # the comparison covered pick-ups and hits
    finally:
        env.close()
