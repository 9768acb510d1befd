"""The modular walkway agent: three SARSA modules learning from one global reward.

Modules ``litter``, ``obstacle`` and ``walkway`` each own a Q table and a reward-estimate
table r̂, both (441 states × 5 actions), initialised with random values (the paper:
"starting from random values"): r̂ uniform in ``[init_low, init_high]`` (default U(0, 1)),
Q the same divided by (1 − γ) (``q_init_scale="value"``, the discounted scale of such
rewards; ``"reward"`` draws Q like r̂). Per step (DESIGN.md, steps 5, 8, 9):

* act: softmax over Σ_{i active} Q_i(s_i, ·) (Eqs. 8–9) at temperature τ(episode)
  (``TemperatureSchedule``: τ_end + (τ_start − τ_end) · exp(−episode / decay));
* credit: r̂_i(s_i, a) from the global reward G (``credit.make_rule``: ``beta=<float>``
  Eqs. 13–15, ``variance`` Eq. 18, ``oracle``, ``naive``);
* learn: SARSA on r̂_i (Eqs. 16–17) with α, γ.

The activation protocol switches on 2 or 3 of the 3 modules per episode with equal
probability, the subset uniform. For evaluation only the agent also counts, per
(module, state, action), the visits while active, the sum of the module's TRUE reward
and how often it was paid (> 0); learners never read these.

Tables are float64 arrays indexed ``[module, state, action]`` in the order of
``AgentConfig.modules``. Pure numpy.
"""
from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

import credit
from modules.activation import ActivationProtocol, Pool
from modules.constants import MODULES, N_ACTIONS, N_STATES
from modules.arbitration import TemperatureSchedule, sample_actions, softmax_probs
from modules.sarsa import sarsa_update



@dataclasses.dataclass(frozen=True, kw_only=True)
class AgentConfig:
    """Learning parameters of the modular agent."""

    learner: str = "beta=0.1"
    """credit rule: beta=<float> (Eq. 15), variance (Eq. 18), oracle, naive"""
    alpha: float = 0.1
    """SARSA learning rate α (Eq. 16; the paper's value)"""
    gamma: float = 0.9
    """discount factor γ (Eq. 17; not given in the paper)"""
    tau_start: float = 0.5
    """softmax temperature (Eq. 9) at episode 0"""
    tau_end: float = 0.05
    """temperature approached late in learning"""
    tau_decay_episodes: float = 100.0
    """e-folding time of the temperature decay, episodes"""
    init_low: float = 0.0
    """lower end of the uniform random initial Q and r̂ values"""
    init_high: float = 1.0
    """upper end of the uniform random initial Q and r̂ values"""
    q_init_scale: Literal["reward", "value"] = "value"
    """initial Q: "value" = U(init_low, init_high) / (1 − γ), the discounted value of
    random rewards on the scale of r̂'s; "reward" = U(init_low, init_high) like r̂ (far
    below the true values, so the actions tried first keep looking best)"""
    episode_steps: int = 325
    """Δ: decision steps per episode (the activation protocol's period)"""
    active_counts: tuple[int, ...] = (2, 3)
    """numbers of modules switched on per episode, one drawn uniformly"""

    def __post_init__(self) -> None:
        credit.make_rule(self.learner)
        if not 0 < self.alpha <= 1:
            raise ValueError(f"alpha={self.alpha!r}: must be in (0, 1]")
        if not 0 <= self.gamma < 1:
            raise ValueError(f"gamma={self.gamma!r}: must be in [0, 1)")
        self.temperature
        if not (np.isfinite(self.init_low) and np.isfinite(self.init_high)
                and self.init_low <= self.init_high):
            raise ValueError(f"init_low={self.init_low!r}, init_high={self.init_high!r}: "
                             "must be finite with init_low <= init_high")
        if self.q_init_scale not in ("reward", "value"):
            raise ValueError(f"q_init_scale={self.q_init_scale!r}: must be reward or value")
        self.protocol

    @property
    def temperature(self) -> TemperatureSchedule:
        return TemperatureSchedule(tau_start=self.tau_start, tau_end=self.tau_end,
                                   decay_episodes=self.tau_decay_episodes)

    @property
    def protocol(self) -> ActivationProtocol:
        return ActivationProtocol(pools=(Pool(modules=MODULES, counts=self.active_counts),),
                                  episode_steps=self.episode_steps)


