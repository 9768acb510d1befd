"""The compiled grid-world engine (numba): one run at a time, step by step, in machine code.

A transcription of the numpy reference (``tools.experiments.gridworld.GridLearners``,
which uses ``scenes.gridworld.step``, ``modules.arbitration``, the ``credit`` rules,
``modules.sarsa`` and ``modules.activation``) for a single run, with every floating-point
operation in the reference's order (numpy sums 4 slots left to right, 8 actions as
((a0+a1)+(a2+a3))+((a4+a5)+(a6+a7)), cumsum left to right), and the run's
``numpy.random.Generator`` drawing the same numbers in the same order inside the kernel
(numba shares the Generator's bit generator state). The one operation that may differ is
``exp`` (numpy's SIMD exp vs libm's, ≤ 1 ulp apart), which only moves a softmax
probability by ~1e-16: an action changes only if a uniform falls that close to a CDF
step. ``tests/tools/test_gridworld_engines.py`` checks the tables are equal.

Why compiled: the reference spends its time in numpy call overhead (~130 small calls per
lock-step step whatever the batch; cProfile in docs/gridworld.md), so all 35 runs of a default
experiment in one batch make well under 100 000 env steps per CPU second, while the
compiled step of one run takes about half a microsecond (``walter bench gridworld``).
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

import credit
from scenes import gridworld as gw

KIND_BETA, KIND_VARIANCE, KIND_ORACLE, KIND_NAIVE = 0, 1, 2, 3
_JIT = dict(nogil=True, cache=True)


@nb.njit(**_JIT)
def _choice(g, n, size, out):
    """``out[:size] = g.choice(n, size, replace=False)`` (numpy's Floyd sampling + shuffle)."""
    taken = np.zeros(n, np.bool_)
    for j in range(n - size, n):
        val = g.integers(0, j + 1)
        if taken[val]:
            val = j
        taken[val] = True
        out[j - n + size] = val
    for i in range(size - 1, 0, -1):
        j = g.integers(0, i + 1)
        out[i], out[j] = out[j], out[i]


@nb.njit(**_JIT)
def _draw_episode(g, counts, k, mods, active, obj, noise, reward_noise):
    """``tools.experiments.gridworld.draw_episode``; returns (agent cell, uniforms)."""
    n_foods = counts[g.integers(0, counts.size)]
    chosen = np.empty(n_foods, np.int64)
    _choice(g, gw.N_FOODS, n_foods, chosen)
    chosen.sort()
    g.integers(0, 1)                                   # the predator pool's count: no draw
    pred = np.empty(1, np.int64)
    _choice(g, gw.N_PREDATORS, 1, pred)
    is_on = np.zeros(gw.N_FOODS, np.bool_)
    for f in chosen:
        is_on[f] = True
    spare = 0                                          # padding: the unused foods, ascending
    for j in range(k - 1):
        active[j] = j < n_foods
        if active[j]:
            mods[j] = chosen[j]
        else:
            while is_on[spare]:
                spare += 1
            mods[j] = spare
            spare += 1
    mods[k - 1] = gw.N_FOODS + pred[0]
    active[k - 1] = True
    cells = g.permutation(gw.N_CELLS)
    obj[:] = cells[1:k + 1]
    u = g.random((noise.size + 1, 1 + k))
    if reward_noise > 0:
        noise[:] = g.standard_normal(noise.size) * reward_noise
    return cells[0], u


@nb.njit(**_JIT)
def _policy(q, mods, active, agent, obj, tau, u, q_sum, e):
    """Eqs. 8-9: softmax over Σ_active Q_i(s_i, ·); inverse-CDF draw with ``u``.
    ``q_sum``, ``e``: (8,) scratch."""
    q_sum[:] = 0.0
    for j in range(mods.size):
        if active[j]:
            base = (agent * gw.N_CELLS + obj[j]) * gw.N_ACTIONS
            for a in range(gw.N_ACTIONS):
                q_sum[a] += q[mods[j], base + a]
    top = q_sum.max()
    for a in range(gw.N_ACTIONS):
        e[a] = math.exp((q_sum[a] - top) / tau)
    total = ((e[0] + e[1]) + (e[2] + e[3])) + ((e[4] + e[5]) + (e[6] + e[7]))
    cdf, action = 0.0, 0
    for a in range(gw.N_ACTIONS):
        cdf += e[a] / total
        action += u >= cdf
    return min(action, gw.N_ACTIONS - 1)


@nb.njit(**_JIT)
def _respawn(slot, u, agent, obj, active):
    """``scenes.gridworld.respawn`` of one object: the rank-th empty cell, rank ~ u."""
    taken = np.int64(1) << agent                    # the 25 cells as bits
    for j in range(obj.size):
        if active[j]:
            taken |= np.int64(1) << obj[j]
    n_free = gw.N_CELLS
    for c in range(gw.N_CELLS):
        n_free -= (taken >> c) & 1
    rank = int(math.floor(u[slot] * n_free))
    for c in range(gw.N_CELLS):
        if not (taken >> c) & 1:
            if rank == 0:
                obj[slot] = c
                return
            rank -= 1


@nb.njit(**_JIT)
def world_step(move, chase, food_reward, predator_reward, agent, obj, active, action, t, u, reward):
    """``scenes.gridworld.step`` for one run: returns the new agent cell, fills ``reward``."""
    agent = move[agent, action]
    k = obj.size
    reward[:] = 0.0
    for j in range(k - 1):
        if active[j] and obj[j] == agent:
            reward[j] = food_reward
            _respawn(j, u, agent, obj, active)
            break
    if t % 2 == 1:
        obj[k - 1] = chase[obj[k - 1], agent]
    if obj[k - 1] == agent:
        _respawn(k - 1, u, agent, obj, active)
    else:
        reward[k - 1] = predator_reward
    return agent


@nb.njit(**_JIT)
def _credit(kind, p, r_hat, sigma_sq, rls, cvisits, mods, pairs, active, G, individual, out,
            cur, gain):
    """One step of the credit rule ``kind`` (Eqs. 13-15, 18, oracle, naive) on the active
    slots; ``out`` gets each slot's reward for its TD error. ``p``: beta, lam[M], sigma0,
    process_var, min_noise_var, cap flag as in ``credit.rules``; ``rls`` (3, M);
    ``cur``, ``gain`` (k,) scratch."""
    k = mods.size
    total = 0.0
    for j in range(k):
        cur[j] = r_hat[mods[j], pairs[j]]
        if active[j]:
            total += cur[j]
    if kind == KIND_BETA or kind == KIND_NAIVE:
        for j in range(k):
            if active[j]:
                delta = G - total if kind == KIND_BETA else G - cur[j]    # Eq. 14 / naive
                out[j] = cur[j] + p[0] * delta                             # Eq. 13
                r_hat[mods[j], pairs[j]] = out[j]
    elif kind == KIND_ORACLE:
        for j in range(k):
            if active[j]:
                m, s = mods[j], pairs[j]
                cvisits[m, s] += 1.0
                r_hat[m, s] = cur[j] + (individual[j] - cur[j]) / max(cvisits[m, s], 1.0)
            out[j] = individual[j]
    else:
        gsum = 0.0
        for j in range(k):
            if active[j]:
                m = mods[j]
                d = G - (total - cur[j])                   # d_i = G − Σ_{j≠i} r̂_j
                lam, prev = p[1 + m], rls[2, m]
                kg = prev / (lam + prev)                   # RLS with forgetting λ
                rls[0, m] += kg * (d - rls[0, m])
                rls[1, m] += kg * (d * d - rls[1, m])
                rls[2, m] = (1.0 - kg) * prev / lam
                var = max(max(rls[1, m] - rls[0, m] * rls[0, m], 0.0), p[-2])
                sig = sigma_sq[m, pairs[j]]
                gain[j] = sig / (sig + var)                # Eq. 18
                gsum += gain[j]
        scale = max(gsum, 1.0) if p[-1] > 0 else 1.0
        for j in range(k):
            if active[j]:
                g_j = gain[j] / scale
                m, s = mods[j], pairs[j]
                sig = sigma_sq[m, s]
                out[j] = cur[j] + g_j * (G - total)
                r_hat[m, s] = out[j]
                sigma_sq[m, s] = (1.0 - g_j) * sig + p[-3]


@nb.njit(**_JIT)
def run_episodes(g, taus, move, chase, counts, k, steps, food_reward, predator_reward,
                 reward_noise, alpha, gamma, kind, p, q, r_hat, visits, sigma_sq, rls, cvisits,
                 reward_out):
    """Play ``taus.size`` episodes of one run (episode e at temperature ``taus[e]``),
    learning as it goes; ``reward_out[e]`` = true G per step. Tables (M, P) in place."""
    mods = np.empty(k, np.int64)
    obj = np.empty(k, np.int64)
    active = np.empty(k, np.bool_)
    noise = np.zeros(steps)
    reward = np.empty(k)
    indiv = np.empty(k)
    td_reward = np.empty(k)
    pairs = np.empty(k, np.int64)
    cur, gain = np.empty(k), np.empty(k)
    q_sum, ex = np.empty(gw.N_ACTIONS), np.empty(gw.N_ACTIONS)
    for e in range(taus.size):
        tau = taus[e]
        agent, u = _draw_episode(g, counts, k, mods, active, obj, noise, reward_noise)
        action = _policy(q, mods, active, agent, obj, tau, u[0, 0], q_sum, ex)
        total = 0.0
        for t in range(steps):
            for j in range(k):
                pairs[j] = (agent * gw.N_CELLS + obj[j]) * gw.N_ACTIONS + action
            agent = world_step(move, chase, food_reward, predator_reward, agent, obj, active,
                               action, t, u[t + 1, 1:], reward)
            G_true = 0.0
            for j in range(k):
                G_true += reward[j]                                    # Eq. 12
            total += G_true
            next_action = _policy(q, mods, active, agent, obj, tau, u[t + 1, 0], q_sum, ex)
            for j in range(k):
                indiv[j] = reward[j] + noise[t]
            _credit(kind, p, r_hat, sigma_sq, rls, cvisits, mods, pairs, active,
                    G_true + noise[t], indiv, td_reward, cur, gain)
            for j in range(k):                                         # Eqs. 16-17
                if active[j]:
                    m = mods[j]
                    nxt = (agent * gw.N_CELLS + obj[j]) * gw.N_ACTIONS + next_action
                    td = td_reward[j] + gamma * q[m, nxt] - q[m, pairs[j]]
                    q[m, pairs[j]] += alpha * td
                    visits[m, pairs[j]] += 1.0
            action = next_action
        reward_out[e] = total / steps


@nb.njit(**_JIT)
def bare_world(move, chase, runs, steps, k, seed):
    """The world dynamics alone for ``runs`` runs of ``steps`` steps, random actions
    (for ``walter bench gridworld``); returns a checksum of the agents' cells."""
    np.random.seed(seed)
    check = 0
    obj = np.empty(k, np.int64)
    active = np.ones(k, np.bool_)
    reward = np.empty(k)
    u = np.empty(k)
    for _ in range(runs):
        cells = np.random.permutation(gw.N_CELLS)
        agent = cells[0]
        obj[:] = cells[1:k + 1]
        for t in range(steps):
            for j in range(k):
                u[j] = np.random.random()
            agent = world_step(move, chase, 1.0, 0.5, agent, obj, active,
                               np.random.randint(0, gw.N_ACTIONS), t, u, reward)
            check += agent
    return check


@nb.njit(**_JIT)
def policy_values(visits, food_r, pred_r, move, chase, gamma, q, tol, max_iter):
    """Q^π (M, P) in place, for each module's own MDP on the true rewards ``food_r`` /
    ``pred_r`` (625, 8), π(a | s) ∝ ``visits`` (uniform where a state was never visited);
    modules >= 15 are predators. ``scenes.gridworld.policy_q`` (dense, slow) is the
    reference: Jacobi iteration of Eq. 1's Bellman form from the ``q`` given, until the
    largest change is below ``tol``. Returns the iterations of the slowest module."""
    n_states = gw.N_STATES
    pi = np.empty((n_states, gw.N_ACTIONS))
    v = np.empty(n_states)
    rm = np.empty(gw.N_CELLS)
    worst = 0
    for m in range(q.shape[0]):
        predator = m >= gw.N_FOODS
        for s in range(n_states):
            row = visits[m, s * gw.N_ACTIONS:(s + 1) * gw.N_ACTIONS]
            n = row.sum()
            for a in range(gw.N_ACTIONS):
                pi[s, a] = row[a] / n if n > 0 else 1.0 / gw.N_ACTIONS
        for it in range(max_iter):
            for s in range(n_states):
                acc = 0.0
                for a in range(gw.N_ACTIONS):
                    acc += pi[s, a] * q[m, s * gw.N_ACTIONS + a]
                v[s] = acc
            for c in range(gw.N_CELLS):          # object reappears on one of the 24 other cells
                acc = 0.0
                for o in range(gw.N_CELLS):
                    if o != c:
                        acc += v[c * gw.N_CELLS + o]
                rm[c] = acc / (gw.N_CELLS - 1)
            change = 0.0
            for s in range(n_states):
                agent, obj = s // gw.N_CELLS, s % gw.N_CELLS
                for a in range(gw.N_ACTIONS):
                    nxt = move[agent, a]
                    stay = rm[nxt] if obj == nxt else v[nxt * gw.N_CELLS + obj]
                    if predator:                 # moves toward the agent with probability 1/2
                        pm = chase[obj, nxt]
                        moved = rm[nxt] if pm == nxt else v[nxt * gw.N_CELLS + pm]
                        new = pred_r[s, a] + gamma * (0.5 * moved + 0.5 * stay)
                    else:
                        new = food_r[s, a] + gamma * stay
                    i = s * gw.N_ACTIONS + a
                    change = max(change, abs(new - q[m, i]))
                    q[m, i] = new
            if change < tol:
                break
        worst = max(worst, it + 1)
    return worst


class CompiledRun:
    """One run (learner, seed) on the compiled engine; tables ``q``, ``r_hat``,
    ``visits`` (M, P) and the credit rule's state, as in the reference."""

    def __init__(self, cfg, learner: str, seed: int) -> None:
        from tools.experiments.gridworld import make_rule, run_seed
        self.cfg, self.world = cfg, cfg.world
        M, P = self.world.n_modules, gw.N_STATES * gw.N_ACTIONS
        self.g = np.random.default_rng(run_seed(cfg, learner, seed))
        self.q = np.full((M, P), float(cfg.q_init))
        self.r_hat, self.visits = np.zeros((M, P)), np.zeros((M, P))
        rule = make_rule(cfg, learner)
        lam = np.ones(M)
        self.sigma_sq = np.zeros((1, 1))
        self.cvisits = np.zeros((1, 1))
        self.rls = np.zeros((3, M))
        if isinstance(rule, credit.ConstantBeta):
            self.kind, beta = KIND_BETA, rule.beta
        elif isinstance(rule, credit.Naive):
            self.kind, beta = KIND_NAIVE, rule.beta
        elif isinstance(rule, credit.Oracle):
            self.kind, beta = KIND_ORACLE, 0.0
            self.cvisits = np.zeros((M, P))
        elif isinstance(rule, credit.VarianceWeighted):
            self.kind, beta = KIND_VARIANCE, 0.0
            rule.reset((1, M, P))
            lam = np.broadcast_to(np.asarray(rule.forgetting, float), (M,)).copy()
            self.sigma_sq = rule.sigma_sq[0].copy()
            self.rls = np.stack([rule.rls.mean[0], rule.rls.mean_sq[0], rule.rls.p[0]])
        else:
            raise TypeError(f"no compiled form of credit rule {type(rule).__name__}")
        extra = ((rule.process_var, rule.min_noise_var, float(rule.cap_total_gain))
                 if self.kind == KIND_VARIANCE else (0.0, 0.0, 0.0))
        self.params = np.array([beta, *lam, *extra])
        self.episode = 0

    def run_episodes(self, n: int) -> np.ndarray:
        """Play ``n`` episodes; returns the true reward per step of each (n,)."""
        cfg, world = self.cfg, self.world
        taus = np.array([cfg.temperature(e) for e in range(self.episode, self.episode + n)])
        out = np.empty(n)
        run_episodes(self.g, taus, gw.MOVE, gw.CHASE, np.asarray(world.active_foods, np.int64),
                     world.n_active, world.episode_steps, float(world.food_reward),
                     float(world.predator_reward), float(cfg.reward_noise), float(cfg.alpha),
                     float(cfg.gamma), self.kind, self.params, self.q, self.r_hat, self.visits,
                     self.sigma_sq, self.rls, self.cvisits, out)
        self.episode += n
        return out
