"""Maximum-likelihood modular inverse RL: each module's reward weight and discount, and the
softmax temperature, from observed choices (Eq. 9 likelihood, ``modules.irl.likelihood``).

Parameters: θ_i = w_i / τ and γ_i per module. The weights are reported normalised to sum
to the number of fitted modules M, w_i = M θ_i / Σ_j θ_j, and the temperature on that
scale, τ = M / Σ_j θ_j (choices fix only w / τ). log L is concave in θ at fixed γ;
in γ it need not be, so the fit is started from each of ``discount_starts`` and the best
optimum kept. L-BFGS-B with the analytic gradient (Q*_γ and ∂Q*/∂γ by policy iteration,
cached per module and discount, warm-started from the nearest cached discount).

Confidence intervals: bootstrap over episodes — resample the episodes with replacement,
refit from the estimate, take the 2.5 / 97.5 % percentiles.
"""
from __future__ import annotations

import bisect
import dataclasses

import numpy as np
import scipy.optimize

from modules.irl.dp import QSolution, solve_q
from modules.irl.likelihood import Steps, log_likelihood


@dataclasses.dataclass(frozen=True, kw_only=True)
class FitConfig:
    """How the likelihood is maximised and the confidence intervals are drawn."""

    discount_min: float = 0.0
    """smallest discount searched"""
    discount_max: float = 0.99
    """largest discount searched"""
    discount_starts: tuple[float, ...] = (0.5, 0.9)
    """the optimiser starts with every module at each of these discounts; the best fit wins"""
    bootstrap: int = 50
    """bootstrap resamples of the episodes for the 95-percent intervals (0 = none)"""
    seed: int = 0
    """seed of the bootstrap resampling"""
    max_iter: int = 500
    """L-BFGS-B iterations per start"""

    def __post_init__(self) -> None:
        if not 0 <= self.discount_min < self.discount_max < 1:
            raise ValueError(f"discount_min={self.discount_min!r}, discount_max={self.discount_max!r}: "
                             "must satisfy 0 <= min < max < 1")
        if not self.discount_starts or not all(
                self.discount_min <= g <= self.discount_max for g in self.discount_starts):
            raise ValueError(f"discount_starts={self.discount_starts!r}: must lie in "
                             f"[{self.discount_min}, {self.discount_max}]")
        if self.bootstrap < 0 or self.max_iter < 1:
            raise ValueError(f"bootstrap={self.bootstrap!r}, max_iter={self.max_iter!r}: must be "
                             ">= 0 and >= 1")


class QCache:
    """Q*_γ of one module, solved once per discount (warm-started from the nearest one)."""

    def __init__(self, model, max_size: int = 4096) -> None:
        self.model, self.max_size = model, max_size
        self._gammas: list[float] = []
        self._solutions: dict[float, QSolution] = {}

    def __call__(self, gamma: float) -> QSolution:
        gamma = float(gamma)
        if gamma in self._solutions:
            return self._solutions[gamma]
        i = bisect.bisect_left(self._gammas, gamma)
        near = [self._gammas[j] for j in (i - 1, i) if 0 <= j < len(self._gammas)]
        start = self._solutions[min(near, key=lambda g: abs(g - gamma))].policy if near else None
        sol = solve_q(self.model, gamma, policy=start)
        if len(self._gammas) < self.max_size:
            bisect.insort(self._gammas, gamma)
            self._solutions[gamma] = sol
        return sol


@dataclasses.dataclass(frozen=True, eq=False)
class FitResult:
    """One maximum-likelihood fit."""

    theta: np.ndarray
    """(M,) θ_i = w_i / τ"""
    gamma: np.ndarray
    """(M,) discounts"""
    log_likelihood: float
    converged: bool
    iterations: int

    @property
    def weights(self) -> np.ndarray:
        """(M,) weights normalised to sum to M (nan when Σθ <= 0)."""
        return normalise(self.theta)[0]

    @property
    def temperature(self) -> float:
        """τ on the scale of the normalised weights, M / Σθ."""
        return normalise(self.theta)[1]


