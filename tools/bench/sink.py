"""``walter bench sink``: per-step cost of the Rerun sink as a ratio to a rendered step.

Baseline (timed in the same run): one egocentric MuJoCo frame (``mujoco.Renderer``,
fast settings) of a small inline-XML scene with ~70 cylinders, plus ``mj_forward`` —
the cheapest part of a real walter step. Sink: one step's entities (skeleton, trajectory,
heading, gaze ray, eye pose, 3 modules, action, rewards) plus a JPEG image every k-th
step, with inputs prepared beforehand so only logging is timed. Also reports the
recording size per 1000 steps.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
from modules.errors import UserError


def register(sub) -> None:
    parser = sub.add_parser("sink", help="Rerun sink overhead per step vs a rendered frame",
                            description="Per-step cost of the Rerun sink (a step's entities + "
                                        "a JPEG every k-th step) as a ratio to one rendered "
                                        "MuJoCo frame timed in the same run.")
    parser.add_argument("--steps", type=int, default=300, help="steps timed per case (default 300)")
    parser.add_argument("--image-every", type=int, nargs="+", default=[1, 5],
                        help="image cadences k to time (default: 1 5)")
    parser.add_argument("--height", type=int, default=96, help="image height in pixels")
    parser.add_argument("--width", type=int, default=128, help="image width in pixels")
    parser.set_defaults(func=run)


def _inputs(n_steps: int, tiny, rng: np.random.Generator) -> list[dict]:
    """Per-step inputs of the sink (numpy arrays), prepared outside the timed loop."""
    from tools.bench.demo import PARENT, look_at_R, stick_figure

    steps = []
    for t in range(n_steps):
        root = np.array([0.36 * t, 0.1 * np.sin(t / 10.0)])
        heading = 0.05 * np.cos(t / 10.0)
        body = stick_figure(root, heading, phase=2.1 * t)
        target = np.array([root[0] + 4.0, 0.5, 0.25])
        cam_R = look_at_R(body[2], target)
        steps.append(dict(body=body, parent=PARENT, root=root, heading=heading, head=body[2],
                          target=target, cam_R=cam_R, rgb=tiny.render(body[2], cam_R),
                          mean=rng.normal(size=2), cov=np.diag(rng.uniform(0.01, 0.1, 2)),
                          q=rng.normal(size=5)))
    return steps


def _log_step(sink, t: int, s: dict, intr: dict) -> None:
    sink.set_time(step=t, episode=t // 325, sim_time_s=0.3 * t)
    sink.log_avatar(s["body"], s["parent"], s["root"], s["heading"])
    sink.log_gaze(s["head"], s["target"], "litter")
    sink.log_ego_image(t, s["rgb"], intr, s["head"], s["cam_R"])
    for name in ("litter", "obstacle", "walkway"):
        sink.log_module(name, active=True, belief_mean=s["mean"], belief_cov=s["cov"],
                        state_index=t % 441, q_values=s["q"], r_hat=0.1)
    sink.log_action(t % 5, 7.5)
    sink.log_rewards(1.0, {"litter": 1.0, "obstacle": 0.0, "walkway": 0.0})


def time_sink(steps: list[dict], image_every: int, intr: dict, out_dir: Path) -> tuple[float, int]:
    """(seconds per step, recording bytes beyond an empty one) for ``steps`` at cadence k."""
    from tools.recording.sink import RerunSink

    empty = out_dir / "empty.rrd"
    with RerunSink(empty):
        pass  # fixed cost: blueprint, properties
    path = out_dir / f"bench_k{image_every}.rrd"
    with RerunSink(path, image_every=image_every) as sink:
        start = time.perf_counter()
        for t, s in enumerate(steps):
            _log_step(sink, t, s, intr)
        sink.flush()
        elapsed = time.perf_counter() - start
    return elapsed / len(steps), path.stat().st_size - empty.stat().st_size


def time_render(tiny, steps: list[dict]) -> float:
    start = time.perf_counter()
    for s in steps:
        tiny.render(s["head"], s["cam_R"])
    return (time.perf_counter() - start) / len(steps)


def run(args) -> int:
    if args.steps < 10:
        raise UserError(f"--steps {args.steps}: must be >= 10")
    if min(args.image_every) < 1:
        raise UserError(f"--image-every {args.image_every}: each must be >= 1")
    if not (8 <= args.width <= 1280 and 8 <= args.height <= 960):
        raise UserError(f"--width {args.width} --height {args.height}: must be in [8, 1280] "
                        "x [8, 960]")
    from tools.experiments import gl  # noqa: PLC0415

    gl.require_rendering()
    from tools.bench.demo import TinyScene, intrinsics, make_scene

    rng = np.random.default_rng(0)
    tiny = TinyScene(make_scene(rng), height=args.height, width=args.width)
    try:
        steps = _inputs(args.steps, tiny, rng)
        intr = intrinsics(args.height, args.width)
        base = time_render(tiny, steps)
        print(f"baseline: one {args.width}x{args.height} MuJoCo frame (fast settings) "
              f"= {base * 1e3:.2f} ms per step")
        with tempfile.TemporaryDirectory(prefix="walter-bench-") as tmp:
            for k in args.image_every:
                per_step, size = time_sink(steps, k, intr, Path(tmp))
                mb_per_1000 = size / len(steps) * 1000 / 1e6
                print(f"sink, image every {k:>2} steps: {per_step / base:.2f} x baseline "
                      f"({per_step * 1e3:.2f} ms/step), {mb_per_1000:.2f} MB per 1000 steps")
    finally:
        tiny.close()
    return 0
