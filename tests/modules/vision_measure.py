"""Standalone accuracy and cost measurement of the visual routines in the test scenes.

Random object layouts and camera poses from seeds (the routines' defaults were never
tuned on them), rendered with MuJoCo EGL at each requested resolution; prints a JSON
dict {"<H>x<W>": {"accuracy": evaluate(...), "fov_within_10m": ..., "cost": ...}}.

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

import numpy as np  # noqa: E402
from vision_scenes import Pose, SceneRenderer, scene_xml  # noqa: E402

from modules.constants import MODULES as ROUTINE_NAMES  # noqa: E402
from modules.vision import VisualRoutines, evaluate  # noqa: E402


def random_layout(rng: np.random.Generator, n_each: int = 20):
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


def run(scenes: int, frames: int, seed: int, size: tuple[int, int], n_each: int) -> dict:
    """Accuracy (evaluate dicts) at one resolution (H, W) over scenes x frames renders."""
    vision = VisualRoutines()
    est = {k: [] for k in ROUTINE_NAMES}
    truth = {k: [] for k in est}
    for child in np.random.SeedSequence(seed).spawn(scenes):
        rng = np.random.default_rng(child)
        lit, obs = random_layout(rng, n_each)
        scene = SceneRenderer(scene_xml(lit, obs), height=size[0], width=size[1])
        for _ in range(frames):
            pose = random_pose(rng)
            rgb = scene.render(pose)
            ms = vision.measure_all(rgb, scene.intrinsics, *pose.camera_in_ground())
            seg = scene.segmentation(pose)
            for k, xy in (("litter", lit), ("obstacle", obs)):
                truth[k].append(nearest_visible(pose, xy, scene.visible_pixels(pose, k, seg)))
            walk_seen = scene.visible_pixels(pose, "walkway", seg)[0] >= 1
            truth["walkway"].append(np.array([pose.y_m, pose.heading_rad]) if walk_seen
                                    else np.full(2, np.nan))
            for k in est:
                est[k].append(ms[k])
        scene.close()
    truth = {k: np.array(v) for k, v in truth.items()}
    near = {}
    for k in ("litter", "obstacle"):
        # the target set: in the field of view (|angle| < 50 deg) within 10 m
        sel = ~((truth[k][:, 0] > 10.0) | (np.abs(truth[k][:, 1]) >= np.deg2rad(50)))
        near[k] = evaluate({k: [m for m, s in zip(est[k], sel) if s]}, {k: truth[k][sel]})[k]
    return {"accuracy": evaluate(est, truth), "fov_within_10m": near}


def cost(frames: int, seed: int, size: tuple[int, int], n_each: int, repeats: int = 5) -> dict:
    """Milliseconds per frame of the bare render and of each routine, and their ratios.

    One scene with 2 x n_each props; each timing is the best of `repeats` passes over the
    same frames (the machine is shared), measured in the same process and run.
    """
    rng = np.random.default_rng(seed)
    lit, obs = random_layout(rng, n_each)
    scene = SceneRenderer(scene_xml(lit, obs), height=size[0], width=size[1])
    poses = [random_pose(rng) for _ in range(frames)]
    cams = [p.camera_in_ground() for p in poses]
    rgbs = [scene.render(p) for p in poses]
    vision = VisualRoutines()
    intr = scene.intrinsics

    def best(fn) -> float:
        out = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            for k in range(frames):
                fn(k)
            out = min(out, (time.perf_counter() - t0) / frames * 1e3)
        return out

    res = {"render_ms": best(lambda k: scene.render(poses[k]))}
    for name in ROUTINE_NAMES:
        res[f"{name}_ms"] = best(lambda k: vision.measure(name, rgbs[k], intr, *cams[k]))
    res["all_three_ms"] = best(lambda k: vision.measure_all(rgbs[k], intr, *cams[k]))
    scene.close()
    for name in (*ROUTINE_NAMES, "all_three"):
        res[f"{name}_to_render"] = res[f"{name}_ms"] / res["render_ms"]
    res["n_props"] = 2 * n_each
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=10)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--sizes", default="96x128,120x160", help="comma-separated HxW")
    ap.add_argument("--objects", type=int, default=20, help="litter and obstacles each")
    ap.add_argument("--cost-frames", type=int, default=100)
    ap.add_argument("--out", default="", help="write the JSON here too")
    args = ap.parse_args(argv)
    res = {}
    for s in args.sizes.split(","):
        h, w = (int(x) for x in s.split("x"))
        res[s] = run(args.scenes, args.frames, args.seed, (h, w), args.objects)
        res[s]["cost"] = cost(args.cost_frames, args.seed, (h, w), 38)
    text = json.dumps(res, indent=1)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
