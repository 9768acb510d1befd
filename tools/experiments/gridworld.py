"""Grid-world experiment runner (paper Fig. 6): every learner × seed on scenes.gridworld.

Every run (one learner, one seed ``s`` of ``cfg.seeds``) owns its random stream, a
Generator seeded from ``SeedSequence([cfg.seed, s, crc32(learner)])``, and draws each
episode's random numbers in one block at the episode start, in this order: the active
modules (``ActivationProtocol.draw_indices``: foods, then the predator), the cells of the
agent and the k objects (``permutation(25)[:k + 1]``), the uniforms ``(Δ + 1, 1 + k)``
(column 0 the action draws, columns 1.. the respawns), the reward noise ``(Δ,)`` if any.
A run's results therefore do not depend on which other runs share its batch, its thread
or its engine. Two engines compute the same tables (``GridRunConfig.engine``):

* ``numpy``: :class:`GridLearners`, all runs in lock-step, vectorised over runs, built
  from the library parts (``scenes.gridworld.step``, ``modules.arbitration``, the
  ``credit`` rules, ``modules.sarsa``, ``modules.activation``). The reference.
* ``compiled``: ``tools.experiments.gridworld_jit`` (numba), one run at a time, runs in
  parallel threads, tens of times faster per core (``walter bench gridworld``); equal to
  the reference table for table (``tests/tools/test_gridworld_engines.py``).
"""
from __future__ import annotations

import dataclasses
import threading
import zlib
from typing import Callable, Literal

import numpy as np

import credit
from modules.activation import ActivationProtocol, Pool
from modules.arbitration import TemperatureSchedule, sample_actions, softmax_probs
from modules.errors import UserError
from modules.sarsa import sarsa_update
from scenes import gridworld as gw

DEFAULT_LEARNERS = ("beta=0.01", "beta=0.1", "beta=0.2", "beta=0.5", "variance", "oracle", "naive")


