"""``walter bench train``: decision steps per second of the training loop.

For each perception mode (truth, privileged, rendered) one episode of ``--steps``
decision steps is played with learning on (no recording); the time of each full
decision step (perceive, arbitrate, env step, credit, SARSA) is measured between
consecutive steps. In rendered mode every step is followed by a bare re-render of the
same frame (``EgoCamera.render`` at the same physics state, not counted in the step),
and the full step is printed as a ratio to it. Episode start (scene regeneration and
recompile) is reported separately, and so is the share of a core the process got
(process CPU time / wall time): on a shared machine, wall-clock rates scale with it.
"""
from __future__ import annotations

import statistics
import time

from modules.agent import ModularAgent
from tools.experiments import runstate as ts
from tools.experiments.episode import EpisodeRunner
from tools.experiments.train import TrainConfig, episode_setup
from modules.errors import UserError


def register(sub) -> None:
    parser = sub.add_parser("train", help="decision steps per second of walter train")
    parser.add_argument("--steps", type=int, default=100,
                        help="decision steps timed per mode (default: 100)")
    parser.add_argument("--scene", default="default", help="scene preset (default: default)")
    parser.add_argument("--modes", default="truth,privileged,rendered",
                        help="comma-separated perception modes (default: all three)")
    parser.set_defaults(func=run)


def time_mode(mode: str, steps: int, scene: str = "default") -> dict:
    """{"step_ms": median full step, "render_ms": median bare render (rendered) or None,
    "reset_s": episode start}."""
    cfg = TrainConfig(perception=mode, episode_steps=steps, episodes=1, record_every=0,
                      scene=scene)
    agent = ModularAgent(cfg.agent, ts.init_generator(cfg.seed))
    step_s: list[float] = []
    render_s: list[float] = []
    step_cpu: list[float] = []
    render_cpu: list[float] = []
    state = {"last": None, "cpu": None}

    def on_step(record):
        now, cpu = time.perf_counter(), time.process_time()
        if state["last"] is not None:
            step_s.append(now - state["last"])
            step_cpu.append(cpu - state["cpu"])
        ego = getattr(runner.world, "ego", None)
        if ego is not None:
            t0, c0 = time.perf_counter(), time.process_time()
            ego.render()
            render_s.append(time.perf_counter() - t0)
            render_cpu.append(time.process_time() - c0)
        state["last"], state["cpu"] = time.perf_counter(), time.process_time()

    runner = EpisodeRunner(cfg.scene, cfg.task_config, on_step=on_step)
    try:
        runner.begin([episode_setup(cfg, agent, 0)])  # warm-up (imports, GL context)
        t0, r0 = time.perf_counter(), time.process_time()
        runner.begin([episode_setup(cfg, agent, 0)])  # a timed episode start
        t1, reset_cpu = time.perf_counter(), time.process_time() - r0
        c0, w0 = time.process_time(), time.perf_counter()
        runner.run_episode(episode_setup(cfg, agent, 0), agent)
        cpu_share = (time.process_time() - c0) / (time.perf_counter() - w0)
    finally:
        runner.close()
    return {"step_ms": 1e3 * statistics.median(step_s), "cpu_share": cpu_share,
            "step_cpu_ms": 1e3 * statistics.mean(step_cpu),
            "render_cpu_ms": 1e3 * statistics.mean(render_cpu) if render_cpu else None,
            "render_ms": 1e3 * statistics.median(render_s) if render_s else None,
            "reset_s": t1 - t0, "reset_cpu_s": reset_cpu}


def run(args) -> int:
    if args.steps < 3:
        raise UserError(f"--steps {args.steps}: must be >= 3")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    bad = [m for m in modes if m not in ("truth", "privileged", "rendered")]
    if bad or not modes:
        raise UserError(f"--modes {args.modes!r}: choose from truth, privileged, rendered")
    from scenes.spec import load_spec  # noqa: PLC0415
    from tools.experiments import gl  # noqa: PLC0415

    if "rendered" in modes:
        gl.require_rendering()
    else:
        gl.without_rendering()
    load_spec(args.scene)
    results = {m: time_mode(m, args.steps, args.scene) for m in modes}
    base = results[modes[0]]["step_ms"]
    print(f"walter train, scene {args.scene!r}, {args.steps} decision steps per mode "
          f"(medians; ratios to the {modes[0]} step measured in this run)")
    for m, r in results.items():
        line = (f"  {m:>10}: {1e3 / r['step_ms']:8.1f} decision steps/s  "
                f"({r['step_ms']:6.2f} ms/step, {r['step_ms'] / base:5.2f}x {modes[0]}; "
                f"episode start {r['reset_s']:.2f} s, CPU {r['reset_cpu_s']:.2f} s; "
                f"this process got "
                f"{100 * r['cpu_share']:.0f}% of a core)")
        line += f"\n{'':>14}CPU time {r['step_cpu_ms']:.2f} ms/step (all threads)"
        if r["render_ms"]:
            line += (f"\n{'':>14}full step = {r['step_ms'] / r['render_ms']:.2f}x the bare "
                     f"render of the same frame ({r['render_ms']:.2f} ms; CPU time "
                     f"{r['step_cpu_ms'] / r['render_cpu_ms']:.2f}x, "
                     f"{r['render_cpu_ms']:.2f} ms)")
        print(line)
    paper = {m: 1000 * (325 * r["step_cpu_ms"] / 1e3 + r["reset_cpu_s"]) / 3600
             for m, r in results.items()}
    print("  paper scale (1000 episodes x 325 steps) on one free core, from CPU times: "
          + ", ".join(f"{m} ~{h:.1f} h" for m, h in paper.items()))
    return 0
