"""Accuracy of the visual routines on real rendered walks through generated sidewalks.

For each of ``scenes`` scenes (layout seeds derived from ``seed``; the routines were
developed on other seeds) the avatar walks one episode of ``frames`` decision steps with
its real gait: half of the steps a random heading command, half the command steering
back to the walkway. Before each frame the gaze is chosen: look ahead (the default
pitched camera), fixate a random object 1-8 m ahead, or point head and eye at a random
ground point (random head/eye pointing). Every frame is one egocentric RGB render, on
which all three routines run (walkway heading prior 0: no truth leaks in).

Ground truth (``GROUND_TRUTH``): the nearest object of each class that has at least one
pixel in a segmentation render of the same frame (partially visible and occluded-but-
peeking objects count; objects out of view or fully hidden do not), its distance and
bearing from ``scenes.layout.egocentric``; the walkway pose from ``task.ground_truth``
whenever any walkway pixel is visible. No visible object / walkway = nothing to see.
"""
from __future__ import annotations

import dataclasses
import heapq
import sys
import time

import numpy as np
from tqdm import tqdm

from modules.constants import ACTIONS_DEG as CONSTANT_ACTIONS_DEG
from modules.constants import MODULES as ROUTINE_NAMES
from tools.experiments.render import camera_in_ground
from modules.errors import UserError

GAZE_MODES = ("ahead", "fixate", "random")
OBJECTS = ("litter", "obstacle")
ACTIONS_DEG = np.array(CONSTANT_ACTIONS_DEG)
FOV_HALF_DEG = 50.0
NEAR_M = 10.0
GROUND_TRUTH = ("objects: the nearest object of the class with >= 1 pixel in a segmentation "
                "render of the same frame (distance, bearing from scenes.layout.egocentric); "
                "walkway: task.ground_truth pose whenever >= 1 walkway pixel is visible")
TARGETS = (  # (routine, metric, subset, comparison, threshold)
    ("litter", "bin_within_1", "fov_within_10m", ">=", 0.95),
    ("litter", "angle_error_deg_median", "fov_within_10m", "<=", 2.0),
    ("obstacle", "bin_within_1", "fov_within_10m", ">=", 0.95),
    ("obstacle", "angle_error_deg_median", "fov_within_10m", "<=", 2.0),
    ("walkway", "offset_error_m_median", "all", "<=", 0.15),
    ("walkway", "heading_error_deg_median", "all", "<=", 3.0),
)


@dataclasses.dataclass(frozen=True, kw_only=True)
class EvalVisionConfig:
    """What ``walter eval-vision`` renders and measures."""

    scenes: int = 10
    """Number of generated scenes (one walk each)."""
    frames: int = 100
    """Frames (decision steps) rendered along the walk in each scene, 1..325."""
    seed: int = 20261213
    """Seed from which the scene layouts, actions and gazes are derived."""
    scene: str = "default"
    """Scene spec: a preset name (walter scene presets) or a TOML file."""
    width: int = 128
    """Egocentric image width, pixels."""
    height: int = 96
    """Egocentric image height, pixels."""
    fixate_fraction: float = 0.3
    """Fraction of frames fixating a random object 1-8 m ahead (when there is one)."""
    random_gaze_fraction: float = 0.2
    """Fraction of frames pointing head and eye at a random ground point 1.5-12 m away."""
    sheet_frames: int = 16
    """Annotated frames in frames.png (a quarter of them the worst frames)."""

    def __post_init__(self) -> None:
        if self.scenes < 1:
            raise UserError(f"scenes={self.scenes!r}: must be an integer >= 1")
        if not 1 <= self.frames <= 325:
            raise UserError(f"frames={self.frames!r}: must be an integer in [1, 325] "
                             "(one episode's walk; use more scenes for more frames)")
        if self.seed < 0:
            raise UserError(f"seed={self.seed!r}: must be an integer >= 0")
        if not (8 <= self.width <= 1280 and 8 <= self.height <= 960):
            raise UserError(f"width={self.width!r}, height={self.height!r}: must be in "
                             "[8, 1280] x [8, 960] pixels")
        fix, rnd = self.fixate_fraction, self.random_gaze_fraction
        if not (0 <= fix <= 1 and 0 <= rnd <= 1 and fix + rnd <= 1):
            raise UserError(f"fixate_fraction={fix!r}, random_gaze_fraction={rnd!r}: must be "
                             "in [0, 1] with a sum <= 1")
        if self.sheet_frames < 1:
            raise UserError(f"sheet_frames={self.sheet_frames!r}: must be an integer >= 1")