@dataclasses.dataclass(frozen=True, kw_only=True)
class GridRunConfig:
    """Options of ``walter gridworld``."""

    episodes: int = 200_000
    """episodes per run (Δ = 50 steps each)"""
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    """seeds, one run per learner and seed (confidence intervals are over seeds)"""
    learners: tuple[str, ...] = DEFAULT_LEARNERS
    """credit rules to compare: beta=<float>, variance, oracle, naive"""
    food_reward: float = 1.0
    """reward of eating a food"""
    predator_reward: float = 0.5
    """reward of every step not caught by the predator"""
    active_foods: tuple[int, ...] = (1, 2, 3)
    """numbers of foods present per episode, one drawn uniformly each episode. The paper
    always has 3, which leaves the food/predator split of G unidentifiable (docs/gridworld.md);
    pass 3 for the paper's exact protocol"""
    reward_noise: float = 0.0
    """s.d. of Gaussian noise added to the reward signal the learners receive"""
    seed: int = 0
    """base seed of the whole experiment"""
    alpha: float = 0.1
    """SARSA learning rate α (Eq. 16)"""
    gamma: float = 0.9
    """discount factor γ (Eq. 17)"""
    q_init: float = 5.0
    """initial Q of every pair (r̂ starts at 0). Optimistic, at least every module's
    discounted value (0.5 / (1 − γ) = 5 for a predator), so that SARSA tries every action;
    with 0 the first actions tried keep looking best and the agent barely eats (docs/gridworld.md)"""
    tau_start: float = 1.0
    """softmax temperature at the first episode (Eq. 9)"""
    tau_end: float = 0.05
    """temperature approached late in learning"""
    tau_decay_episodes: float = 300.0
    """e-folding time of the temperature, in episodes"""
    eval_points: int = 100
    """number of points on the error curves (they cost a pass over all tables)"""
    workers: int = 2
    """threads running the runs of the compiled engine in parallel"""
    engine: Literal["compiled", "numpy"] = "compiled"
    """compiled (numba, fast) or numpy (the lock-step reference: same tables, much slower)"""

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise UserError(f"episodes={self.episodes!r}: must be a positive count")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds) or min(self.seeds) < 0:
            raise UserError(f"seeds={self.seeds!r}: must be distinct integers >= 0")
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
        if self.engine not in ("compiled", "numpy"):
            raise UserError(f"engine={self.engine!r}: must be compiled or numpy")
        self.world  # validates rewards
        self.temperature
        if not 0 < self.alpha <= 1:
            raise UserError(f"alpha={self.alpha!r}: must be in (0, 1]")
        if not 0 <= self.gamma < 1:
            raise UserError(f"gamma={self.gamma!r}: must be in [0, 1)")
        if not np.isfinite(self.q_init):
            raise UserError(f"q_init={self.q_init!r}: must be a finite number")

    @property
    def world(self) -> gw.GridWorldConfig:
        return gw.GridWorldConfig(food_reward=self.food_reward, predator_reward=self.predator_reward,
                                  active_foods=self.active_foods)

    @property
    def temperature(self) -> TemperatureSchedule:
        return TemperatureSchedule(tau_start=self.tau_start, tau_end=self.tau_end,
                                   decay_episodes=self.tau_decay_episodes)

    @property
    def protocol(self) -> ActivationProtocol:
        """1 predator of 5 and ``active_foods`` foods of 15 per episode of Δ steps."""
        return ActivationProtocol(pools=(Pool(modules=gw.FOOD_NAMES, counts=self.active_foods),
                                         Pool(modules=gw.PREDATOR_NAMES, counts=(1,))),
                                  episode_steps=self.world.episode_steps)

    def expected_on_steps(self) -> tuple[float, ...]:
        """v of footnote 4 for each of the 20 modules, from its activation probability
        (a food: mean(active_foods) / 15, i.e. 2/15 by default; a predator: 1/5)."""
        protocol = self.protocol
        return tuple(protocol.expected_on_steps(m) for m in gw.MODULE_NAMES)

    def runs(self) -> list[tuple[str, int]]:
        """Every (learner, seed), learner-major."""
        return [(name, s) for name in self.learners for s in self.seeds]

    def eval_episodes(self) -> np.ndarray:
        """Episode counts (after how many episodes) at which the error curves are sampled."""
        return np.unique(np.linspace(0, self.episodes, self.eval_points + 1)[1:].round().astype(int))


