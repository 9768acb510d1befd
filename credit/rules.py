"""Credit-assignment rules: how modules split one global reward G (Eqs. 12–15, 18).

All rules work on *batched* tables so that many independent runs (learners × seeds)
can step in lock-step: ``r_hat`` is a float array of shape ``(B, M, P)`` — B runs,
M modules, P = n_states × n_actions state-action pairs. One call updates, for every run
b, the ``k`` modules active in it, each at its own current pair:

    modules (B, k) int   index of the module in 0..M-1
    pairs   (B, k) int   flat state-action index s * n_actions + a of that module
    G       (B,)  float  global reward: sum of the active modules' true rewards (Eq. 12)
    individual (B, k) float  the modules' true rewards; only ``oracle`` may read them
    active  (B, k) bool  optional: which of the k slots hold an active module (runs with
                         fewer active modules pad their slots; padded slots are ignored)

``update`` changes ``r_hat`` in place and returns the reward (B, k) each module puts in
its SARSA TD error (Eq. 17): its new estimate r̂_i, or for ``oracle`` its own reward.
A single run is the case B = 1.
"""
from __future__ import annotations

import dataclasses
import warnings

import numpy as np


def _index(table: np.ndarray, modules: np.ndarray, pairs: np.ndarray) -> tuple:
    rows = np.arange(table.shape[0])[:, None]
    return rows, modules, pairs


def _mask(active: np.ndarray | None, like: np.ndarray) -> np.ndarray:
    return np.ones(like.shape) if active is None else active.astype(float)


class CreditRule:
    """Interface: ``reset(shape)`` allocates state, ``update(...)`` applies one step."""

    name: str = "rule"
    uses_individual_rewards: bool = False

    def reset(self, shape: tuple[int, int, int]) -> None:
        """Allocate per-run state for tables of shape ``(B, M, P)``."""

    def update(self, r_hat: np.ndarray, modules: np.ndarray, pairs: np.ndarray,
               G: np.ndarray, individual: np.ndarray | None = None,
               active: np.ndarray | None = None) -> np.ndarray:
        raise NotImplementedError

    def state_dict(self) -> dict[str, np.ndarray]:
        """Arrays that, with ``r_hat``, fully determine future updates (for checkpoints)."""
        return {}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        for key, value in state.items():
            getattr(self, key)[...] = value


@dataclasses.dataclass
class ConstantBeta(CreditRule):
    """Constant-β credit assignment, Eqs. 13–15.

    Every active module i moves its estimate by the same residual:
        δ = G − Σ_{j∈M} r̂_j            (Eq. 14)
        r̂_i ← r̂_i + β δ               (Eq. 13)
            = (1 − β) r̂_i + β (G − Σ_{j≠i} r̂_j)   (Eq. 15)
    using the estimates from before the step for every i. Converges when
    (k − 1) β < 1, k the most modules active at once (see ``converges``).
    """

    beta: float = 0.1
    name: str = dataclasses.field(init=False, default="")

    def __post_init__(self) -> None:
        if not (np.isfinite(self.beta) and self.beta > 0):
            raise ValueError(f"beta={self.beta!r}: must be a number > 0")
        self.name = f"beta={self.beta:g}"
        self.row_beta = self.beta

    @classmethod
    def stacked(cls, betas) -> "ConstantBeta":
        """One rule whose run b uses ``betas[b]``: lets runs of several β share a batch."""
        betas = np.asarray(betas, float)
        rule = cls(beta=float(betas.min()))
        rule.row_beta = betas[:, None]
        rule.name = "beta=" + ",".join(f"{b:g}" for b in betas)
        return rule

    def update(self, r_hat, modules, pairs, G, individual=None, active=None):
        idx = _index(r_hat, modules, pairs)
        on = _mask(active, modules)
        current = r_hat[idx]
        residual = G - (on * current).sum(axis=1)
        new = current + on * self.row_beta * residual[:, None]
        r_hat[idx] = new
        return new


