"""Per-episode behaviour metrics of the training loop, on a hand-made layout (no MuJoCo)."""
import numpy as np
import pytest

from scenes.kinematic import StepOutcome
from scenes.layout import generate_layout, LayoutConfig
from tools.experiments.episode import NEAR_M, EpisodeStats


def _outcome(path_xy, obstacle_hit, n_obstacles, on=False, G=1.0):
    hit = np.zeros((1, n_obstacles), bool)
    hit[0, obstacle_hit] = True
    return StepOutcome(G=np.array([G]), rewards=np.zeros((1, 3)),
                       heading_change_deg=np.zeros(1), path=np.asarray(path_xy, float)[None],
                       on_walkway=np.array([on]), litter_hit=np.zeros((1, 0), bool),
                       obstacle_hit=hit)


def test_obstacles_passed_near_and_hit_fraction():
    layout = generate_layout(LayoutConfig(), np.random.default_rng(0))
    layout = type(layout)(**{**layout.__dict__, "obstacle_xy": np.array(
        [[2.0, 0.0], [4.0, 0.9], [6.0, 3.0]])})   # on the path, 0.9 m beside it, far away
    stats = EpisodeStats([("obstacle", "walkway")], [layout])
    xs = np.linspace(0.0, 8.0, 21)
    for k in range(20):   # walk along y = 0 in 20 steps; the first obstacle is hit twice
        path = np.c_[np.linspace(xs[k], xs[k + 1], 4), np.zeros(4)]
        hit = [0] if k in (4, 5) else []   # paths from 1.6 m and 2.0 m
        stats.add(_outcome(path, hit, 3, on=k < 5), np.array([1 if k % 2 else 2]))
    row = stats.row(0, 0)
    assert NEAR_M == 1.0
    assert row["obstacles_passed_near"] == 2        # 0 m and 0.9 m; 3 m is not near
    assert row["obstacles_hit"] == 1 and row["obstacle_hit_steps"] == 2
    assert row["obstacle_hit_fraction"] == 0.5
    assert abs(row["distance_walked_m"] - 8.0) < 1e-9
    assert row["on_walkway_fraction"] == 0.25
    assert row["return_G"] == 20.0
    assert row["fixation_shares"] == {"obstacle": 0.5, "walkway": 0.5}


def test_no_obstacle_near_gives_no_fraction():
    layout = generate_layout(LayoutConfig(), np.random.default_rng(1))
    stats = EpisodeStats([("litter", "walkway")], [layout])
    far = layout.obstacle_xy.min(axis=0) - 50.0
    path = np.stack([far, far + [0.4, 0.0]])
    stats.add(_outcome(path, [], len(layout.obstacle_xy), G=0.0), np.array([-1]))
    row = stats.row(0, 0)
    assert row["obstacles_passed_near"] == 0 and row["obstacle_hit_fraction"] is None
    assert row["fixation_shares"] == {"none": 1.0}


def test_state_error_shares_count_steps_acting_on_a_wrong_belief_state():
    from modules.discretize import module_states
    layout = generate_layout(LayoutConfig(), np.random.default_rng(2))
    stats = EpisodeStats([("obstacle", "walkway")], [layout])
    truth = np.array([[[5.0, 0.0], [3.0, 0.1], [0.0, 0.0]]])
    right = module_states(truth)                       # (1, 3)
    path = np.zeros((2, 2))
    n = len(layout.obstacle_xy)
    for obstacle_state, walkway_state in [(right[0, 1], right[0, 2] + 1),
                                          (right[0, 1] + 21, right[0, 2] + 1),
                                          (right[0, 1], right[0, 2]),
                                          (right[0, 1], right[0, 2])]:
        states = np.array([[-1, obstacle_state, walkway_state]])   # litter inactive
        stats.add(_outcome(path, [], n), np.array([1]), states, truth)
    row = stats.row(0, 0)
    assert row["state_error_shares"] == {"obstacle": 0.25, "walkway": 0.5}
    assert row["state_bins_off"] == {"obstacle": 0.25, "walkway": 0.5}   # one bin each time


def test_gaze_losses_sum_only_where_both_are_known():
    layout = generate_layout(LayoutConfig(), np.random.default_rng(4))
    stats = EpisodeStats([("litter", "obstacle")], [layout])
    n = len(layout.obstacle_xy)
    path = np.zeros((2, 2))
    stats.add(_outcome(path, [], n), np.array([0]), None, None,
              np.array([[0.2, 0.4, np.nan]]), np.array([[0.1, 0.0, np.nan]]))
    stats.add(_outcome(path, [], n), np.array([1]), None, None,
              np.array([[0.4, 0.2, np.nan]]), np.array([[0.3, 1.0, np.nan]]))
    stats.add(_outcome(path, [], n), np.array([1]))   # round-robin: no losses
    row = stats.row(0, 0)
    assert row["gaze_losses"] == {
        "litter": {"steps": 2, "eq11_sum": pytest.approx(0.6), "realised_sum": pytest.approx(0.4)},
        "obstacle": {"steps": 2, "eq11_sum": pytest.approx(0.6), "realised_sum": pytest.approx(1.0)}}
    assert row["state_error_shares"] == {}
