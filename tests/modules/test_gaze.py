"""Gaze schedulers: Eq. 11 by hand, certain vs uncertain beliefs, coverage of all modules."""
import numpy as np
import pytest

from modules.discretize import object_state, walkway_state
from modules.perception.gaze import (MODEL_GAZE_NAMES, ClairvoyantGaze, RandomGaze,
                                     RoundRobinGaze, UncertaintyGaze, eq11_gains,
                                     eq11_losses, learned_tables, make_gaze, realised_losses)
from modules.perception.tracking import ObjectTracker, WalkwayTracker
from modules.perception.measurement import Measurement

# Two modules, two states, three actions.
Q_A = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
Q_B = np.array([[0.0, 1.0, 0.0], [0.0, 0.5, 0.0]])


class FixedBelief:
    """A 'tracker' whose samples are given states (column 0), for exact Eq. 11 checks."""

    def __init__(self, states, mean_state):
        self.states, self.mean_state = np.asarray(states, float), float(mean_state)

    def sample(self, rng, n, horizon=1):   # a belief that does not grow
        assert n == len(self.states)
        return np.column_stack([self.states, np.zeros(n)])

    def estimate(self):
        return np.array([self.mean_state, 0.0])


IDENTITY = {"a": lambda s: s[:, 0].astype(int), "b": lambda s: s[:, 0].astype(int)}


def test_eq11_two_modules_by_hand():
    # A's belief: state 0 or 1 with equal weight; B is certain (state 0).
    # Q^E_A = [0.5, 0, 1], Q^E_B = [0, 1, 0], sum = [0.5, 1, 1]: baseline = 1.
    # loss_A = (max[1, 1, 0] + max[0, 1, 2]) / 2 - 1 = 0.5; loss_B = max[0.5, 1, 1] - 1 = 0.
    losses = eq11_losses({"a": Q_A, "b": Q_B}, {"a": [0, 1], "b": [0, 0]})
    assert losses == pytest.approx({"a": 0.5, "b": 0.0})
    # weights 3/4, 1/4: Q^E_A = [0.75, 0, 0.5], sum = [0.75, 1, 0.5];
    # loss_A = (3 * 1 + 2) / 4 - 1 = 0.25
    losses = eq11_losses({"a": Q_A, "b": Q_B}, {"a": [0, 0, 0, 1], "b": [0, 0, 0, 0]})
    assert losses == pytest.approx({"a": 0.25, "b": 0.0})


def test_eq11_mean_state_variant_by_hand():
    # Q^E_i = Q_i(mean state): A's mean state 1 -> [0, 0, 2]; sum with B = [0, 1, 2]: 2.
    # loss_A = (1 + 2) / 2 - 2 = -0.5; loss_B = max(Q_B[0] + [0, 0, 2]) - 2 = 0.
    losses = eq11_losses({"a": Q_A, "b": Q_B}, {"a": [0, 1], "b": [0, 0]}, {"a": 1, "b": 0},
                         expectation="mean")
    assert losses == pytest.approx({"a": -0.5, "b": 0.0})


def test_uncertainty_gaze_chooses_by_eq11():
    rng = np.random.default_rng(0)
    trackers = {"a": FixedBelief([0, 1], 1), "b": FixedBelief([0, 0], 0)}
    gaze = UncertaintyGaze(n_samples=2)
    assert gaze.choose(["a", "b"], trackers, {"a": Q_A, "b": Q_B}, IDENTITY, rng) == "a"
    assert gaze.last_losses == pytest.approx({"a": 0.5, "b": 0.0})
    mean_gaze = UncertaintyGaze(n_samples=2, expectation="mean")
    assert mean_gaze.choose(["a", "b"], trackers, {"a": Q_A, "b": Q_B}, IDENTITY, rng) == "b"


