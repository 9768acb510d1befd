"""Tiny MuJoCo scenes with known ground truth for the visual-routine tests.

Grass ground plane, a grey walkway strip along world +x (centre line y = 0, width
2 m), magenta litter / blue obstacle cylinders (r 0.2 m, h 0.5 m) and one free camera
(fovy 80 deg) whose pose is set per frame. Colours follow BRIEF_COMMON.md. Rendering is
the fast setting of DESIGN.md (shadows, reflections off, offsamples 0, coarse
tessellation). Test helper only: this file may import mujoco, modules/vision may not.
"""
from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from modules.vision.camera import camera_rotation, intrinsics_from_fovy

LITTER_RGBA = (0.85, 0.10, 0.75, 1)
OBSTACLE_RGBA = (0.10, 0.35, 0.95, 1)
WALKWAY_RGBA = (0.62, 0.62, 0.60, 1)
GRASS_RGBA = (0.25, 0.50, 0.20, 1)
RADIUS_M = 0.20
HEIGHT_M = 0.50
FOVY_DEG = 80.0


def _rgba(c) -> str:
    return " ".join(f"{x:g}" for x in c)


def scene_xml(litter_xy=(), obstacle_xy=(), *, walkway_width_m: float = 2.0,
              walkway_y_m: float = 0.0, light_dir=(0.3, 0.2, -1.0), light_scale: float = 1.0,
              sky_rgb=((0.70, 0.82, 0.95), (0.85, 0.90, 0.97)),
              walkway_end_x_m: float = 200.0, walkway_arc_radius_m: float | None = None) -> str:
    """MJCF text of a test scene; objects at world ground positions (x, y) in metres.

    light_scale multiplies the headlight and the directional light; sky_rgb is the
    skybox gradient (rgb1, rgb2); the walkway spans x in [-200, walkway_end_x_m], or, with
    walkway_arc_radius_m = R, is a circle of radius R about (0, R) turning left from the
    origin along +x (1-degree mitred boxes from 30 degrees behind to 210 ahead).
    """
    half_len, mid_x = (walkway_end_x_m + 200.0) / 2, (walkway_end_x_m - 200.0) / 2
    amb, dif, sun = (f"{light_scale * x:g} " * 3 for x in (0.35, 0.35, 0.6))
    sky1, sky2 = (" ".join(f"{x:g}" for x in c) for c in sky_rgb)
    props = []
    for kind, rgba, xys in (("litter", LITTER_RGBA, litter_xy),
                            ("obstacle", OBSTACLE_RGBA, obstacle_xy)):
        for i, (x, y) in enumerate(xys):
            props.append(
                f'<geom name="{kind}{i}" type="cylinder" size="{RADIUS_M} {HEIGHT_M / 2}" '
                f'pos="{x} {y} {HEIGHT_M / 2}" rgba="{_rgba(rgba)}"/>')
    ld = " ".join(f"{v:g}" for v in light_dir)
    walkway = (f'<geom name="walkway" type="box" size="{half_len} {walkway_width_m / 2} 0.001" '
               f'pos="{mid_x} {walkway_y_m} 0.001" rgba="{_rgba(WALKWAY_RGBA)}"/>')
    if walkway_arc_radius_m is not None:
        r, step = walkway_arc_radius_m, np.deg2rad(1.0)
        half = r * np.sin(step / 2) + walkway_width_m / 2 * np.tan(step / 2)   # mitred
        boxes = []
        for i, a in enumerate(np.arange(-30, 210) * step + step / 2):
            x, y = r * np.sin(a) * np.cos(step / 2), r - r * np.cos(a) * np.cos(step / 2)
            boxes.append(f'<geom name="walkway{i}" type="box" size="{half:.6f} '
                         f'{walkway_width_m / 2} 0.001" pos="{x:.6f} {y:.6f} 0.001" '
                         f'euler="0 0 {np.rad2deg(a):.6f}" rgba="{_rgba(WALKWAY_RGBA)}"/>')
        walkway = "".join(boxes)
    return f"""
<mujoco>
  <statistic extent="1" center="0 0 0"/>
  <visual>
    <quality shadowsize="0" offsamples="0" numslices="12" numstacks="6"/>
    <headlight ambient="{amb}" diffuse="{dif}" specular="0.1 0.1 0.1"/>
    <map znear="0.01" zfar="100"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="{sky1}"
             rgb2="{sky2}" width="64" height="64"/>
  </asset>
  <worldbody>
    <light directional="true" dir="{ld}" diffuse="{sun}" castshadow="false"/>
    <geom name="grass" type="plane" size="200 200 0.1" rgba="{_rgba(GRASS_RGBA)}"/>
    {walkway}
    {''.join(props)}
    <camera name="eye" pos="0 0 1.6" fovy="{FOVY_DEG}"/>
  </worldbody>
</mujoco>"""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Pose:
    """Avatar ground pose in the world and its camera mount.

    The avatar ground frame: origin (x_m, y_m, 0), x along heading_rad, y left, z up.
    The camera sits at cam_offset (ground frame) pitched pitch_deg down, rolled roll_deg,
    yawed yaw_deg (head turn) relative to the heading.
    """
    x_m: float = 0.0
    y_m: float = 0.0
    heading_rad: float = 0.0
    cam_offset: tuple = (0.1, 0.0, 1.6)
    pitch_deg: float = 20.0
    yaw_deg: float = 0.0
    roll_deg: float = 0.0

    def camera_in_ground(self) -> tuple[np.ndarray, np.ndarray]:
        """Camera position (3,) and rotation ground-from-camera (3, 3)."""
        rot = camera_rotation(pitch_deg=self.pitch_deg, yaw_deg=self.yaw_deg,
                              roll_deg=self.roll_deg)
        return np.asarray(self.cam_offset, float), rot

    def ground_to_world(self) -> np.ndarray:
        """Rotation (3, 3) world-from-ground (a yaw by heading_rad)."""
        c, s = np.cos(self.heading_rad), np.sin(self.heading_rad)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])

    def egocentric(self, xy_world) -> tuple[np.ndarray, np.ndarray]:
        """True distance_m and angle_rad (positive left) of world points (N, 2)."""
        d = np.atleast_2d(np.asarray(xy_world, float)) - [self.x_m, self.y_m]
        c, s = np.cos(self.heading_rad), np.sin(self.heading_rad)
        x = c * d[:, 0] + s * d[:, 1]
        y = -s * d[:, 0] + c * d[:, 1]
        return np.hypot(x, y), np.arctan2(y, x)