class ModularAgent:
    """Q and r̂ tables (3, 441, 5), a credit rule, arbitration and SARSA for one run.

    ``rng`` draws only the random initial tables; every per-step random number comes
    from the Generator passed to :meth:`act`, so runs can be split into per-episode
    random streams.
    """

    def __init__(self, config: AgentConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.modules = MODULES
        shape = (len(MODULES), N_STATES, N_ACTIONS)
        self.q = rng.uniform(config.init_low, config.init_high, shape)
        if config.q_init_scale == "value":
            self.q /= 1.0 - config.gamma
        self.r_hat = rng.uniform(config.init_low, config.init_high, shape)
        self.q_init, self.r_hat_init = self.q.copy(), self.r_hat.copy()
        self.protocol = config.protocol
        v = self.protocol.expected_on_steps(MODULES[0])  # footnote 4; equal for all three
        self.rule = credit.make_rule(config.learner, expected_on_steps=v)
        self.rule.reset((1, len(MODULES), N_STATES * N_ACTIONS))
        self.visits = np.zeros(shape)
        self.true_sum = np.zeros(shape)
        self.paid = np.zeros(shape)
        self.episode = 0
        self.active: tuple[str, ...] = MODULES
        self._idx = np.arange(len(MODULES))

    # --- episodes ----------------------------------------------------------------------
    def draw_active(self, rng: np.random.Generator) -> tuple[str, ...]:
        """The episode's active modules (protocol: 2 or 3 of 3, subset uniform)."""
        return self.protocol.draw(rng)

    def begin_episode(self, episode: int, active: tuple[str, ...]) -> None:
        """Set the episode index (temperature) and the active modules (canonical order)."""
        bad = [m for m in active if m not in MODULES]
        if bad or not active:
            raise ValueError(f"active={active!r}: must be a non-empty subset of {MODULES}")
        self.episode = int(episode)
        self.active = tuple(m for m in MODULES if m in active)
        self._idx = np.array([MODULES.index(m) for m in self.active])

    @property
    def tau(self) -> float:
        """Softmax temperature of the current episode."""
        return self.config.temperature(self.episode)

    def q_tables(self) -> dict[str, np.ndarray]:
        """{name: (441, 5) Q table} of the active modules (views, do not modify)."""
        return {m: self.q[i] for m, i in zip(self.active, self._idx)}

    def r_hat_tables(self) -> dict[str, np.ndarray]:
        """{name: (441, 5) reward estimates r̂} of the active modules (views, do not modify)."""
        return {m: self.r_hat[i] for m, i in zip(self.active, self._idx)}

    # --- one step ----------------------------------------------------------------------
    def _states(self, states: dict[str, int]) -> np.ndarray:
        return np.array([int(states[m]) for m in self.active])

    def action_probs(self, states: dict[str, int]) -> np.ndarray:
        """(5,) softmax probabilities over Σ_{active i} Q_i(s_i, ·) (Eqs. 8–9)."""
        q_sum = self.q[self._idx, self._states(states)].sum(axis=0)
        return softmax_probs(q_sum, self.tau)

    def act(self, states: dict[str, int], rng: np.random.Generator) -> int:
        """Draw an action index 0..4 (one uniform number from ``rng``)."""
        return int(sample_actions(self.action_probs(states)[None], rng.random(1))[0])

    def learn(self, states: dict[str, int], action: int, G: float,
              individual: dict[str, float], next_states: dict[str, int],
              next_action: int) -> np.ndarray:
        """Credit (Eqs. 13–15/18) then SARSA (Eqs. 16–17) for every active module.

        ``G``: the global reward of the step (sum over ACTIVE modules, Eq. 12).
        ``individual``: each module's true reward — passed to the credit rule only when
        it is ``oracle``; otherwise used solely for the evaluation counters.
        Returns the TD errors (k,) of the active modules.
        """
        s, s2 = self._states(states), self._states(next_states)
        pairs = s * N_ACTIONS + action
        true = np.array([float(individual[m]) for m in self.active])
        r_flat = self.r_hat.reshape(1, len(MODULES), N_STATES * N_ACTIONS)
        shown = true[None] if self.rule.uses_individual_rewards else None
        td_reward = self.rule.update(r_flat, self._idx[None], pairs[None],
                                     np.array([float(G)]), shown)[0]
        td = sarsa_update(self.q, (self._idx, s, np.full_like(s, action)),
                          (self._idx, s2, np.full_like(s2, next_action)), td_reward,
                          alpha=self.config.alpha, gamma=self.config.gamma)
        at = (self._idx, s, action)
        self.visits[at] += 1.0
        self.true_sum[at] += true
        self.paid[at] += true > 0
        return td

    # --- checkpoints -------------------------------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray]:
        """Every array that determines future learning, plus the evaluation counters."""
        out = {"q": self.q, "r_hat": self.r_hat, "q_init": self.q_init,
               "r_hat_init": self.r_hat_init, "visits": self.visits,
               "true_sum": self.true_sum, "paid": self.paid}
        out.update({f"credit/{k}": v for k, v in self.rule.state_dict().items()})
        return {k: np.array(v, copy=True) for k, v in out.items()}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore from :meth:`state_dict`; ``ValueError`` on missing keys or bad shapes."""
        mine = self.state_dict()
        missing = sorted(set(mine) - set(state))
        if missing:
            raise ValueError(f"agent state lacks {', '.join(missing)} (learner "
                             f"{self.config.learner!r})")
        for key, ref in mine.items():
            if np.shape(state[key]) != ref.shape:
                raise ValueError(f"agent state {key}: shape {np.shape(state[key])}, "
                                 f"expected {ref.shape}")
        for key in ("q", "r_hat", "q_init", "r_hat_init", "visits", "true_sum", "paid"):
            getattr(self, key)[...] = state[key]
        credit_state = {k.split("/", 1)[1]: np.asarray(v) for k, v in state.items()
                        if k.startswith("credit/")}
        self.rule.load_state_dict(credit_state)


def true_reward(agent: ModularAgent) -> np.ndarray:
    """(3, 441, 5) empirical mean true reward per visited pair (NaN where unvisited)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(agent.visits > 0, agent.true_sum / agent.visits, np.nan)


def normalised_rms_error(r_hat: np.ndarray, true_sum: np.ndarray, visits: np.ndarray,
                         configured: float) -> float:
    """Visit-weighted RMS of r̂ − empirical true reward over visited pairs, ÷ |configured|.

    All arrays (441, 5) of one module. NaN when nothing was visited.
    """
    n = visits.sum()
    if n == 0:
        return float("nan")
    mean = np.divide(true_sum, visits, out=np.zeros_like(true_sum), where=visits > 0)
    rms = np.sqrt((visits * (r_hat - mean) ** 2).sum() / n)
    return float(rms / abs(configured)) if configured else float(rms)


def mean_estimate_on_paid(r_hat: np.ndarray, visits: np.ndarray, paid: np.ndarray,
                          min_paid_fraction: float = 0.5) -> float:
    """Estimated reward per payment on the pairs where the module's reward is paid.

    Over the pairs where the true reward was paid on at least ``min_paid_fraction`` of
    the visits: Σ n · r̂ / Σ n_paid, i.e. the visit-weighted mean r̂ there divided by
    the fraction of those visits that were paid. With r̂ equal to the empirical mean
    reward this is exactly the configured reward — also for litter, which a pair pays
    on only some of its visits. NaN if no pair qualifies.
    """
    where = (paid > 0) & (paid >= min_paid_fraction * visits)
    if not where.any():
        return float("nan")
    return float((visits[where] * r_hat[where]).sum() / paid[where].sum())


def reward_estimates(agent: ModularAgent, configured: dict[str, float]) -> dict[str, dict]:
    """Per module: normalised_rms_error (now and with the initial random r̂), mean
    estimate on paid pairs, configured reward, visited and paid pair counts."""
    out = {}
    for i, m in enumerate(MODULES):
        v, t, p = agent.visits[i], agent.true_sum[i], agent.paid[i]
        out[m] = {
            "normalised_rms_error": normalised_rms_error(agent.r_hat[i], t, v, configured[m]),
            "normalised_rms_error_initial": normalised_rms_error(agent.r_hat_init[i], t, v,
                                                                 configured[m]),
            "mean_estimate_on_paid": mean_estimate_on_paid(agent.r_hat[i], v, p),
            "configured_reward": float(configured[m]),
            "visited_pairs": int((v > 0).sum()),
            "paid_pairs": int((p > 0).sum()),
        }
    return out
