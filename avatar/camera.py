"""Offscreen rendering for the avatar: egocentric, third-person and top-down cameras.

All renders use ``mujoco.Renderer`` (EGL on the CPU machines, ``MUJOCO_GL=egl``). Call
``apply_fast_render_settings`` on the model (or its MJCF) BEFORE creating any renderer:
shadow map size, offscreen multisampling and tessellation are read at context creation.
A renderer is bound to one compiled model: if the Task recompiles the model (e.g. a new
arena per episode), make a new ``EgoCamera``.

Pixel convention: pixel (u, v) covers [u, u+1) x [v, v+1), u to the right, v down; the
optical axis hits (cx, cy) = (width / 2, height / 2).
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

from avatar.walker import WALKER_GEOM_GROUP, Avatar

# Offscreen buffer large enough for figures; read when the GL context is created.
_OFFSCREEN_MAX = (1280, 960)
_HIDDEN_EGO_GROUPS = (1, WALKER_GEOM_GROUP)  # group 1: dm_control's nose; 2: the walker


def apply_fast_render_settings(model_or_mjcf) -> None:
    """Shadows and reflections off, offsamples=0, numslices=12, numstacks=6.

    Accepts a ``mujoco.MjModel``, a dm_control ``Physics.model`` wrapper or an
    ``mjcf.RootElement``. For an MjModel it must run before a ``Renderer`` is created.
    Measured (DESIGN.md): ~6-8 ms per ego frame instead of ~140 ms with the defaults.
    """
    if hasattr(model_or_mjcf, "visual") and hasattr(model_or_mjcf, "find_all"):
        _fast_mjcf(model_or_mjcf)
        return
    model = getattr(model_or_mjcf, "ptr", model_or_mjcf)
    if not isinstance(model, mujoco.MjModel):
        raise ValueError(f"model_or_mjcf={model_or_mjcf!r}: must be an MjModel, a dm_control "
                         "Physics.model or an mjcf.RootElement")
    model.vis.quality.shadowsize = 0
    model.vis.quality.offsamples = 0
    model.vis.quality.numslices = 12
    model.vis.quality.numstacks = 6
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, _OFFSCREEN_MAX[0])
    model.vis.global_.offheight = max(model.vis.global_.offheight, _OFFSCREEN_MAX[1])
    model.mat_reflectance[:] = 0.0
    model.light_castshadow[:] = 0


def _fast_mjcf(root) -> None:
    quality = root.visual.quality
    quality.shadowsize, quality.offsamples = 0, 0
    quality.numslices, quality.numstacks = 12, 6
    glob = root.visual.get_children("global")
    glob.offwidth = max(glob.offwidth or 640, _OFFSCREEN_MAX[0])
    glob.offheight = max(glob.offheight or 480, _OFFSCREEN_MAX[1])
    for material in root.find_all("material"):
        material.reflectance = 0.0
    for light in root.find_all("light"):
        light.castshadow = False


def fast_scene_flags(renderer: mujoco.Renderer) -> None:
    """Turn off the shadow and reflection passes of ``renderer``'s scene (persistent)."""
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0


def scene_option(*, hide_walker: bool) -> mujoco.MjvOption:
    """MjvOption showing geom groups 0-2 and ``WALKER_GEOM_GROUP``; optionally hiding the
    walker: its geoms, and every site (markers, not things an eye sees; the CMU walker's
    ``lwrist`` and ``root`` sites are grey spheres in site group 0, and the wrist one
    showed as a grey pixel in the grass that turned the walkway routine's fit)."""
    option = mujoco.MjvOption()
    option.geomgroup[:3] = 1
    option.geomgroup[WALKER_GEOM_GROUP] = 1
    if hide_walker:
        for group in _HIDDEN_EGO_GROUPS:
            option.geomgroup[group] = 0
        option.sitegroup[:] = 0
    return option