class HorizonBelief(FixedBelief):
    """A FixedBelief whose samples spread to states_h when sampled at horizon >= 2."""

    def __init__(self, states, states_h, mean_state):
        super().__init__(states, mean_state)
        self.states_h, self.horizons = np.asarray(states_h, float), []

    def sample(self, rng, n, horizon=1):
        self.horizons.append(horizon)
        return np.column_stack([self.states if horizon == 1 else self.states_h, np.zeros(n)])


def test_a_gaze_horizon_prices_the_beliefs_grown_to_it():
    # A is certain now (state 0) but drifts to {0, 1} within the horizon; B stays certain.
    # Now both losses are 0; at horizon 3, loss_A = 0.5 as in test_eq11_two_modules_by_hand.
    rng = np.random.default_rng(0)
    q = {"a": Q_A, "b": Q_B}
    trackers = {"a": HorizonBelief([0, 0], [0, 1], 0), "b": FixedBelief([0, 0], 0)}
    now = UncertaintyGaze(n_samples=2)
    now.choose(["a", "b"], trackers, q, IDENTITY, rng)
    assert now.last_losses == pytest.approx({"a": 0.0, "b": 0.0})
    ahead = UncertaintyGaze(n_samples=2, horizon=3)
    assert ahead.choose(["a", "b"], trackers, q, IDENTITY, rng) == "a"
    assert ahead.last_losses == pytest.approx({"a": 0.5, "b": 0.0})
    assert trackers["a"].horizons == [1, 3]
    # the clairvoyant yardstick keeps the present beliefs
    make_gaze("clairvoyant", n_samples=2, horizon=3).choose(
        ["a", "b"], trackers, q, IDENTITY, rng, true_states={"a": 0, "b": 0})
    assert trackers["a"].horizons == [1, 3, 1]
    with pytest.raises(ValueError, match="gaze_horizon=0"):
        UncertaintyGaze(horizon=0)


def test_eq11_gains_by_hand():
    # H = 2. Step 1: A certain (state 0), B certain: both losses 0. Step 2, unattended: A
    # drifts to {0, 1}: loss_A = 0.5 (test_eq11_two_modules_by_hand), loss_B = 0. Known now,
    # A would drift less, to {0, 0, 0, 1}: loss 0.25 (the 3/4, 1/4 case); B known = B.
    q = {"a": Q_A, "b": Q_B}
    unattended = [{"a": [0, 0], "b": [0, 0]}, {"a": [0, 1], "b": [0, 0]}]
    known = [{"a": [0, 0, 0, 1], "b": [0, 0]}]
    assert eq11_gains(q, unattended, known) == pytest.approx({"a": 0.5 - 0.25, "b": 0.0})
    # the look's worth is what it avoids, not the unattended loss: known = certain -> 0.5
    assert eq11_gains(q, unattended, [{"a": [0, 0], "b": [0, 0]}])["a"] == pytest.approx(0.5)
    # H = 1 is Eq. 11
    one = {"a": [0, 1], "b": [0, 0]}
    assert eq11_gains(q, [one], []) == eq11_losses(q, one)
    with pytest.raises(ValueError, match="known: 0 steps"):
        eq11_gains(q, unattended, [])


class StepBelief:
    """A 'tracker' for the gain price: its samples on step h (cov h I from horizon_cov,
    (h - 1) I known) are given state lists, so every Eq. 11 term is exact."""

    last_q = np.eye(2)

    def __init__(self, unattended, known):
        self.unattended, self.known = unattended, known   # per step h = 1..H / h = 2..H

    def horizon_cov(self, horizon=1):
        return horizon * np.eye(2)

    def draw(self, rng, n):
        return None

    def samples_from(self, draw, cov, *, identity=True):
        h = int(round(cov[0, 0]))
        states = self.unattended[h - 1] if identity else self.known[h - 2]
        return np.column_stack([np.asarray(states, float), np.zeros(len(states))])

    def sample(self, rng, n, horizon=1):
        return self.samples_from(None, self.horizon_cov(horizon))

    def estimate(self):
        return np.zeros(2)


