"""A synthetic walter run for the Rerun sink: tests, ``walter bench sink``, screenshots.

Everything here stands in for the real world and learners (numpy only, plus an optional
tiny MuJoCo scene from inline XML for real egocentric frames): a stick figure walks a
gently curving walkway among litter and obstacles, fixates one module per step, and
three fake modules report beliefs and Q-values. The point is to exercise every entity of
the sink with data of realistic shape and size.
"""
from __future__ import annotations

import dataclasses
import os

import numpy as np

from modules.constants import ACTIONS_DEG, MODULES

from tools.recording.sink import RerunSink
from tools.recording.world import COLORS

STEP_S = 0.3
SPEED_M_S = 1.2
EYE_HEIGHT_M = 1.6
# stick figure: pelvis, spine, head, 2 x (shoulder, elbow, hand), 2 x (hip, knee, foot)
PARENT = np.array([-1, 0, 1, 1, 3, 4, 1, 6, 7, 0, 9, 10, 0, 12, 13])


@dataclasses.dataclass(frozen=True, kw_only=True)
class DemoScene:
    """A synthetic scene: walkway centre line, object centres (world frame, metres)."""
    centerline: np.ndarray
    width_m: float
    litter_xy: np.ndarray
    obstacle_xy: np.ndarray


def make_scene(rng: np.random.Generator, length_m: float = 60.0, n_objects: int = 36) -> DemoScene:
    x = np.linspace(0.0, length_m, 121)
    centerline = np.stack([x, 1.5 * np.sin(x / 12.0)], axis=1)

    def objects(n):
        ox = rng.uniform(3.0, length_m, n)
        return np.stack([ox, 1.5 * np.sin(ox / 12.0) + rng.uniform(-3.0, 3.0, n)], axis=1)

    return DemoScene(centerline=centerline, width_m=2.0, litter_xy=objects(n_objects),
                     obstacle_xy=objects(n_objects))


def stick_figure(root_xy: np.ndarray, heading_rad: float, phase: float) -> np.ndarray:
    """(15, 3) body positions of a walking stick figure (see ``PARENT``)."""
    f = np.array([np.cos(heading_rad), np.sin(heading_rad)])
    l = np.array([-f[1], f[0]])
    swing = 0.25 * np.sin(phase)
    local = [  # (forward, left, up) in metres
        (0, 0, 0.95), (0, 0, 1.35), (0.05, 0, EYE_HEIGHT_M),
        (0, 0.2, 1.35), (-swing, 0.25, 1.05), (-1.5 * swing, 0.27, 0.80),
        (0, -0.2, 1.35), (swing, -0.25, 1.05), (1.5 * swing, -0.27, 0.80),
        (0, 0.1, 0.95), (swing, 0.1, 0.50), (1.6 * swing, 0.1, 0.05),
        (0, -0.1, 0.95), (-swing, -0.1, 0.50), (-1.6 * swing, -0.1, 0.05)]
    local = np.asarray(local, dtype=np.float64)
    xy = root_xy + local[:, :1] * f + local[:, 1:2] * l
    return np.concatenate([xy, local[:, 2:]], axis=1)


