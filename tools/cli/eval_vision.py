"""``walter eval-vision``: accuracy of the visual routines on rendered walks (issue 4).

Writes DIR/vision.json (metrics per routine, distance bands, the issue targets with
pass/fail), DIR/errors.png (estimate vs truth per routine), DIR/run.rrd (the same per
frame, for Rerun) and DIR/frames.png (a contact
sheet of annotated frames). See tools/experiments/eval_vision.py for the walk and the ground truth.
"""
from __future__ import annotations

from tools.experiments import io as wio
from tools.cli.args import add_dataclass_args, dataclass_from_args
from tools.cli.hints import command, next_commands
from tools.experiments.eval_vision import OBJECTS, EvalVisionConfig

def register(sub) -> None:
    parser = sub.add_parser(
        "eval-vision", help="measure the visual routines against ground truth on rendered walks",
        description="Walks the avatar through generated scenes, runs the litter, obstacle and "
                    "walkway routines on every egocentric frame and compares them with the "
                    "simulator's ground truth; writes vision.json, errors.png and frames.png.")
    add_dataclass_args(parser, EvalVisionConfig)
    parser.add_argument("--out", default="runs/eval_vision",
                        help="output folder (default: runs/eval_vision)")
    parser.add_argument("--force", action="store_true",
                        help="replace the outputs in a non-empty --out (refused without it)")
    parser.set_defaults(func=run)


OUTPUTS = ("vision.json", "errors.png", "frames.png", "run.rrd")


def run(args) -> int:
    cfg = dataclass_from_args(EvalVisionConfig, args)
    wio.check_new_run_dir(args.out, force=args.force)
    from scenes.spec import load_spec  # noqa: PLC0415
    from tools.experiments import gl  # noqa: PLC0415

    gl.require_rendering()
    from scenes.appearance import vision_config  # noqa: PLC0415

    # unknown preset / bad spec / colours the routines cannot separate: UserError before
    # anything is written
    vision_config(load_spec(cfg.scene))
    with wio.open_run_dir(args.out, force=args.force, outputs=OUTPUTS) as run_dir:
        _run(cfg, run_dir.path)
    return 0


def _run(cfg: EvalVisionConfig, out) -> None:
    from tools.experiments.eval_vision import record, summarise, walk_scenes  # noqa: PLC0415
    from tools.figures import vision as vision_figures  # noqa: PLC0415

    rec, cost, seeds = walk_scenes(cfg)
    report = summarise(cfg, rec, cost, seeds)
    vision_figures.errors_figure(rec, out / "errors.png", title=(
        f"{cfg.scenes} scenes x {cfg.frames} frames, scene {cfg.scene}, seed {cfg.seed}, "
        f"{cfg.width}x{cfg.height}"))
    vision_figures.frames_png(rec.sheet_items(), out / "frames.png")
    record(out / "run.rrd", cfg, rec)
    wio.write_json(out / "vision.json", report)
    print(format_table(report))
    print(f"wrote {out / 'vision.json'}, {out / 'errors.png'}, {out / 'frames.png'}, {out / 'run.rrd'}")
    print(next_commands([(command("replay", out), "estimates against ground truth in the Rerun viewer")]))


def _fmt(x, spec: str = ".3f") -> str:
    return "-" if x is None else format(x, spec)


def format_table(report: dict) -> str:
    """Plain-text table: overall metrics per routine, then the targets with pass/fail."""
    rows = [f"{'routine':<22}{'n':>6}{'detect':>8}{'bin=':>7}{'bin±1':>7}"
            f"{'ang/off med':>12}{'p90':>8}{'dist/hd med':>12}{'p90':>8}"]
    blocks = [(k, report[k]) for k in ("litter", "obstacle", "walkway")]
    blocks += [(f"{k} fov<10m", report[k]["fov_within_10m"]) for k in OBJECTS]
    for name, b in blocks:
        if name.startswith("walkway"):
            e1, e2 = "offset_error_m", "heading_error_deg"
        else:
            e1, e2 = "angle_error_deg", "distance_error_m"
        rows.append(f"{name:<22}{b['n']:>6}{_fmt(b['detection_rate']):>8}{_fmt(b['bin_exact']):>7}"
                    f"{_fmt(b['bin_within_1']):>7}{_fmt(b[e1 + '_median']):>12}"
                    f"{_fmt(b[e1 + '_p90']):>8}{_fmt(b[e2 + '_median']):>12}{_fmt(b[e2 + '_p90']):>8}")
    rows.append("(objects: angle deg, distance m; walkway: offset m, heading deg)")
    for k in OBJECTS:
        sub = report[k]["fov_within_10m"]
        rows.append(f"{k} fov<10m: picked another visible object in {_fmt(sub['picked_other_rate'])}"
                    f" of detections (median distance gap {_fmt(sub['picked_other_gap_m_median'], '.2f')} m)")
    for name, t in report["targets"].items():
        rows.append(f"target {name:<40} {t['target']:>8}  measured {_fmt(t['measured'], '.4f'):>8}"
                    f"  n={t['n']:<5} {'PASS' if t['pass'] else 'FAIL'}")
    c = report["cost"]
    rows.append(f"cost per frame: render {c['render_ms']:.2f} ms; all three {c['all_three_to_render']:.2f}x"
                f" render; litter {c['litter_to_render']:.2f}x, obstacle {c['obstacle_to_render']:.2f}x,"
                f" walkway {c['walkway_to_render']:.2f}x")
    return "\n".join(rows)


