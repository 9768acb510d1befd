"""Walkway task: rewards from MuJoCo distance queries, litter removal, G over active modules."""
import math

import numpy as np
import pytest

from avatar.walker import AvatarConfig
from scenes.env import make_env
from scenes.layout import Layout
from modules.constants import MODULES, TRUTH_KEYS
from modules.discretize import module_state
from scenes.task import TaskConfig

STRAIGHT = 2  # action index of a 0 deg heading change


def _layout(litter=(), obstacles=(), heading=0.0, length=30.0):
    return Layout(centerline=np.array([[0.0, 0.0], [length, 0.0]]), width_m=2.0,
                  litter_xy=np.array(litter, dtype=float).reshape(-1, 2),
                  obstacle_xy=np.array(obstacles, dtype=float).reshape(-1, 2),
                  object_radius_m=0.2, start_xy=np.array([1.0, 0.0]), start_heading=heading)


def _env(layout, steps=20, **task_kw):
    env = make_env("small", seed=0, task_config=TaskConfig(episode_steps=steps, **task_kw),
                   avatar_config=AvatarConfig(heading_noise_var_deg2=0.0))
    env.task.arena.fix_layout(layout)
    return env


def _walk(env, n, action=STRAIGHT):
    env.reset()
    out = []
    for _ in range(n):
        ts = env.step(action)
        out.append((ts, env.task.module_rewards, env.task.last_step_info.path_xy.copy()))
    return out


def test_walking_into_litter_gives_one_reward_and_removes_it():
    env = _env(_layout(litter=[[3.0, 0.05]], obstacles=[[8.0, 1.8]]))
    steps = _walk(env, 12)
    litter = np.array([r["litter"] for _, r, _ in steps])
    assert litter.sum() == 4.0 and np.count_nonzero(litter) == 1
    assert not env.task.litter_present[0]
    frame = env.physics.bind(env.task.arena.prop_frames("litter")[0])
    assert frame.xpos[2] < -1.0  # moved below the ground, out of sight
    assert math.isinf(env.task.ground_truth(env.physics)["nearest_litter"][0])


def test_obstacle_reward_is_zero_exactly_on_intersecting_steps():
    obstacle = np.array([3.0, 0.3])
    env = _env(_layout(obstacles=[obstacle]))
    reach = env.task.avatar.body_radius_m + 0.2
    zero_steps = 0
    for _, rewards, path in _walk(env, 8):
        # the footprint (cylinder) meets the obstacle (cylinder) iff centres are closer than reach
        touches = np.min(np.linalg.norm(path - obstacle, axis=1)) < reach - 1e-3
        clear = np.min(np.linalg.norm(path - obstacle, axis=1)) > reach + 1e-3
        assert rewards["obstacle"] == (0.0 if touches else 1.0) or not (touches or clear)
        zero_steps += rewards["obstacle"] == 0.0
    assert zero_steps >= 2  # a 0.39 m step walks through a 0.9 m wide overlap zone


def test_leaving_the_walkway_stops_the_walkway_reward():
    env = _env(_layout(heading=math.pi / 2))  # walk straight off to the left
    steps = _walk(env, 6)
    walkway = [r["walkway"] for _, r, _ in steps]
    ends = [p[-1] for _, _, p in steps]
    expected = [0.8 if abs(e[1]) <= 1.0 else 0.0 for e in ends]
    assert walkway == pytest.approx(expected)
    assert walkway[0] == 0.8 and walkway[-1] == 0.0
    env.reset()
    on = []
    for _ in range(6):
        env.step(STRAIGHT)
        on.append(env.task.last_on_walkway)
    assert on == [e > 0 for e in expected]


@pytest.mark.parametrize("active", [("litter", "walkway"), ("obstacle",), MODULES])
def test_global_reward_is_sum_over_active_modules_only(active):
    env = _env(_layout(litter=[[2.5, 0.0]], obstacles=[[4.5, 0.1]]))
    env.task.set_active(active)
    for ts, rewards, _ in _walk(env, 12):
        assert ts.reward == pytest.approx(sum(rewards[m] for m in active))
        np.testing.assert_array_equal(ts.observation["active_modules"],
                                      [m in active for m in MODULES])


def test_reward_values_are_configurable():
    env = _env(_layout(litter=[[2.5, 0.0]]), litter_reward=10.0, obstacle_reward=0.5,
               walkway_reward=2.0)
    steps = _walk(env, 6)
    assert sum(r["litter"] for _, r, _ in steps) == 10.0
    assert {r["obstacle"] for _, r, _ in steps} == {0.5}
    assert steps[0][1]["walkway"] == 2.0


def test_episode_truncates_after_episode_steps_with_discount_one():
    env = _env(_layout(), steps=5)
    steps = _walk(env, 5)
    assert [ts.last() for ts, _, _ in steps] == [False] * 4 + [True]
    assert steps[-1][0].discount == 1.0


def test_ground_truth_follows_conventions():
    env = _env(_layout(litter=[[5.0, 2.0]], obstacles=[[5.0, -1.0]]))
    env.reset()
    truth = env.task.ground_truth(env.physics)
    d, a = truth["nearest_litter"]
    assert d == pytest.approx(math.hypot(4.0, 2.0), abs=0.02) and a > 0  # left
    d, a = truth["nearest_obstacle"]
    assert d == pytest.approx(math.hypot(4.0, 1.0), abs=0.02) and a < 0  # right
    env.step(4)  # turn left 15 deg and walk
    offset, heading = env.task.ground_truth(env.physics)["walkway"]
    assert heading == pytest.approx(math.radians(15), abs=1e-3) and offset > 0


def test_physics_steps_do_not_move_the_kinematic_avatar():
    env = _env(_layout())
    env.reset()
    for _ in range(3):
        env.step(STRAIGHT)
    xy = env.task.avatar.xy(env.physics)
    assert xy == pytest.approx([1.0 + 3 * 0.39, 0.0], abs=0.02)


def test_bad_action_and_module_names_raise():
    env = _env(_layout())
    env.reset()
    with pytest.raises(ValueError, match="action"):
        env.step(7)
    with pytest.raises(ValueError, match="modules"):
        env.task.set_active(["litter", "food"])


def test_observation_is_the_noiseless_discretised_ground_truth():
    # litter at (4, 2) and obstacle at (4, -1) from the start: d' = log(1 + d) in 20 bins
    # of log(21) / 20 below 20 m, angles in 21 bins of 100/21 deg over +-50 deg.
    # litter: d = 4.472 -> 11.17 -> bin 11; 26.57 deg -> (26.57 + 50) / 4.762 = 16.08 -> 16
    # obstacle: d = 4.123 -> 10.73 -> 10; -14.04 deg -> 7.55 -> 7; walkway (0 m, 0 rad) -> 10, 10
    env = _env(_layout(litter=[[5.0, 2.0]], obstacles=[[5.0, -1.0]]))
    ts = env.reset()
    assert {k: int(ts.observation[f"{k}_state"]) for k in MODULES} == {
        "litter": 11 * 21 + 16, "obstacle": 10 * 21 + 7, "walkway": 10 * 21 + 10}
    for action in (4, 4, 0, 2):
        ts = env.step(action)
        truth = env.task.ground_truth(env.physics)
        expected = {m: module_state(m, truth[TRUTH_KEYS[m]]) for m in MODULES}
        assert {m: int(ts.observation[f"{m}_state"]) for m in MODULES} == expected
        assert env.task.module_states(env.physics) == expected
