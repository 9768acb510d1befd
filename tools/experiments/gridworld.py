"""Grid-world experiment runner (paper Fig. 6): many learners × seeds in lock-step.

Every run (one learner, one seed) owns its random stream, seeded from
``SeedSequence([seed, seed_index, crc32(learner)])``, and draws each episode's random
numbers in one block at the episode start. The world and SARSA steps are vectorised over
all runs; results of a run therefore do not depend on which other runs share its batch
or worker process.
"""
from __future__ import annotations

import dataclasses
import zlib
from typing import Callable

import numpy as np

import credit
from modules.arbitration import TemperatureSchedule, sample_actions, softmax_probs
from scenes import gridworld as gw
from modules.errors import UserError

DEFAULT_LEARNERS = ("beta=0.01", "beta=0.1", "beta=0.2", "beta=0.5", "variance", "oracle", "naive")


@dataclasses.dataclass(frozen=True, kw_only=True)
class GridRunConfig:
    """Options of ``walter gridworld``."""

    episodes: int = 10000
    """episodes per run (Δ = 50 steps each)"""
    seeds: int = 5
    """independent seeds per learner (confidence intervals are over seeds)"""
    learners: tuple[str, ...] = DEFAULT_LEARNERS
    """credit rules to compare: beta=<float>, variance, oracle, naive"""
    food_reward: float = 1.0
    """reward of eating a food"""
    predator_reward: float = 0.5
    """reward of every step not caught by the predator"""
    active_foods: tuple[int, ...] = (1, 2, 3)
    """numbers of foods present per episode, one drawn uniformly each episode. The paper
    always has 3, which leaves the food/predator split of G unidentifiable (README);
    pass 3 for the paper's exact protocol"""
    reward_noise: float = 0.0
    """s.d. of Gaussian noise added to the reward signal the learners receive"""
    seed: int = 0
    """base seed of the whole experiment"""
    alpha: float = 0.1
    """SARSA learning rate α (Eq. 16)"""
    gamma: float = 0.9
    """discount factor γ (Eq. 17)"""
    tau_start: float = 1.0
    """softmax temperature at the first episode (Eq. 9)"""
    tau_end: float = 0.05
    """temperature approached late in learning"""
    tau_decay_episodes: float = 300.0
    """e-folding time of the temperature, in episodes"""
    eval_points: int = 100
    """number of points on the error curves (they cost a pass over all tables)"""
    workers: int = 2
    """worker processes (the runs are split between them)"""

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise UserError(f"episodes={self.episodes!r}: must be a positive count")
        if self.seeds < 1:
            raise UserError(f"seeds={self.seeds!r}: must be a positive count")
        if not self.learners:
            raise UserError("learners=(): give at least one learner")
        if len(set(self.learners)) != len(self.learners):
            raise UserError(f"learners={','.join(self.learners)}: names repeat")
        for name in self.learners:
            credit.make_rule(name)
        if not (np.isfinite(self.reward_noise) and self.reward_noise >= 0):
            raise UserError(f"reward_noise={self.reward_noise!r}: must be >= 0")
        if self.eval_points < 2:
            raise UserError(f"eval_points={self.eval_points!r}: must be >= 2")
        if self.workers < 1:
            raise UserError(f"workers={self.workers!r}: must be >= 1")
        self.world  # validates rewards
        self.temperature
        if not 0 < self.alpha <= 1:
            raise UserError(f"alpha={self.alpha!r}: must be in (0, 1]")
        if not 0 <= self.gamma < 1:
            raise UserError(f"gamma={self.gamma!r}: must be in [0, 1)")

    @property
    def world(self) -> gw.GridWorldConfig:
        return gw.GridWorldConfig(food_reward=self.food_reward, predator_reward=self.predator_reward,
                                  active_foods=self.active_foods)

    @property
    def temperature(self) -> TemperatureSchedule:
        return TemperatureSchedule(tau_start=self.tau_start, tau_end=self.tau_end,
                                   decay_episodes=self.tau_decay_episodes)

    def eval_episodes(self) -> np.ndarray:
        """Episode counts (after how many episodes) at which the error curves are sampled."""
        return np.unique(np.linspace(0, self.episodes, self.eval_points + 1)[1:].round().astype(int))