def prop_geoms(env, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """(geom ids (G,), owning prop index (G,)) of the props of ``kind`` in layout order."""
    ids, owner = [], []
    for i, prop in enumerate(env.task.arena.props(kind)):
        gids = np.atleast_1d(env.physics.bind(prop.geoms).element_id)
        ids.extend(int(g) for g in gids)
        owner.extend([i] * gids.size)
    return np.array(ids, dtype=int), np.array(owner, dtype=int)


def visible_truth(env, seg: np.ndarray, geoms: dict) -> dict[str, np.ndarray]:
    """Ground truth of one frame from its segmentation render seg (H, W, 2).

    Returns {routine: (2,) truth, NaN when nothing is visible} and, for the object
    classes, "<kind>_visible": (M, 2) [distance_m, angle_rad] of every visible object,
    nearest first (row 0 = the truth).
    """
    from scenes import layout as layout_lib  # noqa: PLC0415

    task, physics = env.task, env.physics
    ids = seg[..., 0][seg[..., 1] == 5]  # mjOBJ_GEOM
    counts = np.bincount(ids[ids >= 0], minlength=physics.model.ngeom)
    xy, h = task.avatar.xy(physics), task.avatar.heading_rad(physics)
    layout = task.arena.layout
    out = {}
    for kind, objs in (("litter", layout.litter_xy), ("obstacle", layout.obstacle_xy)):
        gids, owner = geoms[kind]
        vis = np.bincount(owner, weights=counts[gids], minlength=len(objs)) > 0
        d, a = layout_lib.egocentric(xy, h, objs)
        order = np.flatnonzero(vis)[np.argsort(d[vis])]
        out[f"{kind}_visible"] = np.stack([d[order], a[order]], axis=1)
        out[kind] = out[f"{kind}_visible"][0] if len(order) else np.full(2, np.nan)
    seen = counts[geoms["walkway"]].sum() > 0
    out["walkway"] = task.ground_truth(physics)["walkway"] if seen else np.full(2, np.nan)
    return out


def picked_other(value: np.ndarray, visible: np.ndarray) -> float:
    """Distance gap (m) to the visible object an estimate (2,) [d, a] is closest to on the
    ground, when that is NOT the nearest one (visible row 0); NaN when it is."""
    if len(visible) < 2:
        return np.nan
    def ground(p):
        return np.stack([p[..., 0] * np.cos(p[..., 1]), p[..., 0] * np.sin(p[..., 1])], -1)
    j = int(np.argmin(np.linalg.norm(ground(visible) - ground(value), axis=1)))
    return float(visible[j, 0] - visible[0, 0]) if j else np.nan


def choose_action(env, rng: np.random.Generator) -> int:
    """A random action, or (half the time) the one steering back to the walkway."""
    if rng.random() < 0.5:
        return int(rng.integers(len(ACTIONS_DEG)))
    off, head = env.task.ground_truth(env.physics)["walkway"]
    want = np.rad2deg(-0.6 * head - 0.25 * off)
    return int(np.argmin(np.abs(ACTIONS_DEG - want)))


def choose_gaze(env, rng: np.random.Generator, cfg: EvalVisionConfig) -> str:
    """Point the gaze for the next frame; returns the mode used (one of GAZE_MODES)."""
    from scenes import layout as layout_lib  # noqa: PLC0415

    avatar, physics, layout = env.task.avatar, env.physics, env.task.arena.layout
    xy, h = avatar.xy(physics), avatar.heading_rad(physics)
    u = rng.random()
    if u < cfg.fixate_fraction:
        objs = np.r_[layout.litter_xy, layout.obstacle_xy]
        d, a = layout_lib.egocentric(xy, h, objs)
        near = np.flatnonzero((d < 8.0) & (d > 1.0) & (np.abs(a) < np.deg2rad(60)))
        if len(near):
            avatar.look_at(physics, np.r_[objs[rng.choice(near)], 0.25])
            return "fixate"
    elif u < cfg.fixate_fraction + cfg.random_gaze_fraction:
        r, yaw = rng.uniform(1.5, 12.0), h + np.deg2rad(rng.uniform(-50.0, 50.0))
        avatar.look_at(physics, np.r_[xy + r * np.array([np.cos(yaw), np.sin(yaw)]), 0.0])
        return "random"
    avatar.look_ahead(physics)
    return "ahead"


def _frame_score(est: dict, seen: dict, truth: dict) -> float:
    """How bad a frame is, in units of the targets (> 1 = worse than a target)."""
    score = 0.0
    for k in OBJECTS:
        d, a = truth[k]
        if not (d < NEAR_M and abs(a) < np.deg2rad(FOV_HALF_DEG)):
            continue
        err = abs(np.rad2deg(np.angle(np.exp(1j * (est[k][1] - a))))) if seen[k] else 20.0
        score = max(score, err / 2.0)
    if np.isfinite(truth["walkway"]).all():
        if not seen["walkway"]:
            return max(score, 10.0)
        e, t = est["walkway"], truth["walkway"]
        score = max(score, abs(e[0] - t[0]) / 0.15,
                    abs(np.rad2deg(np.angle(np.exp(1j * (e[1] - t[1]))))) / 3.0)
    return float(score)


class _Recorder:
    """Per-frame arrays of every routine plus the frames kept for the contact sheet."""

    def __init__(self, total: int, cfg: EvalVisionConfig) -> None:
        n = total
        self.est = {k: np.zeros((n, 2)) for k in ROUTINE_NAMES}
        self.sigma = {k: np.ones((n, 2)) for k in ROUTINE_NAMES}
        self.seen = {k: np.zeros(n, bool) for k in ROUTINE_NAMES}
        self.truth = {k: np.full((n, 2), np.nan) for k in ROUTINE_NAMES}
        self.nearest = {k: np.full((n, 2), np.nan) for k in OBJECTS}
        self.other_gap = {k: np.full(n, np.nan) for k in OBJECTS}
        self.gaze = np.empty(n, dtype=object)
        n_worst = cfg.sheet_frames // 4
        self.spaced = set(np.linspace(0, n - 1, cfg.sheet_frames - n_worst).round().astype(int))
        self.n_worst = n_worst
        self.kept: dict[int, tuple] = {}
        self.worst: list[tuple] = []  # min-heap of (score, index, tile data)

    def add(self, i: int, ms: dict, truth: dict, nearest: dict, gaze: str, tag: str, rgb) -> None:
        for k in ROUTINE_NAMES:
            m = ms[k]
            self.seen[k][i] = m.seen
            if m.seen:
                self.est[k][i] = m.value
                self.sigma[k][i] = np.sqrt(np.diag(m.covariance))
            self.truth[k][i] = truth[k]
        for k in OBJECTS:
            self.nearest[k][i] = nearest[k]
            if ms[k].seen:
                self.other_gap[k][i] = picked_other(ms[k].value, truth[f"{k}_visible"])
        self.gaze[i] = gaze
        item = (rgb, ms, truth, tag)
        if i in self.spaced:
            self.kept[i] = item
        elif self.n_worst:
            score = _frame_score({k: m.value for k, m in ms.items()},
                                 {k: m.seen for k, m in ms.items()}, truth)
            entry = (score, i, item)
            if len(self.worst) < self.n_worst:
                heapq.heappush(self.worst, entry)
            elif score > self.worst[0][0]:
                heapq.heapreplace(self.worst, entry)

    def sheet_items(self) -> list[tuple]:
        """[(rgb, measurements, truth, tag)]: evenly spaced frames, then the worst ones."""
        spaced = [self.kept[i] for i in sorted(self.kept)]
        worst = sorted(self.worst, key=lambda e: -e[0])
        return spaced + [(r, m, t, f"WORST x{s:.1f} {tag}") for s, _, (r, m, t, tag) in worst]


def walk_scenes(cfg: EvalVisionConfig, *, progress: bool = True) -> tuple[_Recorder, dict, list]:
    """Render and measure cfg.scenes x cfg.frames frames.

    Returns (recorder, cost {"render" | "all_three" | routine: [seconds per frame]},
    scene seeds).
    """
    from avatar.camera import EgoCamera, apply_fast_render_settings  # noqa: PLC0415
    from scenes import make_env  # noqa: PLC0415
    from scenes.spec import load_spec  # noqa: PLC0415

    from modules.vision import VisualRoutines  # noqa: PLC0415 (OpenCV only when measuring)
    from scenes.appearance import vision_config  # noqa: PLC0415

    spec = load_spec(cfg.scene)
    vision = VisualRoutines(vision_config(spec))
    rec = _Recorder(cfg.scenes * cfg.frames, cfg)
    cost: dict[str, list[float]] = {k: [] for k in ("render", "all_three", *ROUTINE_NAMES)}
    seeds = []
    bar = tqdm(total=cfg.scenes * cfg.frames, desc="eval-vision", unit="frame",
               file=sys.stderr, disable=not progress, dynamic_ncols=True)
    for s, child in enumerate(np.random.SeedSequence(cfg.seed).spawn(cfg.scenes)):
        rng = np.random.default_rng(child)
        seeds.append(int(rng.integers(2**31)))
        env = make_env(spec, seed=seeds[-1])
        env.reset()
        apply_fast_render_settings(env.physics.model)
        cam = EgoCamera(env.physics, env.task.avatar, width=cfg.width, height=cfg.height,
                        segmentation=True)
        geoms = {k: prop_geoms(env, k) for k in OBJECTS}
        names = [env.physics.model.id2name(g, "geom") or "" for g in range(env.physics.model.ngeom)]
        geoms["walkway"] = np.array([g for g, n in enumerate(names) if n.startswith("walkway/")], int)
        if not len(geoms["walkway"]):
            raise UserError(f"scene={cfg.scene!r}: the scene has no 'walkway/' geoms")
        for f in range(cfg.frames):
            env.step(choose_action(env, rng))
            gaze = choose_gaze(env, rng, cfg)
            rgb, ms = _measure(vision, cam, env, cost)
            truth = visible_truth(env, cam.render_segmentation(), geoms)
            gt = env.task.ground_truth(env.physics)
            nearest = {"litter": gt["nearest_litter"], "obstacle": gt["nearest_obstacle"]}
            rec.add(s * cfg.frames + f, ms, truth, nearest, gaze, f"s{s} f{f} {gaze}", rgb)
            bar.update()
        cam.close()
        env.close()
    bar.close()
    return rec, cost, seeds


def _measure(vision, cam, env, cost: dict) -> tuple[np.ndarray, dict]:
    """(rgb (H, W, 3) uint8, {routine: Measurement}) of one rendered frame; adds the render
    and routine times (all three together, then each alone) to ``cost``."""
    t0 = time.perf_counter()
    rgb = cam.render()
    t1 = time.perf_counter()
    pose = camera_in_ground(cam, env.task.avatar, env.physics)
    k = cam.intrinsics()
    ms = vision.measure_all(rgb, k, *pose)
    t2 = time.perf_counter()
    cost["render"].append(t1 - t0)
    cost["all_three"].append(t2 - t1)
    for name in ROUTINE_NAMES:  # one routine alone, as in a gaze step
        t3 = time.perf_counter()
        vision.measure(name, rgb, k, *pose)
        cost[name].append(time.perf_counter() - t3)
    return rgb, ms


def _in_fov_near(truth: np.ndarray) -> np.ndarray:
    """(N,) bool: truth present, closer than NEAR_M and inside the angle field of view."""
    with np.errstate(invalid="ignore"):
        return (truth[:, 0] < NEAR_M) & (np.abs(truth[:, 1]) < np.deg2rad(FOV_HALF_DEG))


def _routine_block(rec: _Recorder, k: str) -> dict:
    """evaluate_arrays metrics of routine k, plus the fov_within_10m subset (objects),
    a by_gaze breakdown and, for objects, how often the nearest object was hidden."""
    args = (rec.est[k], rec.seen[k], rec.truth[k])
    kind = "walkway" if k == "walkway" else k
    from modules.vision import evaluate_arrays  # noqa: PLC0415

    out = evaluate_arrays(kind, *args, sigma=rec.sigma[k])
    if k in OBJECTS:
        sel = _in_fov_near(rec.truth[k])
        sub = evaluate_arrays(kind, *(a[sel] for a in args), sigma=rec.sigma[k][sel])
        sub.pop("bands")
        out["fov_within_10m"] = sub
        for block, rows in ((out, np.ones(len(sel), bool)), (sub, sel)):
            det = rows & rec.seen[k] & np.isfinite(rec.truth[k][:, 0])
            gap = rec.other_gap[k][det]
            other = np.isfinite(gap)
            block["picked_other_rate"] = float(other.mean()) if det.any() else None
            block["picked_other_gap_m_median"] = float(np.median(gap[other])) if other.any() else None
        present = np.isfinite(rec.truth[k][:, 0])
        hidden = present & (rec.nearest[k][:, 0] < rec.truth[k][:, 0] - 1e-9)
        out["nearest_hidden_rate"] = float(hidden.sum() / present.sum()) if present.any() else None
    out["by_gaze"] = {}
    for mode in GAZE_MODES:
        sel = rec.gaze == mode
        if sel.any():
            block = evaluate_arrays(kind, *(a[sel] for a in args))
            block.pop("bands")
            out["by_gaze"][mode] = block
    return out


def targets_block(report: dict) -> dict:
    """{"<routine>_<metric>": {target, subset, measured, margin, n, pass}} for each issue
    target; margin > 0 = met with that much room, < 0 = missed by that much."""
    out = {}
    for k, metric, subset, op, thr in TARGETS:
        block = report[k] if subset == "all" else report[k][subset]
        value = block[metric]
        ok = value is not None and (value >= thr if op == ">=" else value <= thr)
        label = ("truth seen, distance < 10 m, |angle| < 50 deg" if subset == "fov_within_10m"
                 else "walkway visible")
        margin = None if value is None else (value - thr if op == ">=" else thr - value)
        out[f"{k}_{metric}"] = {"target": f"{op} {thr:g}", "subset": label, "measured": value,
                                "margin": margin, "n": block["n"], "pass": bool(ok)}
    return out


def summarise(cfg: EvalVisionConfig, rec: _Recorder, cost: dict, seeds: list[int]) -> dict:
    """The vision.json content (see docs/vision.md)."""
    n = cfg.scenes * cfg.frames
    report: dict = {"config": dataclasses.asdict(cfg), "scene_seeds": seeds,
                    "ground_truth": GROUND_TRUTH, "n_frames": n,
                    "gaze_frames": {m: int((rec.gaze == m).sum()) for m in GAZE_MODES}}
    for k in ROUTINE_NAMES:
        report[k] = _routine_block(rec, k)
    report["targets"] = targets_block(report)
    report["all_targets_pass"] = all(t["pass"] for t in report["targets"].values())
    med = {k: float(np.median(v)) for k, v in cost.items()}  # the median skips GL warm-up
    report["cost"] = {"per_frame": "median", "render_ms": 1e3 * med["render"],
                      **{f"{k}_ms": 1e3 * med[k] for k in ("all_three", *ROUTINE_NAMES)},
                      **{f"{k}_to_render": med[k] / med["render"]
                         for k in ("all_three", *ROUTINE_NAMES)}}
    return report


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
