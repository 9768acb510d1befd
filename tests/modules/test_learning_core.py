"""SARSA (Eqs. 16–17), softmax arbitration (Eq. 9) and the activation protocol."""
import numpy as np
import pytest

from modules.activation import ActivationProtocol, Pool
from modules.arbitration import TemperatureSchedule, sample_actions, select_action, softmax_probs
from modules.sarsa import SarsaConfig, sarsa_update


def _chain_step(q, s, a, reward, s2, a2, cfg):
    """One Eq. 16-17 update of a (2 states x 1 action) table; returns the TD error."""
    td = sarsa_update(q, (np.array([s]), np.array([a])), (np.array([s2]), np.array([a2])),
                      np.array([reward]), alpha=cfg.alpha, gamma=cfg.gamma)
    return float(td[0])


def test_sarsa_two_state_chain_by_hand():
    cfg, q = SarsaConfig(alpha=0.5, gamma=0.9), np.zeros((2, 1))
    assert _chain_step(q, 0, 0, 1.0, 1, 0, cfg) == pytest.approx(1.0)      # 1 + 0.9*0 - 0
    assert q[0, 0] == pytest.approx(0.5)
    assert _chain_step(q, 1, 0, 0.0, 0, 0, cfg) == pytest.approx(0.45)     # 0 + 0.9*0.5 - 0
    assert q[1, 0] == pytest.approx(0.225)
    assert _chain_step(q, 0, 0, 1.0, 1, 0, cfg) == pytest.approx(0.7025)   # 1 + 0.9*0.225 - 0.5
    assert q[0, 0] == pytest.approx(0.85125)


def test_sarsa_converges_to_bellman_values_of_the_chain():
    cfg, q = SarsaConfig(alpha=0.1, gamma=0.5), np.zeros((2, 1))
    for _ in range(2000):
        _chain_step(q, 0, 0, 1.0, 1, 0, cfg)
        _chain_step(q, 1, 0, 0.0, 0, 0, cfg)
    # V0 = 1 + 0.5 V1, V1 = 0.5 V0  =>  V0 = 4/3, V1 = 2/3
    np.testing.assert_allclose(q[:, 0], [4 / 3, 2 / 3], atol=0.02)


def test_softmax_probabilities_by_hand():
    tau = 0.5
    q = tau * np.log([1.0, 2.0, 3.0])
    np.testing.assert_allclose(softmax_probs(q, tau), [1 / 6, 2 / 6, 3 / 6])
    np.testing.assert_allclose(softmax_probs(q + 100.0, tau), [1 / 6, 2 / 6, 3 / 6])


def test_softmax_sums_module_q_values():
    rng = np.random.default_rng(1)
    counts = np.zeros(2)
    for _ in range(4000):
        counts[select_action([[0.0, 1.0], [1.0, 0.0], [0.0, 0.5]], 1.0, rng)] += 1
    # summed Q = [1, 1.5]: P(a=1) = e^1.5 / (e^1 + e^1.5)
    assert counts[1] / counts.sum() == pytest.approx(np.exp(1.5) / (np.exp(1) + np.exp(1.5)), abs=0.03)


def test_sample_actions_inverse_cdf():
    probs = np.array([[1 / 6, 2 / 6, 3 / 6]] * 3)
    np.testing.assert_array_equal(sample_actions(probs, np.array([0.1, 0.2, 0.9])), [0, 1, 2])


def test_temperature_schedule_decreases():
    sched = TemperatureSchedule(tau_start=1.0, tau_end=0.1, decay_episodes=10.0)
    assert sched(0) == pytest.approx(1.0)
    assert sched(10) == pytest.approx(0.1 + 0.9 / np.e)
    assert sched(1000) == pytest.approx(0.1)
    with pytest.raises(ValueError, match="tau_start"):
        TemperatureSchedule(tau_start=0.0)


def test_activation_walkway_protocol():
    proto = ActivationProtocol(pools=(Pool(modules=("litter", "obstacle", "walkway"), counts=(2, 3)),),
                               episode_steps=325)
    rng = np.random.default_rng(0)
    draws = [proto.draw(rng) for _ in range(3000)]
    sizes = np.array([len(d) for d in draws])
    assert set(sizes) == {2, 3}
    assert np.mean(sizes == 3) == pytest.approx(0.5, abs=0.03)
    assert proto.activation_probability("litter") == pytest.approx(5 / 6)
    assert proto.expected_on_steps("litter") == pytest.approx(325 * 6)


def test_activation_gridworld_protocol():
    foods = tuple(f"food{i}" for i in range(15))
    preds = tuple(f"predator{i}" for i in range(5))
    proto = ActivationProtocol(pools=(Pool(modules=foods, counts=(3,)), Pool(modules=preds, counts=(1,))),
                               episode_steps=50)
    active = proto.draw(np.random.default_rng(3))
    assert len(active) == 4 and sum(a.startswith("predator") for a in active) == 1
    assert proto.max_active == 4
    assert proto.expected_on_steps("food0") == pytest.approx(62.5)


def test_activation_refuses_more_than_four():
    with pytest.raises(ValueError, match="at most 4"):
        ActivationProtocol(pools=(Pool(modules=tuple("abcde"), counts=(5,)),), episode_steps=10)
