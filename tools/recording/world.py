"""World entities of the Rerun sink: scene primitives, avatar, gaze ray, egocentric image.

A mixin of :class:`tools.recording.sink.RerunSink` (it uses ``self.rec``, the sink's own
``rr.RecordingStream``). Inputs are numpy arrays in the world frame (z up, metres,
radians); entity paths mirror the scene:

    world/scene/ground, world/scene/walkway, world/scene/litter/<i>, world/scene/obstacle/<i>
    world/avatar/skeleton, world/avatar/trajectory, world/avatar/heading
    world/avatar/head/eye (Transform3D + Pinhole), world/avatar/head/eye/image (JPEG)
    world/gaze (a ray from the head to the fixated point, coloured by module)
"""
from __future__ import annotations

from typing import Mapping

import cv2
import numpy as np
import rerun as rr

COLORS: dict[str, tuple[float, float, float, float]] = {
    "litter": (0.85, 0.10, 0.75, 1.0),
    "obstacle": (0.10, 0.35, 0.95, 1.0),
    "walkway": (0.62, 0.62, 0.60, 1.0),
    "grass": (0.25, 0.50, 0.20, 1.0),
}
"""Shared colour conventions (RGBA 0..1)."""

GAZE_COLORS: dict[str, tuple[float, float, float, float]] = {
    "litter": COLORS["litter"], "obstacle": COLORS["obstacle"],
    # the grey walkway would vanish on the grey walkway: a light green ray instead
    "walkway": (0.55, 0.95, 0.45, 1.0),
}
"""Colour of the gaze ray by fixated module; unknown modules are drawn white."""

SKELETON_COLOR = (0.95, 0.80, 0.55, 1.0)
TRAJECTORY_COLOR = (1.0, 0.55, 0.10, 1.0)
TRAJECTORY_Z_M = 0.02
"""Height at which the root trajectory and heading arrow are drawn (just above the ground)."""
TRAJECTORY_RECENT = 8
TRAJECTORY_DECIMATE = 8
"""The trajectory strip keeps the last ``TRAJECTORY_RECENT`` roots and every
``TRAJECTORY_DECIMATE``-th older one: a smooth path, logged every step at O(n / 8) cost."""