def look_at_R(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World-from-camera rotation, MuJoCo camera axes (x right, y up, looking along -z)."""
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(back, right), back], axis=1)


def synthetic_image(step: int, height: int = 96, width: int = 128) -> np.ndarray:
    """(H, W, 3) uint8: sky above, grass below, grey walkway wedge, a moving blob."""
    img = np.empty((height, width, 3), dtype=np.uint8)
    img[: height // 2] = (170, 200, 235)
    img[height // 2:] = (np.array(COLORS["grass"][:3]) * 255).astype(np.uint8)
    rows = np.arange(height // 2, height)
    half = ((rows - height // 2) / (height / 2) * width * 0.45 + 2).astype(int)
    for r, h in zip(rows, half):
        img[r, max(0, width // 2 - h): width // 2 + h] = (158, 158, 153)
    cx = int(width / 2 + 0.3 * width * np.sin(step / 7.0))
    img[height // 2 + 5: height // 2 + 20, max(0, cx - 4): cx + 4] = (217, 25, 191)
    return img


def intrinsics(height: int, width: int, fovy_deg: float = 45.0) -> dict[str, float]:
    fy = 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2.0)
    return dict(fx=fy, fy=fy, cx=width / 2.0, cy=height / 2.0, width=width, height=height)


def run_demo(sink: RerunSink, *, n_steps: int, steps_per_episode: int = 325,
             seed: int = 0, renderer_for=None) -> None:
    """Log ``n_steps`` synthetic steps into ``sink``.

    ``renderer_for``: None for numpy images, or a callable ``DemoScene -> render`` where
    ``render(cam_pos, cam_R) -> rgb`` (e.g. ``lambda s: TinyScene(s).render``) for real
    MuJoCo frames of each episode's scene.
    """
    rng = np.random.default_rng(seed)
    sink.log_config({"demo": True, "n_steps": n_steps, "seed": seed,
                     "steps_per_episode": steps_per_episode, "image_every": sink.image_every})
    root, heading, episode, scene, returns, render = np.zeros(2), 0.0, -1, None, [], None
    for step in range(n_steps):
        if step // steps_per_episode != episode:
            if episode >= 0:
                sink.log_episode(episode, {"return_G": float(np.sum(returns)), "steps": len(returns)})
            episode, root, heading, returns = step // steps_per_episode, np.zeros(2), 0.0, []
            sink.set_time(step=step, episode=episode, sim_time_s=step * STEP_S)
            scene = make_scene(rng)
            render = None if renderer_for is None else renderer_for(scene)
            sink.log_scene(scene.centerline, scene.width_m, scene.litter_xy, scene.obstacle_xy)
            picked = np.zeros(len(scene.litter_xy), dtype=bool)
        sink.set_time(step=step, episode=episode, sim_time_s=step * STEP_S)
        _log_step(sink, rng, step, scene, picked, root, heading, render)
        action = int(rng.integers(0, 5))
        path_heading = np.arctan2(0.125 * np.cos(root[0] / 12.0), 1.0)
        heading = 0.8 * heading + 0.2 * path_heading + np.deg2rad(ACTIONS_DEG[action]) * 0.1
        root = root + SPEED_M_S * STEP_S * np.array([np.cos(heading), np.sin(heading)])
        sink.log_action(action, ACTIONS_DEG[action] + rng.normal())
        near = np.linalg.norm(scene.litter_xy - root, axis=1) < 0.5
        for i in np.flatnonzero(near & ~picked):
            sink.log_litter_removed(int(i))
        picked |= near
        individual = {"litter": float(near.sum()), "obstacle": 0.0, "walkway": 0.1}
        returns.append(sum(individual.values()))
        sink.log_rewards(returns[-1], individual)
    sink.log_episode(episode, {"return_G": float(np.sum(returns)), "steps": len(returns)})


def _log_step(sink, rng, step, scene, picked, root, heading, render) -> None:
    body = stick_figure(root, heading, phase=step * 2.1)
    sink.log_avatar(body, PARENT, root, heading)
    head = body[2]
    module = MODULES[step % 3]
    if module == "walkway":
        target = np.array([root[0] + 3.0, 1.5 * np.sin((root[0] + 3.0) / 12.0), 0.0])
    else:
        xy = scene.litter_xy[~picked] if module == "litter" else scene.obstacle_xy
        xy = xy if len(xy) else scene.obstacle_xy
        ahead = xy[(xy[:, 0] > root[0])] if np.any(xy[:, 0] > root[0]) else xy
        nearest = ahead[np.argmin(np.linalg.norm(ahead - root, axis=1))]
        target = np.array([nearest[0], nearest[1], 0.25])
    sink.log_gaze(head, target, module)
    cam_R = look_at_R(head, target)
    rgb = synthetic_image(step) if render is None else render(head, cam_R)
    sink.log_ego_image(step, rgb, intrinsics(*rgb.shape[:2]), head, cam_R)
    for name in MODULES:
        cov = np.diag([0.05, 0.02]) * (1.0 + (step % 3 != MODULES.index(name)) * 2.0)
        sink.log_module(name, active=True, belief_mean=rng.normal(size=2), belief_cov=cov,
                        state_index=int(rng.integers(0, 441)), q_values=rng.normal(size=5),
                        r_hat=float(rng.normal()))


class TinyScene:
    """A small MuJoCo scene (inline XML) of a :class:`DemoScene`, rendered from an eye.

    Walkway as box segments, litter and obstacles as cylinders (shared colours), fast
    render settings (no shadows, no reflections, ``offsamples=0``, coarse tessellation).
    Needs an OpenGL context (``MUJOCO_GL=egl``).
    """

    def __init__(self, scene: DemoScene, height: int = 96, width: int = 128,
                 fovy_deg: float = 45.0) -> None:
        os.environ.setdefault("MUJOCO_GL", "egl")  # before the first mujoco import
        import mujoco

        self._mujoco = mujoco
        self.model = mujoco.MjModel.from_xml_string(self.xml(scene, height, width, fovy_deg))
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height=height, width=width)
        self._quat = np.zeros(4)

    @staticmethod
    def xml(scene: DemoScene, height: int, width: int, fovy_deg: float) -> str:
        def rgba(key):
            return " ".join(f"{c:.3f}" for c in COLORS[key])

        geoms = []
        c = scene.centerline[::4]
        for a, b in zip(c[:-1], c[1:]):
            mid, d = 0.5 * (a + b), b - a
            yaw = np.degrees(np.arctan2(d[1], d[0]))
            geoms.append(f'<geom type="box" pos="{mid[0]:.3f} {mid[1]:.3f} 0.005" '
                         f'size="{0.5 * np.linalg.norm(d) + 0.05:.3f} {scene.width_m / 2} 0.005" '
                         f'euler="0 0 {yaw:.2f}" rgba="{rgba("walkway")}"/>')
        for kind, xy in (("litter", scene.litter_xy), ("obstacle", scene.obstacle_xy)):
            geoms += [f'<geom type="cylinder" pos="{x:.3f} {y:.3f} 0.25" size="0.2 0.25" '
                      f'rgba="{rgba(kind)}"/>' for x, y in xy]
        return f"""<mujoco>
  <visual><quality shadowsize="0" offsamples="0" numslices="12" numstacks="6"/>
    <global offwidth="{width}" offheight="{height}"/></visual>
  <asset><texture type="skybox" builtin="gradient" rgb1="0.65 0.78 0.95" rgb2="0.95 0.97 1"
    width="32" height="32"/></asset>
  <worldbody>
    <light pos="0 0 20" dir="0.3 0.2 -1" directional="true" castshadow="false"/>
    <geom type="plane" size="200 200 0.1" rgba="{rgba("grass")}"/>
    {chr(10).join(geoms)}
    <body name="eye" mocap="true" pos="0 0 {EYE_HEIGHT_M}"><camera name="eye" fovy="{fovy_deg}"/></body>
  </worldbody>
</mujoco>"""

    def render(self, cam_pos: np.ndarray, cam_R: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 frame from ``cam_pos`` (3,) with world-from-camera ``cam_R``."""
        self._mujoco.mju_mat2Quat(self._quat, np.ascontiguousarray(cam_R).ravel())
        self.data.mocap_pos[0], self.data.mocap_quat[0] = cam_pos, self._quat
        self._mujoco.mj_forward(self.model, self.data)
        self.renderer.update_scene(self.data, camera="eye")
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()
