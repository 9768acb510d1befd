"""``walter bench gridworld``: grid-world environment steps per second.

Prints, for one batch of runs in this process: the bare world dynamics (scenes.gridworld
.step with random actions) and the full learning step (arbitration, credit, SARSA), both
in environment steps per second summed over the batch, and their ratio.
"""
from __future__ import annotations

import time

import numpy as np

from scenes import gridworld as gw
from tools.experiments.gridworld import DEFAULT_LEARNERS, GridLearners, GridRunConfig
from modules.errors import UserError


def register(sub) -> None:
    parser = sub.add_parser("gridworld", help="grid-world environment steps per second")
    parser.add_argument("--runs", type=int, default=28, help="runs in the batch (default: 28)")
    parser.add_argument("--episodes", type=int, default=20, help="episodes timed (default: 20)")
    parser.set_defaults(func=run)


def _bare_world(cfg: gw.GridWorldConfig, runs: int, steps: int) -> float:
    rng = np.random.default_rng(0)
    k = cfg.n_active
    agent = rng.integers(gw.N_CELLS, size=runs)
    obj = np.stack([rng.permutation(gw.N_CELLS)[:k] for _ in range(runs)])
    obj[obj == agent[:, None]] = (agent[:, None].repeat(k, 1)[obj == agent[:, None]] + 1) % gw.N_CELLS
    active = np.ones((runs, k), bool)
    actions = rng.integers(gw.N_ACTIONS, size=(steps, runs))
    u = rng.random((steps, runs, k))
    t0 = time.perf_counter()
    for t in range(steps):
        agent, _ = gw.step(cfg, agent, obj, active, actions[t], t, u[t])
    return time.perf_counter() - t0


def run(args) -> int:
    if args.runs < 1 or args.episodes < 1:
        raise UserError(f"--runs {args.runs} --episodes {args.episodes}: both must be >= 1")
    cfg = GridRunConfig(episodes=args.episodes, eval_points=2)
    runs = [(DEFAULT_LEARNERS[i % len(DEFAULT_LEARNERS)], i) for i in range(args.runs)]
    batch = GridLearners(cfg, runs)
    steps = args.episodes * cfg.world.episode_steps
    t_world = _bare_world(cfg.world, args.runs, steps)
    t0 = time.perf_counter()
    for _ in range(args.episodes):
        batch.run_episode()
    t_learn = time.perf_counter() - t0
    n = steps * args.runs
    print(f"batch of {args.runs} runs, {steps} steps each")
    print(f"  world dynamics only : {n / t_world:12,.0f} env steps/s")
    print(f"  full learning step  : {n / t_learn:12,.0f} env steps/s   "
          f"({t_learn / t_world:.1f}x the bare world step)")
    print(f"  one core per worker; `walter gridworld --workers 2` runs two such batches at once")
    return 0