def _xy(name: str, a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{name}: must have shape (n, 2), got {a.shape}")
    return a


def _vec(name: str, a: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"{name}: must have shape {shape}, got {a.shape}")
    return a


def walkway_ribbon(centerline_xy: np.ndarray, width_m: float,
                   z_m: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of a walkway: ``(vertices (2n, 3), triangles (2(n-1), 3) uint32)``.

    ``centerline_xy`` (n, 2), n >= 2; the ribbon is ``width_m`` wide, centred on it.
    """
    c = _xy("walkway_centerline", centerline_xy)
    if len(c) < 2:
        raise ValueError(f"walkway_centerline: needs >= 2 points, got {len(c)}")
    tangent = np.gradient(c, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    left = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1) * (0.5 * width_m)
    verts = np.empty((2 * len(c), 3))
    verts[0::2, :2], verts[1::2, :2] = c + left, c - left
    verts[:, 2] = z_m
    i = 2 * np.arange(len(c) - 1)
    tris = np.concatenate([np.stack([i, i + 1, i + 2], 1), np.stack([i + 1, i + 3, i + 2], 1)])
    return verts, tris.astype(np.uint32)


def skeleton_segments(body_xyz: np.ndarray, parent: np.ndarray) -> np.ndarray:
    """Bone segments ``(k, 2, 3)`` from each body to its parent (parent < 0: a root)."""
    body_xyz = np.asarray(body_xyz, dtype=np.float64)
    parent = np.asarray(parent)
    if body_xyz.ndim != 2 or body_xyz.shape[1] != 3 or parent.shape != body_xyz.shape[:1]:
        raise ValueError(f"body_xyz {body_xyz.shape} must be (nb, 3) and parent {parent.shape} (nb,)")
    if np.any(parent >= len(body_xyz)):
        raise ValueError(f"parent: indices must be < {len(body_xyz)}, got max {parent.max()}")
    child = np.flatnonzero(parent >= 0)
    return np.stack([body_xyz[parent[child]], body_xyz[child]], axis=1)


def decimated_path(points: list[np.ndarray]) -> np.ndarray:
    """(k, 3) strip: every ``TRAJECTORY_DECIMATE``-th old point, then the recent ones."""
    n_old = max(0, len(points) - TRAJECTORY_RECENT)
    keep = list(range(0, n_old, TRAJECTORY_DECIMATE)) + list(range(n_old, len(points)))
    return np.stack([points[i] for i in keep])


def encode_jpeg(rgb: np.ndarray, quality: int) -> bytes:
    """JPEG bytes of an (H, W, 3) uint8 RGB image."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb: must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    ok, buf = cv2.imencode(".jpg", rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError("rgb: JPEG encoding failed")
    return buf.tobytes()


class WorldLogging:
    """Scene, avatar, gaze and egocentric-image methods of ``RerunSink``."""

    rec: rr.RecordingStream
    image_every: int
    jpeg_quality: int

    def _init_world(self, *, styles: bool = True) -> None:
        self._n_scene = {"litter": 0, "obstacle": 0}
        self._trajectory: list[np.ndarray] = []
        self._trajectory_episode: int | None = None
        self._pinhole: tuple | None = None
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if not styles:
            return
        # Style that never changes is logged once, statically: per-step rows then carry
        # only the geometry (smaller files, fewer conversions per step).
        for path, style in (
                ("world/avatar/skeleton", rr.LineStrips3D.from_fields(
                    radii=0.025, colors=SKELETON_COLOR)),
                ("world/avatar/trajectory", rr.LineStrips3D.from_fields(
                    radii=0.03, colors=TRAJECTORY_COLOR)),
                ("world/avatar/heading", rr.Arrows3D.from_fields(
                    radii=0.03, colors=TRAJECTORY_COLOR)),
                ("world/gaze", rr.LineStrips3D.from_fields(radii=0.015))):
            self.rec.log(path, style, static=True)

    def log_scene(self, walkway_centerline: np.ndarray, walkway_width_m: float,
                  litter_xy: np.ndarray, obstacle_xy: np.ndarray,
                  object_radius_m: float = 0.20, object_height_m: float = 0.50,
                  colors: Mapping[str, tuple] | None = None, *,
                  grass_margin_m: float = 5.0) -> None:
        """Log the scene of an episode at the current time (call it at each regeneration).

        Args:
            walkway_centerline: (n, 2) metres, world frame; walkway_width_m: metres.
            litter_xy, obstacle_xy: (n, 2), (m, 2) object centres on the ground.
            object_radius_m, object_height_m: the cylinders' size (standing on z = 0).
            colors: overrides of :data:`COLORS` by key (litter, obstacle, walkway, grass).
        """
        col = {**COLORS, **(colors or {})}
        verts, tris = walkway_ribbon(walkway_centerline, walkway_width_m)
        self.rec.log("world/scene/walkway", rr.Mesh3D(
            vertex_positions=verts, triangle_indices=tris, albedo_factor=col["walkway"]))
        lo = verts[:, :2].min(0) - grass_margin_m
        hi = verts[:, :2].max(0) + grass_margin_m
        self.rec.log("world/scene/ground", rr.Mesh3D(
            vertex_positions=[[lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0],
                              [lo[0], hi[1], 0]],
            triangle_indices=[[0, 1, 2], [0, 2, 3]], albedo_factor=col["grass"]))
        for kind, xy in (("litter", litter_xy), ("obstacle", obstacle_xy)):
            xy = _xy(f"{kind}_xy", xy) if len(np.asarray(xy)) else np.zeros((0, 2))
            for i, (x, y) in enumerate(xy):
                self.rec.log(f"world/scene/{kind}/{i}", rr.Cylinders3D(
                    centers=[[x, y, 0.5 * object_height_m]], lengths=[object_height_m],
                    radii=[object_radius_m], colors=[col[kind]], fill_mode="solid"))
            # objects of the previous scene beyond the new count disappear
            for i in range(len(xy), self._n_scene[kind]):
                self.rec.log(f"world/scene/{kind}/{i}", rr.Clear(recursive=True))
            self._n_scene[kind] = len(xy)

    def log_litter_removed(self, i: int) -> None:
        """Litter object ``i`` was picked up: clear it from the current time on."""
        self.rec.log(f"world/scene/litter/{int(i)}", rr.Clear(recursive=True))

    def log_avatar(self, body_xyz: np.ndarray, parent: np.ndarray, root_xy: np.ndarray,
                   heading_rad: float, *, episode: int | None = None) -> None:
        """Skeleton (line segments to parents), root trajectory and heading arrow.

        Args:
            body_xyz: (nb, 3) body origins, world frame, metres.
            parent: (nb,) int index of each body's parent (< 0 for the root).
            root_xy: (2,) pelvis projected onto the ground; heading_rad: yaw, CCW from +x.
            episode: the trajectory restarts when this changes (default: the
                ``episode`` timeline's current value).
        """
        segs = skeleton_segments(body_xyz, parent).astype(np.float32)
        self.rec.log("world/avatar/skeleton",
                     rr.LineStrips3D.from_fields(strips=segs))
        root = _vec("root_xy", root_xy, (2,))
        episode = self._time.get("episode") if episode is None else episode
        if episode != self._trajectory_episode:
            self._trajectory, self._trajectory_episode = [], episode
        self._trajectory.append(np.array([root[0], root[1], TRAJECTORY_Z_M], dtype=np.float32))
        # a new episode's first root: an empty strip hides the previous episode's path
        strips = [decimated_path(self._trajectory)] if len(self._trajectory) >= 2 else \
            np.zeros((0, 2, 3), np.float32)
        self.rec.log("world/avatar/trajectory", rr.LineStrips3D.from_fields(strips=strips))
        direction = np.array([np.cos(heading_rad), np.sin(heading_rad), 0.0])
        self.rec.log("world/avatar/heading", rr.Arrows3D.from_fields(
            origins=[[root[0], root[1], TRAJECTORY_Z_M]], vectors=[direction]))

    def log_gaze(self, head_xyz: np.ndarray, target_xyz: np.ndarray, module: str) -> None:
        """The gaze ray from ``head_xyz`` (3,) to the fixated point ``target_xyz`` (3,)."""
        head = _vec("head_xyz", head_xyz, (3,))
        target = _vec("target_xyz", target_xyz, (3,))
        color = GAZE_COLORS.get(module, (1.0, 1.0, 1.0, 1.0))
        self.rec.log("world/gaze", rr.LineStrips3D.from_fields(
            strips=[np.stack([head, target])], colors=color, labels=module))

    def wants_image(self, step: int) -> bool:
        """True if ``log_ego_image`` at ``step`` will record the image (every k-th step)."""
        return int(step) % self.image_every == 0

    def log_ego_image(self, step: int, rgb: np.ndarray, intrinsics: Mapping[str, float],
                      cam_pos: np.ndarray, cam_R: np.ndarray) -> bool:
        """The eye's pose (every call), pinhole (static) and JPEG image (every k-th step).

        Args:
            step: decision step (sets the ``step`` timeline); the image is kept when
                ``step % image_every == 0``.
            rgb: (H, W, 3) uint8 RGB.
            intrinsics: fx, fy, cx, cy (pixels), width, height.
            cam_pos: (3,) camera position, world frame; cam_R: (3, 3) world-from-camera
                rotation, MuJoCo camera axes (x right, y up, looking along -z).
        Returns: whether the image was recorded.
        """
        self.set_time(step=step)
        pos = _vec("cam_pos", cam_pos, (3,))
        rot = _vec("cam_R", cam_R, (3, 3))
        self.rec.log("world/avatar/head/eye", rr.Transform3D(translation=pos, mat3x3=rot))
        key = tuple(float(intrinsics[k]) for k in ("fx", "fy", "cx", "cy", "width", "height"))
        if key != self._pinhole:
            fx, fy, cx, cy, w, h = key
            self.rec.log("world/avatar/head/eye", rr.Pinhole(
                focal_length=[fx, fy], principal_point=[cx, cy], width=w, height=h,
                camera_xyz=rr.ViewCoordinates.RUB, image_plane_distance=0.5), static=True)
            self._pinhole = key
        if not self.wants_image(step):
            return False
        self.rec.log("world/avatar/head/eye/image", rr.EncodedImage(
            contents=encode_jpeg(rgb, self.jpeg_quality), media_type="image/jpeg"))
        return True
