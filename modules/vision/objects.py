"""Litter / obstacle routine: nearest cylinder of one colour -> (distance_m, angle_rad).

Pipeline (one RGB frame): HSV colour threshold (cv2.inRange) restricted to pixels whose
ray meets the ground within max_range_m (no sky blobs) -> optional closing -> connected
components -> a coarse distance per blob keeps only the candidates for the nearest ->
per candidate a ground-contact pixel -> back-projection through the pinhole onto a
horizontal plane -> the cylinder centre -> polar coordinates in the avatar ground frame
and a covariance from the pixel noise (col/row/border sigmas) propagated through the
back-projection Jacobian. The nearest blob wins — with a foveal window
(``measure(..., fovea_rad=...)``, rendered perception) the nearest among the blobs whose
centre lies within the window around the optical axis; nothing outside it is measured.

Contact pixel. With no anti-aliasing a pixel shows the object iff its centre ray hits
it, so the object's lowest image point lies on the bottom edge of its lowest pixel
row (v = row + 1). The lowest image point of the base circle is where an iso-row ground
line touches the circle, so the centre lies radius_m beyond it along the ground normal
of that iso-row line (away from the camera). Its column is the middle of the lowest-row
run of pixels (the nearer of merged objects owns the lowest row). If the blob touches
the bottom image border the base is cut off: the topmost point (far rim of the top
face, plane z = height_m) is used instead, and the centre lies radius_m before it.
If it touches a side border, the column comes from the visible side edge minus the
expected half width (fx * radius / depth). A depth image, when given, replaces the
plane intersection by the measured 3-D point of the blob's central column.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import cv2
import numpy as np

from modules.vision.camera import (backproject, backproject_jacobian, ground_range, pixel_rays,
                                   polar_from_xy, prepare_frame)
from modules.perception.measurement import Measurement


@dataclasses.dataclass(frozen=True, kw_only=True)
class ObjectRoutineConfig:
    """Colour thresholds and geometry of one object class (OpenCV HSV: H 0..180, S, V 0..255)."""
    name: str = "litter"
    """Module name the routine serves ("litter" or "obstacle")."""
    hue_min: int = 140
    """Lowest hue (OpenCV units, 0..180) of the object colour; above hue_max the interval
    wraps past 180 (reds: e.g. 168..12)."""
    hue_max: int = 170
    """Highest hue (OpenCV units, 0..180) of the object colour."""
    sat_min: int = 100
    """Lowest saturation (0..255); the light-blue sky and the grey walkway lie below."""
    val_min: int = 40
    """Lowest value/brightness (0..255); keeps the shaded side, drops near-black."""
    radius_m: float = 0.20
    """Cylinder radius, metres."""
    height_m: float = 0.50
    """Cylinder height, metres."""
    min_area_px: int = 1
    """Smallest blob (pixels) kept; far objects are 1-2 pixels wide at 96x128."""
    close_px: int = 0
    """Side of the square closing kernel (pixels); 0 = no morphology (default: the
    renders are clean and an opening would erase far objects)."""
    col_sigma_px: float = 0.6
    """Column standard deviation of the contact pixel (pixels), propagated to the ground
    (calibrated on the test renders: median |error|/sigma ~ 0.65 for the angle)."""
    row_sigma_px: float = 0.35
    """Row standard deviation of the contact pixel (pixels), propagated to the ground."""
    border_sigma_px: float = 5.0
    """Column standard deviation (pixels) when the blob is cut by a side border."""
    merged_sigma_factor: float = 2.0
    """Column standard deviation multiplier for a "merged" blob."""
    min_sigma_distance_m: float = 0.03
    """Floor on the distance standard deviation (model error), metres."""
    min_sigma_angle_deg: float = 0.3
    """Floor on the angle standard deviation (model error), degrees."""
    max_range_m: float = 30.0
    """Pixels whose ray meets the ground farther than this (or never) are ignored, and so
    are blobs whose contact point lies beyond it, metres (the last distance bin starts
    at 20 m; a 0.4 m wide object at 30 m is one pixel wide at 96x128)."""
    merge_factor: float = 1.4
    """A blob wider than merge_factor x the expected object width + 1 px is flagged "merged"."""

    def __post_init__(self):
        for f in ("hue_min", "hue_max"):
            if not 0 <= getattr(self, f) <= 180:
                raise ValueError(f"{f}={getattr(self, f)}: must be in 0..180")
        for f in ("sat_min", "val_min"):
            if not 0 <= getattr(self, f) <= 255:
                raise ValueError(f"{f}={getattr(self, f)}: must be in 0..255")
        for f in ("radius_m", "height_m", "col_sigma_px", "row_sigma_px", "border_sigma_px",
                  "merged_sigma_factor", "max_range_m", "merge_factor"):
            if not getattr(self, f) > 0:
                raise ValueError(f"{f}={getattr(self, f)}: must be > 0")
        for f in ("min_area_px", "close_px", "min_sigma_distance_m", "min_sigma_angle_deg"):
            if getattr(self, f) < 0:
                raise ValueError(f"{f}={getattr(self, f)}: must be >= 0")


LITTER = ObjectRoutineConfig(name="litter", hue_min=140, hue_max=170, sat_min=100)
"""Magenta (0.85, 0.10, 0.75): rendered hue ~154. The routine's default, for unit tests on
synthetic renders; scene runs take their classes from the scene's templates
(``scenes.appearance.vision_config``)."""
OBSTACLE = ObjectRoutineConfig(name="obstacle", hue_min=100, hue_max=122, sat_min=130)
"""Blue (0.10, 0.35, 0.95): rendered hue ~111, saturation ~228 (sky: ~50). Default for
unit tests, as LITTER."""


def _runs(cols: np.ndarray) -> list[np.ndarray]:
    """Split sorted integer columns into contiguous runs."""
    return np.split(cols, np.nonzero(np.diff(cols) > 1)[0] + 1)


def _iso_row_normal(xy3: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Unit ground normal (2,) of an iso-row line, pointing away from the camera.

    xy3: ground points (3, 2) of pixels (u, v), (u - 1, v), (u + 1, v).
    """
    e = xy3[2] - xy3[1]
    n = np.array([e[1], -e[0]]) / np.hypot(e[0], e[1])
    return n if n @ (xy3[0] - pos[:2]) >= 0 else -n


