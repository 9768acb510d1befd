"""Export a built scene as self-contained MJCF and render overview images."""
from __future__ import annotations

import math

import mujoco
import numpy as np

_STRIP_LENGTH_M = 30.0
_STRIP_WIDTH_PX = 1200
_SEPARATOR_PX = 4
_TOP_HEIGHT_M = 150.0
_MAX_STRIP_HEIGHT_PX = 2400
_EXPORT_TIMESTEP_S = 0.005


def scene_mjcf(env) -> tuple[str, dict[str, bytes]]:
    """(scene.xml text, {asset file name: bytes}) of a reset walkway environment.

    The walker's free joint starts at its current pose (upright at the layout's start),
    so MuJoCo's viewer opens the scene with the humanoid standing where episodes begin.
    Dynamics stay disabled (kinematic scene); the timestep is written as 5 ms instead of
    the task's one-step-per-decision 300 ms.
    The text is checked to compile in plain MuJoCo before it is returned.
    """
    task, physics = env.task, env.physics
    frame = physics.bind(task.walker_frame)
    task.walker_frame.pos = frame.xpos.copy()
    task.walker_frame.quat = frame.xquat.copy()
    root = task.root_entity.mjcf_model
    control_step_s = root.option.timestep
    root.option.timestep = _EXPORT_TIMESTEP_S  # sane if a user re-enables dynamics
    try:
        xml = root.to_xml_string(precision=6, zero_threshold=1e-9)
    finally:
        root.option.timestep = control_step_s
    assets = root.get_assets()
    mujoco.MjModel.from_xml_string(xml, assets)
    return xml, assets


def _strip_windows(layout, strip_length_m: float) -> tuple[list[tuple[np.ndarray, float]], float]:
    """(centre xy, half height) of consecutive windows along x covering the layout;
    about ``strip_length_m`` long each (adjusted so they tile the walkway exactly)."""
    lo, hi = layout.bounds(margin_m=0.5)
    lo[0], hi[0] = layout.centerline[:, 0].min() - 1.0, layout.centerline[:, 0].max() + 1.0
    n = max(1, round((hi[0] - lo[0]) / strip_length_m))
    strip_length_m = (hi[0] - lo[0]) / n
    pts = np.concatenate([layout.centerline, layout.litter_xy, layout.obstacle_xy])
    windows = []
    for i in range(n):
        x0 = lo[0] + i * strip_length_m
        inside = pts[(pts[:, 0] >= x0 - 1) & (pts[:, 0] <= x0 + strip_length_m + 1)]
        inside = inside if len(inside) else pts
        y_lo, y_hi = inside[:, 1].min() - 1.5, inside[:, 1].max() + 1.5
        windows.append((np.array([x0 + strip_length_m / 2, (y_lo + y_hi) / 2]), (y_hi - y_lo) / 2))
    return windows, strip_length_m


def render_top(physics, layout, *, strip_length_m: float = _STRIP_LENGTH_M,
               width_px: int = _STRIP_WIDTH_PX) -> np.ndarray:
    """(H, W, 3) uint8 top-down view of the whole walkway, cut into strips along +x.

    Each strip shows ``strip_length_m`` of the walkway (+x to the right, +y up); strips
    are stacked top to bottom, in walking order, separated by white lines. Each carries a
    metric scale bar and its x range (``modules.vision.draw.scale_bar``). The offscreen
    framebuffer is enlarged to the strip size (a winding walkway makes tall strips).
    """
    from avatar.camera import apply_fast_render_settings, scene_option  # noqa: PLC0415
    from modules.vision.draw import scale_bar  # noqa: PLC0415

    apply_fast_render_settings(physics.model)
    windows, strip_length_m = _strip_windows(layout, strip_length_m)
    half_h = max(h for _, h in windows)
    # pixels per metre: the strip's length fills the width, unless the strip would be
    # taller than _MAX_STRIP_HEIGHT_PX (then it shows a little more than its length)
    px_per_m = min(width_px / strip_length_m, _MAX_STRIP_HEIGHT_PX / (2 * half_h))
    height_px = max(16, int(round(2 * half_h * px_per_m)))
    model = physics.model.ptr
    saved = (model.vis.global_.fovy, model.vis.global_.offwidth, model.vis.global_.offheight)
    # a perspective camera high above (MuJoCo's Renderer ignores MjvCamera.orthographic):
    # on the ground the view is height_px / px_per_m metres high
    model.vis.global_.fovy = math.degrees(2 * math.atan(height_px / px_per_m / (2 * _TOP_HEIGHT_M)))
    model.vis.global_.offwidth = max(saved[1], width_px)
    model.vis.global_.offheight = max(saved[2], height_px)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.distance, camera.azimuth, camera.elevation = _TOP_HEIGHT_M, 90.0, -90.0
    renderer = mujoco.Renderer(model, height=height_px, width=width_px)
    try:
        strips = []
        for centre, _ in windows:
            camera.lookat[:] = [centre[0], centre[1], 0.0]
            renderer.update_scene(physics.data.ptr, camera=camera,
                                  scene_option=scene_option(hide_walker=False))
            x0 = centre[0] - strip_length_m / 2
            strips.append(scale_bar(renderer.render(), px_per_m,
                                    f"x {x0:.0f} .. {x0 + strip_length_m:.0f} m"))
            strips.append(np.full((_SEPARATOR_PX, width_px, 3), 255, np.uint8))
    finally:
        renderer.close()
        (model.vis.global_.fovy, model.vis.global_.offwidth,
         model.vis.global_.offheight) = saved
    return np.concatenate(strips[:-1])


def render_ego(physics, avatar, *, width: int = 320, height: int = 240) -> np.ndarray:
    """(H, W, 3) uint8 first-person view from the avatar's EgoCamera (body hidden)."""
    from avatar.camera import EgoCamera, apply_fast_render_settings  # noqa: PLC0415

    apply_fast_render_settings(physics.model)
    camera = EgoCamera(physics, avatar, width=width, height=height)
    try:
        return camera.render()
    finally:
        camera.close()
