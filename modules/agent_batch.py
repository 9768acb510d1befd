"""B modular agents learning in lock-step: ``ModularAgent`` vectorised over runs.

``AgentBatch(agents)`` stacks the tables of B ``modules.agent.ModularAgent`` (same
config, independent seeds) into arrays (B, 3, 441, 5), acts for all runs with one
softmax (Eq. 9) and learns with one call of the batched credit rule (``credit.rules``'
(B, M, P) contract, Eqs. 13–15 / 18) and one SARSA update (Eqs. 16–17). Runs with two
active modules pad their third slot (the credit rule's ``active`` mask); the arithmetic
of every run is the one ``ModularAgent`` does, so run b's tables stay bit-identical to a
single agent's (tests/modules/test_agent_batch.py). ``write_back()`` copies the tables
into the agents (checkpoints, summaries and figures read those).

States are (B, 3) int arrays in MODULES order, -1 for an inactive module.
"""
from __future__ import annotations

import numpy as np

import credit
from modules.arbitration import sample_actions, softmax_probs
from modules.constants import MODULES, N_ACTIONS, N_STATES
from modules.perception.gaze import learned_tables
from modules.sarsa import sarsa_update

_TABLES = ("q", "r_hat", "q_init", "r_hat_init", "visits", "true_sum", "paid")


