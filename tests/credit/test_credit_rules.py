"""Credit rules against hand-computed updates (Eqs. 13–15, 18)."""
import warnings

import numpy as np
import pytest

import credit
from credit.rules import RecursiveVariance


def one_run(values):
    """r_hat (1, k, 1) with module i at pair 0, for a single run with k modules."""
    values = np.asarray(values, float)
    r_hat = values.reshape(1, -1, 1).copy()
    modules = np.arange(values.size)[None]
    pairs = np.zeros((1, values.size), int)
    return r_hat, modules, pairs


def test_eq15_two_modules():
    r_hat, m, p = one_run([1.0, 2.0])
    new = credit.ConstantBeta(beta=0.1).update(r_hat, m, p, np.array([4.0]))
    # residual 4 - 3 = 1; each module gains 0.1; Eq. 15: 0.9*1 + 0.1*(4-2) = 1.1
    np.testing.assert_allclose(new[0], [1.1, 2.1])
    np.testing.assert_allclose(r_hat[0, :, 0], [1.1, 2.1])


def test_eq15_three_modules_uses_pre_update_values():
    r_hat, m, p = one_run([0.5, 0.0, 1.0])
    credit.ConstantBeta(beta=0.2).update(r_hat, m, p, np.array([2.0]))
    # residual 2 - 1.5 = 0.5 for all three: +0.1 each
    np.testing.assert_allclose(r_hat[0, :, 0], [0.6, 0.1, 1.1])


def test_padded_slots_are_ignored():
    r_hat, m, p = one_run([0.5, 7.0, 1.0])
    credit.ConstantBeta(beta=0.2).update(r_hat, m, p, np.array([2.0]),
                                         active=np.array([[True, False, True]]))
    # residual 2 - 1.5 = 0.5 over the two active modules; the padded one is untouched
    np.testing.assert_allclose(r_hat[0, :, 0], [0.6, 7.0, 1.1])


def test_stacked_betas_match_separate_rules():
    r_hat = np.array([[[1.0], [2.0]], [[1.0], [2.0]]])
    m = np.array([[0, 1], [0, 1]])
    p = np.zeros((2, 2), int)
    credit.ConstantBeta.stacked([0.1, 0.5]).update(r_hat, m, p, np.array([4.0, 4.0]))
    np.testing.assert_allclose(r_hat[:, :, 0], [[1.1, 2.1], [1.5, 2.5]])


def test_convergence_condition_warns_but_allows():
    assert credit.converges(0.2, 4) and not credit.converges(0.5, 4)
    with pytest.warns(UserWarning, match="not guaranteed"):
        assert credit.check_convergence(credit.ConstantBeta(beta=0.5), 4) is False
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert credit.check_convergence(credit.ConstantBeta(beta=0.1), 4) is True


def test_forgetting_factor_footnote4():
    assert credit.forgetting_factor(8.0) == pytest.approx(0.75)      # 1 - 8^(-2/3) = 1 - 1/4
    assert credit.forgetting_factor(27.0) == pytest.approx(1 - 1 / 9)
    with pytest.raises(ValueError, match="v="):
        credit.forgetting_factor(1.0)


def test_rls_gain_and_variance_by_hand():
    rls = RecursiveVariance((1,), forgetting=0.75)
    rls.mean[:] = 0.0
    rls.mean_sq[:] = 0.5
    rls.p[:] = 1.0
    rls.update((np.array([0]),), np.array([1.0]))
    k = 1.0 / (0.75 + 1.0)                   # = 4/7
    assert rls.mean[0] == pytest.approx(k)
    assert rls.mean_sq[0] == pytest.approx(0.5 + k * 0.5)
    assert rls.p[0] == pytest.approx((1 - k) / 0.75)
    assert rls.variance((np.array([0]),))[0] == pytest.approx(0.5 + k / 2 - k * k)


