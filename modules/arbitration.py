"""Action selection shared by all active modules: softmax over summed Q (Eqs. 8–9)."""
from __future__ import annotations

import dataclasses

import numpy as np


def softmax_probs(q_sum: np.ndarray, tau: float) -> np.ndarray:
    """Eq. 9: P(a) = exp(Q(a)/τ) / Σ_a' exp(Q(a')/τ) over the last axis.

    ``q_sum`` (..., n_actions): Σ_i Q_i(s_i, a) over the active modules (Eq. 8).
    Shifted by the maximum for numerical safety; returns the same shape.
    """
    if not tau > 0:
        raise ValueError(f"tau={tau!r}: must be > 0")
    z = (q_sum - q_sum.max(axis=-1, keepdims=True)) / tau
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def sample_actions(probs: np.ndarray, uniforms: np.ndarray) -> np.ndarray:
    """Draw one action per row of ``probs`` (B, A) by inverse CDF with ``uniforms`` (B,)."""
    cdf = np.cumsum(probs, axis=-1)
    actions = (uniforms[..., None] >= cdf).sum(axis=-1)
    return np.minimum(actions, probs.shape[-1] - 1)


def select_action(q_values: list[np.ndarray] | np.ndarray, tau: float,
                  rng: np.random.Generator) -> int:
    """Softmax choice (Eq. 9) from the active modules' Q rows, each (n_actions,)."""
    q_sum = np.sum(np.atleast_2d(np.asarray(q_values, float)), axis=0)
    return int(sample_actions(softmax_probs(q_sum, tau)[None], rng.random(1))[0])


@dataclasses.dataclass(frozen=True, kw_only=True)
class TemperatureSchedule:
    """τ(e) = τ_end + (τ_start − τ_end) · exp(−e / decay_episodes), e = episode index.

    Exploration falls from ``tau_start`` toward ``tau_end`` over a few ``decay_episodes``
    (the paper says only that τ "usually decreases over time").
    """

    tau_start: float = 1.0
    """softmax temperature at episode 0"""
    tau_end: float = 0.05
    """temperature approached late in learning"""
    decay_episodes: float = 200.0
    """e-folding time of the decay, in episodes"""

    def __post_init__(self) -> None:
        if not (0 < self.tau_start < np.inf and 0 < self.tau_end < np.inf):
            raise ValueError(f"tau_start={self.tau_start!r}, tau_end={self.tau_end!r}: must be "
                             "finite and > 0")
        if not 0 < self.decay_episodes < np.inf:
            raise ValueError(f"decay_episodes={self.decay_episodes!r}: must be finite and > 0")

    def __call__(self, episode: int | float) -> float:
        return float(self.tau_end + (self.tau_start - self.tau_end)
                     * np.exp(-episode / self.decay_episodes))
