"""``walter scene``: build a scene from a spec (MJCF + top/ego images), list the presets."""
from __future__ import annotations

import json
from pathlib import Path

from tools.cli.args import OneLineParser
from modules.errors import UserError


def register(sub) -> None:
    parser = sub.add_parser("scene", help="build scenes from TOML specs, list the presets")
    scene_sub = parser.add_subparsers(dest="scene_command", metavar="ACTION",
                                      parser_class=OneLineParser)
    scene_sub.required = True
    build = scene_sub.add_parser(
        "build", help="write DIR/scene.xml (+ assets), DIR/top.png, DIR/ego.png, DIR/views.png, "
                      "DIR/layout.json")
    build.add_argument("spec", metavar="SPEC",
                       help="a scene spec TOML file or the name of a preset (default = the paper's)")
    build.add_argument("--out", required=True, metavar="DIR", help="output folder")
    build.add_argument("--seed", type=int, default=None,
                       help="layout seed (default: the spec's seed)")
    build.add_argument("--ego-width", type=int, default=320, help="ego.png width, pixels")
    build.add_argument("--ego-height", type=int, default=240, help="ego.png height, pixels")
    build.add_argument("--views", type=int, default=8, metavar="N",
                       help="egocentric frames in views.png, walking the first --view-steps "
                            "steps with the visual routines on (0: no views.png)")
    build.add_argument("--view-steps", type=int, default=240, metavar="STEPS",
                       help="decision steps of the walk views.png samples (<= 324)")
    build.add_argument("--force", action="store_true",
                       help="replace the outputs in a non-empty --out (refused without it)")
    build.set_defaults(func=run_build)
    presets = scene_sub.add_parser("presets", help="list the shipped scene specs")
    presets.set_defaults(func=run_presets)


def run_presets(args) -> int:
    from scenes.spec import load_spec, preset_names  # noqa: PLC0415

    del args
    for name in preset_names():
        print(f"{name:10s} {load_spec(name, check_templates=False).description}")
    return 0


def _png(image) -> bytes:
    import cv2  # noqa: PLC0415

    ok, buf = cv2.imencode(".png", image[..., ::-1])
    if not ok:
        raise OSError("PNG encoding failed")
    return buf.tobytes()


def run_build(args) -> int:
    from scenes.spec import MAX_SEED, load_spec  # noqa: PLC0415
    from tools.experiments import gl  # noqa: PLC0415
    from tools.experiments.io import check_new_run_dir, open_run_dir  # noqa: PLC0415

    if args.seed is not None and not 0 <= args.seed <= MAX_SEED:
        raise UserError(f"--seed {args.seed}: must be an integer in 0..{MAX_SEED}")
    if min(args.ego_width, args.ego_height) < 8 or max(args.ego_width, args.ego_height) > 1280:
        raise UserError(f"--ego-width/--ego-height {args.ego_width}x{args.ego_height}: "
                         "must be in [8, 1280]")
    if not 0 <= args.views <= 32:
        raise UserError(f"--views {args.views}: must be in 0..32")
    if not 1 <= args.view_steps <= 324:
        raise UserError(f"--view-steps {args.view_steps}: must be in 1..324")
    check_new_run_dir(args.out, force=args.force)
    gl.require_rendering()   # before mujoco / dm_control are imported
    from scenes import export  # noqa: PLC0415
    from scenes.env import make_env  # noqa: PLC0415

    from scenes.appearance import vision_config  # noqa: PLC0415

    spec = load_spec(args.spec)
    vision = vision_config(spec)  # colours the visual routines cannot separate: refused
    seed = spec.seed if args.seed is None else args.seed
    env = make_env(spec, seed=seed)
    env.reset()
    xml, assets = export.scene_mjcf(env)
    layout = env.task.arena.layout
    top = export.render_top(env.physics, layout)
    ego = export.render_ego(env.physics, env.task.avatar, width=args.ego_width,
                            height=args.ego_height)
    views = None
    if args.views:
        from modules.vision import VisualRoutines  # noqa: PLC0415
        from tools.experiments.scene_views import walk_views  # noqa: PLC0415
        from tools.figures.vision import frames_sheet  # noqa: PLC0415

        views = frames_sheet(walk_views(env, VisualRoutines(vision), frames=args.views,
                                        steps=args.view_steps))
    # everything above is validated and built in memory
    with open_run_dir(args.out, force=args.force, outputs=SCENE_OUTPUTS + tuple(assets)) as run_dir:
        _write(run_dir.path, spec, seed, xml, assets, top, ego, layout, views)
    env.close()
    print(f"wrote {Path(args.out) / 'scene.xml'} ({len(layout.litter_xy)} litter, "
          f"{len(layout.obstacle_xy)} obstacles), top.png, ego.png, "
          f"{'views.png, ' if views is not None else ''}layout.json")
    return 0


SCENE_OUTPUTS = ("scene.xml", "top.png", "ego.png", "views.png", "layout.json")


def _write(out: Path, spec, seed: int, xml: str, assets: dict, top, ego, layout, views) -> None:
    from tools.experiments.io import write_bytes, write_json, write_text  # noqa: PLC0415

    for name, data in assets.items():
        write_bytes(out / name, data)
    write_text(out / "scene.xml", xml)
    write_bytes(out / "top.png", _png(top))
    write_bytes(out / "ego.png", _png(ego))
    if views is not None:
        write_bytes(out / "views.png", _png(views))
    write_json(out / "layout.json", {
        "spec": str(spec.path), "seed": seed, "width_m": layout.width_m,
        "object_radius_m": layout.object_radius_m,
        "centerline": layout.centerline.tolist(), "litter_xy": layout.litter_xy.tolist(),
        "obstacle_xy": layout.obstacle_xy.tolist(), "start_xy": layout.start_xy.tolist(),
        "start_heading_rad": layout.start_heading})