class SceneRenderer:
    """Render one test scene from arbitrary avatar poses (EGL, fast settings)."""

    def __init__(self, xml: str, *, height: int = 96, width: int = 128):
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height=height, width=width)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self.intrinsics = intrinsics_from_fovy(width=width, height=height, fovy_deg=FOVY_DEG)

    def close(self) -> None:
        self.renderer.close()

    def _place(self, pose: Pose) -> None:
        """Move the camera to pose and update the scene."""
        pos_g, rot_g = pose.camera_in_ground()
        w_from_g = pose.ground_to_world()
        cam = self.model.cam("eye")
        cam.pos[:] = w_from_g @ pos_g + [pose.x_m, pose.y_m, 0.0]
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, (w_from_g @ rot_g).ravel())
        cam.quat[:] = quat
        mujoco.mj_forward(self.model, self.data)
        self.renderer.update_scene(self.data, camera="eye")
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False

    def render(self, pose: Pose, *, depth: bool = False):
        """RGB (H, W, 3) uint8 (and z-depth (H, W) float metres if depth) from pose."""
        self._place(pose)
        rgb = self.renderer.render().copy()
        if not depth:
            return rgb
        self.renderer.enable_depth_rendering()
        z = self.renderer.render().copy()
        self.renderer.disable_depth_rendering()
        return rgb, z

    def segmentation(self, pose: Pose) -> np.ndarray:
        """Geom id per pixel (H, W) int (-1 = background) from pose."""
        self._place(pose)
        self.renderer.enable_segmentation_rendering()
        seg = self.renderer.render()[..., 0].copy()
        self.renderer.disable_segmentation_rendering()
        return seg

    def visible_pixels(self, pose: Pose, prefix: str, seg: np.ndarray | None = None) -> np.ndarray:
        """Visible pixel count (K,) of each geom prefix0, prefix1, ... (or of geom prefix)."""
        seg = self.segmentation(pose) if seg is None else seg
        counts = np.bincount(seg[seg >= 0].ravel(), minlength=self.model.ngeom)
        if prefix == "walkway":
            return counts[[self.model.geom("walkway").id]]
        ids = []
        while True:
            try:
                ids.append(self.model.geom(f"{prefix}{len(ids)}").id)
            except KeyError:
                break
        return counts[np.array(ids, int)]
