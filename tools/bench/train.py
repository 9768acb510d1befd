"""``walter bench train``: decision steps per second of the training loop, bench.json.

Per perception mode (truth, privileged, rendered) one episode of ``--steps`` decision
steps is played with learning on and no recording (what ``walter train`` does between
recorded episodes); its wall time minus the episode start is the steps' time. The
episode start (scene, activation, perception reset) is timed on its own, as a median.
In rendered mode the bare render of a frame (``EgoCamera.render`` at the last state) is
timed too and the step is printed as a ratio to it. Lock-step: ``--seeds`` agents play
one privileged episode together (``walter train --seeds``). Recording: one rendered
episode logged to Rerun every step (image every 5th), the logging time as a share of the
step. Every figure also as CPU time and the share of a core the process got (process
CPU time / wall time): on a shared machine wall-clock rates scale with it.
``--out DIR`` writes the numbers to ``DIR/bench.json``.
"""
from __future__ import annotations

import dataclasses
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from modules.agent import ModularAgent
from modules.agent_batch import AgentBatch
from modules.errors import UserError
from tools.experiments import io as wio
from tools.experiments import runstate as ts
from tools.experiments.episode import EpisodeRunner
from tools.experiments.train import TrainConfig, episode_setup

MODES = ("truth", "privileged", "rendered")


def register(sub) -> None:
    parser = sub.add_parser("train", help="decision steps per second of walter train")
    parser.add_argument("--steps", type=int, default=325,
                        help="decision steps timed per mode (default: 325, one episode)")
    parser.add_argument("--scene", default="default", help="scene preset (default: default)")
    parser.add_argument("--modes", default="truth,privileged,rendered",
                        help="comma-separated perception modes (default: all three)")
    parser.add_argument("--seeds", type=int, default=16,
                        help="agents in the lock-step privileged measurement (default: 16; 0 = skip)")
    parser.add_argument("--no-recording", action="store_true",
                        help="skip the Rerun logging measurement")
    parser.add_argument("--out", default=None, metavar="DIR", help="also write DIR/bench.json")
    parser.add_argument("--force", action="store_true",
                        help="replace bench.json in a non-empty --out (otherwise refused)")
    parser.set_defaults(func=run)


class _Clock:
    """Wall and process-CPU time of a block."""

    def __enter__(self):
        self.w0, self.c0 = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall, self.cpu = time.perf_counter() - self.w0, time.process_time() - self.c0


def _agents(cfg: TrainConfig, seeds) -> tuple[list, list, AgentBatch]:
    cfgs = [dataclasses.replace(cfg, seed=s) for s in seeds]
    agents = [ModularAgent(c.agent, ts.init_generator(c.seed)) for c in cfgs]
    return cfgs, agents, AgentBatch(agents)


def _setups(cfgs, agents, batch, episode: int) -> list:
    setups = [episode_setup(c, a, episode) for c, a in zip(cfgs, agents)]
    batch.begin_episode()
    return setups