class EgoCamera:
    """The avatar's egocentric eye camera, rendered offscreen without the avatar's body."""

    def __init__(self, physics, avatar: Avatar, *, width: int = 128, height: int = 96,
                 depth: bool = False, segmentation: bool = False) -> None:
        if width < 1 or height < 1:
            raise ValueError(f"width={width!r}, height={height!r}: must be integers >= 1")
        self._physics = physics
        self._avatar = avatar
        self._camera_id = avatar.camera_id(physics)
        self._renderer = mujoco.Renderer(physics.model.ptr, height=height, width=width)
        fast_scene_flags(self._renderer)
        self._option = scene_option(hide_walker=True)
        self.width, self.height = width, height
        self.depth_enabled, self.segmentation_enabled = depth, segmentation

    def reload_model(self) -> None:
        """Re-upload what the GL context baked from the model at creation (planes are
        tessellated at their size then) after the model was changed in place, e.g. a
        ground plane resized for a new layout (``scenes.pooled``). Keeps the EGL context
        (~20 ms instead of a new renderer's ~100 ms)."""
        r = self._renderer
        gl, mjr = getattr(r, "_gl_context", None), getattr(r, "_mjr_context", None)
        if gl is None or mjr is None:   # another mujoco.Renderer layout: make a new one
            self._renderer.close()
            self._renderer = mujoco.Renderer(self._physics.model.ptr, height=self.height,
                                             width=self.width)
            fast_scene_flags(self._renderer)
            return
        gl.make_current()
        mjr.free()
        r._mjr_context = mujoco.MjrContext(self._physics.model.ptr,
                                           mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, r._mjr_context)
        r._mjr_context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR

    def _update(self) -> None:
        self._renderer.update_scene(self._physics.data.ptr, camera=self._camera_id,
                                    scene_option=self._option)

    def render(self) -> np.ndarray:
        """(H, W, 3) uint8 RGB egocentric frame, the walker's own body hidden."""
        self._update()
        return self._renderer.render()

    def render_depth(self) -> np.ndarray:
        """(H, W) float32 depth in metres along the optical axis."""
        if not self.depth_enabled:
            raise ValueError("depth=False: make the EgoCamera with depth=True to render depth")
        self._update()
        self._renderer.enable_depth_rendering()
        try:
            return self._renderer.render().astype(np.float32)
        finally:
            self._renderer.disable_depth_rendering()

    def render_segmentation(self) -> np.ndarray:
        """(H, W, 2) int32: [..., 0] object id, [..., 1] mjtObj type (-1 = background)."""
        if not self.segmentation_enabled:
            raise ValueError("segmentation=False: make the EgoCamera with segmentation=True")
        self._update()
        self._renderer.enable_segmentation_rendering()
        try:
            return self._renderer.render()
        finally:
            self._renderer.disable_segmentation_rendering()

    def intrinsics(self) -> dict:
        """Pinhole intrinsics: fx, fy, cx, cy (pixels), width, height, fovy_deg."""
        fovy_deg = float(self._physics.model.cam_fovy[self._camera_id])
        fy = 0.5 * self.height / math.tan(math.radians(fovy_deg) / 2)
        return {"fx": fy, "fy": fy, "cx": self.width / 2, "cy": self.height / 2,
                "width": self.width, "height": self.height, "fovy_deg": fovy_deg}

    def pose_world(self) -> tuple[np.ndarray, np.ndarray]:
        """Camera position (3,) and R (3, 3) world-from-camera (x right, y up, looks -z)."""
        data = self._physics.data
        return (data.cam_xpos[self._camera_id].copy(),
                data.cam_xmat[self._camera_id].reshape(3, 3).copy())

    def project(self, point_world: np.ndarray) -> np.ndarray | None:
        """(2,) pixel (u, v) of a world point, or None if it is behind the camera."""
        position, rot = self.pose_world()
        p_cam = rot.T @ (np.asarray(point_world, dtype=np.float64) - position)
        if p_cam[2] >= 0:
            return None
        k = self.intrinsics()
        return np.array([k["cx"] + k["fx"] * p_cam[0] / -p_cam[2],
                         k["cy"] - k["fy"] * p_cam[1] / -p_cam[2]])

    def close(self) -> None:
        """Free the GL resources."""
        self._renderer.close()


def _render_free_camera(physics, camera: mujoco.MjvCamera, width: int, height: int,
                        renderer: mujoco.Renderer | None) -> np.ndarray:
    own = renderer is None
    renderer = renderer or mujoco.Renderer(physics.model.ptr, height=height, width=width)
    try:
        fast_scene_flags(renderer)
        renderer.update_scene(physics.data.ptr, camera=camera,
                              scene_option=scene_option(hide_walker=False))
        return renderer.render()
    finally:
        if own:
            renderer.close()


def render_third_person(physics, avatar: Avatar, *, width: int = 320, height: int = 240,
                        distance_m: float = 4.0, view_from_deg: float = 150.0,
                        elevation_deg: float = -12.0,
                        renderer: mujoco.Renderer | None = None) -> np.ndarray:
    """(H, W, 3) uint8 RGB view of the avatar from behind and to its side.

    The camera looks at the pelvis from ``distance_m``, placed in the direction
    ``view_from_deg`` from the avatar, measured from the walking direction CCW
    (180 = straight behind, 90 = from the left side, 0 = from the front). Pass a
    ``renderer`` of the same size to avoid creating a GL context per frame.
    """
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    pelvis = physics.bind(avatar.walker.root_body).xpos
    camera.lookat[:] = [pelvis[0], pelvis[1], 0.9]
    camera.distance = distance_m
    # MuJoCo's azimuth is the viewing direction: opposite to where the camera sits.
    camera.azimuth = math.degrees(avatar.heading_rad(physics)) + view_from_deg + 180.0
    camera.elevation = elevation_deg
    return _render_free_camera(physics, camera, width, height, renderer)


def render_top_down(physics, *, center_xy: np.ndarray, extent_m: float, width: int,
                    height: int, renderer: mujoco.Renderer | None = None) -> np.ndarray:
    """(H, W, 3) uint8 RGB view straight down; +x to the right, +y up in the image.

    The vertical field of view spans ``extent_m`` metres at ground level (perspective).
    """
    if not extent_m > 0:
        raise ValueError(f"extent_m={extent_m!r}: must be > 0")
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = [center_xy[0], center_xy[1], 0.0]
    fovy = math.radians(physics.model.vis.global_.fovy)
    camera.distance = 0.5 * extent_m / math.tan(fovy / 2)
    camera.azimuth = 90.0
    camera.elevation = -90.0
    return _render_free_camera(physics, camera, width, height, renderer)
