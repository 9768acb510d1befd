"""``walter eval-vision``: accuracy of the visual routines on rendered walks (issue 4).

Writes DIR/vision.json (metrics per routine, distance bands, the issue targets with
pass/fail), DIR/errors.png (estimate vs truth per routine), DIR/run.rrd (the same per
frame, for Rerun) and DIR/frames.png (a contact
sheet of annotated frames). See tools/eval_vision.py for the walk and the ground truth.
"""
from __future__ import annotations

import io

import numpy as np

from tools.experiments import io as wio
from tools.cli.args import add_dataclass_args, dataclass_from_args
from tools.experiments.eval_vision import FOV_HALF_DEG, NEAR_M, OBJECTS, EvalVisionConfig

_STRIP_PX = 40
"""Height of the black strip under each annotated frame holding the truth text."""


def register(sub) -> None:
    parser = sub.add_parser(
        "eval-vision", help="measure the visual routines against ground truth on rendered walks",
        description="Walks the avatar through generated scenes, runs the litter, obstacle and "
                    "walkway routines on every egocentric frame and compares them with the "
                    "simulator's ground truth; writes vision.json, errors.png and frames.png.")
    add_dataclass_args(parser, EvalVisionConfig)
    parser.add_argument("--out", default="runs/eval_vision",
                        help="output folder (default: runs/eval_vision)")
    parser.set_defaults(func=run)


def run(args) -> int:
    from scenes.spec import load_spec  # noqa: PLC0415
    from tools.experiments.eval_vision import summarise, walk_scenes  # noqa: PLC0415

    cfg = dataclass_from_args(EvalVisionConfig, args)
    load_spec(cfg.preset)  # unknown preset / bad spec: ValueError before anything is written
    out = wio.prepare_out_dir(args.out)
    rec, cost, seeds = walk_scenes(cfg)
    report = summarise(cfg, rec, cost, seeds)
    errors_figure(rec, out / "errors.png", title=f"{cfg.scenes} scenes x {cfg.frames} frames, "
                  f"preset {cfg.preset}, seed {cfg.seed}, {cfg.width}x{cfg.height}")
    wio.write_bytes(out / "frames.png", _png(frames_sheet(rec.sheet_items())))
    record(out / "run.rrd", cfg, rec)
    wio.write_json(out / "vision.json", report)
    print(format_table(report))
    print(f"wrote {out / 'vision.json'}, {out / 'errors.png'}, {out / 'frames.png'}, {out / 'run.rrd'}")
    return 0


QUANTITIES = {"litter": ("distance_m", "angle_rad"), "obstacle": ("distance_m", "angle_rad"),
              "walkway": ("offset_m", "heading_rad")}


def record(path, cfg, rec) -> None:
    """run.rrd: the config and, per routine, estimate and ground truth of both state
    quantities over the frame index (timeline ``step``; NaN where not seen / absent)."""
    from tools.recording.sink import RerunSink  # noqa: PLC0415  (rerun only when recording)

    with RerunSink(path, application_id="walter_eval_vision", blueprint=None) as sink:
        sink.log_config(cfg)
        for name, (q0, q1) in QUANTITIES.items():
            est = np.where(rec.seen[name][:, None], rec.est[name], np.nan)
            truth = rec.truth[name]
            frames = np.arange(len(est))
            sink.log_curves(f"vision/{name}", "step", frames, {
                f"estimate/{q0}": est[:, 0], f"estimate/{q1}": est[:, 1],
                f"truth/{q0}": truth[:, 0], f"truth/{q1}": truth[:, 1],
                "seen": rec.seen[name].astype(float)})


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


def _png(image: np.ndarray) -> bytes:
    import cv2  # noqa: PLC0415

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(image[..., ::-1]))
    if not ok:
        raise OSError("PNG encoding failed")
    return buf.tobytes()


def _truth_text(truth: dict) -> list[str]:
    def obj(k):
        d, a = truth[k]
        return f"{k[:3]} {d:.1f}m {np.rad2deg(a):+.0f}d" if np.isfinite(d) else f"{k[:3]} none"
    off, hd = truth["walkway"]
    walk = f"walk off {off:+.2f}m hd {np.rad2deg(hd):+.0f}d" if np.isfinite(off) else "walk none"
    return [f"true {obj('litter')}  {obj('obstacle')}", f"true {walk}"]


