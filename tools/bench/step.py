"""``walter bench step``: cost of one avatar decision step, with and without rendering.

Rows (milliseconds per decision step, median over ``--steps`` repetitions), printed as
ratios to the bare renderer time measured in the same run:
  render (bare)      ``mujoco.Renderer.update_scene + render`` of the egocentric frame
  step, no render    ``Avatar.step`` (kinematic gait + mj_forward)
  step + ego render  ``Avatar.step`` then ``EgoCamera.render``
  env.step           (``--scene default`` only) the full dm_control environment step
  render, default    (``--default-settings``) the bare render with MuJoCo's default
                     settings (shadows, reflections, multisampling) for comparison
Scenes: ``floor`` = a floor with ``--props`` cylinders (like the sidewalk's 80 props);
``default`` = ``scenes.make_env("default")``.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from modules.constants import ACTIONS_DEG
from modules.errors import UserError



def register(sub) -> None:
    parser = sub.add_parser("step", help="time one avatar decision step, with/without rendering")
    parser.add_argument("--scene", choices=("default", "floor"), default="default",
                        help="the shipped default sidewalk (scenes.make_env), or a plain "
                             "floor with --props cylinders (default: default)")
    parser.add_argument("--props", type=int, default=80,
                        help="number of cylinder props in the floor scene (default: 80)")
    parser.add_argument("--steps", type=int, default=60,
                        help="decision steps timed per row (default: 60)")
    parser.add_argument("--width", type=int, default=128, help="ego image width (default: 128)")
    parser.add_argument("--height", type=int, default=96, help="ego image height (default: 96)")
    parser.add_argument("--seed", type=int, default=0, help="seed (default: 0)")
    parser.add_argument("--default-settings", action=argparse.BooleanOptionalAction,
                        default=False, help="also time a render with MuJoCo's default "
                                            "settings (slow; default: off)")
    parser.set_defaults(func=run)


def _interleaved_ms(fns: dict, n: int, warmup: int = 5) -> dict[str, float]:
    """Median ms of each callable, timed in interleaved rounds (fair under CPU sharing)."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(n):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return {name: 1e3 * statistics.median(t) for name, t in times.items()}


def _build(scene: str, props: int, seed: int, fast: bool = True):
    """(physics, avatar, env or None) ready to walk; ``fast`` applies the fast settings."""
    from avatar.floor_scene import build_floor_physics  # noqa: PLC0415
    from avatar.walker import Avatar  # noqa: PLC0415

    if scene == "default":
        from scenes.env import make_env  # noqa: PLC0415
        from scenes.task import TaskConfig  # noqa: PLC0415

        env = make_env("default", seed=seed, task_config=TaskConfig(ego_image=False))
        env.reset()
        from avatar.camera import apply_fast_render_settings  # noqa: PLC0415

        if fast:
            apply_fast_render_settings(env.physics.model)  # before any Renderer exists
        return env.physics, env.task.avatar, env
    avatar = Avatar()
    physics = build_floor_physics(avatar, n_props=props, rng=np.random.default_rng(seed),
                                  fast_render=fast)
    avatar.reset(physics, xy=np.zeros(2), heading_rad=0.0)
    return physics, avatar, None


def _bare_renderer(physics, avatar, width: int, height: int, fast: bool = True):
    """(frame callable, renderer): bare ``update_scene + render`` of the ego camera."""
    import mujoco  # noqa: PLC0415

    from avatar.camera import fast_scene_flags, scene_option  # noqa: PLC0415

    renderer = mujoco.Renderer(physics.model.ptr, height=height, width=width)
    if fast:
        fast_scene_flags(renderer)
    option, camera_id = scene_option(hide_walker=True), avatar.camera_id(physics)

    def frame():
        renderer.update_scene(physics.data.ptr, camera=camera_id, scene_option=option)
        renderer.render()

    return frame, renderer


def run(args: argparse.Namespace) -> int:
    if args.steps < 1 or args.props < 0 or args.width < 1 or args.height < 1:
        raise UserError(f"steps={args.steps}, props={args.props}, width={args.width}, "
                         f"height={args.height}: steps, width, height must be >= 1, props >= 0")
    if args.props > 400 or args.width > 1280 or args.height > 960:
        raise UserError(f"props={args.props}, width={args.width}, height={args.height}: at most "
                        "400 props and 1280 x 960 pixels")
    if not 0 <= args.seed <= 2**32 - 1:
        raise UserError(f"seed={args.seed}: must be in 0..{2**32 - 1}")
    from tools.experiments import gl  # noqa: PLC0415

    gl.require_rendering()
    from avatar.camera import EgoCamera  # noqa: PLC0415

    physics, avatar, env = _build(args.scene, args.props, args.seed)
    ngeom = physics.model.ngeom
    rng = np.random.default_rng(args.seed)
    counter = iter(range(10**9))

    def step():
        avatar.step(physics, ACTIONS_DEG[next(counter) % 5], rng)

    ego = EgoCamera(physics, avatar, width=args.width, height=args.height)
    bare, renderer = _bare_renderer(physics, avatar, args.width, args.height)
    fns = {"render (bare)": bare, "step, no render": step,
           "step + ego render": lambda: (step(), ego.render())}
    if env is not None:
        fns["env.step"] = lambda: env.step(2)
    rows = list(_interleaved_ms(fns, args.steps).items())
    ego.close()
    renderer.close()
    if args.default_settings:
        rows.append(("render, default", _default_render_ms(args)))
    base = rows[0][1]
    print(f"scene={args.scene} ngeom={ngeom} image={args.width}x{args.height} "
          f"steps={args.steps} (median ms per decision step)")
    for name, ms in rows:
        print(f"  {name:<20s} {ms:8.2f} ms  {ms / base:6.2f}x render")
    return 0


def _default_render_ms(args: argparse.Namespace) -> float:
    """Bare ego render of the same scene built WITHOUT the fast render settings."""
    physics, avatar, _ = _build(args.scene, args.props, args.seed, fast=False)
    frame, renderer = _bare_renderer(physics, avatar, args.width, args.height, fast=False)
    ms = _interleaved_ms({"default": frame}, max(5, args.steps // 6), warmup=2)["default"]
    renderer.close()
    return ms