def test_gain_price_counts_the_steps_a_look_serves():
    # A (a lost object) is {0, 1} on every step, known: certain. W (the walkway) drifts:
    # certain, then {0,0,0,1}, {0,0,1,1}, {0,1,1,1}; known now it is certain on steps 2
    # and 3 and {0,0,0,1} on step 4 (known_W(4) = 0.25).
    # loss_A = 0.5 on every step (s_A = 0: max[5, 4, 1] = 5; s_A = 1: max[2, 5, 2] = 5;
    # minus max(Q^E_A + Q_W[0]) = max[3.5, 4.5, 1.5]); loss_W = 0, 0.25, 0.5, 0.75.
    # Eq. 11 at horizon 4 looks at W (0.75 > 0.5); the gain at A: 4 x 0.5 - 0 = 2 against
    # W's 0 + 0.25 + 0.5 + 0.75 - (0 + 0 + 0.25) = 1.25.
    q = {"a": np.array([[3.0, 1.0, 1.0], [0.0, 2.0, 2.0]]),
         "w": np.array([[2.0, 3.0, 0.0], [0.0, 1.0, 2.0]])}
    trackers = {"a": StepBelief([[0, 1]] * 4, [[0, 0]] * 3),
                "w": StepBelief([[0] * 4, [0, 0, 0, 1], [0, 0, 1, 1], [0, 1, 1, 1]],
                                [[0] * 4, [0] * 4, [0, 0, 0, 1]])}
    fns = {"a": IDENTITY["a"], "w": IDENTITY["a"]}
    rng = np.random.default_rng(0)
    loss = UncertaintyGaze(n_samples=4, horizon=4)
    assert loss.choose(["a", "w"], trackers, q, fns, rng) == "w"
    assert loss.last_losses == pytest.approx({"a": 0.5, "w": 0.75})
    gain = UncertaintyGaze(n_samples=4, horizon=4, price="gain")
    assert gain.choose(["a", "w"], trackers, q, fns, rng) == "a"
    assert gain.last_losses == pytest.approx({"a": 2.0, "w": 1.25})
    with pytest.raises(ValueError, match="gaze_price='value'"):
        UncertaintyGaze(price="value")
    with pytest.raises(ValueError, match="gain needs expectation='samples'"):
        UncertaintyGaze(price="gain", expectation="mean")


def test_learned_tables_by_hand():
    q = np.array([[1.0, 0.2, 9.0], [2.0, 2.0, 8.0], [4.0, 6.0, 3.0]])
    visits = np.array([[30, 0, 25], [1, 2, 3], [20, 19, 20]])
    # state 0: a1 untried -> mean(1, 9) = 5; state 1: nothing tried 20 times -> a constant
    # row (0); state 2: a1 (19 visits) -> mean(4, 3) = 3.5
    out = learned_tables(q, visits, 20)
    assert out == pytest.approx(np.array([[1.0, 5.0, 9.0], [0.0, 0.0, 0.0], [4.0, 3.5, 3.0]]))
    assert learned_tables(q, visits, 0) == pytest.approx(q)
    assert q[0, 1] == 0.2   # a copy
    with pytest.raises(ValueError, match="visits shape"):
        learned_tables(q, visits[:2], 20)
    with pytest.raises(ValueError, match="min_visits"):
        learned_tables(q, visits, -1)


def test_an_untried_action_costs_no_look():
    # B's belief straddles states 0 and 1; in state 0 action 2 was never tried, so its Q is
    # the initial draw 0.1. A (certain) slightly prefers action 2: R = [0, 0, 0.5].
    # Raw: rows + R = [9, 9, 0.6] and [9, 9, 9.5]: E max = 9.25; Q^E_B + R = [9, 9, 5.05]:
    # max 9, so loss_B = 0.25, a look bought by an action nobody tried. Learned: state 0's
    # action 2 is priced at 9 -> both rows [9, 9, 9.5]: loss_B = 0.
    q_b = np.array([[9.0, 9.0, 0.1], [9.0, 9.0, 9.0]])
    visits_b = np.array([[50, 40, 0], [30, 30, 30]])
    q_a = np.array([[0.0, 0.0, 0.5]])
    samples = {"a": [0, 0], "b": [0, 1]}
    assert eq11_losses({"a": q_a, "b": q_b}, samples)["b"] == pytest.approx(0.25)
    priced = learned_tables(q_b, visits_b, 20)
    assert eq11_losses({"a": q_a, "b": priced}, samples)["b"] == pytest.approx(0.0)