def frames_sheet(items: list[tuple], *, cols: int = 4) -> np.ndarray:
    """Contact sheet (uint8 RGB) of annotated frames, each with its truth and tag below."""
    import cv2  # noqa: PLC0415

    from modules.vision import annotate, contact_sheet  # noqa: PLC0415

    tiles = []
    for rgb, ms, truth, tag in items:
        img = annotate(rgb, ms, scale=3)
        strip = np.zeros((_STRIP_PX, img.shape[1], 3), np.uint8)
        for j, text in enumerate([tag, *_truth_text(truth)]):
            colour = (255, 90, 90) if text.startswith("WORST") else (235, 235, 235)
            cv2.putText(strip, text, (3, 11 + 12 * j), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                        colour, 1, cv2.LINE_AA)
        tile = np.concatenate([img, strip], axis=0)
        tile[:, -1] = tile[-1, :] = 60  # thin grey separators
        tiles.append(tile)
    return contact_sheet(tiles, cols=min(cols, len(tiles)))


def _scatter(ax, truth, est, seen, sel, unit: str, title: str, *, log: bool = False,
             sel_label: str = f"in FOV, < {NEAR_M:g} m") -> None:
    """Estimate vs truth of one quantity; sel (N,) bool points in colour, misses as ticks."""
    ok = seen & np.isfinite(truth)
    if (ok & ~sel).any():
        ax.scatter(truth[ok & ~sel], est[ok & ~sel], s=5, c="0.6", alpha=0.6, lw=0, label="other")
    ax.scatter(truth[ok & sel], est[ok & sel], s=5, c="tab:blue", alpha=0.7, lw=0,
               label=sel_label)
    present = np.isfinite(truth)
    if ok.any():
        lo, hi = np.nanmin(np.r_[truth[ok], est[ok]]), np.nanmax(np.r_[truth[ok], est[ok]])
        ax.plot([lo, hi], [lo, hi], "k-", lw=0.6)
    if log:
        from matplotlib import ticker  # noqa: PLC0415

        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(ticker.FormatStrFormatter("%g"))
            axis.set_minor_formatter(ticker.NullFormatter())
    miss = present & ~seen
    if miss.any():  # misses as ticks along the bottom
        ax.plot(truth[miss], np.full(miss.sum(), ax.get_ylim()[0]), "r|", ms=8, label="missed")
    ax.set_xlabel(f"truth ({unit})")
    ax.set_ylabel(f"estimate ({unit})")
    ax.set_title(f"{title}  (n={int(present.sum())}, missed {int(miss.sum())})", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", markerscale=2)


def errors_figure(rec, path, *, title: str = "") -> None:
    """2 x 3 scatter of estimate vs truth: objects distance / angle, walkway offset / heading."""
    from tools.figures import common as figures  # noqa: PLC0415  (sets the Agg backend)

    plt = figures.plt
    fig, axes = plt.subplots(2, 3, figsize=(14, 8.5))
    for col, k in enumerate(OBJECTS):
        t, e, seen = rec.truth[k], rec.est[k], rec.seen[k]
        with np.errstate(invalid="ignore"):
            sel = (t[:, 0] < NEAR_M) & (np.abs(t[:, 1]) < np.deg2rad(FOV_HALF_DEG))
        _scatter(axes[0, col], t[:, 0], e[:, 0], seen, sel, "m", f"{k} distance", log=True)
        _scatter(axes[1, col], np.rad2deg(t[:, 1]), np.rad2deg(e[:, 1]), seen, sel, "deg",
                 f"{k} angle")
    t, e, seen = rec.truth["walkway"], rec.est["walkway"], rec.seen["walkway"]
    allsel = np.ones(len(t), bool)
    _scatter(axes[0, 2], t[:, 0], e[:, 0], seen, allsel, "m", "walkway offset",
             sel_label="walkway visible")
    _scatter(axes[1, 2], np.rad2deg(t[:, 1]), np.rad2deg(e[:, 1]), seen, allsel, "deg",
             "walkway heading", sel_label="walkway visible")
    fig.suptitle(f"visual routines: estimate vs ground truth — {title}", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    wio.write_bytes(path, buf.getvalue())