def _variance_rule(cap):
    rule = credit.VarianceWeighted(expected_on_steps=8.0, cap_total_gain=cap)   # λ = 0.75
    rule.reset((1, 2, 1))
    rule.sigma_sq[0, :, 0] = [1.0, 0.25]
    rule.rls.mean[:] = 0.0
    rule.rls.mean_sq[:] = 0.5
    rule.rls.p[:] = 1.0
    return rule


def test_eq18_gains_by_hand():
    rule = _variance_rule(cap=False)
    r_hat, m, p = one_run([0.0, 0.0])
    rule.update(r_hat, m, p, np.array([1.0]))
    k = 4 / 7
    v = 0.5 + k / 2 - k * k                  # RLS variance of d_i = G - sum_{j!=i} r_j = 1
    beta = np.array([1.0 / (1.0 + v), 0.25 / (0.25 + v)])     # Eq. 18
    np.testing.assert_allclose(r_hat[0, :, 0], beta * 1.0)    # residual G - 0 = 1
    np.testing.assert_allclose(rule.sigma_sq[0, :, 0], (1 - beta) * [1.0, 0.25])


def test_eq18_total_gain_capped_at_one():
    rule = _variance_rule(cap=True)
    r_hat, m, p = one_run([0.0, 0.0])
    rule.update(r_hat, m, p, np.array([1.0]))
    k = 4 / 7
    v = 0.5 + k / 2 - k * k
    beta = np.array([1.0 / (1.0 + v), 0.25 / (0.25 + v)])
    assert beta.sum() > 1
    np.testing.assert_allclose(r_hat[0, :, 0], beta / beta.sum())
    assert r_hat.sum() == pytest.approx(1.0)   # never overshoots G


def test_uncertain_module_takes_more_credit():
    rule = _variance_rule(cap=True)
    r_hat, m, p = one_run([0.0, 0.0])
    rule.update(r_hat, m, p, np.array([1.0]))
    assert r_hat[0, 0, 0] > r_hat[0, 1, 0]      # σ² 1 vs 0.25


def test_oracle_uses_individual_rewards_and_sample_mean():
    rule = credit.Oracle()
    rule.reset((1, 2, 1))
    r_hat, m, p = one_run([0.0, 0.0])
    for r in ([1.0, 0.0], [3.0, 0.5]):
        td = rule.update(r_hat, m, p, np.array([sum(r)]), individual=np.array([r]))
        np.testing.assert_allclose(td[0], r)
    np.testing.assert_allclose(r_hat[0, :, 0], [2.0, 0.25])


def test_naive_takes_global_reward_as_its_own():
    r_hat, m, p = one_run([0.0, 1.0])
    credit.Naive(beta=0.5).update(r_hat, m, p, np.array([2.0]))
    np.testing.assert_allclose(r_hat[0, :, 0], [1.0, 1.5])


def test_constant_beta_converges_on_varied_combinations():
    """Three modules with constant true rewards, random pairs of them active: Eq. 15
    recovers each module's own reward from the sums alone."""
    rng = np.random.default_rng(0)
    true = np.array([4.0, 1.0, 0.8])
    r_hat = np.zeros((1, 3, 1))
    rule = credit.ConstantBeta(beta=0.1)
    for _ in range(3000):
        k = rng.integers(2, 4)
        mods = np.sort(rng.choice(3, size=k, replace=False))[None]
        rule.update(r_hat, mods, np.zeros_like(mods), np.array([true[mods[0]].sum()]))
    np.testing.assert_allclose(r_hat[0, :, 0], true, atol=1e-3)


@pytest.mark.parametrize("name, kind", [("beta=0.1", credit.ConstantBeta), ("variance", credit.VarianceWeighted),
                                        ("oracle", credit.Oracle), ("naive", credit.Naive)])
def test_make_rule(name, kind):
    assert isinstance(credit.make_rule(name), kind)


@pytest.mark.parametrize("name, match", [("beta=0", "must be > 0"), ("beta=-1", "must be > 0"),
                                         ("beta=x", "must be a number"), ("magic", "unknown learner")])
def test_make_rule_rejects(name, match):
    with pytest.raises(ValueError, match=match):
        credit.make_rule(name)
