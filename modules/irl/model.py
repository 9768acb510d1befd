"""Each module's own MDP over its 21 × 21 states and 5 actions, from sampled transitions.

A module's model is what the world looks like to that module alone (Rothkopf & Ballard
2013's modular decomposition): P_i(s' | s, a) over its own discretised state and the
expected unit reward r_i(s, a) of its task. This module only counts: it turns sampled
transitions — states, actions, next states and each module's unit rewards — into each
module's ``ModuleModel`` (``TransitionCounts``). Where the transitions come from (poses
scattered over the scene's sidewalks, every action taken from each, in the MuJoCo-free
walkway world) is the client's business: ``tools.experiments.irl_world``. A state never
sampled gets a self-loop with reward 0 under every action (its Q is then 0: the module
is indifferent there).
"""
from __future__ import annotations

import dataclasses
import functools

import numpy as np

from modules.constants import MODULES, N_ACTIONS, N_STATES


@dataclasses.dataclass(frozen=True, eq=False)
class ModuleModel:
    """One module's MDP: ``transitions`` (S, A, S) rows summing to 1, ``reward`` (S, A)."""

    transitions: np.ndarray
    """(S, A, S) float64 P(s' | s, a)"""
    reward: np.ndarray
    """(S, A) float64 expected unit reward of taking a in s"""
    counts: np.ndarray
    """(S, A) int64 samples behind each row (0: a self-loop with reward 0)"""

    def __post_init__(self) -> None:
        s, a, s2 = self.transitions.shape
        if s != s2 or self.reward.shape != (s, a) or self.counts.shape != (s, a):
            raise ValueError(f"transitions {self.transitions.shape}, reward {self.reward.shape}, "
                             f"counts {self.counts.shape}: must be (S, A, S), (S, A), (S, A)")
        if not np.allclose(self.transitions.sum(-1), 1.0):
            raise ValueError("transitions: every row P(. | s, a) must sum to 1")

    @functools.cached_property
    def transitions_csr(self):
        """``transitions`` as a (S·A, S) ``scipy.sparse`` CSR matrix, row s·A + a."""
        import scipy.sparse  # noqa: PLC0415

        return scipy.sparse.csr_matrix(self.transitions.reshape(-1, self.n_states))

    @property
    def n_states(self) -> int:
        return self.transitions.shape[0]

    @property
    def n_actions(self) -> int:
        return self.transitions.shape[1]

    @classmethod
    def from_counts(cls, counts_sas: np.ndarray, reward_sum: np.ndarray) -> "ModuleModel":
        """Normalise transition counts (S, A, S) and reward sums (S, A); unseen rows self-loop."""
        n = counts_sas.sum(-1)
        p = counts_sas / np.maximum(n, 1)[..., None]
        empty = n == 0
        s_idx, a_idx = np.nonzero(empty)
        p[s_idx, a_idx, s_idx] = 1.0
        r = np.where(empty, 0.0, reward_sum / np.maximum(n, 1))
        return cls(transitions=p, reward=r, counts=n.astype(np.int64))


class TransitionCounts:
    """Running counts of sampled transitions per module, turned into ``ModuleModel`` s.

    ``add(module, states, actions, next_states, rewards)`` takes N transitions of one
    module: int arrays of states 0..S-1, actions 0..A-1, next states, and their float unit
    rewards (any matching shapes, flattened). ``models()``: module -> ``ModuleModel``
    (P(s' | s, a) = count(s, a, s') / count(s, a), r(s, a) = mean reward of (s, a)).
    """

    def __init__(self, modules=MODULES, n_states: int = N_STATES, n_actions: int = N_ACTIONS):
        self.n_states, self.n_actions = n_states, n_actions
        self.counts = {m: np.zeros(n_states * n_actions * n_states, np.int64) for m in modules}
        self.reward_sum = {m: np.zeros(n_states * n_actions) for m in modules}

    def add(self, module: str, states, actions, next_states, rewards) -> None:
        s, a, s1 = (np.asarray(x, np.int64).ravel() for x in (states, actions, next_states))
        r = np.asarray(rewards, float).ravel()
        if not s.size == a.size == s1.size == r.size:
            raise ValueError(f"states, actions, next_states, rewards of sizes {s.size}, "
                             f"{a.size}, {s1.size}, {r.size}: must be equal")
        for name, x, n in (("states", s, self.n_states), ("actions", a, self.n_actions),
                           ("next_states", s1, self.n_states)):
            if x.size and (x.min() < 0 or x.max() >= n):
                raise ValueError(f"{name}: values in {x.min()}..{x.max()}, must be in 0..{n - 1}")
        sa = s * self.n_actions + a
        self.counts[module] += np.bincount(sa * self.n_states + s1,
                                           minlength=self.counts[module].size)
        self.reward_sum[module] += np.bincount(sa, weights=r, minlength=self.reward_sum[module].size)

    def models(self) -> dict[str, ModuleModel]:
        s, a = self.n_states, self.n_actions
        return {m: ModuleModel.from_counts(self.counts[m].reshape(s, a, s),
                                           self.reward_sum[m].reshape(s, a)) for m in self.counts}