def run_seed(cfg: GridRunConfig, learner: str, seed_index: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([cfg.seed, seed_index, zlib.crc32(learner.encode())])


class GridLearners:
    """A batch of runs: ``runs`` is a list of (learner name, seed index), grouped by learner."""

    def __init__(self, cfg: GridRunConfig, runs: list[tuple[str, int]]) -> None:
        self.cfg = cfg
        self.world = cfg.world
        order = sorted(range(len(runs)), key=lambda i: (cfg.learners.index(runs[i][0]), runs[i][1]))
        self.runs = [runs[i] for i in order]
        B, M = len(self.runs), self.world.n_modules
        self.B, self.M, self.P = B, M, gw.N_STATES * gw.N_ACTIONS
        self.q = np.zeros((B, M, self.P))
        self.r_hat = np.zeros((B, M, self.P))
        self.visits = np.zeros((B, M, self.P))
        self.rngs = [np.random.default_rng(run_seed(cfg, name, s)) for name, s in self.runs]
        self.groups = self._make_groups()
        food_r, pred_r = gw.true_rewards(self.world)
        self.true_r = np.concatenate([np.tile(food_r.reshape(1, -1), (gw.N_FOODS, 1)),
                                      np.tile(pred_r.reshape(1, -1), (gw.N_PREDATORS, 1))])
        self.q_star = None
        self.episode = 0

    def _make_groups(self) -> list[tuple[slice, credit.CreditRule]]:
        """Contiguous row blocks sharing one rule object; all constant-β runs share one."""
        v = self.world.episode_steps / (1 - 1 / 5)  # footnote 4: each food/predator is on in 1/5 of episodes
        rules = [credit.make_rule(name, expected_on_steps=v) for name, _ in self.runs]
        groups, start = [], 0
        for b in range(1, len(rules) + 1):
            same = b < len(rules) and (
                type(rules[b]) is type(rules[start])
                and (isinstance(rules[b], credit.ConstantBeta) or self.runs[b][0] == self.runs[start][0]))
            if same:
                continue
            rule = rules[start]
            if isinstance(rule, credit.ConstantBeta):
                rule = credit.ConstantBeta.stacked([r.beta for r in rules[start:b]])
            rule.reset((b - start, self.M, self.P))
            groups.append((slice(start, b), rule))
            start = b
        return groups

    # -- one episode ------------------------------------------------------------------
    def _draw_episode(self):
        steps, k = self.world.episode_steps, self.world.n_active
        mods = np.empty((self.B, k), int)
        obj = np.empty((self.B, k), int)
        active = np.ones((self.B, k), bool)
        agent = np.empty(self.B, int)
        u = np.empty((self.B, steps + 1, 1 + k))
        noise = np.zeros((self.B, steps))
        for b, g in enumerate(self.rngs):
            n_foods = self.world.active_foods[g.integers(len(self.world.active_foods))]
            mods[b, :-1] = g.permutation(gw.N_FOODS)[: k - 1]   # slots >= n_foods: padding
            active[b, n_foods:-1] = False
            mods[b, -1] = gw.N_FOODS + g.integers(gw.N_PREDATORS)
            cells = g.permutation(gw.N_CELLS)[: k + 1]
            agent[b], obj[b] = cells[0], cells[1:]
            u[b] = g.random((steps + 1, 1 + k))
            if self.cfg.reward_noise > 0:
                noise[b] = g.standard_normal(steps) * self.cfg.reward_noise
        return mods, obj, agent, u, noise, active

    def _policy(self, mods, obj, agent, active, tau, uniforms):
        states = gw.module_state(agent[:, None], obj)
        base = (mods * self.P + states * gw.N_ACTIONS)                 # (B, k)
        rows = np.arange(self.B)[:, None, None]
        q_rows = self.q.reshape(self.B, -1)[rows, base[:, :, None] + np.arange(gw.N_ACTIONS)]
        q_sum = (q_rows * active[:, :, None]).sum(axis=1)
        return sample_actions(softmax_probs(q_sum, tau), uniforms), states

    def run_episode(self) -> np.ndarray:
        """Play one episode in every run, learning as it goes; returns true G per step (B,)."""
        cfg, world = self.cfg, self.world
        tau = cfg.temperature(self.episode)
        mods, obj, agent, u, noise, active = self._draw_episode()
        action, states = self._policy(mods, obj, agent, active, tau, u[:, 0, 0])
        rows = np.arange(self.B)[:, None]
        q_flat = self.q.reshape(self.B, -1)
        total = np.zeros(self.B)
        k = world.n_active
        for t in range(world.episode_steps):
            agent, reward = gw.step(world, agent, obj, active, action, t, u[:, t + 1, 1:])
            G_true = reward.sum(axis=1)
            total += G_true
            next_action, next_states = self._policy(mods, obj, agent, active, tau, u[:, t + 1, 0])
            pairs = states * gw.N_ACTIONS + action[:, None]
            signal = G_true + noise[:, t]
            td_reward = np.empty((self.B, k))
            for sl, rule in self.groups:
                indiv = reward[sl] + noise[sl, t, None] if rule.uses_individual_rewards else None
                td_reward[sl] = rule.update(self.r_hat[sl], mods[sl], pairs[sl], signal[sl], indiv,
                                            active[sl])
            idx = (rows, mods * self.P + pairs)
            nidx = (rows, mods * self.P + next_states * gw.N_ACTIONS + next_action[:, None])
            td = td_reward + cfg.gamma * q_flat[nidx] - q_flat[idx]     # Eq. 17, active slots only
            q_flat[idx] += cfg.alpha * td * active
            self.visits.reshape(self.B, -1)[idx] += active
            action, states = next_action, next_states
        self.episode += 1
        return total / world.episode_steps

    # -- evaluation ---------------------------------------------------------------------
    def errors(self) -> tuple[np.ndarray, np.ndarray]:
        """Visit-weighted RMS error of r̂ against the true expected rewards and of Q
        against Q* of each module's own MDP, over all visited pairs; (B,) each."""
        if self.q_star is None:
            qf, qp = gw.optimal_q(self.world, self.cfg.gamma)
            self.q_star = np.concatenate([np.tile(qf.reshape(1, -1), (gw.N_FOODS, 1)),
                                          np.tile(qp.reshape(1, -1), (gw.N_PREDATORS, 1))])
        n = self.visits
        norm = np.maximum(n.sum(axis=(1, 2)), 1.0)
        r_err = np.sqrt((n * (self.r_hat - self.true_r) ** 2).sum(axis=(1, 2)) / norm)
        q_err = np.sqrt((n * (self.q - self.q_star) ** 2).sum(axis=(1, 2)) / norm)
        return r_err, q_err


    def mean_estimates(self) -> dict[str, np.ndarray]:
        """Visit-weighted mean r̂ over visited pairs where the true reward is paid
        (food: the eating moves; predator: pairs with a positive expected reward),
        per run (B,) — to compare against the configured rewards."""
        out = {}
        for name, mods in (("food", slice(0, gw.N_FOODS)), ("predator", slice(gw.N_FOODS, None))):
            paid = (self.true_r[mods] > 0)[None] * self.visits[:, mods]
            out[name] = (paid * self.r_hat[:, mods]).sum(axis=(1, 2)) / np.maximum(paid.sum(axis=(1, 2)), 1)
        return out


def run_batch(cfg: GridRunConfig, runs: list[tuple[str, int]],
              progress: Callable[[int], None] | None = None) -> dict:
    """Run ``runs`` to the end; returns curves keyed by (learner, seed index)."""
    batch = GridLearners(cfg, runs)
    evals = cfg.eval_episodes()
    reward = np.zeros((cfg.episodes, batch.B))
    r_err = np.zeros((len(evals), batch.B))
    q_err = np.zeros((len(evals), batch.B))
    e_i = 0
    for episode in range(cfg.episodes + 1):
        while e_i < len(evals) and evals[e_i] == episode:
            r_err[e_i], q_err[e_i] = batch.errors()
            e_i += 1
        if episode == cfg.episodes:
            break
        reward[episode] = batch.run_episode()
        if progress is not None:
            progress(1)
    means = batch.mean_estimates()
    return {run: {"reward_per_step": reward[:, b], "rms_reward_error": r_err[:, b],
                  "rms_value_error": q_err[:, b],
                  "mean_estimate_on_paid": {k: float(v[b]) for k, v in means.items()}}
            for b, run in enumerate(batch.runs)}