def normalise(theta):
    """(w, τ) of θ (..., M): w = M θ / Σθ, τ = M / Σθ; nan where Σθ <= 0 (no common
    positive scale). τ is a float for a 1-D θ, else an array (...)."""
    theta = np.asarray(theta, float)
    m = theta.shape[-1]
    total = theta.sum(axis=-1, keepdims=True)
    ok = total > 0
    w = np.where(ok, m * theta / np.where(ok, total, 1.0), np.nan)
    tau = np.where(ok, m / np.where(ok, total, 1.0), np.nan)[..., 0]
    return w, (float(tau) if theta.ndim == 1 else tau)


class Objective:
    """−log L / T and its gradient in x = [θ (M), γ (M)], with per-module Q caches."""

    def __init__(self, models, steps: Steps, caches=None) -> None:
        if len(models) != steps.n_modules:
            raise ValueError(f"{len(models)} models for {steps.n_modules} module columns")
        self.models, self.steps = list(models), steps
        self.caches = caches or [QCache(m) for m in self.models]

    def value_and_grad(self, x, weights=None):
        m = len(self.models)
        theta, gamma = x[:m], x[m:]
        sols = [cache(g) for cache, g in zip(self.caches, gamma)]
        ll, g_theta, g_gamma = log_likelihood([s.q for s in sols], theta, self.steps, weights,
                                              [s.dq_dgamma for s in sols])
        n = len(self.steps) if weights is None else float(np.sum(weights))
        return -ll / n, -np.concatenate([g_theta, g_gamma]) / n

    def log_likelihood(self, theta, gamma, weights=None) -> float:
        sols = [cache(g) for cache, g in zip(self.caches, gamma)]
        return log_likelihood([s.q for s in sols], theta, self.steps, weights)[0]


def fit(models, steps: Steps, cfg: FitConfig = FitConfig(), *, weights=None, x0=None,
        objective: Objective | None = None) -> FitResult:
    """Maximum-likelihood θ, γ of the modules (``models``: M ``ModuleModel``s, the columns
    of ``steps.states``). ``x0`` = [θ, γ] replaces the configured starts."""
    obj = objective or Objective(models, steps)
    m = len(obj.models)
    bounds = [(None, None)] * m + [(cfg.discount_min, cfg.discount_max)] * m
    starts = [np.asarray(x0, float)] if x0 is not None else [
        np.concatenate([np.zeros(m), np.full(m, g)]) for g in cfg.discount_starts]
    best = None
    for start in starts:
        res = scipy.optimize.minimize(obj.value_and_grad, start, args=(weights,), jac=True,
                                      method="L-BFGS-B", bounds=bounds,
                                      options={"maxiter": cfg.max_iter, "ftol": 1e-13, "gtol": 1e-9})
        if best is None or res.fun < best.fun:
            best = res
    n = len(steps) if weights is None else float(np.sum(weights))
    return FitResult(theta=best.x[:m].copy(), gamma=best.x[m:].copy(),
                     log_likelihood=float(-best.fun * n), converged=bool(best.success),
                     iterations=int(best.nit))


def bootstrap(models, steps: Steps, estimate: FitResult, cfg: FitConfig = FitConfig(), *,
              objective: Objective | None = None, progress=None) -> tuple[np.ndarray, np.ndarray]:
    """θ (B, M) and γ (B, M) refitted on ``cfg.bootstrap`` resamples of the episodes.

    Each resample draws as many episodes as there are, with replacement (seeded by
    ``cfg.seed``), and weights every step by its episode's multiplicity; each refit starts
    at ``estimate``. ``progress()`` is called after every refit.
    """
    obj = objective or Objective(models, steps)
    ids, inverse = np.unique(steps.episodes, return_inverse=True)
    rng = np.random.default_rng(cfg.seed)
    x0 = np.concatenate([estimate.theta, estimate.gamma])
    thetas, gammas = [], []
    for _ in range(cfg.bootstrap):
        mult = np.bincount(rng.integers(len(ids), size=len(ids)), minlength=len(ids))
        res = fit(models, steps, cfg, weights=mult[inverse].astype(float), x0=x0, objective=obj)
        thetas.append(res.theta)
        gammas.append(res.gamma)
        if progress is not None:
            progress()
    m = steps.n_modules
    return np.reshape(thetas, (-1, m)), np.reshape(gammas, (-1, m))
