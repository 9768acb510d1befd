"""What perception sees in a scene: a walk along it with the visual routines on (silent).

``walk_views(env, vision, ...)`` steers the avatar along the walkway (back towards the
centre line, with the body's heading noise), and at evenly spaced steps renders the
egocentric frame at perception's resolution, runs the three routines with the scene's
colour classes and takes the ground truth of what is visible (``eval_vision.visible_truth``).
``walter scene build`` draws them as ``views.png`` (detections, fitted walkway edges,
estimated and true states per frame), so an author sees at once whether a new prop is
detected and how well a curved walkway is fitted.
"""
from __future__ import annotations

import numpy as np

from modules.constants import ACTIONS_DEG


def steer_to_centre(env) -> int:
    """The action steering back to the walkway's centre line (ground truth)."""
    off, head = env.task.ground_truth(env.physics)["walkway"]
    want = np.rad2deg(-0.6 * head - 0.25 * off)
    return int(np.argmin(np.abs(np.asarray(ACTIONS_DEG) - want)))


def walk_views(env, vision, *, frames: int = 8, steps: int = 240, width: int = 128,
               height: int = 96) -> list[tuple]:
    """[(rgb, {routine: Measurement}, truth, tag)] of ``frames`` frames over ``steps`` steps
    of a reset ``env`` (looking ahead). ``vision``: a ``modules.vision.VisualRoutines``."""
    from avatar.camera import EgoCamera, apply_fast_render_settings  # noqa: PLC0415
    from tools.experiments.eval_vision import prop_geoms, visible_truth  # noqa: PLC0415
    from tools.experiments.render import camera_in_ground  # noqa: PLC0415

    steps = min(steps, env.task.config.episode_steps - 1)
    at = set(np.linspace(0, steps, frames).round().astype(int).tolist())
    apply_fast_render_settings(env.physics.model)
    cam = EgoCamera(env.physics, env.task.avatar, width=width, height=height,
                    segmentation=True)
    names = [env.physics.model.id2name(g, "geom") or "" for g in range(env.physics.model.ngeom)]
    geoms = {k: prop_geoms(env, k) for k in ("litter", "obstacle")}
    geoms["walkway"] = np.array([g for g, n in enumerate(names) if n.startswith("walkway/")], int)
    items = []
    try:
        for t in range(steps + 1):
            if t in at:
                env.task.avatar.look_ahead(env.physics)
                rgb = cam.render()
                ms = vision.measure_all(rgb, cam.intrinsics(),
                                        *camera_in_ground(cam, env.task.avatar, env.physics))
                truth = visible_truth(env, cam.render_segmentation(), geoms)
                x, y = env.task.avatar.xy(env.physics)
                items.append((rgb, ms, truth, f"step {t} at ({x:.0f}, {y:.0f}) m"))
            env.step(steer_to_centre(env))
    finally:
        cam.close()
    return items
