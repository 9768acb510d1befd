"""Pinhole camera geometry: pixels <-> rays <-> the ground plane of the avatar frame.

Frames. The avatar ground frame has its origin at the avatar root projected on z = 0,
x along the heading, y to the left, z up. The camera frame is MuJoCo's: x right, y up,
looking along -z. A camera pose is (position (3,), R (3, 3)) with R mapping camera
vectors to ground vectors (ground-from-camera).

Pixel coordinates are continuous: (u, v) = (column, row) measured from the image's
top-left corner, so the centre of pixel [row i, column j] is (j + 0.5, i + 0.5).
Intrinsics are a dict with keys fx, fy, cx, cy (pixels) and width, height (pixels).
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

INTRINSIC_KEYS = ("fx", "fy", "cx", "cy", "width", "height")


def intrinsics_from_fovy(*, width: int, height: int, fovy_deg: float) -> dict:
    """Intrinsics of a MuJoCo camera: square pixels, principal point at the image centre.

    MuJoCo's ``fovy`` is the full vertical field of view, so fy = (height/2)/tan(fovy/2).
    """
    if width <= 0 or height <= 0:
        raise ValueError(f"width={width}, height={height}: must be positive")
    if not 0.0 < fovy_deg < 180.0:
        raise ValueError(f"fovy_deg={fovy_deg}: must be in (0, 180)")
    f = 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2.0)
    return {"fx": float(f), "fy": float(f), "cx": width / 2.0, "cy": height / 2.0,
            "width": int(width), "height": int(height)}


def check_intrinsics(intrinsics: Mapping, image_shape: tuple) -> None:
    """Raise ValueError unless intrinsics has every key and matches image_shape (H, W, ...)."""
    missing = [k for k in INTRINSIC_KEYS if k not in intrinsics]
    if missing:
        raise ValueError(f"intrinsics={dict(intrinsics)!r}: missing keys {missing}")
    if (int(intrinsics["height"]), int(intrinsics["width"])) != tuple(image_shape[:2]):
        raise ValueError(f"intrinsics size {intrinsics['width']}x{intrinsics['height']}: "
                         f"must match the image (H, W) = {tuple(image_shape[:2])}")


def prepare_frame(rgb, intrinsics: Mapping, cam_position, cam_rot, hsv=None):
    """Validate one routine input; returns (rgb, position (3,), rotation (3, 3), hsv).

    rgb must be (H, W, 3) uint8 and match ``intrinsics``; ``hsv`` (OpenCV HSV of rgb) is
    computed unless given, so several routines on one frame can share it.
    """
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb shape {rgb.shape} dtype {rgb.dtype}: must be (H, W, 3) uint8")
    check_intrinsics(intrinsics, rgb.shape)
    if hsv is None:
        import cv2  # noqa: PLC0415  (the geometry above stays numpy-only)
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    return rgb, np.asarray(cam_position, float), np.asarray(cam_rot, float), hsv


def camera_rotation(*, pitch_deg: float, yaw_deg: float = 0.0, roll_deg: float = 0.0) -> np.ndarray:
    """Ground-from-camera rotation (3, 3) of a camera yawed left, pitched down, rolled.

    pitch_deg > 0 looks down; yaw_deg > 0 looks left of the heading; roll_deg rotates the
    image about the viewing axis (counter-clockwise as seen from behind the camera).
    """
    p, y, r = np.deg2rad([pitch_deg, yaw_deg, roll_deg])
    fwd = np.array([np.cos(p) * np.cos(y), np.cos(p) * np.sin(y), -np.sin(p)])
    right = np.array([np.sin(y), -np.cos(y), 0.0])
    up = np.cross(-fwd, right)
    rot0 = np.column_stack([right, up, -fwd])
    c, s = np.cos(r), np.sin(r)
    return rot0 @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def pixel_rays(u, v, intrinsics: Mapping, rot: np.ndarray) -> np.ndarray:
    """Ground-frame ray directions (N, 3) (not normalised, camera-z component -1) of pixels."""
    u = np.atleast_1d(np.asarray(u, float))
    v = np.atleast_1d(np.asarray(v, float))
    d_cam = np.stack([(u - intrinsics["cx"]) / intrinsics["fx"],
                      -(v - intrinsics["cy"]) / intrinsics["fy"],
                      -np.ones_like(u)], axis=-1)
    return d_cam @ np.asarray(rot, float).T


def ground_range(intrinsics: Mapping, position, rot) -> np.ndarray:
    """Horizontal distance (H, W) metres from the camera to where each pixel-centre ray
    meets the ground z = 0; inf for rays at or above the horizon."""
    pos, rot = np.asarray(position, float), np.asarray(rot, float)
    u = np.arange(int(intrinsics["width"])) + 0.5
    v = np.arange(int(intrinsics["height"])) + 0.5
    xn = ((u - intrinsics["cx"]) / intrinsics["fx"])[None, :]
    yn = (-(v - intrinsics["cy"]) / intrinsics["fy"])[:, None]
    d = [rot[k, 0] * xn + rot[k, 1] * yn - rot[k, 2] for k in range(3)]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -pos[2] / d[2]
        r = t * np.hypot(d[0], d[1])
    return np.where((d[2] < 0) & np.isfinite(r), r, np.inf)


def backproject(u, v, intrinsics: Mapping, position, rot, plane_z: float = 0.0):
    """Intersect pixel rays with the horizontal plane z = plane_z.

    Returns (xy (N, 2) ground-frame metres, valid (N,) bool); invalid rays (pointing at
    or above the plane's horizon) get NaN.
    """
    pos = np.asarray(position, float)
    d = pixel_rays(u, v, intrinsics, rot)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (plane_z - pos[2]) / d[:, 2]
    valid = np.isfinite(t) & (t > 0)
    xy = pos[:2] + t[:, None] * d[:, :2]
    xy[~valid] = np.nan
    return xy, valid


def backproject_jacobian(u, v, intrinsics: Mapping, position, rot, plane_z: float = 0.0):
    """d(x, y)/d(u, v) (N, 2, 2) of the plane intersection, in metres per pixel."""
    pos = np.asarray(position, float)
    rot = np.asarray(rot, float)
    d = pixel_rays(u, v, intrinsics, rot)
    t = (plane_z - pos[2]) / d[:, 2]
    dd = np.stack([rot[:, 0] / intrinsics["fx"], -rot[:, 1] / intrinsics["fy"]], axis=-1)  # (3, 2)
    # P = pos + t d with t = h / d_z:  dP = t (dd - d dd_z / d_z)
    jac = t[:, None, None] * (dd[None, :2, :] - d[:, :2, None] * dd[None, 2:3, :] / d[:, 2, None, None])
    return jac


def project(points, intrinsics: Mapping, position, rot):
    """Pixel coordinates (N, 2) of ground-frame points (N, 3); NaN behind the camera."""
    pts = np.atleast_2d(np.asarray(points, float)) - np.asarray(position, float)
    cam = pts @ np.asarray(rot, float)
    z = -cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([intrinsics["cx"] + intrinsics["fx"] * cam[:, 0] / z,
                       intrinsics["cy"] - intrinsics["fy"] * cam[:, 1] / z], axis=-1)
    uv[z <= 0] = np.nan
    return uv


def polar_from_xy(xy, cov_xy=None):
    """(distance_m, angle_rad) (N, 2) of ground points (N, 2), and their covariance.

    angle is atan2(y, x): positive to the left. cov_xy (N, 2, 2) is propagated with the
    polar Jacobian when given; returns (polar, cov_polar or None).
    """
    xy = np.atleast_2d(np.asarray(xy, float))
    r = np.hypot(xy[:, 0], xy[:, 1])
    polar = np.stack([r, np.arctan2(xy[:, 1], xy[:, 0])], axis=-1)
    if cov_xy is None:
        return polar, None
    rr = np.maximum(r, 1e-6)
    jac = np.stack([np.stack([xy[:, 0] / rr, xy[:, 1] / rr], -1),
                    np.stack([-xy[:, 1] / rr**2, xy[:, 0] / rr**2], -1)], axis=1)
    return polar, jac @ cov_xy @ np.transpose(jac, (0, 2, 1))
