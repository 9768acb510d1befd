"""Gaze schedulers: which ONE module gets the fixation (and a measurement) this step.

``UncertaintyGaze`` implements the uncertainty loss of Sprague et al. 2007 (paper
Eq. 11). For each active module b, with n samples s_b^k of its Kalman belief
(discretised to states):

    loss_b = E_k[ max_a ( Q_b(s_b^k, a) + sum_{i != b} Q_i^E(a) ) ] - sum_i Q_i^E(a_E),
    a_E = argmax_a sum_i Q_i^E(a),

the expected return when s_b were known and the others not, minus the expected return
when none is known. Q_i^E(a) is module i's value of action a under its belief:

* ``expectation="samples"`` (default; Sprague's Q^E): Q_i^E(a) = E_k[Q_i(s_i^k, a)],
  the sample mean over the same samples. Then loss_b >= 0 (Jensen: E max >= max E),
  and a module whose belief is certain has loss exactly 0, so it is never preferred
  over an uncertain one.
* ``expectation="mean"``: Q_i^E(a) = Q_i(s_hat_i, a) with s_hat_i the state of the belief
  mean (cheaper; loss_b may be negative when the mean state is untypical of the belief).

The fixated module is argmax_b loss_b; ties (within 1e-9) are broken by the rng.
``RoundRobinGaze`` cycles through the active modules in order, ``RandomGaze`` picks one
uniformly, ``WalkwayOnlyGaze`` always fixates the walkway (a yardstick: what the object
modules' looks are worth).

``ClairvoyantGaze`` is not a model of the avatar but a yardstick for Eq. 11: it prices
module b's uncertainty with b's TRUE state s_b* (privileged perception only) instead of
samples of b's belief, the others at their beliefs' Q^E as in Eq. 11 (``realised_losses``):

    loss*_b = max_a ( Q_b(s_b*, a) + sum_{i != b} Q_i^E(a) ) - ( Q_b(s_b*, a_E) + sum_{i != b} Q_i^E(a_E) ),

what knowing s_b would gain on this step's action by the tables' own account (>= 0): the
quantity Eq. 11 estimates in expectation over the belief, computed exactly. If it does
not beat round-robin, a more accurate Eq. 11 (beliefs, samples, identity hazard) is not
the way to beat round-robin with the same Q tables. It is myopic too, so an estimate can
still beat it by luck of what it overprices (a wide belief also predicts later losses).

Eq. 11 is myopic: it prices what not knowing s_b costs on THIS step's action, although a
look also keeps b's belief tight for the steps until b is looked at again, while the
others drift. ``horizon`` H (an extension, not the paper's; H = 1 is Eq. 11 as published)
prices every belief as it will be after H - 1 more unattended steps: the samples s_b^k
come from N(mean_b, P_b + (H - 1) Q_b), Q_b the process noise of b's last prediction
(``tracking._Tracker.horizon_cov``; the mean and the identity hazard are not
extrapolated). The module whose belief would cost the most if left unattended for H
steps gets the look.

``price="gain"`` (an extension, not the paper's) prices instead what a look AVOIDS over
the H steps until the module is looked at again: the belief left unattended costs
loss_b(h) on step h = 1..H (samples of N(mean_b, P_b + (h - 1) Q_b), identity hazard as
now), while a look now makes s_b known, as Eq. 11 assumes, and the known state then
drifts (samples of N(mean_b, (h - 1) Q_b), no identity hazard), so

    gain_b = sum_{h=1..H} loss_b(h) - sum_{h=2..H} known_b(h)                  (``eq11_gains``)

(known_b(1) = 0: a known state costs nothing). H = 1 is Eq. 11 exactly. A look's worth
then counts every step its information serves: a lost object tracker whose belief costs
L per step is worth ~H L; a tracked belief's excess covariance P_b persists too, worth
less on each later step as the drift swamps it. All H beliefs come from the same random
numbers (``tracking._Tracker.draw``). Measured on rendered validation scenes it does worse
than "loss" (docs/gaze.md, 2026-12-24).

All schedulers share ``choose(names, trackers, q_tables, state_fn, rng, true_states=None)``;
only ``ClairvoyantGaze`` reads ``true_states`` ({name: state of the ground truth}).
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from modules.errors import UserError
from modules.perception.tracking import check_horizon, grown_cov

_TIE_TOL = 1e-9

GAZE_PRICES = ("loss", "gain")
"""``UncertaintyGaze``'s prices of a look (module docstring): "loss" = Eq. 11 (of the belief
at the horizon), "gain" = the Eq. 11 loss a look avoids over the horizon."""


def check_price(price: str, expectation: str = "samples") -> None:
    """Raise ``UserError`` (one line for the CLI) unless ``price`` is one of ``GAZE_PRICES``
    and, for "gain", expectation is "samples"."""
    if price not in GAZE_PRICES:
        raise UserError(f"gaze_price={price!r}: must be one of {', '.join(GAZE_PRICES)}")
    if price == "gain" and expectation != "samples":
        raise UserError(f"gaze_price='gain' with expectation={expectation!r}: "
                        "gain needs expectation='samples'")

MIN_VISITS = 20
"""Default of ``learned_tables``' min_visits in ``walter train --min-visits`` (the tables it
is learning): after 20 SARSA updates at alpha = 0.1 a Q keeps 0.9^20 = 12 % of its draw.
``walter eval-gaze`` prices finished tables with its own, validated default
(``tools.experiments.eval_gaze.EVAL_MIN_VISITS``)."""


def eq11_losses(q_tables: Mapping[str, np.ndarray], samples: Mapping[str, np.ndarray],
                mean_states: Mapping[str, int] | None = None, *,
                expectation: str = "samples") -> dict[str, float]:
    """Eq. 11 uncertainty loss of every module.

    q_tables: {name: (n_states, n_actions) float}; samples: {name: (n,) int} sampled
    states of each module's belief (equal weights; repeat a state to weight it);
    mean_states: {name: int} the belief-mean state (needed for expectation="mean").
    Returns {name: loss_b} (float, in Q units).
    """
    names = list(q_tables)
    if expectation not in ("samples", "mean"):
        raise ValueError(f"expectation={expectation!r}: must be 'samples' or 'mean'")
    per_sample = {n: np.asarray(q_tables[n], float)[np.asarray(samples[n], int)] for n in names}
    if expectation == "samples":
        q_e = {n: per_sample[n].mean(axis=0) for n in names}  # (A,)
    else:
        if mean_states is None:
            raise ValueError("mean_states=None: needed with expectation='mean'")
        q_e = {n: np.asarray(q_tables[n], float)[int(mean_states[n])] for n in names}
    total = np.sum([q_e[n] for n in names], axis=0)
    baseline = float(total.max())  # = sum_i Q_i^E(a_E)
    return {b: float(np.mean(np.max(per_sample[b] + (total - q_e[b]), axis=1)) - baseline)
            for b in names}


def eq11_gains(q_tables: Mapping[str, np.ndarray], unattended: Sequence[Mapping[str, np.ndarray]],
               known: Sequence[Mapping[str, np.ndarray]]) -> dict[str, float]:
    """Price ``"gain"`` of every module (module docstring): the Eq. 11 loss a look avoids
    over the H steps until the next look, expectation="samples".

    q_tables: {name: (n_states, n_actions)}; unattended: H dicts {name: (n,) int}, the
    sampled states of every belief grown h - 1 unattended steps (h = 1..H); known: H - 1
    dicts {name: (n,) int}, the sampled states of each belief known now and grown h - 1
    steps (h = 2..H). On step h module b's known belief is priced against the others'
    unattended ones. Returns {name: gain_b} (Q units); H = 1 gives ``eq11_losses``.
    """
    if len(known) != len(unattended) - 1:
        raise ValueError(f"known: {len(known)} steps, must be one fewer than unattended's "
                         f"{len(unattended)}")
    gains = dict.fromkeys(q_tables, 0.0)
    for h, samples in enumerate(unattended):
        for b, loss in eq11_losses(q_tables, samples).items():
            gains[b] += loss
        if h:
            for b in q_tables:
                gains[b] -= eq11_losses(q_tables, {**samples, b: known[h - 1][b]})[b]
    return gains


def realised_losses(q_tables: Mapping[str, np.ndarray], samples: Mapping[str, np.ndarray],
                    true_states: Mapping[str, int]) -> dict[str, float]:
    """``ClairvoyantGaze``'s loss*_b of every module (module docstring; in Q units, >= 0).

    q_tables: {name: (n_states, n_actions)}; samples: {name: (n,) int} sampled belief
    states (Q_i^E = their mean, as ``eq11_losses`` with expectation="samples");
    true_states: {name: int} each module's true state s_b*. a_E = the first argmax of
    sum_i Q_i^E.
    """
    names = list(q_tables)
    q = {n: np.asarray(q_tables[n], float) for n in names}
    q_e = {n: q[n][np.asarray(samples[n], int)].mean(axis=0) for n in names}
    total = np.sum([q_e[n] for n in names], axis=0)
    a_e = int(np.argmax(total))
    out = {}
    for b in names:
        row = q[b][int(true_states[b])] + (total - q_e[b])
        out[b] = float(row.max() - row[a_e])
    return out


def learned_tables(q: np.ndarray, visits: np.ndarray, min_visits: int) -> np.ndarray:
    """The Q tables Eq. 11 prices: a (state, action) pair tried fewer than ``min_visits``
    times still holds mostly its initial draw (after n SARSA updates at rate alpha it keeps
    (1 - alpha)^n of it: 0.9^20 = 12 %), so it is priced as the mean of the pairs of that
    state tried at least ``min_visits`` times; a state with none gets a constant row.

    A constant added to a whole row changes neither Eq. 11's losses nor the joint argmax
    (it cancels between E_k[max_a] and max_a E_k, and shifts every action of Q^E alike), so
    such a row carries no preference. q, visits: (..., n_states, n_actions); min_visits:
    int >= 0 (0: q unchanged). Returns a new array.
    """
    q = np.array(q, float)
    visits = np.asarray(visits)
    if visits.shape != q.shape:
        raise ValueError(f"visits shape {visits.shape}: must match q {q.shape}")
    if int(min_visits) != min_visits or min_visits < 0:
        raise ValueError(f"min_visits={min_visits!r}: must be an integer >= 0")
    if min_visits == 0:
        return q
    tried = visits >= min_visits
    n = tried.sum(axis=-1, keepdims=True)
    row_mean = np.where(n > 0, np.where(tried, q, 0.0).sum(axis=-1, keepdims=True)
                        / np.maximum(n, 1), 0.0)
    return np.where(tried, q, row_mean)


def _argmax_random(values: Sequence[float], rng: np.random.Generator) -> int:
    v = np.asarray(values, float)
    best = np.flatnonzero(v >= v.max() - _TIE_TOL)
    return int(best[0]) if len(best) == 1 else int(rng.choice(best))


class GazeScheduler:
    """Interface: pick the module to fixate this step."""
    name = "base"

    def reset(self) -> None:
        """Start of an episode (forget any schedule state)."""

    needs_truth = False
    """True: ``choose`` needs ``true_states`` (privileged perception only)."""

    uses_horizon = False
    """True: ``choose`` samples the beliefs grown to its ``horizon`` (module docstring)."""

    def choose(self, names: Sequence[str], trackers: Mapping, q_tables: Mapping[str, np.ndarray],
               state_fn: Mapping[str, Callable[[np.ndarray], np.ndarray]],
               rng: np.random.Generator, true_states: Mapping[str, int] | None = None) -> str:
        """Name of the module to fixate.

        names: active modules; trackers: {name: tracker with sample(rng, n) -> (n, 2) and
        estimate() -> (2,)} (modules.perception.tracking); q_tables: {name: (441, 5)}; state_fn:
        {name: samples (n, 2) -> states (n,) int}; rng: for sampling and ties; true_states:
        {name: true state} (read only by schedulers with ``needs_truth``).
        """
        raise NotImplementedError


class UncertaintyGaze(GazeScheduler):
    """Fixate the module whose state uncertainty costs the most expected reward (Eq. 11)."""
    name = "uncertainty"

    def __init__(self, n_samples: int = 32, expectation: str = "samples", horizon: int = 1,
                 price: str = "loss"):
        """horizon: price each belief as it will be after horizon - 1 more unattended steps
        (``tracking.check_horizon``; module docstring); 1 = the paper's Eq. 11. price:
        "loss" (the belief's Eq. 11 loss at the horizon) or "gain" (the loss a look avoids
        over the horizon; needs expectation="samples"; ``check_price``)."""
        if n_samples < 1:
            raise ValueError(f"n_samples={n_samples!r}: must be an integer >= 1")
        if expectation not in ("samples", "mean"):
            raise ValueError(f"expectation={expectation!r}: must be 'samples' or 'mean'")
        check_horizon(horizon)
        check_price(price, expectation)
        self.n_samples, self.expectation, self.horizon = int(n_samples), expectation, int(horizon)
        self.price = price
        self.last_losses: dict[str, float] = {}
        """Eq. 11 losses of the last choose() call (for logging)."""

    uses_horizon = True

    def choose(self, names, trackers, q_tables, state_fn, rng, true_states=None) -> str:
        names = list(names)
        if not names:
            raise ValueError("names=[]: need at least one active module")
        h = self.horizon if self.uses_horizon else 1
        q = {n: q_tables[n] for n in names}
        if self.uses_horizon and self.price == "gain":
            draws = {n: trackers[n].draw(rng, self.n_samples) for n in names}

            def states(n, cov, identity=True):
                return np.asarray(state_fn[n](trackers[n].samples_from(
                    draws[n], cov, identity=identity)), int)
            unattended = [{n: states(n, trackers[n].horizon_cov(k)) for n in names}
                          for k in range(1, h + 1)]
            known = [{n: states(n, grown_cov(np.zeros((2, 2)), trackers[n].last_q, k),
                             identity=False) for n in names} for k in range(2, h + 1)]
            self.last_losses = eq11_gains(q, unattended, known)
        else:
            samples = {n: np.asarray(state_fn[n](trackers[n].sample(rng, self.n_samples, h)),
                                     int) for n in names}
            self.last_losses = self._losses(names, trackers, q, state_fn, samples, true_states)
        return names[_argmax_random([self.last_losses[n] for n in names], rng)]

    def _losses(self, names, trackers, q_tables, state_fn, samples, true_states):
        """{name: loss_b} from the belief samples (Eq. 11)."""
        means = {n: int(np.asarray(state_fn[n](trackers[n].estimate()[None]))[0]) for n in names}
        return eq11_losses(q_tables, samples, means, expectation=self.expectation)


class ClairvoyantGaze(UncertaintyGaze):
    """Yardstick, not a model: Eq. 11 priced with each module's TRUE state (module docstring);
    Q_i^E is always the sample mean of the present beliefs (``expectation`` and ``horizon``
    are not used)."""
    name = "clairvoyant"
    needs_truth = True
    uses_horizon = False

    def _losses(self, names, trackers, q_tables, state_fn, samples, true_states):
        if true_states is None or any(n not in true_states for n in names):
            raise ValueError("true_states: clairvoyant gaze needs every active module's true "
                             "state (privileged perception)")
        return realised_losses(q_tables, samples, true_states)


class RoundRobinGaze(GazeScheduler):
    """Fixate the active modules in turn, in the order given."""
    name = "round-robin"

    def __init__(self):
        self._turn = 0

    def reset(self) -> None:
        self._turn = 0

    def choose(self, names, trackers, q_tables, state_fn, rng, true_states=None) -> str:
        names = list(names)
        if not names:
            raise ValueError("names=[]: need at least one active module")
        name = names[self._turn % len(names)]
        self._turn += 1
        return name


class RandomGaze(GazeScheduler):
    """Fixate an active module chosen uniformly at random."""
    name = "random"

    def choose(self, names, trackers, q_tables, state_fn, rng, true_states=None) -> str:
        names = list(names)
        if not names:
            raise ValueError("names=[]: need at least one active module")
        return names[int(rng.integers(len(names)))]


class WalkwayOnlyGaze(GazeScheduler):
    """Yardstick, not a model: fixate the walkway module whenever it is active (else the
    first active module, in the order given), so the object modules never see their targets
    (their trackers stay at the prior). It measures what the object modules' looks are worth
    against the walkway's: a scheduler that looks at litter or obstacles and earns less than
    this one pays more for those looks than they return."""
    name = "walkway-only"

    def choose(self, names, trackers, q_tables, state_fn, rng, true_states=None) -> str:
        names = list(names)
        if not names:
            raise ValueError("names=[]: need at least one active module")
        return "walkway" if "walkway" in names else names[0]


GAZE = {"uncertainty": UncertaintyGaze, "round-robin": RoundRobinGaze, "random": RandomGaze,
        "clairvoyant": ClairvoyantGaze, "walkway-only": WalkwayOnlyGaze}
"""Gaze-scheduler registry: name -> class (``UncertaintyGaze`` and ``ClairvoyantGaze`` take
n_samples, expectation)."""
GAZE_NAMES = tuple(GAZE)
SAMPLING_GAZE_NAMES = tuple(n for n, c in GAZE.items() if issubclass(c, UncertaintyGaze))
"""Schedulers that draw belief samples (and take n_samples, expectation)."""
TRUTH_GAZE_NAMES = tuple(n for n, c in GAZE.items() if c.needs_truth)
"""Schedulers that read the true states (privileged perception only)."""
HORIZON_GAZE_NAMES = tuple(n for n, c in GAZE.items() if c.uses_horizon)
"""Schedulers that read ``gaze_horizon`` ("uncertainty")."""
MODEL_GAZE_NAMES = ("uncertainty", "round-robin", "random")
"""The schedulers of the paper's Fig. 3B (eval-gaze's default); "clairvoyant" and
"walkway-only" are yardsticks."""


def make_gaze(name: str, *, n_samples: int = 32, expectation: str = "samples",
              horizon: int = 1, price: str = "loss") -> GazeScheduler:
    """Scheduler by name (``GAZE``): "uncertainty" (Eq. 11), "round-robin", "random",
    "clairvoyant" (the Eq. 11 yardstick; needs true states) or "walkway-only" (a fixed
    allocation, the object modules' yardstick)."""
    if name not in GAZE:
        raise ValueError(f"gaze={name!r}: must be one of {', '.join(GAZE)}")
    if name in SAMPLING_GAZE_NAMES:
        return GAZE[name](n_samples=n_samples, expectation=expectation, horizon=horizon,
                          price=price)
    return GAZE[name]()
