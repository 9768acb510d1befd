"""Tabular SARSA on a module's reward estimate (Eqs. 16–17)."""
from __future__ import annotations

import dataclasses

import numpy as np


def sarsa_update(q: np.ndarray, index: tuple, next_index: tuple, reward: np.ndarray,
                 *, alpha: float, gamma: float) -> np.ndarray:
    """One SARSA step on ``q`` in place; returns the TD errors.

    Eq. 17: δ_i = r̂_i + γ Q_i(s', a') − Q_i(s, a);  Eq. 16: Q_i(s, a) ← Q_i(s, a) + α δ_i.

    ``index`` and ``next_index`` are tuples of integer arrays addressing ``q`` (numpy
    fancy indexing) at (s, a) and (s', a'), each broadcasting to ``reward``'s shape.
    The addressed (s, a) entries must be distinct within one call.
    """
    td = reward + gamma * q[next_index] - q[index]
    q[index] += alpha * td
    return td


@dataclasses.dataclass(frozen=True, kw_only=True)
class SarsaConfig:
    """Learning parameters of one module."""

    alpha: float = 0.1
    """learning rate α of Eq. 16 (the paper's value)"""
    gamma: float = 0.9
    """discount factor γ of Eq. 17 (the paper does not give it)"""

    def __post_init__(self) -> None:
        if not 0 < self.alpha <= 1:
            raise ValueError(f"alpha={self.alpha!r}: must be in (0, 1]")
        if not 0 <= self.gamma < 1:
            raise ValueError(f"gamma={self.gamma!r}: must be in [0, 1)")

