"""The Singh & Cohn (1998) predator/food grid world as modified in the paper (Fig. 5).

Pure numpy. A 5×5 grid; the agent moves in the 8 compass directions and stays put when
a move would leave the grid. 15 food sources and 5 predators exist; at each episode
start 3 foods and 1 predator are drawn uniformly (the activation protocol) and placed
on distinct random cells with the agent. Choices the paper leaves open, made here:

* Order within a step: the agent moves; a food on its new cell is eaten (its module is
  paid ``food_reward``) and reappears on a uniformly drawn empty cell (no agent, food
  or predator); then, on every other step (steps 1, 3, 5, … of the episode), the
  predator moves one king-move toward the agent (each coordinate by sign(Δ)).
* Caught: the predator shares the agent's cell after both moves. That step pays the
  predator module 0 instead of ``predator_reward`` and the predator reappears on a
  uniformly drawn empty cell; the episode goes on.
* Module state: (agent cell, own object's cell) → 25 × 25 = 625 states, 8 actions.
* Each module's *own MDP* (for the true expected rewards and Q* by value iteration):
  the module sees no phase, so the predator moves with probability 1/2 per step; an
  eaten food / a catching predator reappears uniformly on one of the 24 cells other
  than the agent's.
"""
from __future__ import annotations

import dataclasses
import functools

import numpy as np

