"""Modular IRL core on tiny hand-made MDPs: Q* by value / policy iteration, the Eq. 9
likelihood, its gradient, and recovery of weights and discounts."""
import math

import numpy as np
import pytest

from modules.irl.dp import solve_q, value_iteration
from modules.irl.fit import FitConfig, Objective, bootstrap, fit, normalise
from modules.irl.likelihood import Steps, action_log_probs, log_likelihood
from modules.irl.model import ModuleModel, TransitionCounts


def chain_model():
    """State 0: action 0 stays (reward 1), action 1 moves to state 1 (reward 0).
    State 1: both actions stay, action 0 pays 2, action 1 pays 0."""
    p = np.zeros((2, 2, 2))
    p[0, 0, 0] = p[0, 1, 1] = p[1, 0, 1] = p[1, 1, 1] = 1.0
    r = np.array([[1.0, 0.0], [2.0, 0.0]])
    return ModuleModel(transitions=p, reward=r, counts=np.ones((2, 2), np.int64))


def random_model(rng, n_s=6, n_a=3, sparsity=0.5):
    p = rng.random((n_s, n_a, n_s)) * (rng.random((n_s, n_a, n_s)) < sparsity)
    p[..., 0] += 1e-3
    p /= p.sum(-1, keepdims=True)
    return ModuleModel(transitions=p, reward=rng.random((n_s, n_a)) * (rng.random((n_s, n_a)) < 0.4),
                       counts=np.ones((n_s, n_a), np.int64))


def test_q_star_of_the_chain_by_hand():
    g = 0.9
    # V(1) = 2 / (1 - g) = 20; Q(0, 1) = 0 + g V(1) = 18; Q(0, 0) = 1 + g V(0), V(0) = max(Q(0, .))
    # staying gives 1 / (1 - g) = 10 < 18, so V(0) = 18 and Q(0, 0) = 1 + 0.9 * 18 = 17.2
    expected = np.array([[17.2, 18.0], [20.0, 18.0]])
    np.testing.assert_allclose(value_iteration(chain_model(), g), expected, atol=1e-9)
    sol = solve_q(chain_model(), g)
    np.testing.assert_allclose(sol.q, expected, atol=1e-12)
    assert sol.policy.tolist() == [1, 0]
    # dV(1)/dg = 2 / (1 - g)^2 = 200; dQ(0, 1)/dg = V(1) + g dV(1)/dg = 20 + 180 = 200
    assert sol.dq_dgamma[0, 1] == pytest.approx(200.0)
    assert sol.dq_dgamma[0, 0] == pytest.approx(18.0 + 0.9 * 200.0)


def test_policy_iteration_equals_value_iteration_and_its_derivative_the_finite_difference():
    rng = np.random.default_rng(0)
    for _ in range(5):
        model = random_model(rng)
        for g in (0.0, 0.3, 0.8, 0.97):
            sol = solve_q(model, g)
            np.testing.assert_allclose(sol.q, value_iteration(model, g), atol=1e-8)
            if g > 0:
                h = 1e-6
                fd = (solve_q(model, g + h).q - solve_q(model, g - h).q) / (2 * h)
                np.testing.assert_allclose(sol.dq_dgamma, fd, rtol=1e-5, atol=1e-5)
            warm = solve_q(model, g, policy=sol.policy)
            np.testing.assert_allclose(warm.q, sol.q, atol=1e-10)


