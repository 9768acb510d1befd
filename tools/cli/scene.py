"""``walter scene``: build a scene from a spec (MJCF + top/ego images), list the presets."""
from __future__ import annotations

import contextlib
import dataclasses
import json
import tempfile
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
    _add_build_options(build)
    build.add_argument("--out", required=True, metavar="DIR", help="output folder")
    build.add_argument("--force", action="store_true",
                       help="replace the outputs in a non-empty --out (refused without it)")
    build.set_defaults(func=run_build)
    view = scene_sub.add_parser(
        "view", help="build a scene and show it in Rerun: 3-D scene, top view, egocentric views",
        description="Build a scene as `walter scene build` does and log it to a Rerun recording "
                    "(DIR/scene.rrd): the 3-D scene (walkway pieces, props, the humanoid at "
                    "its start), top.png, ego.png and the walk's egocentric frames; then show "
                    "it like `walter replay` (web viewer and its URL without a display).")
    _add_build_options(view)
    view.add_argument("--out", default=None, metavar="DIR",
                      help="write DIR/scene.rrd (default: a temporary folder, removed when "
                           "the viewer stops)")
    view.add_argument("--force", action="store_true",
                      help="replace the outputs in a non-empty --out (refused without it)")
    view.add_argument("--no-serve", action="store_true",
                      help="only write DIR/scene.rrd (needs --out); show it later with "
                           "walter replay DIR/scene.rrd")
    from tools.cli.replay import add_viewer_options  # noqa: PLC0415

    add_viewer_options(view)
    view.set_defaults(func=run_view)
    presets = scene_sub.add_parser("presets", help="list the shipped scene specs")
    presets.set_defaults(func=run_presets)


def _add_build_options(parser) -> None:
    parser.add_argument("spec", metavar="SPEC",
                        help="a scene spec TOML file or the name of a preset (default = the paper's)")
    parser.add_argument("--seed", type=int, default=None,
                        help="layout seed (default: the spec's seed)")
    parser.add_argument("--ego-width", type=int, default=320, help="ego.png width, pixels")
    parser.add_argument("--ego-height", type=int, default=240, help="ego.png height, pixels")
    parser.add_argument("--views", type=int, default=8, metavar="N",
                        help="egocentric frames in views.png, walking the first --view-steps "
                             "steps with the visual routines on (0: no views.png)")
    parser.add_argument("--view-steps", type=int, default=240, metavar="STEPS",
                        help="decision steps of the walk views.png samples (<= 324)")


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


def _check_build_args(args) -> None:
    from scenes.spec import MAX_SEED  # noqa: PLC0415

    if args.seed is not None and not 0 <= args.seed <= MAX_SEED:
        raise UserError(f"--seed {args.seed}: must be an integer in 0..{MAX_SEED}")
    if min(args.ego_width, args.ego_height) < 8 or max(args.ego_width, args.ego_height) > 1280:
        raise UserError(f"--ego-width/--ego-height {args.ego_width}x{args.ego_height}: "
                         "must be in [8, 1280]")
    if not 0 <= args.views <= 32:
        raise UserError(f"--views {args.views}: must be in 0..32")
    if not 1 <= args.view_steps <= 324:
        raise UserError(f"--view-steps {args.view_steps}: must be in 1..324")


@dataclasses.dataclass
class _Built:
    """A scene built in memory (what `scene build` writes and `scene view` logs)."""

    env: object
    spec: object
    seed: int
    xml: str
    assets: dict
    layout: object
    top: object
    ego: object
    views: object = None           # views.png (contact sheet) or None
    geoms: object = None           # scene_views.SceneGeoms (for_view only)
    ego_pose: object = None        # scene_views.EyePose of ego.png (for_view only)
    walk: list = dataclasses.field(default_factory=list)    # [(rgb, EyePose)]
    tiles: list = dataclasses.field(default_factory=list)   # views.png's tiles