class RecursiveVariance:
    """Scalar recursive least squares with exponential forgetting λ for mean and variance.

    Estimates θ = (E[d], E[d²]) of a signal d with regressor 1: gain
    k_t = P_{t−1} / (λ + P_{t−1}), θ ← θ + k (y − θ), P_t = (1 − k) P_{t−1} / λ.
    The gain tends to 1 − λ, i.e. an exponentially weighted average over ~1/(1 − λ)
    samples. Vectorised over any leading shape.
    """

    def __init__(self, shape: tuple[int, ...], forgetting, p0: float = 1e3) -> None:
        lam = np.asarray(forgetting, float)
        if not np.all((lam > 0) & (lam < 1)):
            raise ValueError(f"forgetting={forgetting!r}: must be in (0, 1)")
        # a scalar, or one λ per trailing index (e.g. per module of a (B, M) estimator)
        self.forgetting = np.broadcast_to(lam, shape)
        self.mean = np.zeros(shape)
        self.mean_sq = np.zeros(shape)
        self.p = np.full(shape, p0)

    def update(self, index, d: np.ndarray) -> None:
        p = self.p[index]
        lam = self.forgetting[index]
        gain = p / (lam + p)
        self.mean[index] += gain * (d - self.mean[index])
        self.mean_sq[index] += gain * (d * d - self.mean_sq[index])
        self.p[index] = (1.0 - gain) * p / lam

    def variance(self, index) -> np.ndarray:
        return np.maximum(self.mean_sq[index] - self.mean[index] ** 2, 0.0)


def forgetting_factor(v):
    """λ = 1 − v^(−2/3) (footnote 4), v = expected steps a module stays switched on.

    ``v`` a number, or a sequence of numbers (one per module) giving a tuple of λ's.
    """
    if isinstance(v, (tuple, list, np.ndarray)):
        return tuple(forgetting_factor(float(x)) for x in v)
    if not v > 1:
        raise ValueError(f"v={v!r}: the expected on-duration must be > 1 step")
    return 1.0 - v ** (-2.0 / 3.0)


@dataclasses.dataclass
class VarianceWeighted(CreditRule):
    """Variance-weighted credit assignment, Eq. 18.

    Module i keeps a local uncertainty σ_i²(s, a) for every pair and tracks, with a
    recursive least-squares estimator with forgetting λ = 1 − v^(−2/3) (footnote 4;
    ``expected_on_steps`` v is one number or one per module, as the modules' activation
    probabilities may differ),
    the variance V_i of d_i = G − Σ_{j≠i} r̂_j — its on-line stand-in for
    Σ_{j≠i} σ_j² (the other modules' uncertainty plus observation noise). Its gain is
        β_i = σ_i² / (σ_i² + V_i)          (Eq. 18)
    and r̂_i ← r̂_i + β_i (G − Σ_j r̂_j); then σ_i² ← (1 − β_i) σ_i² + q, the posterior
    variance of a scalar Kalman update with process noise q.
    """

    expected_on_steps: float | tuple[float, ...] = 62.5
    sigma0_sq: float = 1.0
    process_var: float = 0.0
    min_noise_var: float = 1e-4
    cap_total_gain: bool = True
    name: str = dataclasses.field(init=False, default="variance")

    def __post_init__(self) -> None:
        self.forgetting = forgetting_factor(self.expected_on_steps)
        if not self.sigma0_sq > 0:
            raise ValueError(f"sigma0_sq={self.sigma0_sq!r}: must be > 0")
        if self.process_var < 0:
            raise ValueError(f"process_var={self.process_var!r}: must be >= 0")

    def reset(self, shape):
        self.sigma_sq = np.full(shape, self.sigma0_sq)
        self.rls = RecursiveVariance(shape[:2], self.forgetting)

    def update(self, r_hat, modules, pairs, G, individual=None, active=None):
        idx = _index(r_hat, modules, pairs)
        mod_idx = idx[:2]
        on = _mask(active, modules)
        current = r_hat[idx]
        total = (on * current).sum(axis=1, keepdims=True)
        others = G[:, None] - (total - current)          # d_i = G − Σ_{j≠i} r̂_j
        old = (self.rls.mean[mod_idx], self.rls.mean_sq[mod_idx], self.rls.p[mod_idx])
        self.rls.update(mod_idx, others)
        if active is not None:  # padded slots keep their estimator untouched
            for arr, prev in zip((self.rls.mean, self.rls.mean_sq, self.rls.p), old):
                arr[mod_idx] = np.where(active, arr[mod_idx], prev)
        noise_var = np.maximum(self.rls.variance(mod_idx), self.min_noise_var)
        sigma_sq = self.sigma_sq[idx]
        gain = on * sigma_sq / (sigma_sq + noise_var)   # Eq. 18
        if self.cap_total_gain:
            gain /= np.maximum(gain.sum(axis=1, keepdims=True), 1.0)
        new = current + gain * (G[:, None] - total)
        r_hat[idx] = new
        self.sigma_sq[idx] = (1.0 - gain) * sigma_sq + self.process_var
        return new

    def state_dict(self):
        return {"sigma_sq": self.sigma_sq, "rls_mean": self.rls.mean,
                "rls_mean_sq": self.rls.mean_sq, "rls_p": self.rls.p}

    def load_state_dict(self, state):
        self.sigma_sq[...] = state["sigma_sq"]
        self.rls.mean[...] = state["rls_mean"]
        self.rls.mean_sq[...] = state["rls_mean_sq"]
        self.rls.p[...] = state["rls_p"]


