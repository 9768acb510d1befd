"""Interfaces: dm_env contract (EnvironmentTestMixin), Gymnasium check_env, determinism."""
import warnings

import numpy as np
from absl.testing import absltest
from dm_env import test_utils
from gymnasium.utils.env_checker import check_env

from scenes import make_env
from scenes.gym_env import WalkwayGymEnv
from scenes.task import TaskConfig

SHORT = TaskConfig(episode_steps=12)


class WalkwayEnvContractTest(test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return make_env("small", seed=3, task_config=SHORT)

    def make_action_sequence(self):
        rng = np.random.default_rng(0)
        for _ in range(30):  # crosses two episode ends
            yield np.int64(rng.integers(0, 5))


def test_same_seed_same_trajectory_different_seed_differs():
    def run(seed):
        env = make_env("small", seed=seed, task_config=SHORT)
        obs = [env.reset().observation["nearest_obstacle"]]
        obs += [env.step(a).observation["nearest_obstacle"] for a in (0, 2, 4, 2)]
        env.close()
        return np.array(obs)
    np.testing.assert_array_equal(run(5), run(5))
    assert not np.allclose(run(5), run(6))


def test_episodes_regenerate_the_scene():
    env = make_env("small", seed=1, task_config=TaskConfig(episode_steps=2))
    env.reset()
    first = env.task.arena.layout.litter_xy.copy()
    env.reset()
    second = env.task.arena.layout.litter_xy
    assert first.shape != second.shape or not np.allclose(first, second)


def test_gymnasium_check_env_passes():
    env = WalkwayGymEnv("small", task_config=SHORT)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # infinite Box bounds (distances) are intended
        check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=4, options={"active_modules": ["walkway"]})
    assert set(obs) >= {"nearest_litter", "nearest_obstacle", "walkway"}
    _, reward, terminated, truncated, info = env.step(2)
    assert reward == info["module_rewards"]["walkway"] and not terminated and not truncated
    for _ in range(SHORT.episode_steps - 1):
        *_, truncated, info = env.step(2)
    assert truncated and info["step"] == SHORT.episode_steps
    env.close()
