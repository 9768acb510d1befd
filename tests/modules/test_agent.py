"""The modular walkway agent: tables, arbitration, credit + SARSA step, protocol, metrics."""
import numpy as np
import pytest

from modules.agent import (AgentConfig, ModularAgent, mean_estimate_on_paid, normalised_rms_error,
                           reward_estimates)
from modules.constants import MODULES, N_ACTIONS, N_STATES


def make(learner="beta=0.1", seed=0, **kw):
    return ModularAgent(AgentConfig(learner=learner, **kw), np.random.default_rng(seed))


def test_random_initial_tables_in_documented_range_and_seeded():
    a, b = make(init_low=-0.5, init_high=2.0), make(init_low=-0.5, init_high=2.0)
    assert a.q.shape == a.r_hat.shape == (3, N_STATES, N_ACTIONS)
    assert a.r_hat.min() >= -0.5 and a.r_hat.max() <= 2.0 and a.r_hat.std() > 0.5
    # default q_init_scale="value": Q = U(init_low, init_high) / (1 - gamma), gamma = 0.9
    assert a.q.min() >= -5.0 and a.q.max() <= 20.0 and a.q.std() > 5.0
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(a.q, make(seed=1).q)
    c = make(init_low=-0.5, init_high=2.0, q_init_scale="reward", gamma=0.5)
    assert c.q.min() >= -0.5 and c.q.max() <= 2.0
    np.testing.assert_allclose(make(gamma=0.5).q, 2.0 * make(q_init_scale="reward").q)
    with pytest.raises(ValueError, match="q_init_scale"):
        AgentConfig(q_init_scale="huge")


def test_protocol_switches_on_two_or_three_modules_uniformly():
    agent = make()
    rng = np.random.default_rng(0)
    draws = [agent.draw_active(rng) for _ in range(3000)]
    sizes = np.array([len(d) for d in draws])
    assert set(sizes) == {2, 3} and abs((sizes == 3).mean() - 0.5) < 0.05
    pairs = [d for d in draws if len(d) == 2]
    for combo in (("litter", "obstacle"), ("litter", "walkway"), ("obstacle", "walkway")):
        assert abs(pairs.count(combo) / len(pairs) - 1 / 3) < 0.05


def test_softmax_over_summed_q_of_active_modules_only():
    agent = make()
    agent.begin_episode(0, ("litter", "walkway"))
    states = {"litter": 7, "obstacle": 3, "walkway": 100}
    agent.q[1, 3] = [0, 0, 0, 0, 50.0]           # obstacle inactive: must not matter
    agent.q[0, 7] = [0, 0, 5.0, 0, 0]
    agent.q[2, 100] = [0, 0, 0, 5.0, 0]
    p = agent.action_probs(states)
    assert np.isclose(p.sum(), 1) and np.isclose(p[2], p[3]) and p[4] < p[2]
    agent.config = AgentConfig(tau_start=1e-3, tau_end=1e-3)
    agent.q[2, 100, 2] = 5.0
    assert agent.act(states, np.random.default_rng(0)) == 2


def test_learn_applies_eq15_credit_then_sarsa():
    agent = make(gamma=0.5)
    agent.begin_episode(0, ("litter", "obstacle"))
    s, s2 = {"litter": 10, "obstacle": 20}, {"litter": 11, "obstacle": 21}
    r0 = agent.r_hat[[0, 1], [10, 20], 3].copy()
    q0 = agent.q[[0, 1], [10, 20], 3].copy()
    qn = agent.q[[0, 1], [11, 21], 1].copy()
    G = 1.0
    agent.learn(s, 3, G, {"litter": 0.0, "obstacle": 1.0, "walkway": 0.8}, s2, 1)
    r1 = r0 + 0.1 * (G - r0.sum())                                  # Eq. 13-15
    np.testing.assert_allclose(agent.r_hat[[0, 1], [10, 20], 3], r1)
    np.testing.assert_allclose(agent.q[[0, 1], [10, 20], 3], q0 + 0.1 * (r1 + 0.5 * qn - q0))
    assert agent.visits[0, 10, 3] == 1 and agent.paid[1, 20, 3] == 1 and agent.paid[0, 10, 3] == 0
    assert agent.visits[2].sum() == 0                                # walkway inactive


