"""Accuracy and cost of the visual routines in the REAL walter scenes (scenes/ + avatar/).

Needs the world and body packages (scenes.make_env, avatar.camera.EgoCamera) on the
path. The avatar random-walks along the walkway (steering back towards it now and then)
and sometimes fixates a nearby object; every step one egocentric frame is rendered.
Truth: the nearest object of each class with >= 1 visible pixel in a segmentation
render (so partially visible and occluded objects count, hidden ones do not), from
scenes.layout.egocentric; the walkway pose from task.ground_truth when any walkway
pixel is visible. Prints {"<H>x<W>": {"accuracy", "fov_within_10m", "cost"}} as JSON.

    MUJOCO_GL=egl PYTHONPATH=<path with modules, scenes, avatar, assets> \\
        python tests/modules/vision_measure_world.py --scenes 4 --frames 100
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from modules.vision import ROUTINE_NAMES, VisualRoutines, evaluate  # noqa: E402


def ground_pose(cam, avatar, physics):
    """Camera position (3,) and rotation (3, 3) in the avatar ground frame."""
    pos_w, rot_w = cam.pose_world()
    xy, h = avatar.xy(physics), avatar.heading_rad(physics)
    c, s = np.cos(h), np.sin(h)
    g_from_w = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return g_from_w @ (pos_w - np.r_[xy, 0.0]), g_from_w @ rot_w


def truths(task, physics, seg, walkway_ids):
    """{name: (2,) truth or NaN} from a segmentation frame (H, W, 2)."""
    from scenes import layout as layout_lib  # noqa: PLC0415
    ids = seg[..., 0][seg[..., 1] == 5]  # mjOBJ_GEOM
    counts = np.bincount(ids[ids >= 0], minlength=physics.model.ngeom)
    avatar, layout = task.avatar, task.arena.layout
    xy, h = avatar.xy(physics), avatar.heading_rad(physics)
    out = {}
    for kind, objs in (("litter", layout.litter_xy), ("obstacle", layout.obstacle_xy)):
        gids, owner = task._prop_geoms[kind]  # noqa: SLF001 (evaluation only)
        vis = np.bincount(owner, weights=counts[gids], minlength=len(objs)) > 0
        if not vis.any():
            out[kind] = np.full(2, np.nan)
            continue
        d, a = layout_lib.egocentric(xy, h, objs)
        k = np.flatnonzero(vis)[np.argmin(d[vis])]
        out[kind] = np.array([d[k], a[k]])
    seen = counts[walkway_ids].sum() > 0
    out["walkway"] = task.ground_truth(physics)["walkway"] if seen else np.full(2, np.nan)
    return out


def choose_action(task, physics, rng) -> int:
    """Random action, or (half the time) the one steering back to the walkway."""
    if rng.random() < 0.5:
        return int(rng.integers(5))
    off, head = task.ground_truth(physics)["walkway"]
    want = np.rad2deg(-0.6 * head - 0.25 * off)
    return int(np.argmin(np.abs(np.array([-15, -7.5, 0, 7.5, 15]) - want)))


def maybe_fixate(task, physics, rng) -> None:
    """A third of the steps fixate a random object within 8 m ahead, else look ahead."""
    avatar, layout = task.avatar, task.arena.layout
    if rng.random() > 0.33:
        avatar.look_ahead(physics)
        return
    from scenes import layout as layout_lib  # noqa: PLC0415
    objs = np.r_[layout.litter_xy, layout.obstacle_xy]
    d, a = layout_lib.egocentric(avatar.xy(physics), avatar.heading_rad(physics), objs)
    near = np.flatnonzero((d < 8.0) & (d > 1.0) & (np.abs(a) < np.deg2rad(60)))
    if len(near):
        avatar.look_at(physics, np.r_[objs[rng.choice(near)], 0.25])
    else:
        avatar.look_ahead(physics)


def run(preset: str, scenes: int, frames: int, seed: int, size) -> dict:
    """Accuracy and cost at one resolution (H, W) over scenes x frames steps."""
    from avatar.camera import EgoCamera, apply_fast_render_settings  # noqa: PLC0415
    from scenes import make_env  # noqa: PLC0415
    vision = VisualRoutines()
    est = {k: [] for k in ROUTINE_NAMES}
    truth = {k: [] for k in ROUTINE_NAMES}
    t_render = t_vision = 0.0
    t_single = dict.fromkeys(ROUTINE_NAMES, 0.0)
    for i, child in enumerate(np.random.SeedSequence(seed).spawn(scenes)):
        rng = np.random.default_rng(child)
        env = make_env(preset, seed=int(rng.integers(2**31)))
        env.reset()
        task, physics = env.task, env.physics
        apply_fast_render_settings(physics.model)
        cam = EgoCamera(physics, task.avatar, width=size[1], height=size[0], segmentation=True)
        names = [physics.model.id2name(g, "geom") or "" for g in range(physics.model.ngeom)]
        walkway_ids = np.array([g for g, n in enumerate(names) if n.startswith("walkway/")])
        for _ in range(frames):
            env.step(choose_action(task, physics, rng))
            maybe_fixate(task, physics, rng)
            t0 = time.perf_counter()
            rgb = cam.render()
            t1 = time.perf_counter()
            ms = vision.measure_all(rgb, cam.intrinsics(), *ground_pose(cam, task.avatar, physics))
            t2 = time.perf_counter()
            t_render, t_vision = t_render + t1 - t0, t_vision + t2 - t1
            pose = ground_pose(cam, task.avatar, physics)
            for k in ROUTINE_NAMES:  # one routine alone, as in a gaze step
                t3 = time.perf_counter()
                vision.measure(k, rgb, cam.intrinsics(), *pose)
                t_single[k] += time.perf_counter() - t3
            tr = truths(task, physics, cam.render_segmentation(), walkway_ids)
            for k in ROUTINE_NAMES:
                est[k].append(ms[k])
                truth[k].append(tr[k])
        cam.close()
    truth = {k: np.array(v) for k, v in truth.items()}
    near = {}
    for k in ("litter", "obstacle"):
        sel = ~((truth[k][:, 0] > 10.0) | (np.abs(truth[k][:, 1]) >= np.deg2rad(50)))
        near[k] = evaluate({k: [m for m, s in zip(est[k], sel) if s]}, {k: truth[k][sel]})[k]
    n = scenes * frames
    return {"accuracy": evaluate(est, truth), "fov_within_10m": near,
            "cost": {"render_ms": 1e3 * t_render / n, "all_three_ms": 1e3 * t_vision / n,
                     "all_three_to_render": t_vision / t_render,
                     **{f"{k}_ms": 1e3 * t / n for k, t in t_single.items()},
                     **{f"{k}_to_render": t / t_render for k, t in t_single.items()}}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="default")
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--seed", type=int, default=4242)
    ap.add_argument("--sizes", default="96x128,120x160")
    ap.add_argument("--out", default="")
    args = ap.parse_args(argv)
    res = {}
    for s in args.sizes.split(","):
        h, w = (int(x) for x in s.split("x"))
        res[s] = run(args.preset, args.scenes, args.frames, args.seed, (h, w))
    text = json.dumps(res, indent=1)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