class ObjectRoutine:
    """Find the nearest object of one colour; see the module docstring for the method."""

    def __init__(self, config: ObjectRoutineConfig = LITTER):
        self.config = config

    def mask(self, hsv: np.ndarray, ground: np.ndarray | None = None) -> np.ndarray:
        """uint8 (H, W) mask (255 = object colour) of an HSV image (H, W, 3) uint8.

        ground: optional boolean (H, W) of pixels whose ray meets the ground within
        max_range_m; an object's lowest pixels always do, so sky (above the horizon, or
        beyond a clipped/finite ground plane) cannot make blobs.
        """
        c = self.config
        if c.hue_min <= c.hue_max:
            m = cv2.inRange(hsv, (c.hue_min, c.sat_min, c.val_min), (c.hue_max, 255, 255))
        else:  # wraps past 180
            m = (cv2.inRange(hsv, (c.hue_min, c.sat_min, c.val_min), (180, 255, 255))
                 | cv2.inRange(hsv, (0, c.sat_min, c.val_min), (c.hue_max, 255, 255)))
        if ground is not None:
            m[~ground] = 0
        if c.close_px > 1:
            m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((c.close_px, c.close_px), np.uint8))
        return m

    def measure(self, rgb: np.ndarray, intrinsics: Mapping, cam_position, cam_rot, *,
                depth: np.ndarray | None = None, hsv: np.ndarray | None = None,
                fovea_rad: float | None = None, field_rad: float = np.pi) -> Measurement:
        """Nearest object as (distance_m, angle_rad) in the avatar ground frame.

        rgb: (H, W, 3) uint8; intrinsics: dict fx, fy, cx, cy, width, height;
        cam_position: (3,) metres and cam_rot: (3, 3) ground-from-camera (camera.py);
        depth: optional (H, W) float z-depth in metres (MuJoCo depth rendering);
        hsv: optional precomputed cv2.COLOR_RGB2HSV of rgb (shared between routines).
        fovea_rad: the foveal window — only detections whose centre (at half the object
        height) lies within this angle of the optical axis count (None: the whole
        frame); field_rad: only detections at most this far off the heading count.
        Without a window, only blobs whose coarse range (bounding-box bottom on the
        ground) is near the smallest one are measured fully (cost flat in the blob count).
        """
        if fovea_rad is None:
            dets = self.detect_all(rgb, intrinsics, cam_position, cam_rot, depth=depth, hsv=hsv,
                                   nearest_only=True)
        else:
            dets = self.detect_all(rgb, intrinsics, cam_position, cam_rot, depth=depth, hsv=hsv,
                                   fovea_rad=fovea_rad)
            dets = [m for m in dets if self.foveal_angle(m, cam_position, cam_rot) <= fovea_rad]
        dets = [m for m in dets if abs(m.value[1]) <= field_rad]
        if not dets:
            return Measurement.not_seen(n_blobs=0)
        best = min(dets, key=lambda m: m.value[0])
        best.extras["n_candidates"] = len(dets)
        return best

    def foveal_angle(self, m: Measurement, cam_position, cam_rot) -> float:
        """Angle (rad) between the optical axis and the ray to detection m's centre."""
        axis = np.asarray(cam_rot, float) @ np.array([0.0, 0.0, -1.0])
        ray = np.array([*m.ground_xy, 0.5 * self.config.height_m]) - np.asarray(cam_position, float)
        return float(np.arccos(np.clip(ray @ axis / max(np.linalg.norm(ray), 1e-9), -1.0, 1.0)))

    def detect_all(self, rgb, intrinsics, cam_position, cam_rot, *, depth=None,
                   hsv=None, nearest_only: bool = False,
                   fovea_rad: float | None = None) -> list[Measurement]:
        """One Measurement per blob of the object colour (unsorted); [] if none.

        nearest_only: measure only the candidates for the nearest blob (see measure);
        fovea_rad: measure only blobs that reach within fovea_rad + 3 deg of the optical
        axis (the caller tests the measured centres exactly).
        """
        rgb, pos, rot, hsv = prepare_frame(rgb, intrinsics, cam_position, cam_rot, hsv)
        mask = self.mask(hsv, ground_range(intrinsics, pos, rot) < self.config.max_range_m)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        ks = np.arange(1, n)[stats[1:, cv2.CC_STAT_AREA] >= self.config.min_area_px]
        if fovea_rad is not None and len(ks):
            ks = ks[self._near_axis(stats[ks], intrinsics, fovea_rad + np.deg2rad(3.0))]
        if nearest_only and len(ks) > 1:
            ks = ks[self._candidates(stats[ks], intrinsics, pos, rot)]
        out = []
        for k in ks:
            x0, y0, w, h = (stats[k, i] for i in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP,
                                                   cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
            rows, cols = np.nonzero(labels[y0:y0 + h, x0:x0 + w] == k)
            m = self._blob(rows + y0, cols + x0, intrinsics, pos, rot, depth)
            if m is not None:
                out.append(m)
        return out

    @staticmethod
    def _near_axis(stats: np.ndarray, intr, radius_rad: float) -> np.ndarray:
        """Boolean (K,) of blobs whose bounding box comes within radius_rad of the optical
        axis (the principal point): the box point nearest to it, as a pinhole angle."""
        x0, y0 = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
        u = np.clip(intr["cx"], x0, x0 + stats[:, cv2.CC_STAT_WIDTH])
        v = np.clip(intr["cy"], y0, y0 + stats[:, cv2.CC_STAT_HEIGHT])
        tan = np.hypot((u - intr["cx"]) / intr["fx"], (v - intr["cy"]) / intr["fy"])
        return np.arctan(tan) <= radius_rad

    def _candidates(self, stats: np.ndarray, intr, pos, rot) -> np.ndarray:
        """Boolean (K,) of blobs that may be the nearest.

        Coarse distance (from the avatar root, like the final value): ground point under
        the bounding-box bottom centre. Kept: every blob cut by the bottom border (base
        out of view, coarse distance unknown) and every other blob within 1.15 x the
        smallest coarse distance of the uncut ones + 0.6 m.
        """
        u = stats[:, cv2.CC_STAT_LEFT] + 0.5 * stats[:, cv2.CC_STAT_WIDTH]
        v = (stats[:, cv2.CC_STAT_TOP] + stats[:, cv2.CC_STAT_HEIGHT]).astype(float)
        xy, ok = backproject(u, v, intr, pos, rot)
        dist = np.where(ok, np.hypot(xy[:, 0], xy[:, 1]), np.inf)
        cut = v >= intr["height"]
        if cut.all():
            return cut
        return cut | (dist <= 1.15 * dist[~cut].min() + 0.6)

    def _blob(self, rows, cols, intr, pos, rot, depth) -> Measurement | None:
        c = self.config
        flags = set()
        if cols.min() == 0:
            flags.add("border_left")
        if cols.max() == int(intr["width"]) - 1:
            flags.add("border_right")
        if rows.max() == int(intr["height"]) - 1:
            flags |= {"border_bottom", "top_rim"}
        est = self._rim_centre(rows, cols, flags, intr, pos, rot)
        if est is None:
            return None
        centre, cov_xy, (u, v) = est
        if depth is not None:
            centre = self._depth_centre(rows, cols, u, depth, intr, pos, rot, centre)
            flags.add("depth")
        if cols.max() - cols.min() + 1 > c.merge_factor * self._expected_width_px(
                centre, intr, pos, rot) + 1:
            flags.add("merged")
            cov_xy = cov_xy * c.merged_sigma_factor**2
        polar, cov = polar_from_xy(centre[None], cov_xy[None])
        cov = cov[0] + np.diag([c.min_sigma_distance_m**2, np.deg2rad(c.min_sigma_angle_deg)**2])
        bbox = (int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1)
        return Measurement(value=polar[0], covariance=cov, seen=True, ground_xy=centre,
                           flags=frozenset(flags), extras={"pixel": (u, v), "bbox": bbox})

    def _rim_centre(self, rows, cols, flags, intr, pos, rot):
        """Centre from the lowest point of the base (or the top rim if the base is cut).

        Returns (centre (2,), cov_xy (2, 2), pixel (u, v)) or None.
        """
        c = self.config
        if "top_rim" in flags:
            # the near object owns the bottom border; its top rim lies above those columns
            near = np.isin(cols, np.unique(cols[rows == int(intr["height"]) - 1]))
            ref_row = rows[near].min()
            v, plane_z, sign = float(ref_row), c.height_m, -1.0
        else:
            ref_row = rows.max()
            v, plane_z, sign = float(ref_row) + 1.0, 0.0, 1.0
        run = max(_runs(np.sort(cols[rows == ref_row])), key=len)
        u = 0.5 * (run[0] + run[-1] + 1.0)
        u, sigma_u = self._side_corrected_u(u, v, rows, cols, flags, intr, pos, rot, plane_z)
        xy3, valid = backproject([u, u - 1.0, u + 1.0], [v, v, v], intr, pos, rot, plane_z)
        if not valid.all() or np.hypot(*xy3[0]) > c.max_range_m:
            return None
        centre = xy3[0] + sign * c.radius_m * _iso_row_normal(xy3, pos)
        jac = backproject_jacobian([u], [v], intr, pos, rot, plane_z)[0]
        cov_xy = jac @ np.diag([sigma_u**2, c.row_sigma_px**2]) @ jac.T
        return centre, cov_xy, (u, v)

    def _expected_width_px(self, centre_xy, intr, pos, rot) -> float:
        """Image width (pixels) of a cylinder of radius_m centred at ground point centre_xy."""
        p = np.array([centre_xy[0], centre_xy[1], 0.5 * self.config.height_m]) - pos
        z = -(p @ rot)[2]
        return 2.0 * intr["fx"] * self.config.radius_m / max(z, 1e-3)

    def _side_corrected_u(self, u, v, rows, cols, flags, intr, pos, rot, plane_z):
        """Column of the object's axis when a side border cuts the blob (else unchanged)."""
        c = self.config
        left, right = "border_left" in flags, "border_right" in flags
        if left == right:  # neither, or spanning the whole width
            return u, c.col_sigma_px if not left else c.border_sigma_px
        xy, valid = backproject([u], [v], intr, pos, rot, plane_z)
        if not valid[0]:
            return u, c.border_sigma_px
        half = 0.5 * self._expected_width_px(xy[0], intr, pos, rot)
        lower = rows >= rows.min() + 0.75 * (rows.max() - rows.min())
        u = (cols[lower].max() + 1.0 - half) if left else (cols[lower].min() + half)
        return float(u), c.border_sigma_px

    def _depth_centre(self, rows, cols, u, depth, intr, pos, rot, fallback):
        """Centre from the depth image: median over the blob's central column pixels."""
        sel = np.abs(cols + 0.5 - u) <= 1.0
        if not sel.any():
            return fallback
        uu, vv = cols[sel] + 0.5, rows[sel] + 0.5
        z = depth[rows[sel], cols[sel]]
        pts = pos + pixel_rays(uu, vv, intr, rot) * z[:, None]  # camera-z of rays is -1
        horiz = pts[:, :2] - pos[:2]
        horiz /= np.linalg.norm(horiz, axis=1, keepdims=True)
        return np.median(pts[:, :2] + self.config.radius_m * horiz, axis=0)