SIZE = 5
N_CELLS = SIZE * SIZE
N_STATES = N_CELLS * N_CELLS
N_FOODS, N_PREDATORS = 15, 5
N_ACTIONS = 8
FOOD_NAMES = tuple(f"food{i}" for i in range(N_FOODS))
PREDATOR_NAMES = tuple(f"predator{i}" for i in range(N_PREDATORS))
MODULE_NAMES = FOOD_NAMES + PREDATOR_NAMES
"""The 20 modules, one per object; module index i is position i here."""
ACTIONS_DRDC = np.array([(-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1)])
"""The 8 compass moves as (row, column) steps: N, NE, E, SE, S, SW, W, NW."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class GridWorldConfig:
    """The grid-world task (paper section "Module selection in the face of multiple
    reward sources")."""

    food_reward: float = 1.0
    """reward a food module is paid when its food is eaten"""
    predator_reward: float = 0.5
    """reward the predator module is paid every step the agent is not caught"""
    episode_steps: int = 50
    """Δ: steps per episode, i.e. per draw of the active modules"""
    active_foods: tuple[int, ...] = (3,)
    """numbers of foods present per episode, one drawn uniformly each episode (the
    paper: always 3); the foods themselves are drawn uniformly from the 15"""

    def __post_init__(self) -> None:
        for name in ("food_reward", "predator_reward"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise ValueError(f"{name}={value!r}: must be a finite number")
        if self.episode_steps < 2:
            raise ValueError(f"episode_steps={self.episode_steps!r}: must be >= 2")
        if not self.active_foods or any(not 1 <= n <= 3 for n in self.active_foods):
            raise ValueError(f"active_foods={self.active_foods!r}: each must be 1..3 "
                             "(at most 4 modules active with the predator)")

    @property
    def n_modules(self) -> int:
        return N_FOODS + N_PREDATORS

    @property
    def n_active(self) -> int:
        """Most modules active at once (k of the convergence condition)."""
        return max(self.active_foods) + 1


def _cell(r, c):
    return r * SIZE + c


def move_table() -> np.ndarray:
    """(25, 8) int: the agent's next cell for each cell and action (clipped at edges)."""
    r, c = np.divmod(np.arange(N_CELLS), SIZE)
    nr = r[:, None] + ACTIONS_DRDC[None, :, 0]
    nc = c[:, None] + ACTIONS_DRDC[None, :, 1]
    inside = (nr >= 0) & (nr < SIZE) & (nc >= 0) & (nc < SIZE)
    return np.where(inside, _cell(nr.clip(0, SIZE - 1), nc.clip(0, SIZE - 1)),
                    np.arange(N_CELLS)[:, None])


def chase_table() -> np.ndarray:
    """(25, 25) int: the predator's next cell for (predator cell, agent cell)."""
    pr, pc = np.divmod(np.arange(N_CELLS), SIZE)
    ar, ac = np.divmod(np.arange(N_CELLS), SIZE)
    nr = pr[:, None] + np.sign(ar[None, :] - pr[:, None])
    nc = pc[:, None] + np.sign(ac[None, :] - pc[:, None])
    return _cell(nr, nc)


MOVE = move_table()
CHASE = chase_table()


def module_state(agent: np.ndarray, obj: np.ndarray) -> np.ndarray:
    """State index agent * 25 + object cell (the module's 625 states)."""
    return agent * N_CELLS + obj


def respawn(need: np.ndarray, u: np.ndarray, agent: np.ndarray, obj: np.ndarray,
            active: np.ndarray) -> None:
    """Move, in each run b with ``need[b] >= 0``, the object in slot ``need[b]`` to a
    uniformly drawn empty cell (no agent, no active object), chosen by ``u[b, slot]``.

    ``obj`` (B, k) and ``active`` (B, k): object cells and which slots are in play;
    ``obj`` is changed in place. The object to move sits on the agent's cell (it was
    eaten, or it caught the agent), so at most one slot per run needs it.
    """
    rows = np.flatnonzero(need >= 0)
    slot = need[rows]
    here = agent[rows, None]
    cells = np.concatenate([here, np.where(active[rows], obj[rows], here)], axis=1)
    free = np.ones((rows.size, N_CELLS), bool)
    free[np.arange(rows.size)[:, None], cells] = False
    rank = np.floor(u[rows, slot] * free.sum(axis=1)).astype(int)
    obj[rows, slot] = np.argmax(np.cumsum(free, axis=1) > rank[:, None], axis=1)


def step(cfg: GridWorldConfig, agent: np.ndarray, obj: np.ndarray, active: np.ndarray,
         action: np.ndarray, t: int, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Advance B worlds by one step ``t`` (0-based within the episode).

    Slots 0..k−2 of ``obj`` (B, k) hold foods, slot k−1 the predator; ``active`` (B, k)
    marks slots in play; ``u`` (B, k) uniforms for respawns. ``obj`` changes in place.
    Returns the agent's new cells (B,) and the individual rewards (B, k) (0 for padding).
    """
    agent = MOVE[agent, action]
    k = obj.shape[1]
    reward = np.zeros(obj.shape)
    eaten = (obj[:, :-1] == agent[:, None]) & active[:, :-1]
    if eaten.any():
        reward[:, :-1] = eaten * cfg.food_reward
        respawn(np.where(eaten.any(axis=1), eaten.argmax(axis=1), -1), u, agent, obj, active)
    if t % 2 == 1:                      # the predator moves every other step
        obj[:, -1] = CHASE[obj[:, -1], agent]
    caught = obj[:, -1] == agent
    reward[:, -1] = np.where(caught, 0.0, cfg.predator_reward)
    if caught.any():
        respawn(np.where(caught, k - 1, -1), u, agent, obj, active)
    return agent, reward


def true_rewards(cfg: GridWorldConfig) -> tuple[np.ndarray, np.ndarray]:
    """Expected individual rewards (625, 8) of a food module and of a predator module."""
    agent, obj = np.divmod(np.arange(N_STATES), N_CELLS)
    nxt = MOVE[agent]                                   # (625, 8)
    food = np.where(nxt == obj[:, None], cfg.food_reward, 0.0)
    caught_if_moves = CHASE[obj[:, None], nxt] == nxt
    caught_if_stays = obj[:, None] == nxt
    p_caught = 0.5 * caught_if_moves + 0.5 * caught_if_stays
    predator = cfg.predator_reward * (1.0 - p_caught)
    return food, predator


@functools.lru_cache(maxsize=2)
def _transitions(cfg: GridWorldConfig) -> tuple[list, list]:
    """Each module MDP as a list over actions of (P (625, 625) sparse, R (625,))."""
    from scipy import sparse   # here, so that importing the world (and walter --help) stays light
    agent, obj = np.divmod(np.arange(N_STATES), N_CELLS)
    food_r, pred_r = true_rewards(cfg)
    food, pred = [], []
    for a in range(N_ACTIONS):
        nxt = MOVE[agent, a]
        p_food = np.zeros((N_STATES, N_STATES))
        eaten = nxt == obj
        p_food[~eaten, module_state(nxt, obj)[~eaten]] = 1.0
        for i in np.flatnonzero(eaten):
            others = np.delete(np.arange(N_CELLS), nxt[i])
            p_food[i, module_state(nxt[i], others)] = 1.0 / len(others)
        food.append((sparse.csr_array(p_food), food_r[:, a]))
        p_pred = np.zeros((N_STATES, N_STATES))
        for moves, pos in ((0.5, CHASE[obj, nxt]), (0.5, obj)):
            ok = pos != nxt
            np.add.at(p_pred, (np.flatnonzero(ok), module_state(nxt, pos)[ok]), moves)
            for i in np.flatnonzero(~ok):
                others = np.delete(np.arange(N_CELLS), nxt[i])
                p_pred[i, module_state(nxt[i], others)] += moves / len(others)
        pred.append((sparse.csr_array(p_pred), pred_r[:, a]))
    return food, pred


def optimal_q(cfg: GridWorldConfig, gamma: float, tol: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """Q* (625, 8) of a food module's and a predator module's own MDP, by value iteration
    of the Bellman optimality equation (Eq. 2) on the true rewards."""
    result = []
    for mdp in _transitions(cfg):
        q = np.zeros((N_STATES, N_ACTIONS))
        for _ in range(10_000):
            v = q.max(axis=1)
            new = np.stack([r + gamma * p @ v for p, r in mdp], axis=1)
            done = np.abs(new - q).max() < tol
            q = new
            if done:
                break
        result.append(q)
    return result[0], result[1]


def policy_q(cfg: GridWorldConfig, gamma: float, pi: np.ndarray, predator: np.ndarray,
             q0: np.ndarray | None = None, tol: float = 1e-9) -> np.ndarray:
    """Q^π (n, 625, 8) of n module MDPs (a food's where ``predator[i]`` is False, else a
    predator's) under the policies ``pi`` (n, 625, 8) (rows sum to 1), on the true
    rewards: iterative policy evaluation of Eq. 1 in its Bellman form,
    Q(s, a) = R(s, a) + γ Σ_s' P(s' | s, a) Σ_a' π(a' | s') Q(s', a'), from ``q0``
    (default 0) until the largest change is below ``tol``. The matrix form (sparse P of
    each action), the reference of the compiled ``policy_values``."""
    mdps = _transitions(cfg)
    q = np.zeros(pi.shape) if q0 is None else np.array(q0, float).reshape(pi.shape)
    for _ in range(100_000):
        v = (pi * q).sum(axis=-1)                                    # (n, 625)
        new = np.empty_like(q)
        for i in range(pi.shape[0]):
            mdp = mdps[int(bool(predator[i]))]
            new[i] = np.stack([r + gamma * p @ v[i] for p, r in mdp], axis=1)
        done = np.abs(new - q).max() < tol
        q = new
        if done:
            break
    return q
