"""Each module's own MDP over its 21 × 21 states and 5 actions, estimated from the kinematics.

A module's model is what the world looks like to that module alone (Rothkopf & Ballard
2013's modular decomposition): P_i(s' | s, a) over its own discretised state and the
expected unit reward r_i(s, a) of its task. Both are estimated by simulation
(``modules.irl.kinematics``: the pure layout and the root motion of the real scenes):
``layouts`` sidewalks are drawn from the scene's ``LayoutConfig``, ``poses_per_layout``
avatar poses are scattered over each (along the walkway uniformly, lateral offset
uniform in ±``offset_range_m``, heading uniform over the circle relative to the
walkway), every one of the 5 actions is taken once from every pose (with its own heading
noise), and the transitions of all three modules' states and their unit rewards are
counted. All litter is present at a sampled pose; picked-up litter is removed for the next
state. A state never sampled gets a self-loop with reward 0 under every action (its Q is
then 0: the module is indifferent there).
"""
from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from modules.constants import ACTIONS_DEG, MODULES, N_ACTIONS, N_STATES
from modules.irl import kinematics as kin


@dataclasses.dataclass(frozen=True, kw_only=True)
class ModelConfig:
    """How the module models are estimated."""

    layouts: int = 100
    """sidewalk layouts drawn from the scene"""
    poses_per_layout: int = 1000
    """avatar poses scattered over each layout (each takes all 5 actions)"""
    offset_range_m: float = 5.0
    """poses lie within this lateral distance of the centre line, metres"""
    object_field_deg: float = 180.0
    """the nearest litter / obstacle is sought within this angle of the heading (the task's
    ``object_field_deg``; 180 = anywhere)"""
    seed: int = 0
    """seed of the layouts, poses and heading noise"""

    def __post_init__(self) -> None:
        for name in ("layouts", "poses_per_layout"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name}={getattr(self, name)!r}: must be an integer >= 1")
        if not (math.isfinite(self.offset_range_m) and self.offset_range_m > 0):
            raise ValueError(f"offset_range_m={self.offset_range_m!r}: must be a number > 0")
        if not 0 < self.object_field_deg <= 180:
            raise ValueError(f"object_field_deg={self.object_field_deg!r}: must be in (0, 180]")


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


def _poses(layouts, cfg: ModelConfig, rng: np.random.Generator, length_m: float):
    """(B, K, 2) positions and (B, K) headings scattered over the layouts."""
    from scenes.layout import point_at  # noqa: PLC0415  (pure)

    k = cfg.poses_per_layout
    xy, heading = [], []
    for lay in layouts:
        along = rng.uniform(0.0, length_m, k)
        offset = rng.uniform(-cfg.offset_range_m, cfg.offset_range_m, k)
        p, tangent = point_at(lay.centerline, along, offset)
        xy.append(p)
        heading.append(tangent + rng.uniform(-math.pi, math.pi, k))
    return np.stack(xy), np.stack(heading)


def estimate_models(layout_config, cfg: ModelConfig = ModelConfig(),
                    motion: kin.Motion = kin.Motion(), *, chunk_layouts: int = 5,
                    progress=None) -> dict[str, ModuleModel]:
    """module -> its ``ModuleModel``, estimated as the module docstring says.

    ``layout_config``: a ``scenes.layout.LayoutConfig`` (the scene's). Same config → the
    same models. ``progress(n)`` is called with the number of layouts done.
    """
    from scenes.layout import generate_layout  # noqa: PLC0415  (pure)

    rng = np.random.default_rng(cfg.seed)
    field = math.radians(cfg.object_field_deg)
    counts = {m: np.zeros(N_STATES * N_ACTIONS * N_STATES, np.int64) for m in MODULES}
    reward = {m: np.zeros(N_STATES * N_ACTIONS) for m in MODULES}
    actions = np.asarray(ACTIONS_DEG)
    sigma = math.sqrt(motion.heading_noise_var_deg2)
    for start in range(0, cfg.layouts, chunk_layouts):
        layouts = [generate_layout(layout_config, rng)
                   for _ in range(min(chunk_layouts, cfg.layouts - start))]
        worlds = kin.Worlds.from_layouts(layouts)
        xy, heading = _poses(layouts, cfg, rng, layout_config.length_m)
        present = np.broadcast_to(worlds.litter_valid[:, None, :], xy.shape[:2] + worlds.litter_valid.shape[1:])
        s0 = kin.states(kin.ground_truth(worlds, xy, heading, present, field))
        noise = rng.normal(0.0, sigma, (N_ACTIONS,) + heading.shape)
        for a in range(N_ACTIONS):
            out = kin.step(worlds, xy, heading, present, np.full(heading.shape, actions[a]),
                           noise[a], motion)
            s1 = kin.states(kin.ground_truth(worlds, out.xy, out.heading, out.litter_present, field))
            for m in MODULES:
                sa = s0[m].ravel() * N_ACTIONS + a
                counts[m] += np.bincount(sa * N_STATES + s1[m].ravel(), minlength=counts[m].size)
                reward[m] += np.bincount(sa, weights=out.rewards[m].ravel(), minlength=reward[m].size)
        if progress is not None:
            progress(len(layouts))
    return {m: ModuleModel.from_counts(counts[m].reshape(N_STATES, N_ACTIONS, N_STATES),
                                       reward[m].reshape(N_STATES, N_ACTIONS)) for m in MODULES}