@dataclasses.dataclass
class Oracle(CreditRule):
    """Upper bound: each module is paid its own individual reward (Sprague & Ballard 2003).

    Its TD error uses that reward directly; r̂_i is the sample mean of the individual
    rewards seen at each pair (kept only so reward errors can be compared).
    """

    name: str = dataclasses.field(init=False, default="oracle")
    uses_individual_rewards = True

    def reset(self, shape):
        self.visits = np.zeros(shape)

    def update(self, r_hat, modules, pairs, G, individual=None, active=None):
        if individual is None:
            raise ValueError("oracle credit needs the individual rewards")
        idx = _index(r_hat, modules, pairs)
        on = _mask(active, modules)
        self.visits[idx] += on
        r_hat[idx] += on * (individual - r_hat[idx]) / np.maximum(self.visits[idx], 1.0)
        return individual

    def state_dict(self):
        return {"visits": self.visits}


@dataclasses.dataclass
class Naive(CreditRule):
    """Baseline that treats the other modules as noise: every module takes G as its own.

    r̂_i ← r̂_i + β (G − r̂_i). Biased whenever other modules contribute reward.
    """

    beta: float = 0.1
    name: str = dataclasses.field(init=False, default="naive")

    def update(self, r_hat, modules, pairs, G, individual=None, active=None):
        idx = _index(r_hat, modules, pairs)
        new = r_hat[idx] + _mask(active, modules) * self.beta * (G[:, None] - r_hat[idx])
        r_hat[idx] = new
        return new


def converges(beta: float, max_active: int) -> bool:
    """The convergence condition (k − 1) β < 1 of the constant-β rule."""
    return (max_active - 1) * beta < 1


def check_convergence(rule: CreditRule, max_active: int) -> bool:
    """Warn (don't refuse) when a constant β breaks (k − 1)β < 1; return whether it holds."""
    if isinstance(rule, ConstantBeta) and not converges(rule.beta, max_active):
        warnings.warn(f"{rule.name}: (k - 1) * beta = {(max_active - 1) * rule.beta:g} >= 1 "
                      f"with k = {max_active} active modules; estimates are not guaranteed "
                      "to converge", stacklevel=2)
        return False
    return True