class AgentBatch:
    """B ``ModularAgent`` in lock-step (module docstring). ``random_headings``: act
    uniformly at random (the ``--policy random`` baseline) while still learning.
    ``gaze_min_visits``: the tables a sampling gaze prices (``q_batch``, ``gaze_tables``)
    have every pair tried fewer than this many times at its state's mean
    (``modules.perception.gaze.learned_tables``; 0 = the live Q); acting always uses Q."""

    def __init__(self, agents, *, random_headings: bool = False,
                 gaze_min_visits: int = 0) -> None:
        self.agents = list(agents)
        self.config = self.agents[0].config
        if any(a.config != self.config for a in self.agents):
            raise ValueError("AgentBatch: the agents must share one AgentConfig")
        self.random_headings = random_headings
        if int(gaze_min_visits) != gaze_min_visits or gaze_min_visits < 0:
            raise ValueError(f"gaze_min_visits={gaze_min_visits!r}: must be an integer >= 0")
        self.gaze_min_visits = int(gaze_min_visits)
        self.B = len(self.agents)
        for name in _TABLES:
            setattr(self, name, np.stack([getattr(a, name) for a in self.agents]))
        self.rule = credit.make_rule(self.config.learner,
                                     expected_on_steps=self.agents[0].protocol.expected_on_steps(
                                         MODULES[0]))
        self.rule.reset((self.B, len(MODULES), N_STATES * N_ACTIONS))
        self.read_agents()
        self.active = np.ones((self.B, len(MODULES)), bool)
        self.tau = np.ones(self.B)

    # --- synchronising with the agents ---------------------------------------------------
    def read_agents(self) -> None:
        """Copy every agent's tables and credit state into the batch (after a resume)."""
        for b, agent in enumerate(self.agents):
            for name in _TABLES:
                getattr(self, name)[b] = getattr(agent, name)
            mine = self.rule.state_dict()
            for key, value in agent.rule.state_dict().items():
                mine[key][b:b + 1] = value

    def write_back(self) -> None:
        """Copy the batch's tables and credit state into the agents."""
        for b, agent in enumerate(self.agents):
            for name in _TABLES:
                getattr(agent, name)[...] = getattr(self, name)[b]
            agent.rule.load_state_dict({k: v[b:b + 1] for k, v in
                                        self.rule.state_dict().items()})

    # --- episodes ----------------------------------------------------------------------
    def begin_episode(self) -> None:
        """Read each agent's episode index (temperature) and active modules
        (``ModularAgent.begin_episode`` was called for the episode)."""
        self.active = np.array([[m in a.active for m in MODULES] for a in self.agents])
        self.tau = np.array([a.tau for a in self.agents])
        self._slots = self._make_slots()

    def _make_slots(self):
        """(B, k) module index per slot (active first, canonical order, then padding) and
        the (B, k) mask of real slots, k = the most modules active in a run."""
        k = int(self.active.sum(axis=1).max())
        modules = np.zeros((self.B, k), int)
        real = np.zeros((self.B, k), bool)
        for b, row in enumerate(self.active):
            on, off = np.flatnonzero(row), np.flatnonzero(~row)
            modules[b] = np.r_[on, off][:k]
            real[b, :len(on)] = True
        return modules, real, None if real.all() else real

    def q_tables(self, b: int) -> dict[str, np.ndarray]:
        """Run b's {module: (441, 5) Q} of the active modules (views)."""
        return {m: self.q[b, i] for i, m in enumerate(MODULES) if self.active[b, i]}

    def r_hat_tables(self, b: int) -> dict[str, np.ndarray]:
        return {m: self.r_hat[b, i] for i, m in enumerate(MODULES) if self.active[b, i]}

    def q_batch(self) -> np.ndarray:
        """(B, 3, 441, 5) the Q tables the gaze prices: the live array, or with
        ``gaze_min_visits`` a priced copy (``learned_tables``)."""
        if not self.gaze_min_visits:
            return self.q
        return learned_tables(self.q, self.visits, self.gaze_min_visits)

    def gaze_tables(self, b: int) -> dict[str, np.ndarray]:
        """Run b's {module: (441, 5)} the gaze prices (``q_batch``) of the active modules."""
        if not self.gaze_min_visits:
            return self.q_tables(b)
        priced = learned_tables(self.q[b], self.visits[b], self.gaze_min_visits)
        return {m: priced[i] for i, m in enumerate(MODULES) if self.active[b, i]}

    # --- one step ----------------------------------------------------------------------
    def act(self, states: np.ndarray, rngs) -> np.ndarray:
        """(B,) actions: softmax over Σ_active Q_i(s_i, ·) (Eqs. 8–9), one uniform each."""
        if self.random_headings:
            return np.array([int(rng.integers(N_ACTIONS)) for rng in rngs])
        rows = np.arange(self.B)[:, None]
        q = self.q[rows, np.arange(len(MODULES))[None], np.maximum(states, 0)]   # (B, 3, 5)
        q = np.where(self.active[..., None], q, 0.0)
        q_sum = (q[:, 0] + q[:, 1]) + q[:, 2]   # ModularAgent's sum over its active rows
        if (self.tau == self.tau[0]).all():   # lock-step runs share their episode index
            probs = softmax_probs(q_sum, float(self.tau[0]))
        else:
            probs = np.empty_like(q_sum)
            for tau in np.unique(self.tau):
                rows_tau = self.tau == tau
                probs[rows_tau] = softmax_probs(q_sum[rows_tau], float(tau))
        uniforms = np.array([rng.random(1)[0] for rng in rngs])
        return sample_actions(probs, uniforms)

    def learn(self, states, actions, G, individual, next_states, next_actions) -> None:
        """Credit (Eqs. 13–15/18) then SARSA (Eqs. 16–17) of every active module of every
        run; individual (B, 3): true rewards (the oracle's input and the evaluation
        counters only)."""
        modules, real, mask = self._slots
        rows = np.arange(self.B)[:, None]
        s, s2 = states[rows, modules], next_states[rows, modules]
        a = np.asarray(actions)[:, None]
        pairs = np.where(real, s * N_ACTIONS + a, 0)
        true = np.where(real, individual[rows, modules], 0.0)
        r_flat = self.r_hat.reshape(self.B, len(MODULES), N_STATES * N_ACTIONS)
        shown = true if self.rule.uses_individual_rewards else None
        td_reward = self.rule.update(r_flat, modules, pairs, np.asarray(G, float), shown, mask)
        b_idx, m_idx = np.nonzero(real)
        m_idx = modules[b_idx, m_idx]
        s_on, s2_on = states[b_idx, m_idx], next_states[b_idx, m_idx]
        a_on, a2_on = np.asarray(actions)[b_idx], np.asarray(next_actions)[b_idx]
        sarsa_update(self.q, (b_idx, m_idx, s_on, a_on), (b_idx, m_idx, s2_on, a2_on),
                     td_reward[real], alpha=self.config.alpha, gamma=self.config.gamma)
        at = (b_idx, m_idx, s_on, a_on)
        true_on = true[real]
        self.visits[at] += 1.0
        self.true_sum[at] += true_on
        self.paid[at] += true_on > 0
