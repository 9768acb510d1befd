"""Standalone accuracy and cost measurement of the visual routines in the test scenes.

Random object layouts and camera poses from seeds (the routines' defaults were never
tuned on them), rendered with MuJoCo EGL at each requested resolution; prints a JSON
dict {"<H>x<W>": {"accuracy": evaluate(...), "within_10m": ..., "cost": ...}}.

    MUJOCO_GL=egl PYTHONPATH=. python tests/modules/vision_measure.py --scenes 10 --frames 40
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, os.path.dirname(__file__))

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from vision_scenes import Pose, SceneRenderer, scene_xml  # noqa: E402

from modules.vision import LITTER, OBSTACLE, ObjectRoutine, WalkwayRoutine, evaluate  # noqa: E402


def random_layout(rng: np.random.Generator, n_each: int = 10):
    """Litter and obstacle world (x, y) arrays (n_each, 2), >= 0.6 m apart."""
    pts: list = []
    while len(pts) < 2 * n_each:
        p = np.array([rng.uniform(-2.0, 30.0), rng.uniform(-4.0, 4.0)])
        if all(np.hypot(*(p - q)) > 0.6 for q in pts):
            pts.append(p)
    pts = np.array(pts)
    return pts[:n_each], pts[n_each:]


def random_pose(rng: np.random.Generator) -> Pose:
    """An avatar pose near the walkway start with a jittered head camera."""
    return Pose(x_m=rng.uniform(-1.0, 4.0), y_m=float(np.clip(rng.normal(0, 0.8), -2.5, 2.5)),
                heading_rad=np.deg2rad(rng.uniform(-60, 60)),
                cam_offset=(rng.uniform(0.0, 0.15), 0.0, rng.uniform(1.5, 1.7)),
                pitch_deg=rng.uniform(15, 25), yaw_deg=rng.uniform(-5, 5),
                roll_deg=rng.uniform(-2, 2))


def nearest_visible(pose: Pose, xy_world: np.ndarray, visible_px: np.ndarray,
                    min_px: int = 1) -> np.ndarray:
    """True (distance_m, angle_rad) of the nearest object with >= min_px visible pixels.

    Visibility comes from a MuJoCo segmentation render (occlusion and borders included);
    NaN when no object of the class is visible.
    """
    d, a = pose.egocentric(xy_world)
    vis = visible_px >= min_px
    if not vis.any():
        return np.full(2, np.nan)
    k = np.flatnonzero(vis)[np.argmin(d[vis])]
    return np.array([d[k], a[k]])


def run(scenes: int, frames: int, seed: int, size: tuple[int, int]) -> dict:
    """Accuracy (evaluate dict) and cost (ms per frame) at one resolution (H, W)."""
    routines = {"litter": ObjectRoutine(LITTER), "obstacle": ObjectRoutine(OBSTACLE)}
    walk = WalkwayRoutine()
    est = {k: [] for k in ("litter", "obstacle", "walkway")}
    truth = {k: [] for k in est}
    t_render = t_vision = 0.0
    for child in np.random.SeedSequence(seed).spawn(scenes):
        rng = np.random.default_rng(child)
        lit, obs = random_layout(rng)
        scene = SceneRenderer(scene_xml(lit, obs), height=size[0], width=size[1])
        for _ in range(frames):
            pose = random_pose(rng)
            t0 = time.perf_counter()
            rgb = scene.render(pose)
            t1 = time.perf_counter()
            pos, rot = pose.camera_in_ground()
            hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
            ms = {k: r.measure(rgb, scene.intrinsics, pos, rot, hsv=hsv) for k, r in routines.items()}
            ms["walkway"] = walk.measure(rgb, scene.intrinsics, pos, rot, hsv=hsv)
            t_vision += time.perf_counter() - t1
            t_render += t1 - t0
            seg = scene.segmentation(pose)
            for k, xy in (("litter", lit), ("obstacle", obs)):
                truth[k].append(nearest_visible(pose, xy, scene.visible_pixels(pose, k, seg)))
            walk_seen = scene.visible_pixels(pose, "walkway", seg)[0] >= 20
            truth["walkway"].append(np.array([pose.y_m, pose.heading_rad]) if walk_seen
                                    else np.full(2, np.nan))
            for k in est:
                est[k].append(ms[k])
        scene.close()
    truth = {k: np.array(v) for k, v in truth.items()}
    acc = evaluate(est, truth)
    near = {}
    for k in ("litter", "obstacle"):
        # the target set: in the field of view (|angle| < 50 deg) within 10 m
        sel = ~((truth[k][:, 0] > 10.0) | (np.abs(truth[k][:, 1]) >= np.deg2rad(50)))
        near[k] = evaluate({k: [m for m, s in zip(est[k], sel) if s]}, {k: truth[k][sel]})[k]
    n = scenes * frames
    return {"accuracy": acc, "within_10m": near,
            "cost": {"render_ms": 1e3 * t_render / n, "routines_ms": 1e3 * t_vision / n,
                     "ratio_routines_to_render": t_vision / t_render}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=10)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--sizes", default="96x128,120x160", help="comma-separated HxW")
    ap.add_argument("--out", default="", help="write the JSON here too")
    args = ap.parse_args(argv)
    res = {}
    for s in args.sizes.split(","):
        h, w = (int(x) for x in s.split("x"))
        res[s] = run(args.scenes, args.frames, args.seed, (h, w))
    text = json.dumps(res, indent=1)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
