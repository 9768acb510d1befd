"""``walter bench vision``: per-frame cost of each visual routine next to the render cost.

The avatar walks ``--frames`` decision steps through a generated scene (the same walk
and gaze mix as ``walter eval-vision``). On every frame, in interleaved rounds
(``--repeats`` per frame, fair under CPU sharing), it times:
  render (bare)     ``mujoco.Renderer.update_scene + render`` of the egocentric camera
  ego render        ``EgoCamera.render`` (what the agent calls)
  litter, obstacle, walkway   one routine alone on that frame (as in a gaze step)
  all three         ``VisualRoutines.measure_all`` (one shared HSV conversion)
Printed: median and mean milliseconds per frame over all frames and repeats, and the
median as a ratio to the bare render of the same frames measured in the same run.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from modules.errors import UserError

ROWS = ("render (bare)", "ego render", "litter", "obstacle", "walkway", "all three")


def register(sub) -> None:
    parser = sub.add_parser("vision", help="time the visual routines per frame, as ratios "
                                           "to the egocentric render")
    parser.add_argument("--frames", type=int, default=60, help="frames timed (default: 60)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="timing rounds per frame (default: 3)")
    parser.add_argument("--width", type=int, default=128, help="ego image width (default: 128)")
    parser.add_argument("--height", type=int, default=96, help="ego image height (default: 96)")
    parser.add_argument("--scene", default="default", help="scene preset name or TOML path (default: default)")
    parser.add_argument("--seed", type=int, default=0, help="seed (default: 0)")
    parser.set_defaults(func=run)


def _check(args: argparse.Namespace) -> None:
    if args.frames < 1 or args.frames > 325 or args.repeats < 1:
        raise UserError(f"frames={args.frames}, repeats={args.repeats}: frames must be in "
                         "[1, 325], repeats >= 1")
    if not (8 <= args.width <= 1280 and 8 <= args.height <= 960):
        raise UserError(f"width={args.width}, height={args.height}: must be in [8, 1280] x [8, 960]")
    if not 0 <= args.seed <= 2**32 - 1:
        raise UserError(f"seed={args.seed}: must be in 0..{2**32 - 1}")


def time_frames(args: argparse.Namespace) -> dict[str, list[float]]:
    """{row: [seconds per call]} over args.frames frames x args.repeats rounds."""
    from avatar.camera import EgoCamera, apply_fast_render_settings  # noqa: PLC0415
    from modules.vision import VisualRoutines  # noqa: PLC0415
    from scenes import make_env  # noqa: PLC0415
    from scenes.spec import load_spec  # noqa: PLC0415
    from tools.bench.step import _bare_renderer  # noqa: PLC0415
    from tools.experiments.eval_vision import EvalVisionConfig, choose_action, choose_gaze  # noqa: PLC0415
    from tools.experiments.render import camera_in_ground  # noqa: PLC0415

    from scenes.appearance import vision_config  # noqa: PLC0415

    spec = load_spec(args.scene)
    env = make_env(spec, seed=args.seed)
    env.reset()
    apply_fast_render_settings(env.physics.model)
    physics, avatar = env.physics, env.task.avatar
    ego = EgoCamera(physics, avatar, width=args.width, height=args.height)
    bare, renderer = _bare_renderer(physics, avatar, args.width, args.height)
    vision, cfg = VisualRoutines(vision_config(spec)), EvalVisionConfig()
    rng = np.random.default_rng(args.seed)
    times: dict[str, list[float]] = {row: [] for row in ROWS}
    for _ in range(args.frames):
        env.step(choose_action(env, rng))
        choose_gaze(env, rng, cfg)
        rgb, k = ego.render(), ego.intrinsics()
        pose = camera_in_ground(ego, avatar, physics)
        fns = {"render (bare)": bare, "ego render": ego.render,
               **{name: (lambda n=name: vision.measure(n, rgb, k, *pose))
                  for name in ("litter", "obstacle", "walkway")},
               "all three": lambda: vision.measure_all(rgb, k, *pose)}
        for _ in range(args.repeats):
            for row, fn in fns.items():
                start = time.perf_counter()
                fn()
                times[row].append(time.perf_counter() - start)
    ego.close()
    renderer.close()
    env.close()
    return times


def run(args: argparse.Namespace) -> int:
    _check(args)
    from scenes.spec import load_spec  # noqa: PLC0415
    from tools.experiments import gl  # noqa: PLC0415

    gl.require_rendering()
    load_spec(args.scene)
    times = time_frames(args)
    med = {row: 1e3 * statistics.median(t) for row, t in times.items()}
    base = med["render (bare)"]
    print(f"scene={args.scene} image={args.width}x{args.height} frames={args.frames} "
          f"repeats={args.repeats} (ms per frame)")
    print(f"  {'':<14s} {'median':>8s} {'mean':>8s}  {'median / bare render':>20s}")
    for row in ROWS:
        mean = 1e3 * statistics.fmean(times[row])
        print(f"  {row:<14s} {med[row]:8.3f} {mean:8.3f}  {med[row] / base:17.3f}x")
    return 0