def _build(args, *, for_view: bool = False) -> _Built:
    """Load the spec, refuse colours the routines cannot separate, build and render the
    scene (top.png, ego.png, the walk of views.png) in memory; ``for_view`` also takes
    the scene's geoms, the cameras' poses and the single tiles. Close ``.env`` after."""
    from scenes.spec import load_spec  # noqa: PLC0415
    from tools.experiments import gl  # noqa: PLC0415

    gl.require_rendering()   # before mujoco / dm_control are imported
    from scenes import export  # noqa: PLC0415
    from scenes.appearance import vision_config  # noqa: PLC0415
    from scenes.env import make_env  # noqa: PLC0415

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
    built = _Built(env=env, spec=spec, seed=seed, xml=xml, assets=assets, layout=layout,
                   top=top, ego=ego)
    if for_view:
        from tools.experiments import scene_views  # noqa: PLC0415

        built.geoms = scene_views.scene_geoms(env)   # before the walk moves the humanoid
        built.ego_pose = scene_views.eye_pose(env, width=args.ego_width, height=args.ego_height)
    if args.views:
        from modules.vision import VisualRoutines  # noqa: PLC0415
        from tools.experiments.scene_views import walk_views  # noqa: PLC0415
        from tools.figures.vision import frames_sheet  # noqa: PLC0415

        poses = [] if for_view else None
        items = walk_views(env, VisualRoutines(vision), frames=args.views,
                           steps=args.view_steps, poses=poses)
        built.views = frames_sheet(items)
        if for_view:
            built.walk = [(item[0], pose) for item, pose in zip(items, poses)]
            built.tiles = [frames_sheet([item]) for item in items]
    return built


def run_build(args) -> int:
    from tools.experiments.io import check_new_run_dir, open_run_dir  # noqa: PLC0415

    _check_build_args(args)
    check_new_run_dir(args.out, force=args.force)
    b = _build(args)
    # everything above is validated and built in memory
    with open_run_dir(args.out, force=args.force, outputs=SCENE_OUTPUTS + tuple(b.assets)) as run_dir:
        _write(run_dir.path, b.spec, b.seed, b.xml, b.assets, b.top, b.ego, b.layout, b.views)
    b.env.close()
    print(f"wrote {Path(args.out) / 'scene.xml'} ({len(b.layout.litter_xy)} litter, "
          f"{len(b.layout.obstacle_xy)} obstacles), top.png, ego.png, "
          f"{'views.png, ' if b.views is not None else ''}layout.json")
    return 0


VIEW_OUTPUTS = ("scene.rrd",)


def run_view(args) -> int:
    from tools.cli.replay import check_port_options, serve, viewer_settings  # noqa: PLC0415
    from tools.experiments.io import check_new_run_dir, open_run_dir  # noqa: PLC0415

    _check_build_args(args)
    check_port_options(args)
    if args.no_serve and args.out is None:
        raise UserError("--no-serve: needs --out DIR (where scene.rrd is written)")
    if args.out is not None:
        check_new_run_dir(args.out, force=args.force)
    settings = None if args.no_serve else viewer_settings(args)  # ports taken: refused now
    b = _build(args, for_view=True)
    b.env.close()
    with contextlib.ExitStack() as stack:
        if args.out is None:
            out = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="walter-scene-")))
        else:
            out = stack.enter_context(open_run_dir(args.out, force=args.force,
                                                   outputs=VIEW_OUTPUTS)).path
        rrd = out / "scene.rrd"
        _record(rrd, b)
        layout = b.layout
        what = (f"{b.spec.path.name} seed {b.seed} "
                f"({len(layout.litter_xy)} litter, {len(layout.obstacle_xy)} obstacles)")
        if args.no_serve:
            print(f"wrote {rrd}: {what}; show it with: walter replay {rrd}")
            return 0
        web, bind, port, web_port = settings
        if args.out is not None:
            what = f"{rrd}, {what}"
        return serve([rrd], what, web=web, bind=bind, port=port, web_port=web_port,
                     prog="walter scene view")


def _record(rrd: Path, b: _Built) -> None:
    from tools.recording.scene import write_scene_recording  # noqa: PLC0415

    layout = b.layout
    description = (f"spec {b.spec.path}, seed {b.seed}: {len(layout.centerline) - 1} walkway "
                   f"pieces, {len(layout.litter_xy)} litter, {len(layout.obstacle_xy)} obstacles")
    write_scene_recording(rrd, geoms=b.geoms, top=b.top, ego=b.ego, ego_pose=b.ego_pose,
                          walk=b.walk, tiles=b.tiles, sheet=b.views, description=description,
                          recording_id=f"walter-scene-{b.spec.path.stem}-seed{b.seed}")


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
        "start_heading_rad": layout.start_heading,
        "curvature_per_m": None if layout.curvature is None else layout.curvature.tolist()})
