"""Interfaces: dm_env contract (EnvironmentTestMixin), Gymnasium check_env, determinism,
and what an observation may hold (module states, the active set, the image: nothing else)."""
import warnings

import gymnasium
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils
from gymnasium.utils.env_checker import check_env

import scenes
from modules.constants import DEFAULT_REWARDS, MODULES, TRUTH_KEYS
from scenes import make_env
from scenes.gym_env import WalkwayGymEnv
from scenes.task import TaskConfig

SHORT = TaskConfig(episode_steps=12)
AGENT_KEYS = {"litter_state", "obstacle_state", "walkway_state", "active_modules"}
"""Everything an observation may hold (plus "ego_image" when enabled)."""


class WalkwayEnvContractTest(test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return make_env("small", seed=3, task_config=SHORT)

    def make_action_sequence(self):
        rng = np.random.default_rng(0)
        for _ in range(30):  # crosses two episode ends
            yield np.int64(rng.integers(0, 5))


def _evaluation_keys(env) -> set[str]:
    """Keys of evaluation-only data (the active set is both seen and reported in info)."""
    keys = set(env.task.evaluation(env.physics)) | set(env.task.ground_truth(env.physics))
    return (keys | set(TRUTH_KEYS.values()) | {"module_rewards", "reward"}) - {"active_modules"}


def _assert_agent_keys_only(keys, env, ego_image: bool) -> None:
    keys = set(keys)
    assert keys == AGENT_KEYS | ({"ego_image"} if ego_image else set())
    assert not keys & _evaluation_keys(env)
    assert not [k for k in keys if "reward" in k or k.startswith("nearest")]


@pytest.mark.parametrize("ego_image", [False, True])
def test_dm_env_observation_holds_no_reward_or_ground_truth(ego_image):
    env = make_env("small", seed=0, task_config=TaskConfig(episode_steps=3, ego_image=ego_image))
    _assert_agent_keys_only(env.observation_spec(), env, ego_image)
    for ts in (env.reset(), env.step(2)):
        _assert_agent_keys_only(ts.observation, env, ego_image)
    for name, spec in env.observation_spec().items():  # every spec declares its bounds
        assert np.isfinite(spec.minimum).all() and np.isfinite(spec.maximum).all(), name
    env.close()


@pytest.mark.parametrize("ego_image", [False, True])
def test_gym_observation_holds_no_reward_or_ground_truth(ego_image):
    env = WalkwayGymEnv("small", task_config=TaskConfig(episode_steps=3, ego_image=ego_image))
    _assert_agent_keys_only(env.observation_space.spaces, env.dm_env, ego_image)
    obs, info = env.reset(seed=0)
    _assert_agent_keys_only(obs, env.dm_env, ego_image)
    obs, reward, _, _, info = env.step(2)
    _assert_agent_keys_only(obs, env.dm_env, ego_image)
    assert set(info["module_rewards"]) == set(MODULES)  # the rewards are in info instead
    assert {"nearest_litter", "nearest_obstacle", "walkway", "on_walkway"} <= set(info)
    env.close()


def test_same_seed_same_trajectory_different_seed_differs():
    def run(seed):
        env = make_env("small", seed=seed, task_config=SHORT)
        steps = [env.reset()] + [env.step(a) for a in (0, 2, 4, 2)]
        truth = env.task.ground_truth(env.physics)["nearest_obstacle"]
        env.close()
        return np.array([[ts.observation[f"{m}_state"] for m in MODULES] for ts in steps]), truth
    (states, truth), (states_again, truth_again) = run(5), run(5)
    np.testing.assert_array_equal(states, states_again)
    np.testing.assert_array_equal(truth, truth_again)
    assert not np.array_equal(run(6)[0], states)


def test_episodes_regenerate_the_scene():
    env = make_env("small", seed=1, task_config=TaskConfig(episode_steps=2))
    env.reset()
    first = env.task.arena.layout.litter_xy.copy()
    env.reset()
    second = env.task.arena.layout.litter_xy
    assert first.shape != second.shape or not np.allclose(first, second)


def test_dm_env_step_after_last_starts_a_new_episode():
    """The documented dm_env behaviour (composer auto-resets; the action is ignored)."""
    env = make_env("small", seed=2, task_config=TaskConfig(episode_steps=2))
    env.reset()
    env.step(2)
    assert env.step(2).last()
    ts = env.step(4)
    assert ts.first() and ts.reward is None and env.task.steps == 0


@pytest.mark.parametrize("ego_image", [False, True])
def test_gymnasium_check_env_passes_without_warnings(ego_image):
    config = TaskConfig(episode_steps=12, ego_image=ego_image)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gymnasium.make(scenes.gym_id("small"), task_config=config)
        check_env(env.unwrapped)  # render modes too: the registered spec remakes the env
    env.close()


def test_gym_rewards_and_truncation():
    env = WalkwayGymEnv("small", task_config=SHORT)
    obs, info = env.reset(seed=4, options={"active_modules": ["walkway"]})
    np.testing.assert_array_equal(obs["active_modules"], [0, 0, 1])
    _, reward, terminated, truncated, info = env.step(2)
    assert reward == info["module_rewards"]["walkway"] == DEFAULT_REWARDS["walkway"]
    assert not terminated and not truncated
    for _ in range(SHORT.episode_steps - 1):
        *_, truncated, info = env.step(2)
    assert truncated and info["step"] == SHORT.episode_steps
    env.close()


@pytest.mark.parametrize("make", ["direct", "gymnasium.make"])
def test_gym_step_after_truncation_says_to_reset(make):
    config = TaskConfig(episode_steps=2)
    env = (WalkwayGymEnv("small", task_config=config) if make == "direct"
           else gymnasium.make(scenes.gym_id("small"), task_config=config))
    with pytest.raises(gymnasium.error.ResetNeeded, match=r"reset\(\)"):
        env.step(2)
    env.reset(seed=0)
    env.step(2)
    assert env.step(2)[3]  # truncated
    with pytest.raises(gymnasium.error.ResetNeeded, match=r"truncated.*call reset\(\)"):
        env.step(2)
    env.reset()
    assert not env.step(2)[3]
    env.close()


def test_two_gym_envs_with_the_same_seed_agree():
    def run(seed):
        env = WalkwayGymEnv("small", task_config=SHORT)
        env.action_space.seed(seed)
        out = [env.reset(seed=seed)]
        out += [env.step(env.action_space.sample()) for _ in range(SHORT.episode_steps)]
        env.close()
        return out
    first, second = run(7), run(7)
    assert gymnasium.utils.env_checker.data_equivalence(first, second, exact=True)
    assert not gymnasium.utils.env_checker.data_equivalence(first, run(8))


@pytest.mark.parametrize("preset", scenes.presets())
def test_gymnasium_make_every_preset(preset):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the passive checker gymnasium.make adds stays silent
        env = gymnasium.make(scenes.GYM_IDS[preset], task_config=TaskConfig(episode_steps=3))
        assert env.unwrapped.task.arena.spec.name == preset
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        obs, *_ = env.step(2)
        assert env.observation_space.contains(obs)
    env.close()
