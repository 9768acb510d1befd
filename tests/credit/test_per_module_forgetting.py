"""Variance-weighted credit with one forgetting factor per module (footnote 4, v per module)."""
import numpy as np
import pytest

import credit
from credit.rules import RecursiveVariance


def test_recursive_variance_with_one_lambda_per_module_equals_separate_estimators():
    rng = np.random.default_rng(0)
    both = RecursiveVariance((3, 2), forgetting=(0.75, 0.5))
    alone = [RecursiveVariance((3, 1), forgetting=lam) for lam in (0.75, 0.5)]
    rows = np.arange(3)[:, None]
    for _ in range(40):
        d = rng.normal(size=(3, 2))
        both.update((rows, np.array([[0, 1]] * 3)), d)
        for m, est in enumerate(alone):
            est.update((rows, np.zeros((3, 1), int)), d[:, m:m + 1])
    for m, est in enumerate(alone):
        np.testing.assert_array_equal(both.mean[:, m], est.mean[:, 0])
        np.testing.assert_array_equal(both.p[:, m], est.p[:, 0])


def test_rls_gain_tends_to_one_minus_lambda_per_module():
    est = RecursiveVariance((1, 2), forgetting=(0.75, 0.5))
    idx = (np.zeros((1, 2), int), np.array([[0, 1]]))
    for _ in range(200):
        est.update(idx, np.ones((1, 2)))
    gain = est.p / (est.forgetting + est.p)          # the gain of the next update
    np.testing.assert_allclose(gain[0], [0.25, 0.5], rtol=1e-9)


def test_variance_rule_takes_one_v_per_module():
    rule = credit.make_rule("variance", expected_on_steps=(8.0, 27.0))
    assert rule.forgetting == pytest.approx((0.75, 1 - 1 / 9))       # λ = 1 − v^(−2/3)
    rule.reset((1, 2, 5))
    np.testing.assert_allclose(rule.rls.forgetting[0], [0.75, 1 - 1 / 9])
    with pytest.raises(ValueError):
        credit.make_rule("variance", expected_on_steps=(8.0, 1.0))