def test_realised_losses_by_hand():
    # Same beliefs as above: total Q^E = [0.5, 1, 1], a_E = 1 (the first maximum).
    # Truth A = 1: row_A = Q_A[1] + (total - Q^E_A) = [0, 0, 2] + [0, 1, 0] = [0, 1, 2]:
    # knowing A gains 2 - 1 = 1; B's truth 0 = its belief: row_B = [0.5, 1, 1], gain 0.
    samples = {"a": [0, 1], "b": [0, 0]}
    q = {"a": Q_A, "b": Q_B}
    assert realised_losses(q, samples, {"a": 1, "b": 0}) == pytest.approx({"a": 1.0, "b": 0.0})
    # Truth A = 0: row_A = [1, 0, 0] + [0, 1, 0] = [1, 1, 0]: a_E is already best, gain 0
    # (Eq. 11 prices the same belief at 0.5 whatever the truth).
    assert realised_losses(q, samples, {"a": 0, "b": 0}) == pytest.approx({"a": 0.0, "b": 0.0})
    # Truth B = 1: row_B = Q_B[1] + [0.5, 0, 1] = [0.5, 0.5, 1]: gain 1 - 0.5 = 0.5.
    assert realised_losses(q, samples, {"a": 0, "b": 1}) == pytest.approx({"a": 0.0, "b": 0.5})


def test_clairvoyant_gaze_fixates_the_module_whose_truth_changes_the_action():
    rng = np.random.default_rng(0)
    trackers = {"a": FixedBelief([0, 1], 1), "b": FixedBelief([0, 0], 0)}
    gaze = make_gaze("clairvoyant", n_samples=2)
    assert isinstance(gaze, ClairvoyantGaze) and gaze.needs_truth
    q = {"a": Q_A, "b": Q_B}
    assert gaze.choose(["a", "b"], trackers, q, IDENTITY, rng, true_states={"a": 1, "b": 0}) == "a"
    assert gaze.last_losses == pytest.approx({"a": 1.0, "b": 0.0})
    assert gaze.choose(["a", "b"], trackers, q, IDENTITY, rng, true_states={"a": 0, "b": 1}) == "b"
    with pytest.raises(ValueError, match="true_states"):
        gaze.choose(["a", "b"], trackers, q, IDENTITY, rng)


def test_ties_are_broken_by_the_rng():
    trackers = {"a": FixedBelief([0, 0], 0), "b": FixedBelief([0, 0], 0)}
    picks = {UncertaintyGaze(n_samples=2).choose(["a", "b"], trackers, {"a": Q_A, "b": Q_A},
                                                 IDENTITY, np.random.default_rng(s))
             for s in range(20)}
    assert picks == {"a", "b"}


def _obj_state(s):
    return object_state(s[:, 0], s[:, 1])


@pytest.mark.parametrize("seed", range(8))
def test_certain_module_never_preferred_over_uncertain(seed):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(441, 5))
    certain, uncertain = ObjectTracker(), ObjectTracker()
    xy = rng.uniform([1.0, -2.0], [6.0, 2.0])
    certain.reset(xy, np.eye(2) * 1e-10)
    uncertain.reset(xy, np.eye(2) * rng.uniform(0.2, 2.0))
    for names in (["certain", "uncertain"], ["uncertain", "certain"]):
        gaze = UncertaintyGaze(n_samples=32)
        pick = gaze.choose(names, {"certain": certain, "uncertain": uncertain},
                           {"certain": q, "uncertain": q},
                           {"certain": _obj_state, "uncertain": _obj_state}, rng)
        losses = gaze.last_losses
        assert losses["certain"] == pytest.approx(0.0, abs=1e-9)
        assert losses["uncertain"] >= losses["certain"] - 1e-9
        if losses["uncertain"] > 1e-9:
            assert pick == "uncertain"


