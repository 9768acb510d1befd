"""A module's Q for unit reward at any discount, and its derivative in the discount.

Q*(s, a) = r(s, a) + γ Σ_s' P(s' | s, a) max_a' Q*(s', a') — the Bellman optimality
equation of the module's own MDP (``modules.irl.model``). With reward weight w the
module's Q is w · Q*_γ (linear in the reward at fixed γ), which is what lets the
likelihood (Eq. 9) be written in the weights and discounts alone.

Two solvers: :func:`value_iteration` (the plain fixed-point iteration, the oracle) and
:func:`solve_q` (policy iteration: exact policy evaluation by a sparse linear solve, then
greedy improvement, until the policy is stable — the same fixed point, to rounding, in a
handful of solves). ``solve_q`` also returns dQ*/dγ: for the greedy policy π,
V = Q*(·, π) and dV/dγ = (I − γ P_π)⁻¹ P_π V, so dQ*/dγ = P V + γ P dV/dγ (exact
wherever the greedy policy has no ties).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse
import scipy.sparse.linalg


def _check_gamma(gamma: float) -> None:
    if not 0 <= gamma < 1:
        raise ValueError(f"gamma={gamma!r}: must be in [0, 1)")


def value_iteration(model, gamma: float, *, tol: float = 1e-12, max_iter: int = 1_000_000,
                    q0: np.ndarray | None = None) -> np.ndarray:
    """Q* (S, A) by iterating Q ← r + γ P max_a Q from ``q0`` (default r) until the sup
    change is below ``tol``."""
    _check_gamma(gamma)
    p, n_s = model.transitions_csr, model.n_states
    r = model.reward.reshape(-1)
    q = r.copy() if q0 is None else np.asarray(q0, float).reshape(-1).copy()
    for _ in range(max_iter):
        new = r + gamma * (p @ q.reshape(n_s, -1).max(axis=1))
        if np.max(np.abs(new - q)) < tol:
            return new.reshape(model.reward.shape)
        q = new
    raise RuntimeError(f"value iteration did not converge in {max_iter} iterations (gamma={gamma})")


@dataclasses.dataclass(frozen=True, eq=False)
class QSolution:
    """Q*_γ of one module."""

    gamma: float
    q: np.ndarray
    """(S, A) optimal Q for unit reward"""
    dq_dgamma: np.ndarray
    """(S, A) derivative of q in gamma"""
    policy: np.ndarray
    """(S,) int greedy action"""


def solve_q(model, gamma: float, *, policy: np.ndarray | None = None,
            max_iter: int = 1000, warm_sweeps: int = 100) -> QSolution:
    """Q*_γ and dQ*/dγ by policy iteration, started from ``policy`` (S,) or, without one,
    from the greedy policy of up to ``warm_sweeps`` value-iteration sweeps.

    An action replaces the current one only when better by more than 1e-12 × the scale
    of Q (ties keep the current action, so the iteration cannot cycle).
    """
    _check_gamma(gamma)
    n_s, n_a = model.n_states, model.n_actions
    p = model.transitions_csr
    r = model.reward
    rows = np.arange(n_s)
    if policy is None:
        q = r.reshape(-1)
        for _ in range(min(warm_sweeps, int(np.ceil(3.0 / max(1e-3, 1.0 - gamma))))):
            q = r.reshape(-1) + gamma * (p @ q.reshape(n_s, -1).max(axis=1))
        policy = np.argmax(q.reshape(r.shape), axis=1)
    pi = np.asarray(policy, dtype=np.int64).copy()
    eye = scipy.sparse.identity(n_s, format="csc")
    for _ in range(max_iter):
        p_pi = p[rows * n_a + pi]                                           # (S, S) sparse
        lu = scipy.sparse.linalg.splu((eye - gamma * p_pi).tocsc())
        v = lu.solve(r[rows, pi])
        q = r + gamma * (p @ v).reshape(r.shape)
        best = np.argmax(q, axis=1)
        tol = 1e-12 * max(1.0, float(np.max(np.abs(q))))
        change = q[rows, best] > q[rows, pi] + tol
        if not change.any():
            u = lu.solve(p_pi @ v)
            dq = (p @ (v + gamma * u)).reshape(r.shape)
            return QSolution(gamma=float(gamma), q=q, dq_dgamma=dq, policy=pi)
        pi = np.where(change, best, pi)
    raise RuntimeError(f"policy iteration did not converge in {max_iter} iterations (gamma={gamma})")
