"""The grid world's dynamics: edges, predator every other step, respawn on empty cells."""
import numpy as np
import pytest

from scenes import gridworld as gw

N, NE, E, SE, S, SW, W, NW = range(8)


def cell(r, c):
    return r * gw.SIZE + c


def test_moves_off_the_edge_stay_in_place():
    assert gw.MOVE[cell(0, 0), N] == cell(0, 0)
    assert gw.MOVE[cell(0, 0), W] == cell(0, 0)
    assert gw.MOVE[cell(0, 0), NE] == cell(0, 0)       # a diagonal off the grid: no move at all
    assert gw.MOVE[cell(0, 0), SE] == cell(1, 1)
    assert gw.MOVE[cell(4, 4), SE] == cell(4, 4)
    assert gw.MOVE[cell(2, 2), NW] == cell(1, 1)
    assert gw.MOVE[cell(2, 4), E] == cell(2, 4)


def test_predator_chases_by_king_moves():
    assert gw.CHASE[cell(0, 0), cell(4, 4)] == cell(1, 1)
    assert gw.CHASE[cell(2, 2), cell(2, 0)] == cell(2, 1)
    assert gw.CHASE[cell(3, 3), cell(3, 3)] == cell(3, 3)


def world_of(agent, foods, predator, n_active=None):
    obj = np.array([foods + [predator]])
    active = np.ones_like(obj, bool)
    if n_active is not None:
        active[0, n_active:-1] = False
    return np.array([agent]), obj, active


def test_predator_moves_every_other_step():
    cfg = gw.GridWorldConfig()
    agent, obj, active = world_of(cell(0, 0), [cell(4, 0), cell(4, 1), cell(4, 2)], cell(4, 4))
    u = np.full((1, 4), 0.5)
    track = []
    for t in range(6):
        agent, _ = gw.step(cfg, agent, obj, active, np.array([N]), t, u)   # agent stays at the corner
        track.append(obj[0, -1])
    assert track == [cell(4, 4), cell(3, 3), cell(3, 3), cell(2, 2), cell(2, 2), cell(1, 1)]


def test_food_eaten_pays_and_respawns_on_an_empty_cell():
    cfg = gw.GridWorldConfig(food_reward=2.0, predator_reward=0.5)
    rng = np.random.default_rng(0)
    for _ in range(200):
        agent, obj, active = world_of(cell(2, 2), [cell(2, 3), cell(0, 0), cell(4, 4)], cell(0, 4))
        u = rng.random((1, 4))
        agent, reward = gw.step(cfg, agent, obj, active, np.array([E]), 0, u)
        assert agent[0] == cell(2, 3)
        np.testing.assert_allclose(reward[0], [2.0, 0.0, 0.0, 0.5])
        others = {int(agent[0]), int(obj[0, 1]), int(obj[0, 2]), int(obj[0, 3])}
        assert int(obj[0, 0]) not in others


def test_respawn_is_uniform_over_empty_cells():
    cfg = gw.GridWorldConfig()
    rng = np.random.default_rng(1)
    counts = np.zeros(gw.N_CELLS)
    for _ in range(4000):
        agent, obj, active = world_of(cell(2, 2), [cell(2, 3), cell(0, 0), cell(4, 4)], cell(0, 4))
        gw.step(cfg, agent, obj, active, np.array([E]), 0, rng.random((1, 4)))
        counts[obj[0, 0]] += 1
    occupied = [cell(2, 3), cell(0, 0), cell(4, 4), cell(0, 4)]
    assert counts[occupied].sum() == 0
    free = np.delete(counts, occupied)
    assert free.min() > 0.6 * free.mean() and free.max() < 1.4 * free.mean()


def test_caught_pays_nothing_and_predator_reappears():
    cfg = gw.GridWorldConfig()
    agent, obj, active = world_of(cell(2, 2), [cell(0, 0), cell(0, 1), cell(0, 2)], cell(2, 3))
    agent, reward = gw.step(cfg, agent, obj, active, np.array([E]), 0, np.full((1, 4), 0.3))
    assert reward[0, -1] == 0.0
    assert obj[0, -1] != agent[0]


def test_padded_food_slots_are_never_eaten():
    cfg = gw.GridWorldConfig()
    agent, obj, active = world_of(cell(2, 2), [cell(0, 0), cell(2, 3), cell(4, 4)], cell(0, 4), n_active=1)
    agent, reward = gw.step(cfg, agent, obj, active, np.array([E]), 0, np.full((1, 4), 0.3))
    assert reward[0, 1] == 0.0 and obj[0, 1] == cell(2, 3)


def test_true_rewards_and_q_star():
    cfg = gw.GridWorldConfig(food_reward=1.0, predator_reward=0.5)
    food, pred = gw.true_rewards(cfg)
    s = gw.module_state(np.array(cell(2, 2)), np.array(cell(2, 3)))
    assert food[s, E] == 1.0 and food[s, W] == 0.0
    # a predator adjacent to the agent: stepping onto it is always caught
    assert pred[s, E] == 0.0
    # stepping away: caught only if it would move onto the new cell (never, one step behind)
    assert pred[s, W] == 0.5
    qf, qp = gw.optimal_q(cfg, gamma=0.9)
    assert qf[s, E] == qf[s].max()          # eating now is optimal
    assert qp[s].argmax() != E
    assert 0 < qp.max() <= 0.5 / (1 - 0.9) + 1e-9


def test_policy_q_by_hand_agent_that_never_moves():
    """Policy "always N": an agent in the top row never moves. A food module's Q^π
    (Eq. 1) is then 1 for eating the food next door now and 0 for everything else."""
    cfg = gw.GridWorldConfig()
    pi = np.zeros((1, gw.N_STATES, gw.N_ACTIONS))
    pi[..., N] = 1.0
    q = gw.policy_q(cfg, 0.9, pi, np.array([False]))[0]
    next_door = gw.module_state(np.array(cell(0, 0)), np.array(cell(0, 1)))
    two_away = gw.module_state(np.array(cell(0, 0)), np.array(cell(0, 2)))
    assert q[next_door, E] == pytest.approx(1.0, abs=1e-8)      # eat, then stand still forever
    assert q[two_away, E] == pytest.approx(0.0, abs=1e-8)
    assert np.abs(q[next_door, N]) < 1e-8


def test_policy_q_of_the_greedy_policy_of_q_star_is_q_star():
    cfg = gw.GridWorldConfig(food_reward=1.0, predator_reward=0.5)
    qf, qp = gw.optimal_q(cfg, gamma=0.9)
    greedy = np.stack([np.eye(gw.N_ACTIONS)[qf.argmax(1)], np.eye(gw.N_ACTIONS)[qp.argmax(1)]])
    q = gw.policy_q(cfg, 0.9, greedy, np.array([False, True]))
    np.testing.assert_allclose(q[0], qf, atol=1e-5)
    np.testing.assert_allclose(q[1], qp, atol=1e-5)


@pytest.mark.parametrize("bad", [dict(food_reward=float("nan")), dict(episode_steps=1),
                                 dict(active_foods=(0,)), dict(active_foods=(4,))])
def test_config_rejects(bad):
    with pytest.raises(ValueError):
        gw.GridWorldConfig(**bad)
