"""The log-likelihood of observed actions under modular softmax arbitration (Eq. 9).

At step t the walker chooses a_t with probability (Eqs. 8–9)

    P(a | s_t) = exp(Σ_{i ∈ A_t} θ_i Q*_i(s_it, a; γ_i)) / Σ_a' exp(Σ_{i ∈ A_t} θ_i Q*_i(s_it, a'; γ_i)),

A_t the modules active at t, Q*_i the module's Q for unit reward (``modules.irl.dp``) and
θ_i = w_i / τ its reward weight over the softmax temperature — only the ratio is
identifiable from choices. log L = Σ_t c_t log P(a_t | s_t), c_t a per-step weight (1, or
a bootstrap multiplicity). Its gradient:

    ∂ log L / ∂θ_i = Σ_t c_t (Q*_i(s_it, a_t) − E_P[Q*_i(s_it, ·)]),
    ∂ log L / ∂γ_i = θ_i Σ_t c_t (∂Q*_i/∂γ(s_it, a_t) − E_P[∂Q*_i/∂γ(s_it, ·)]).
"""
from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True, eq=False)
class Steps:
    """Observed decision steps of one or more episodes."""

    states: np.ndarray
    """(T, M) int64 each module's state at the step; -1 where the module is not active"""
    actions: np.ndarray
    """(T,) int64 chosen action"""
    episodes: np.ndarray
    """(T,) int64 episode id of each step (bootstrap resamples episodes)"""

    def __post_init__(self) -> None:
        t = len(self.actions)
        if self.states.ndim != 2 or self.states.shape[0] != t or self.episodes.shape != (t,):
            raise ValueError(f"states {self.states.shape}, actions {self.actions.shape}, episodes "
                             f"{self.episodes.shape}: must be (T, M), (T,), (T,)")
        object.__setattr__(self, "_index", {})

    def flat_index(self, module: int, n_states: int, n_actions: int) -> tuple[np.ndarray, np.ndarray]:
        """(padded state index (T,), flat (a, s) index (A·T,)) of module column ``module``:
        inactive steps point at state ``n_states`` (a zero row). Computed once."""
        key = (module, n_states, n_actions)
        if key not in self._index:
            ix = np.where(self.states[:, module] >= 0, self.states[:, module], n_states)
            flat = (np.arange(n_actions)[:, None] * (n_states + 1) + ix).ravel()
            self._index[key] = (ix, flat)
        return self._index[key]

    @property
    def n_modules(self) -> int:
        return self.states.shape[1]

    def __len__(self) -> int:
        return len(self.actions)

    def take(self, index) -> "Steps":
        return Steps(states=self.states[index], actions=self.actions[index],
                     episodes=self.episodes[index])


def _rows_t(table: np.ndarray, index: np.ndarray) -> np.ndarray:
    """(A, T) = table (S, A) rows at ``index`` (T,) in 0..S (S = the zero padding row),
    transposed: numpy reduces (A, T) over A far faster than (T, A) over its short axis."""
    padded = np.hstack([table.T, np.zeros((table.shape[1], 1))])
    return np.take(padded, index, axis=1)


def _log_probs_t(q_tables, theta, steps: Steps):
    """(A, T) log P(a | s_t) and the padded state indices of each module."""
    index = [steps.flat_index(i, *q.shape) for i, q in enumerate(q_tables)]
    u = sum(th * _rows_t(q, ix) for q, th, (ix, _) in zip(q_tables, theta, index))
    u = u - np.max(u, axis=0)
    return u - np.log(np.sum(np.exp(u), axis=0)), [flat for _, flat in index]


def action_log_probs(q_tables, theta, steps: Steps) -> np.ndarray:
    """(T, A) log P(a | s_t) of Eq. 9; ``q_tables`` M arrays (S, A), ``theta`` (M,)."""
    return _log_probs_t(q_tables, np.asarray(theta, float), steps)[0].T


def log_likelihood(q_tables, theta, steps: Steps, weights=None, dq_tables=None):
    """log L of Eq. 9 and its gradient.

    Args: q_tables / dq_tables: M arrays (S, A) of Q*_i(·; γ_i) and ∂Q*_i/∂γ_i (the
    latter optional); theta (M,); weights (T,) per-step c_t (default 1).
    Returns (log L, ∂/∂θ (M,), ∂/∂γ (M,) or None).

    The scores are sums over (s, a) of the table times R_i(s, a) = Σ_t c_t [s_it = s]
    (1[a = a_t] − P(a | s_t)): one ``bincount`` per module instead of per-step gathers.
    """
    theta = np.asarray(theta, float)
    n_t, n_a = len(steps), q_tables[0].shape[1]
    c = np.ones(n_t) if weights is None else np.asarray(weights, float)
    t = np.arange(n_t)
    logp, index = _log_probs_t(q_tables, theta, steps)
    ll = float(c @ logp[steps.actions, t])
    resid = -np.exp(logp)
    resid[steps.actions, t] += 1.0
    resid *= c
    g_theta, g_gamma = np.zeros(len(q_tables)), np.zeros(len(q_tables))
    for i, (q, flat) in enumerate(zip(q_tables, index)):
        n_s = q.shape[0]
        r = np.bincount(flat, weights=resid.ravel(), minlength=n_a * (n_s + 1))
        r = r.reshape(n_a, n_s + 1)[:, :n_s].T                     # (S, A)
        g_theta[i] = np.sum(q * r)
        if dq_tables is not None:
            g_gamma[i] = theta[i] * np.sum(dq_tables[i] * r)
    return ll, g_theta, (g_gamma if dq_tables is not None else None)