def run_seed(cfg: GridRunConfig, learner: str, seed: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([cfg.seed, seed, zlib.crc32(learner.encode())])


def make_rule(cfg: GridRunConfig, learner: str) -> credit.CreditRule:
    """The credit rule of ``learner``, its forgetting factor from the real activation
    probabilities (footnote 4)."""
    return credit.make_rule(learner, expected_on_steps=cfg.expected_on_steps())


def draw_episode(cfg: GridRunConfig, protocol: ActivationProtocol, g: np.random.Generator):
    """One run's random numbers for one episode (the order in the module docstring).

    Returns ``mods`` (k,) module per slot (foods ascending, padding, the predator last),
    ``active`` (k,) bool (padding slots, filled with unused foods, are off), ``agent``
    cell, ``obj`` (k,) cells, ``u`` (Δ + 1, 1 + k) uniforms, ``noise`` (Δ,).
    """
    steps, k = cfg.world.episode_steps, cfg.world.n_active
    on = protocol.draw_indices(g)
    foods = on[:-1]
    spare = np.setdiff1d(np.arange(gw.N_FOODS), foods)[: k - 1 - len(foods)]
    mods = np.concatenate([foods, spare, on[-1:]])
    active = np.ones(k, bool)
    active[len(foods):-1] = False
    cells = g.permutation(gw.N_CELLS)[: k + 1]
    u = g.random((steps + 1, 1 + k))
    noise = (g.standard_normal(steps) * cfg.reward_noise if cfg.reward_noise > 0
             else np.zeros(steps))
    return mods, active, cells[0], cells[1:], u, noise


class GridLearners:
    """The numpy reference engine: a batch of runs in lock-step, vectorised over runs.

    ``runs`` is a list of (learner name, seed), regrouped by learner. Tables ``q``,
    ``r_hat``, ``visits`` are (B, M, P): B runs, M = 20 modules, P = 625 × 8 pairs.
    """

    def __init__(self, cfg: GridRunConfig, runs: list[tuple[str, int]]) -> None:
        self.cfg = cfg
        self.world = cfg.world
        self.protocol = cfg.protocol
        order = sorted(range(len(runs)), key=lambda i: (cfg.learners.index(runs[i][0]), runs[i][1]))
        self.runs = [runs[i] for i in order]
        B, M = len(self.runs), self.world.n_modules
        self.B, self.M, self.P = B, M, gw.N_STATES * gw.N_ACTIONS
        self.q = np.full((B, M, self.P), float(cfg.q_init))
        self.r_hat = np.zeros((B, M, self.P))
        self.visits = np.zeros((B, M, self.P))
        self.rngs = [np.random.default_rng(run_seed(cfg, name, s)) for name, s in self.runs]
        self.groups = self._make_groups()
        self.episode = 0

    def _make_groups(self) -> list[tuple[slice, credit.CreditRule]]:
        """Contiguous row blocks sharing one rule object; all constant-β runs share one."""
        rules = [make_rule(self.cfg, name) for name, _ in self.runs]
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

    def _draw_episode(self):
        draws = [draw_episode(self.cfg, self.protocol, g) for g in self.rngs]
        mods, active, agent, obj, u, noise = (np.array(x) for x in zip(*draws))
        return mods, obj, agent, u, noise, active

    def _policy(self, mods, obj, agent, active, tau, uniforms):
        states = gw.module_state(agent[:, None], obj)
        base = (mods * self.P + states * gw.N_ACTIONS)                 # (B, k)
        rows = np.arange(self.B)[:, None, None]
        q_rows = self.q.reshape(self.B, -1)[rows, base[:, :, None] + np.arange(gw.N_ACTIONS)]
        q_sum = (q_rows * active[:, :, None]).sum(axis=1)              # Eq. 8
        return sample_actions(softmax_probs(q_sum, tau), uniforms), states

    def run_episode(self) -> np.ndarray:
        """Play one episode in every run, learning as it goes; returns true G per step (B,)."""
        cfg, world = self.cfg, self.world
        tau = cfg.temperature(self.episode)
        mods, obj, agent, u, noise, active = self._draw_episode()
        action, states = self._policy(mods, obj, agent, active, tau, u[:, 0, 0])
        rows = np.broadcast_to(np.arange(self.B)[:, None], active.shape)[active]
        q_flat = self.q.reshape(self.B, -1)
        total = np.zeros(self.B)
        k = world.n_active
        for t in range(world.episode_steps):
            agent, reward = gw.step(world, agent, obj, active, action, t, u[:, t + 1, 1:])
            G_true = reward.sum(axis=1)                                 # Eq. 12
            total += G_true
            next_action, next_states = self._policy(mods, obj, agent, active, tau, u[:, t + 1, 0])
            pairs = states * gw.N_ACTIONS + action[:, None]
            signal = G_true + noise[:, t]
            td_reward = np.empty((self.B, k))
            for sl, rule in self.groups:
                indiv = reward[sl] + noise[sl, t, None] if rule.uses_individual_rewards else None
                td_reward[sl] = rule.update(self.r_hat[sl], mods[sl], pairs[sl], signal[sl], indiv,
                                            active[sl])
            flat = (mods * self.P + pairs)[active]
            next_flat = (mods * self.P + next_states * gw.N_ACTIONS + next_action[:, None])[active]
            sarsa_update(q_flat, (rows, flat), (rows, next_flat), td_reward[active],
                         alpha=cfg.alpha, gamma=cfg.gamma)              # Eqs. 16-17
            self.visits.reshape(self.B, -1)[rows, flat] += 1.0
            action, states = next_action, next_states
        self.episode += 1
        return total / world.episode_steps


# -- evaluation (shared by both engines) ------------------------------------------------
class Truth:
    """True expected rewards and Q* of each module's own MDP, as (M, P) tables."""

    def __init__(self, cfg: GridRunConfig) -> None:
        self.cfg = cfg
        self.food_reward, self.predator_reward = gw.true_rewards(cfg.world)
        self.reward = _per_module(self.food_reward, self.predator_reward)
        self._q_star = None

    @property
    def q_star(self) -> np.ndarray:
        if self._q_star is None:
            self._q_star = _per_module(*gw.optimal_q(self.cfg.world, self.cfg.gamma))
        return self._q_star

    def behaviour_values(self, visits: np.ndarray, recent: np.ndarray, q_pi: np.ndarray) -> None:
        """Q^π (B, M, P) in place (warm-started from its content): the value of each
        module's TRUE reward in its own MDP under the behaviour π the agent follows now,
        π(a | s) ∝ the visits since the previous evaluation (all visits where a state had
        none since, uniform where never visited). Tables (B, M, P)."""
        from tools.experiments.gridworld_jit import policy_values
        seen = recent.reshape(*recent.shape[:2], gw.N_STATES, gw.N_ACTIONS).sum(axis=-1) > 0
        counts = np.where(np.repeat(seen, gw.N_ACTIONS, axis=-1), recent, visits)
        for b in range(q_pi.shape[0]):
            policy_values(counts[b], self.food_reward, self.predator_reward, gw.MOVE, gw.CHASE,
                          self.cfg.gamma, q_pi[b], 1e-4, 10_000)


def _per_module(food: np.ndarray, predator: np.ndarray) -> np.ndarray:
    return np.concatenate([np.tile(food.reshape(1, -1), (gw.N_FOODS, 1)),
                           np.tile(predator.reshape(1, -1), (gw.N_PREDATORS, 1))])


def _rms(visits, x, target) -> np.ndarray:
    norm = np.maximum(visits.sum(axis=(1, 2)), 1.0)
    return np.sqrt((visits * (x - target) ** 2).sum(axis=(1, 2)) / norm)


def errors(truth: Truth, q, r_hat, visits, q_pi) -> dict[str, np.ndarray]:
    """Visit-weighted RMS errors over all visited pairs, (B,) each, of r̂ against the true
    expected rewards (``rms_reward_error``), of Q against Q^π of the behaviour the agent
    follows (``rms_value_error``; see :meth:`Truth.behaviour_values`) and of Q against Q*
    of each module's own MDP (``rms_value_error_optimal``). Tables (B, M, P)."""
    return {"rms_reward_error": _rms(visits, r_hat, truth.reward),
            "rms_value_error": _rms(visits, q, q_pi),
            "rms_value_error_optimal": _rms(visits, q, truth.q_star)}


def mean_estimates(truth: Truth, r_hat, visits) -> dict[str, np.ndarray]:
    """Visit-weighted mean r̂ over visited pairs where the true reward is paid (food: the
    eating moves; predator: pairs with a positive expected reward), per run (B,) — to
    compare against the configured rewards."""
    out = {}
    for name, mods in (("food", slice(0, gw.N_FOODS)), ("predator", slice(gw.N_FOODS, None))):
        paid = (truth.reward[mods] > 0)[None] * visits[:, mods]
        out[name] = (paid * r_hat[:, mods]).sum(axis=(1, 2)) / np.maximum(paid.sum(axis=(1, 2)), 1)
    return out


# -- running ----------------------------------------------------------------------------
class Interrupted(Exception):
    """Raised inside a run when the experiment was asked to stop."""


def _curves(cfg: GridRunConfig, truth: Truth, tables, advance, progress, stop) -> list[dict]:
    """Drive ``advance(n) -> reward per step (n, B)`` to the end, sampling the errors of
    ``tables() -> (q, r_hat, visits)`` at the eval episodes; returns per-run curves."""
    reward, curves, done = [], {}, 0
    q_pi, before = None, None
    for stop_at in cfg.eval_episodes():
        if stop is not None and stop.is_set():
            raise Interrupted
        while done < stop_at:
            n = min(stop_at - done, 1000)
            reward.append(advance(n))
            done += n
            if progress is not None:
                progress(n)
        q, r_hat, visits = tables()
        if q_pi is None:
            q_pi, before = np.zeros_like(q), np.zeros_like(visits)
        truth.behaviour_values(visits, visits - before, q_pi)
        before = visits.copy()
        for key, value in errors(truth, q, r_hat, visits, q_pi).items():
            curves.setdefault(key, []).append(value)
    means = mean_estimates(truth, *tables()[1:])
    reward = np.concatenate(reward)
    curves = {key: np.array(v) for key, v in curves.items()}
    return [{"reward_per_step": reward[:, b], **{key: v[:, b] for key, v in curves.items()},
             "mean_estimate_on_paid": {k: float(v[b]) for k, v in means.items()}}
            for b in range(reward.shape[1])]


def run_batch(cfg: GridRunConfig, runs: list[tuple[str, int]],
              progress: Callable[[int], None] | None = None, stop: threading.Event | None = None,
              truth: Truth | None = None) -> dict:
    """Run ``runs`` to the end in this thread with ``cfg.engine``; returns curves keyed by
    (learner, seed). ``progress(n)`` is called with episodes done (summed over runs in
    the numpy engine's lock-step batch: counted once)."""
    truth = truth or Truth(cfg)
    out = {}
    if cfg.engine == "numpy":
        batch = GridLearners(cfg, runs)
        tables = lambda: (batch.q, batch.r_hat, batch.visits)  # noqa: E731
        advance = lambda n: np.array([batch.run_episode() for _ in range(n)])  # noqa: E731
        for run, curves in zip(batch.runs, _curves(cfg, truth, tables, advance, progress, stop)):
            out[run] = curves
        return out
    from tools.experiments.gridworld_jit import CompiledRun
    for name, s in runs:
        one = CompiledRun(cfg, name, s)
        tables = lambda: (one.q[None], one.r_hat[None], one.visits[None])  # noqa: E731
        advance = lambda n: one.run_episodes(n)[:, None]  # noqa: E731
        out[(name, s)] = _curves(cfg, truth, tables, advance, progress, stop)[0]
    return out


def run_all(cfg: GridRunConfig, progress: Callable[[int], None] | None = None) -> dict:
    """Every (learner, seed) of ``cfg``; returns ``{(learner, seed): curves}``.

    The compiled engine runs the runs on ``cfg.workers`` daemon threads (the kernel
    releases the GIL); the numpy engine runs them as one lock-step batch here.
    ``progress(n)`` gets episodes done, summed over runs. On KeyboardInterrupt the
    interrupt propagates at once: the threads stop at their next block of at most 1000
    episodes, and being daemons they never hold up the exit of the interpreter (a thread
    still compiling the kernel is simply dropped). No process is ever started.
    """
    runs = cfg.runs()
    truth = Truth(cfg)
    truth.q_star  # computed once, before the threads share it
    if cfg.engine == "numpy" or cfg.workers == 1:
        scale = len(runs) if cfg.engine == "numpy" else 1
        return run_batch(cfg, runs, None if progress is None else (lambda n: progress(n * scale)),
                         truth=truth)
    stop, lock = threading.Event(), threading.Lock()
    todo = list(reversed(runs))
    results: dict = {}
    failures: list[BaseException] = []

    def tick(n):
        if progress is not None:
            with lock:
                progress(n)

    def work():
        while not stop.is_set():
            with lock:
                if not todo:
                    return
                run = todo.pop()
            try:
                out = run_batch(cfg, [run], tick, stop, truth)
            except Interrupted:
                return
            except BaseException as exc:   # re-raised in the calling thread
                failures.append(exc)
                stop.set()
                return
            with lock:
                results.update(out)

    threads = [threading.Thread(target=work, name=f"gridworld-{i}", daemon=True)
               for i in range(min(cfg.workers, len(runs)))]
    try:
        for t in threads:
            t.start()
        for t in threads:
            while t.is_alive():            # join in short slices so Ctrl-C reaches this thread
                t.join(timeout=0.2)
    finally:
        stop.set()
    if failures:
        raise failures[0]
    return {run: results[run] for run in runs}
