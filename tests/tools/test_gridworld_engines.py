"""The compiled grid-world engine against the numpy lock-step reference (its oracle)."""
import numpy as np
import pytest

from scenes import gridworld as gw
from tools.experiments.gridworld import GridLearners, GridRunConfig, Truth, draw_episode, make_rule

jit = pytest.importorskip("tools.experiments.gridworld_jit")

LEARNERS = ("beta=0.1", "beta=0.5", "variance", "oracle", "naive")


def _both(cfg, runs, episodes):
    ref = GridLearners(cfg, runs)
    ref_reward = np.array([ref.run_episode() for _ in range(episodes)])
    fast = {}
    for name, s in runs:
        one = jit.CompiledRun(cfg, name, s)
        fast[(name, s)] = (one, one.run_episodes(episodes))
    return ref, ref_reward, fast


@pytest.mark.parametrize("options", [dict(), dict(reward_noise=0.3), dict(active_foods=(3,), q_init=0.0),
                                     dict(active_foods=(1, 3), alpha=0.3, gamma=0.5)])
def test_compiled_engine_reproduces_the_reference_tables(options):
    cfg = GridRunConfig(learners=LEARNERS, seeds=(0, 3), **options)
    runs = [("beta=0.1", 0), ("beta=0.5", 3), ("variance", 0), ("variance", 3), ("oracle", 3), ("naive", 0)]
    ref, ref_reward, fast = _both(cfg, runs, episodes=12)
    for b, run in enumerate(ref.runs):
        one, reward = fast[run]
        np.testing.assert_array_equal(reward, ref_reward[:, b])
        np.testing.assert_array_equal(one.q, ref.q[b])
        np.testing.assert_array_equal(one.r_hat, ref.r_hat[b])
        np.testing.assert_array_equal(one.visits, ref.visits[b])
        assert one.visits.sum() == 12 * 50 * (1 + cfg.active_foods[0]) or len(cfg.active_foods) > 1
        assert not np.array_equal(one.q, np.full_like(one.q, cfg.q_init))   # it learned something
    var = [g for sl, g in ref.groups if type(g).__name__ == "VarianceWeighted"][0]
    one = fast[("variance", 0)][0]
    np.testing.assert_array_equal(one.sigma_sq, var.sigma_sq[0])
    np.testing.assert_array_equal(one.rls, np.stack([var.rls.mean[0], var.rls.mean_sq[0], var.rls.p[0]]))
    # both engines leave the run's generator at the same place
    b = ref.runs.index(("oracle", 3))
    assert fast[("oracle", 3)][0].g.random() == ref.rngs[b].random()


def test_compiled_draws_replay_the_activation_protocol():
    cfg = GridRunConfig(active_foods=(1, 2, 3))
    protocol = cfg.protocol
    g1, g2 = np.random.default_rng(7), np.random.default_rng(7)
    k = cfg.world.n_active
    mods, active, obj = np.empty(k, np.int64), np.empty(k, bool), np.empty(k, np.int64)
    noise = np.zeros(cfg.world.episode_steps)
    seen = set()
    for _ in range(300):
        m, a, agent, o, u, _n = draw_episode(cfg, protocol, g1)
        agent2, u2 = jit._draw_episode(g2, np.array(cfg.active_foods), k, mods, active, obj, noise, 0.0)
        np.testing.assert_array_equal(m, mods)
        np.testing.assert_array_equal(a, active)
        np.testing.assert_array_equal(o, obj)
        np.testing.assert_array_equal(u, u2)
        assert agent == agent2
        seen.add(int(a.sum()) - 1)
        assert len(set(m)) == k and m[-1] >= gw.N_FOODS and np.all(m[:-1] < gw.N_FOODS)
    assert seen == {1, 2, 3}


def test_policy_values_match_the_dense_reference():
    cfg = GridRunConfig()
    truth = Truth(cfg)
    rng = np.random.default_rng(0)
    visits = rng.integers(0, 3, (20, gw.N_STATES * gw.N_ACTIONS)).astype(float)
    visits[:, :400] = 0                                        # never-visited states: uniform
    q = np.zeros_like(visits)
    jit.policy_values(visits, truth.food_reward, truth.predator_reward, gw.MOVE, gw.CHASE,
                      cfg.gamma, q, 1e-10, 10_000)
    pick = [2, 16]
    counts = visits[pick].reshape(2, gw.N_STATES, gw.N_ACTIONS)
    n = counts.sum(axis=-1, keepdims=True)
    pi = np.where(n > 0, counts / np.maximum(n, 1), 1 / gw.N_ACTIONS)
    ref = gw.policy_q(cfg.world, cfg.gamma, pi, np.array([False, True]))
    np.testing.assert_allclose(q[pick], ref.reshape(2, -1), atol=1e-7)
    warm = q.copy()
    assert jit.policy_values(visits, truth.food_reward, truth.predator_reward, gw.MOVE, gw.CHASE,
                             cfg.gamma, warm, 1e-10, 10_000) == 1       # already the fixed point


def test_forgetting_factor_from_the_real_activation_probabilities():
    lam = np.asarray(make_rule(GridRunConfig(), "variance").forgetting)
    # footnote 4: λ = 1 − v^(−2/3), v = Δ / (1 − p); food p = 2/15 (mean of 1..3 of 15), predator 1/5
    np.testing.assert_allclose(lam[:15], 1 - (50 / (1 - 2 / 15)) ** (-2 / 3))
    np.testing.assert_allclose(lam[15:], 1 - 62.5 ** (-2 / 3))
    assert lam[0] == pytest.approx(0.93302, abs=1e-5) and lam[-1] == pytest.approx(0.93650, abs=1e-5)
    paper = np.asarray(make_rule(GridRunConfig(active_foods=(3,)), "variance").forgetting)
    np.testing.assert_allclose(paper, 1 - 62.5 ** (-2 / 3))   # 3 of 15 and 1 of 5: both p = 1/5
