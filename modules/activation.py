"""The module activation protocol: which modules are on during an episode of Δ steps."""
from __future__ import annotations

import dataclasses

import numpy as np

MAX_ACTIVE = 4
"""At most four modules active at once (Luck & Vogel 1997, as in the paper)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Pool:
    """A group of modules of which ``counts`` (one drawn uniformly) are switched on."""

    modules: tuple[str, ...]
    counts: tuple[int, ...]

    def __post_init__(self) -> None:
        if not self.modules:
            raise ValueError("modules=(): a pool needs at least one module")
        bad = [c for c in self.counts if not 0 <= c <= len(self.modules)]
        if not self.counts or bad:
            raise ValueError(f"counts={self.counts!r}: each must be in 0..{len(self.modules)}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ActivationProtocol:
    """Episodes of Δ = ``episode_steps`` steps; at each start every pool switches on a
    uniformly drawn number of its modules, the subset drawn uniformly.

    Grid world: pools (15 foods, counts (1, 2, 3); the paper: (3,)) and (5 predators,
    counts (1,)), Δ = 50.
    Walkway: one pool (litter, obstacle, walkway) with counts (2, 3), Δ = 325.
    """

    pools: tuple[Pool, ...]
    episode_steps: int

    def __post_init__(self) -> None:
        if self.episode_steps < 1:
            raise ValueError(f"episode_steps={self.episode_steps!r}: must be >= 1")
        most = sum(max(p.counts) for p in self.pools)
        if most > MAX_ACTIVE:
            raise ValueError(f"pools switch on up to {most} modules; at most {MAX_ACTIVE} allowed")
        names = [m for p in self.pools for m in p.modules]
        if len(set(names)) != len(names):
            raise ValueError(f"module names repeat across pools: {names}")

    @property
    def modules(self) -> tuple[str, ...]:
        return tuple(m for p in self.pools for m in p.modules)

    @property
    def max_active(self) -> int:
        return sum(max(p.counts) for p in self.pools)

    def draw_indices(self, rng: np.random.Generator) -> np.ndarray:
        """Indices into ``modules`` (ascending, int) of one episode's active modules.

        Per pool, in order: ``count = counts[rng.integers(len(counts))]`` (a pool with one
        count draws no random number), then ``rng.choice(len(pool), count, replace=False)``.
        The grid world's compiled engine replays exactly these draws.
        """
        active: list[int] = []
        offset = 0
        for pool in self.pools:
            count = pool.counts[rng.integers(len(pool.counts))]
            chosen = rng.choice(len(pool.modules), size=count, replace=False)
            active += [offset + int(i) for i in sorted(chosen)]
            offset += len(pool.modules)
        return np.array(active, dtype=np.int64)

    def draw(self, rng: np.random.Generator) -> tuple[str, ...]:
        """The active modules of one episode, in the order of ``modules``."""
        names = self.modules
        return tuple(names[i] for i in self.draw_indices(rng))

    def activation_probability(self, module: str) -> float:
        """P(module is on in an episode) under the uniform draws."""
        for pool in self.pools:
            if module in pool.modules:
                return float(np.mean(pool.counts)) / len(pool.modules)
        raise ValueError(f"unknown module {module!r}; known: {self.modules}")

    def expected_on_steps(self, module: str) -> float:
        """v of footnote 4: expected consecutive steps a module stays on once switched on.

        Consecutive active episodes form a geometric run with continuation probability p,
        so v = Δ / (1 − p). Used for the forgetting factor λ = 1 − v^(−2/3).
        """
        p = self.activation_probability(module)
        return self.episode_steps / (1.0 - p) if p < 1 else float("inf")