def test_oracle_learns_from_individual_rewards_other_rules_do_not():
    ind = {"litter": 4.0, "obstacle": 1.0, "walkway": 0.0}
    for learner in ("oracle", "beta=0.1", "naive", "variance"):
        agent = make(learner)
        agent.begin_episode(0, ("litter", "obstacle"))
        for _ in range(300):
            agent.learn({"litter": 0, "obstacle": 0}, 0, 5.0, ind, {"litter": 0, "obstacle": 0}, 0)
        est = agent.r_hat[[0, 1], 0, 0]
        if learner == "oracle":
            np.testing.assert_allclose(est, [4.0, 1.0])
        elif learner == "naive":
            np.testing.assert_allclose(est, [5.0, 5.0], atol=1e-3)   # biased: both take G
        else:
            assert np.isclose(est.sum(), 5.0, atol=1e-2)             # only the sum is known


@pytest.mark.parametrize("rewards", [{"litter": 4.0, "obstacle": 1.0, "walkway": 0.8},
                                     {"litter": 1.0, "obstacle": 2.0, "walkway": 0.3}])
def test_credit_recovers_rewards_from_global_reward_under_the_protocol(rewards):
    """Synthetic world: random states, true rewards 4/1/0.8 paid in some states (litter
    and obstacle at random there); only G is shown. Estimates per payment approach the
    configured rewards, for the paper's values and others."""
    agent = make()
    rng = np.random.default_rng(1)
    for episode in range(40):
        agent.begin_episode(episode, agent.draw_active(rng))
        for _ in range(300):
            s = {m: int(rng.integers(4)) for m in MODULES}
            a = int(rng.integers(2))
            paid = {"litter": rng.random() < 0.5 * (s["litter"] == 0),
                    "obstacle": s["obstacle"] != 0 or rng.random() < 0.5,
                    "walkway": s["walkway"] < 2}
            ind = {m: rewards[m] * paid[m] for m in MODULES}
            G = sum(ind[m] for m in agent.active)
            agent.learn(s, a, G, ind, s, a)
    est = reward_estimates(agent, rewards)
    for m in MODULES:
        # constant beta keeps a noise floor where rewards are paid at random
        assert est[m]["normalised_rms_error"] < 0.6 * est[m]["normalised_rms_error_initial"], m
        assert abs(est[m]["mean_estimate_on_paid"] - rewards[m]) < 0.25 * rewards[m], (m, est[m])


def test_metrics_exact_for_exact_estimates():
    v = np.array([[10.0, 0], [4, 2]])
    paid = np.array([[3.0, 0], [4, 0]])
    true_sum = 4.0 * paid
    r = np.divide(true_sum, v, out=np.zeros_like(v), where=v > 0)
    assert normalised_rms_error(r, true_sum, v, 4.0) == 0
    assert np.isclose(mean_estimate_on_paid(r, v, paid), 4.0)
    assert normalised_rms_error(r + 0.4, true_sum, v, 4.0) == pytest.approx(0.1)


def test_state_dict_round_trip_and_shape_errors():
    for learner in ("beta=0.1", "variance", "oracle", "naive"):
        a = make(learner)
        a.begin_episode(0, MODULES)
        a.learn({m: 1 for m in MODULES}, 2, 2.0, {m: 1.0 for m in MODULES}, {m: 2 for m in MODULES}, 0)
        b = make(learner, seed=9)
        b.load_state_dict(a.state_dict())
        for k, v in a.state_dict().items():
            np.testing.assert_array_equal(b.state_dict()[k], v)
    state = a.state_dict()
    state["q"] = state["q"][:, :10]
    with pytest.raises(ValueError, match="shape"):
        make("naive").load_state_dict(state)
    with pytest.raises(ValueError, match="lacks"):
        make("variance").load_state_dict(make("naive").state_dict())


def test_bad_config_values_name_the_field():
    with pytest.raises(ValueError, match="learner"):
        AgentConfig(learner="beta=zero")
    with pytest.raises(ValueError, match="gamma"):
        AgentConfig(gamma=1.0)
    with pytest.raises(ValueError, match="init_low"):
        AgentConfig(init_low=2, init_high=1)