def time_mode(mode: str, steps: int, scene: str = "default", seeds: int = 1,
              starts: int = 5) -> dict:
    """{"ms_per_step", "cpu_ms_per_step", "episode_start_s", "episode_start_cpu_s",
    "cpu_share", "render_ms", "render_cpu_ms"} of ``seeds`` runs in lock-step (per
    lock-step; render only in rendered mode)."""
    cfg = TrainConfig(perception=mode, episode_steps=steps, episodes=1, record_every=0,
                      scene=scene)
    cfgs, agents, batch = _agents(cfg, range(seeds))
    runner = EpisodeRunner(cfg.scene, cfg.task_config)
    try:
        runner.run_episodes(_setups(cfgs, agents, batch, 0), batch)   # warm-up: imports, GL
        begin = []
        for e in range(starts):
            setups = _setups(cfgs, agents, batch, 1 + e)
            with _Clock() as c:
                runner.begin(setups)
            begin.append((c.wall, c.cpu))
        setups = _setups(cfgs, agents, batch, 1)
        begin_fn, this_start = runner.begin, []

        def timed_begin(*args):   # the timed episode's own start, subtracted below
            with _Clock() as b:
                result = begin_fn(*args)
            this_start.append(b)
            return result
        runner.begin = timed_begin
        with _Clock() as c:
            runner.run_episodes(setups, batch)
        runner.begin = begin_fn
        start_wall = statistics.median(w for w, _ in begin)
        start_cpu = statistics.median(cpu for _, cpu in begin)
        out = {"ms_per_step": 1e3 * (c.wall - this_start[0].wall) / steps,
               "cpu_ms_per_step": 1e3 * (c.cpu - this_start[0].cpu) / steps,
               "episode_start_s": start_wall, "episode_start_cpu_s": start_cpu,
               "cpu_share": c.cpu / c.wall, "render_ms": None, "render_cpu_ms": None}
        ego = getattr(runner.world, "ego", None)
        if ego is not None:
            frames = []
            for _ in range(max(20, steps // 5)):
                with _Clock() as r:
                    ego.render()
                frames.append((r.wall, r.cpu))
            out["render_ms"] = 1e3 * statistics.median(w for w, _ in frames)
            out["render_cpu_ms"] = 1e3 * statistics.median(cpu for _, cpu in frames)
    finally:
        runner.close()
    return out


def time_recording(steps: int, scene: str = "default") -> dict:
    """Rerun logging of a recorded rendered episode (every step, image every 5th):
    {"log_ms_per_step", "step_ms", "share_of_step"} (wall)."""
    from tools.recording.train import open_sink  # noqa: PLC0415 (rerun only here)

    cfg = TrainConfig(perception="rendered", episode_steps=steps, episodes=1, record_every=1,
                      image_every=5, scene=scene)
    cfgs, agents, batch = _agents(cfg, [0])
    with tempfile.TemporaryDirectory() as tmp:
        config = json.loads(json.dumps(dataclasses.asdict(cfg)))
        sink = open_sink(Path(tmp), config, rows=[])   # its episode files are dropped at close
        logged = {"wall": 0.0}
        log_step = sink.log_step

        def timed(record):
            t0 = time.perf_counter()
            log_step(record)
            logged["wall"] += time.perf_counter() - t0
        sink.log_step = timed
        runner = EpisodeRunner(cfg.scene, cfg.task_config)
        try:
            runner.run_episodes(_setups(cfgs, agents, batch, 0), batch, sinks=[None])  # warm-up
            with _Clock() as c:
                runner.run_episodes(_setups(cfgs, agents, batch, 1), batch, sinks=[sink])
        finally:
            runner.close()
            sink.close()
    log_ms = 1e3 * logged["wall"] / steps
    step_ms = 1e3 * c.wall / steps - log_ms
    return {"log_ms_per_step": log_ms, "step_ms": step_ms, "share_of_step": log_ms / step_ms}


def measure(steps: int, scene: str, modes, seeds: int, recording: bool) -> dict:
    """Everything ``run`` prints, as bench.json's dict."""
    results = {m: time_mode(m, steps, scene) for m in modes}
    lock = time_mode("privileged", steps, scene, seeds=seeds, starts=2) if seeds > 0 else None
    bench = {
        "scene": scene, "steps": steps, "load_average": list(os.getloadavg()),
        "modes": {m: {"steps_per_s": 1e3 / r["ms_per_step"], "ms_per_step": r["ms_per_step"],
                      "episode_start_s": r["episode_start_s"],
                      "cpu_ms_per_step": r["cpu_ms_per_step"],
                      "episode_start_cpu_s": r["episode_start_cpu_s"],
                      "cpu_share": r["cpu_share"]} for m, r in results.items()},
        "rendered_over_bare_render": None,
        "lockstep": None,
        "cpu_share": min(r["cpu_share"] for r in results.values()) if results else None,
    }
    if "rendered" in results and results["rendered"]["render_ms"]:
        r = results["rendered"]
        bench["rendered_over_bare_render"] = r["ms_per_step"] / r["render_ms"]
        bench["bare_render_ms"] = r["render_ms"]
        bench["rendered_over_bare_render_cpu"] = r["cpu_ms_per_step"] / r["render_cpu_ms"]
    if lock is not None:
        bench["lockstep"] = {"seeds": seeds,
                             "agent_steps_per_s": 1e3 * seeds / lock["ms_per_step"],
                             "agent_steps_per_cpu_s": 1e3 * seeds / lock["cpu_ms_per_step"],
                             "ms_per_lockstep": lock["ms_per_step"],
                             "cpu_share": lock["cpu_share"]}
    if recording and "rendered" in modes:
        bench["recording"] = time_recording(min(steps, 100), scene)
    bench["paper_scale_cpu_min"] = {  # 1000 episodes x 325 steps, from CPU times, one core
        m: 1000 * (325 * r["cpu_ms_per_step"] / 1e3 + r["episode_start_cpu_s"]) / 60
        for m, r in results.items()}
    return bench


def format_bench(bench: dict) -> str:
    lines = [f"walter train, scene {bench['scene']!r}, {bench['steps']} decision steps per mode "
             f"(load average {bench['load_average'][0]:.1f})"]
    for m, r in bench["modes"].items():
        lines.append(f"  {m:>10}: {r['steps_per_s']:8.0f} decision steps/s ({r['ms_per_step']:6.2f}"
                     f" ms/step, CPU {r['cpu_ms_per_step']:.2f} ms); episode start "
                     f"{1e3 * r['episode_start_s']:.1f} ms (CPU {1e3 * r['episode_start_cpu_s']:.1f}"
                     f" ms); this process got {100 * r['cpu_share']:.0f}% of a core")
    if bench.get("rendered_over_bare_render"):
        lines.append(f"  rendered step = {bench['rendered_over_bare_render']:.2f}x the bare render "
                     f"of a frame ({bench['bare_render_ms']:.2f} ms; CPU time "
                     f"{bench['rendered_over_bare_render_cpu']:.2f}x)")
    lock = bench.get("lockstep")
    if lock:
        lines.append(f"  lock-step privileged, {lock['seeds']} seeds: {lock['agent_steps_per_s']:.0f}"
                     f" agent-steps/s ({lock['agent_steps_per_cpu_s']:.0f} per CPU second; "
                     f"{lock['ms_per_lockstep']:.2f} ms per lock-step)")
    rec = bench.get("recording")
    if rec:
        lines.append(f"  Rerun logging of a recorded rendered step (image every 5th): "
                     f"{rec['log_ms_per_step']:.2f} ms = {100 * rec['share_of_step']:.0f}% of the "
                     f"step ({rec['step_ms']:.2f} ms)")
    lines.append("  paper scale (1000 episodes x 325 steps) on one free core, from CPU times: "
                 + ", ".join(f"{m} ~{v:.1f} min" for m, v in bench["paper_scale_cpu_min"].items()))
    return "\n".join(lines)


def run(args) -> int:
    if args.steps < 3:
        raise UserError(f"--steps {args.steps}: must be >= 3")
    if args.seeds < 0:
        raise UserError(f"--seeds {args.seeds}: must be >= 0")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    bad = [m for m in modes if m not in MODES]
    if bad or not modes:
        raise UserError(f"--modes {args.modes!r}: choose from {', '.join(MODES)}")
    from scenes.spec import load_spec  # noqa: PLC0415
    from tools.experiments import gl  # noqa: PLC0415

    if "rendered" in modes:   # also the recording's episode (measured with rendered only)
        gl.require_rendering()
    else:
        gl.without_rendering()
    load_spec(args.scene)
    with wio.open_bench_dir(args.out, force=args.force) as out:
        bench = measure(args.steps, args.scene, modes, args.seeds, not args.no_recording)
        print(format_bench(bench))
        if out is not None:
            wio.write_json(out / "bench.json", bench)
            print(f"wrote {out / 'bench.json'}")
    return 0