def _three_modules():
    t = {"litter": ObjectTracker(pickup=True), "obstacle": ObjectTracker(),
         "walkway": WalkwayTracker()}
    t["litter"].reset(np.array([6.0, 1.0]), np.eye(2) * 0.01)
    t["obstacle"].reset(np.array([8.0, -1.0]), np.eye(2) * 0.01)
    t["walkway"].reset(np.array([0.2, 0.05]), np.diag([0.01, 0.001]))
    fns = {"litter": _obj_state, "obstacle": _obj_state,
           "walkway": lambda s: walkway_state(s[:, 0], s[:, 1])}
    return t, fns


@pytest.mark.parametrize("name", MODEL_GAZE_NAMES)
def test_every_scheduler_picks_every_module(name):
    rng = np.random.default_rng(1)
    trackers, fns = _three_modules()
    q = {n: rng.normal(size=(441, 5)) for n in trackers}
    gaze = make_gaze(name)
    seen = []
    for _ in range(40):
        b = gaze.choose(list(trackers), trackers, q, fns, rng)
        seen.append(b)
        est = trackers[b].estimate()
        trackers[b].update(Measurement(value=est, covariance=np.diag([0.01, 1e-4]), seen=True))
        for t in trackers.values():
            t.predict(0.0, 0.0)  # standing still: uncertainty still grows per step
    assert set(seen) == set(trackers)
    if name == "round-robin":
        assert seen[:6] == ["litter", "obstacle", "walkway"] * 2


def test_walkway_only_always_fixates_the_walkway():
    rng = np.random.default_rng(2)
    trackers, fns = _three_modules()
    q = {n: rng.normal(size=(441, 5)) for n in trackers}
    gaze = make_gaze("walkway-only")
    assert [gaze.choose(list(trackers), trackers, q, fns, rng) for _ in range(5)] == ["walkway"] * 5
    assert gaze.choose(["obstacle", "litter"], trackers, q, fns, rng) == "obstacle"   # first given
    with pytest.raises(ValueError, match="names"):
        gaze.choose([], trackers, q, fns, rng)


def test_make_gaze_names():
    assert isinstance(make_gaze("round-robin"), RoundRobinGaze)
    assert isinstance(make_gaze("random"), RandomGaze)
    assert isinstance(make_gaze("uncertainty", n_samples=8), UncertaintyGaze)
    with pytest.raises(ValueError, match="gaze='fovea': must be one of uncertainty, round-robin, "
                                         "random, clairvoyant"):
        make_gaze("fovea")


def test_realised_losses_average_to_eq11_when_the_truth_follows_the_belief():
    # E_{s* ~ belief}[loss*_b(s*)] = E_k[max_a(...)] - sum_i Q_i^E(a_E) = Eq. 11's loss_b:
    # with s* running over the belief's own samples the two agree exactly (calibration)
    from modules.perception.gaze import eq11_losses, realised_losses
    rng = np.random.default_rng(5)
    q = {m: rng.normal(0, 1, (441, 5)) for m in ("litter", "obstacle", "walkway")}
    samples = {m: rng.integers(0, 441, 16) for m in q}
    eq11 = eq11_losses(q, samples)
    for b in q:
        realised = [realised_losses(q, samples, {**{m: 0 for m in q}, b: int(s)})[b]
                    for s in samples[b]]
        assert np.mean(realised) == pytest.approx(eq11[b], abs=1e-12)
        assert eq11[b] > 0