def test_unvisited_rows_self_loop_with_zero_reward():
    counts = np.zeros((3, 2, 3))
    counts[0, :, 1] = 4
    counts[1, 0, 2], counts[1, 1, 0] = 1, 3
    model = ModuleModel.from_counts(counts, np.array([[2.0, 4.0], [1.0, 0.0], [0.0, 0.0]]))
    assert model.transitions[2, 0, 2] == model.transitions[2, 1, 2] == 1.0
    np.testing.assert_allclose(model.reward, [[0.5, 1.0], [1.0, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(model.transitions.sum(-1), 1.0)
    assert model.counts.tolist() == [[4, 4], [1, 3], [0, 0]]


def test_transition_counts_by_hand():
    counts = TransitionCounts(modules=("a", "b"), n_states=3, n_actions=2)
    # module a: from state 0 action 1, two samples to state 2 (rewards 1, 0), one to 1 (reward 1)
    counts.add("a", [0, 0, 0], [1, 1, 1], [2, 2, 1], [1.0, 0.0, 1.0])
    counts.add("a", np.array([[1]]), np.array([[0]]), np.array([[1]]), np.array([[0.5]]))
    counts.add("b", [2], [0], [0], [3.0])
    models = counts.models()
    a, b = models["a"], models["b"]
    np.testing.assert_allclose(a.transitions[0, 1], [0.0, 1 / 3, 2 / 3])
    assert a.reward[0, 1] == pytest.approx(2 / 3) and a.reward[1, 0] == 0.5
    assert a.counts.tolist() == [[0, 3], [1, 0], [0, 0]]
    assert a.transitions[2, 1, 2] == 1.0 and a.reward[2, 1] == 0.0   # never sampled: self-loop
    assert b.transitions[2, 0, 0] == 1.0 and b.reward[2, 0] == 3.0 and b.counts.sum() == 1
    with pytest.raises(ValueError, match="must be in 0..2"):
        counts.add("a", [3], [0], [0], [0.0])
    with pytest.raises(ValueError, match="must be equal"):
        counts.add("a", [0, 1], [0], [0], [0.0])


def test_eq9_log_probability_by_hand():
    qa, qb = np.array([[1.0, 0.0, 2.0]]), np.array([[0.0, 3.0, 1.0]])
    steps = Steps(states=np.array([[0, 0], [0, -1]]), actions=np.array([1, 2]), episodes=np.array([0, 0]))
    logp = action_log_probs([qa, qb], [2.0, 0.5], steps)
    # step 0: u = 2 qa + 0.5 qb = [2, 1.5, 4.5]; step 1 (b inactive): u = [2, 0, 4]
    for row, u in zip(logp, ([2.0, 1.5, 4.5], [2.0, 0.0, 4.0])):
        u = np.array(u)
        np.testing.assert_allclose(row, u - math.log(np.exp(u).sum()))
    ll = log_likelihood([qa, qb], [2.0, 0.5], steps)[0]
    assert ll == pytest.approx(logp[0, 1] + logp[1, 2])


def _tiny_data(rng, models, theta, gamma, n):
    """Sampled steps: each module's state uniform, module 1 off on a third of the steps."""
    qs = [solve_q(m, g).q for m, g in zip(models, gamma)]
    states = np.stack([rng.integers(m.n_states, size=n) for m in models], axis=1)
    states[rng.random(n) < 1 / 3, 1] = -1
    steps = Steps(states=states, actions=np.zeros(n, np.int64), episodes=np.arange(n) // 50)
    p = np.exp(action_log_probs(qs, theta, steps))
    actions = (rng.random(n)[:, None] > np.cumsum(p, axis=1)).sum(1)
    return Steps(states=states, actions=actions, episodes=steps.episodes), p


def test_likelihood_gradient_matches_finite_differences():
    rng = np.random.default_rng(1)
    models = [random_model(rng), random_model(rng, n_s=4)]
    steps, _ = _tiny_data(rng, models, [3.0, 1.5], [0.7, 0.5], 300)
    obj = Objective(models, steps)
    weights = rng.random(len(steps)) * 2
    for x in (np.array([3.0, 1.5, 0.7, 0.5]), np.array([-1.0, 4.0, 0.2, 0.93])):
        f, g = obj.value_and_grad(x, weights)
        h = 1e-6
        fd = [(obj.value_and_grad(x + h * e, weights)[0] - obj.value_and_grad(x - h * e, weights)[0])
              / (2 * h) for e in np.eye(4)]
        np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-8)


def test_exact_recovery_from_expected_choices():
    """Every step weighted by each action's true probability: log L is the cross-entropy
    with the true policy, maximised exactly at the true θ and γ (Gibbs)."""
    rng = np.random.default_rng(2)
    models = [random_model(rng), random_model(rng, n_s=5)]
    theta, gamma = np.array([4.0, 2.0]), np.array([0.8, 0.4])
    steps, p = _tiny_data(rng, models, theta, gamma, 400)
    n, a = p.shape
    expanded = Steps(states=np.repeat(steps.states, a, axis=0), actions=np.tile(np.arange(a), n),
                     episodes=np.repeat(steps.episodes, a))
    res = fit(models, expanded, FitConfig(discount_starts=(0.5,)), weights=p.ravel())
    np.testing.assert_allclose(res.theta, theta, rtol=1e-4)
    np.testing.assert_allclose(res.gamma, gamma, atol=1e-4)
    w, tau = normalise(res.theta)
    np.testing.assert_allclose(w, [4 / 3, 2 / 3], rtol=1e-4)
    assert tau == pytest.approx(2 / 6, rel=1e-4)


def test_sampled_choices_recover_and_bootstrap_is_seeded():
    rng = np.random.default_rng(3)
    models = [random_model(rng), random_model(rng, n_s=5)]
    steps, _ = _tiny_data(rng, models, [4.0, 2.0], [0.8, 0.4], 6000)
    cfg = FitConfig(bootstrap=4, seed=7)
    res = fit(models, steps, cfg)
    assert res.converged
    np.testing.assert_allclose(res.theta, [4.0, 2.0], rtol=0.15)
    np.testing.assert_allclose(res.gamma, [0.8, 0.4], atol=0.1)
    t1, g1 = bootstrap(models, steps, res, cfg)
    t2, g2 = bootstrap(models, steps, res, cfg)
    assert t1.shape == (4, 2)
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_array_equal(g1, g2)
    assert not np.allclose(t1[0], t1[1])


def test_normalise_sums_to_the_number_of_modules():
    w, tau = normalise([2.0, 6.0, 4.0])
    np.testing.assert_allclose(w, [0.5, 1.5, 1.0])
    assert tau == pytest.approx(0.25)
    w, tau = normalise([1.0, -1.0])
    assert np.isnan(w).all() and math.isnan(tau)
    w, tau = normalise(np.array([[1.0, 1.0], [1.0, 3.0]]))
    np.testing.assert_allclose(w, [[1.0, 1.0], [0.5, 1.5]])
    np.testing.assert_allclose(tau, [1.0, 0.5])
