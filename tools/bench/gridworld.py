"""``walter bench gridworld``: grid-world environment steps per second.

Three numbers, each in environment steps per second summed over all runs and threads:
the bare world dynamics (compiled ``world_step``, random actions), the full learning step
of the compiled engine (arbitration, world, credit, SARSA; the engine ``walter
gridworld`` uses), and the numpy lock-step reference on the same runs (a few episodes).
Wall-clock rates on a shared machine scale with the CPU the process gets, so the load
average (``os.getloadavg``) and the rates per CPU second of this process are printed and
stored with them. ``--out DIR`` writes
``bench.json``.
"""
from __future__ import annotations

import concurrent.futures as cf
import os
import time

import numpy as np

from modules.errors import UserError
from scenes import gridworld as gw
from tools.experiments import io as wio
from tools.experiments.gridworld import DEFAULT_LEARNERS, GridLearners, GridRunConfig


def register(sub) -> None:
    parser = sub.add_parser("gridworld", help="grid-world environment steps per second")
    parser.add_argument("--runs", type=int, default=35,
                        help="runs in the batch (default: 35 = 7 learners x 5 seeds, as walter gridworld)")
    parser.add_argument("--episodes", type=int, default=2000,
                        help="episodes per run timed on the compiled engine (default: 2000)")
    parser.add_argument("--numpy-episodes", type=int, default=3,
                        help="episodes timed on the numpy reference (default: 3)")
    parser.add_argument("--workers", type=int, default=2, help="threads (default: 2)")
    parser.add_argument("--out", default=None, help="folder for bench.json (default: none)")
    parser.add_argument("--force", action="store_true",
                        help="replace bench.json in a non-empty --out (otherwise refused)")
    parser.set_defaults(func=run)


def _runs(n: int) -> list[tuple[str, int]]:
    return [(DEFAULT_LEARNERS[i % len(DEFAULT_LEARNERS)], i // len(DEFAULT_LEARNERS)) for i in range(n)]


def _threads(workers: int, jobs: list) -> tuple[float, float]:
    """(wall seconds, CPU seconds of this process) to run the callables ``jobs`` on
    ``workers`` threads."""
    t0, c0 = time.perf_counter(), time.process_time()
    with cf.ThreadPoolExecutor(max_workers=workers) as pool:
        for f in [pool.submit(job) for job in jobs]:
            f.result()
    return time.perf_counter() - t0, time.process_time() - c0


def measure(runs: int, episodes: int, numpy_episodes: int, workers: int) -> dict:
    """The three rates (env steps per second, all threads together) and their context."""
    from tools.experiments import gridworld_jit as jit
    cfg = GridRunConfig(episodes=episodes, eval_points=2, workers=workers)
    world, steps = cfg.world, cfg.world.episode_steps
    load_before = os.getloadavg()
    jit.bare_world(gw.MOVE, gw.CHASE, 1, 2, world.n_active, 0)          # compile / load cache
    share = [len(range(w, runs, workers)) for w in range(workers)]
    t_world, c_world = _threads(workers, [lambda n=n, w=w: jit.bare_world(gw.MOVE, gw.CHASE, n, episodes * steps,
                                                                 world.n_active, w) for w, n in enumerate(share)])
    engines = [jit.CompiledRun(cfg, name, s) for name, s in _runs(runs)]
    engines[0].run_episodes(1)                                           # compile / load cache
    t_learn, c_learn = _threads(workers, [lambda e=e: e.run_episodes(episodes) for e in engines])
    batch = GridLearners(cfg, _runs(runs))
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(numpy_episodes):
        batch.run_episode()
    t_numpy, c_numpy = time.perf_counter() - t0, time.process_time() - c0
    n, n_numpy = runs * episodes * steps, runs * numpy_episodes * steps
    return {"world_env_steps_per_s": n / t_world, "learning_env_steps_per_s": n / t_learn,
            "numpy_learning_env_steps_per_s": n_numpy / t_numpy,
            "world_env_steps_per_cpu_s": n / c_world, "learning_env_steps_per_cpu_s": n / c_learn,
            "numpy_learning_env_steps_per_cpu_s": n_numpy / c_numpy,
            "workers": workers, "batch": runs, "episodes_per_run": episodes,
            "env_steps_timed": n, "cpus": os.cpu_count(),
            "loadavg_before": list(load_before), "loadavg_after": list(os.getloadavg())}


def run(args) -> int:
    if min(args.runs, args.episodes, args.numpy_episodes, args.workers) < 1:
        raise UserError(f"--runs {args.runs} --episodes {args.episodes} --numpy-episodes "
                        f"{args.numpy_episodes} --workers {args.workers}: all must be >= 1")
    with wio.open_bench_dir(args.out, force=args.force) as out:
        _measure_and_print(args, out)
    return 0


def _measure_and_print(args, out) -> None:
    r = measure(args.runs, args.episodes, args.numpy_episodes, args.workers)
    print(f"grid world: {r['batch']} runs x {r['episodes_per_run']} episodes x 50 steps, "
          f"{r['workers']} threads, {r['cpus']} CPUs, load average "
          f"{r['loadavg_before'][0]:.2f} before, {r['loadavg_after'][0]:.2f} after")
    print(f"  {'':<34}{'env steps/s':>14}{'per CPU second':>16}")
    for label, key in (("world dynamics (compiled)", "world"), ("full learning step (compiled)", "learning"),
                       ("full learning step (numpy ref.)", "numpy_learning")):
        print(f"  {label:<34}{r[key + '_env_steps_per_s']:>14,.0f}{r[key + '_env_steps_per_cpu_s']:>16,.0f}")
    print(f"  compiled / numpy per CPU second: "
          f"{r['learning_env_steps_per_cpu_s'] / r['numpy_learning_env_steps_per_cpu_s']:.0f}x")
    if out is not None:
        wio.write_json(out / "bench.json", r)
        print(f"wrote {out / 'bench.json'}")
