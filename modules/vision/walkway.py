"""Walkway routine: grey strip on green grass -> (offset_m, heading_rad).

Method. Grey (low saturation) and grass (green hue) masks, without specks of fewer
than ``min_blob_px`` pixels; an edge point is the
boundary between a grey pixel and a 4-neighbouring grass pixel (sub-pixel neutral:
the shared pixel side). Edge points below the horizon and within max_edge_range_m
(fallback_range_m if too few) are back-projected onto the ground plane z = 0 together with the direction towards
the grey side. In the ground frame the two edges are parallel lines n.p = c_R and
n.p = c_L (n = left normal of the walkway direction t): a grid search over the
direction picks the one minimising the weighted within-edge spread, each point being
labelled right or left edge by the side its grey neighbour lies on; a weighted
Gauss-Newton fit of (theta, c_L, c_R) with a soft width prior (c_L - c_R = width_m)
and 3-sigma outlier trimming refines it. Weights come from the pixel noise propagated
to the ground (so far points count less). The prior also makes one visible edge enough.
A fit whose width is more than ``max_width_error_m`` from the prior is refused (not
seen): its edge points were given to the wrong sides.

offset_m = -(c_L + c_R) / 2 (signed distance of the avatar root, the ground-frame
origin, to the left of the centre line); heading_rad = -angle(t) (avatar heading minus
walkway direction, positive = turned left).

Direction ambiguity: one image cannot tell the walkway's +x direction from -x; the
routine returns the branch closest to heading_prior_rad (default 0, i.e. heading in
(-90, 90] degrees). A tracker or the body's odometry should pass its prediction.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import cv2
import numpy as np

from modules.frames import wrap_angle
from modules.vision.camera import backproject, backproject_jacobian, prepare_frame, project
from modules.perception.measurement import Measurement


@dataclasses.dataclass(frozen=True, kw_only=True)
class WalkwayRoutineConfig:
    """Colour thresholds (OpenCV HSV) and fit settings of the walkway routine."""
    grey_sat_max: int = 30
    """Highest saturation (0..255) of walkway grey (sky renders ~50, grass ~150)."""
    grey_val_min: int = 60
    """Lowest value (0..255) of walkway grey."""
    grass_hue_min: int = 35
    """Lowest hue (0..180) of grass."""
    grass_hue_max: int = 85
    """Highest hue (0..180) of grass."""
    grass_sat_min: int = 60
    """Lowest saturation (0..255) of grass."""
    grass_val_min: int = 30
    """Lowest value (0..255) of grass."""
    width_m: float = 2.0
    """Walkway width used as a soft prior, metres."""
    width_prior_sigma_m: float = 0.15
    """Standard deviation of the width prior, metres."""
    max_edge_range_m: float = 6.0
    """Edge points farther than this from the camera are ignored, metres. Short keeps
    the fit on the local walkway piece where it bends (12 deg turns: p90 heading error
    5.9 deg at 6 m vs 7.0 deg at 15 m) at almost no cost on straight walkways."""
    fallback_range_m: float = 15.0
    """With fewer than min_edge_points within max_edge_range_m, points up to this range
    are used instead (flag "far_edges"), metres."""
    min_edge_points: int = 6
    """Fewer edge points than this -> not seen."""
    max_edge_points: int = 240
    """More edge points than this are subsampled evenly (cost control)."""
    pixel_sigma_px: float = 0.5
    """Standard deviation of an edge point (pixels) propagated to the ground."""
    angle_step_deg: float = 3.0
    """Grid step of the direction search, degrees."""
    min_sigma_offset_m: float = 0.02
    """Floor on the offset standard deviation, metres."""
    min_sigma_heading_deg: float = 0.5
    """Floor on the heading standard deviation, degrees."""
    max_curvature_per_m: float = 0.25
    """Largest |curvature| of the fitted edges (1/m; 0.25 = a 4 m radius); 0 = straight
    edges only (the parallel-line fit)."""
    curvature_steps: int = 4
    """Grid values of the curvature search on each side of 0 (spaced quadratically up to
    max_curvature_per_m, denser near straight)."""
    curvature_prior_sigma_per_m: float = 0.1
    """Standard deviation (1/m) of the zero-mean prior on the curvature, which keeps
    straight walkways straight when the edges are short or noisy."""
    straight_below_sigmas: float = 2.0
    """A fitted curvature within this many of its standard deviations of 0 is not
    significant: the edges are refitted as straight lines (kappa = 0), which keeps a
    straight walkway's accuracy. 0 = always keep the curved fit."""
    grid_points: int = 48
    """The (theta, kappa) grid search runs on at most this many evenly subsampled edge
    points (the Gauss-Newton fit on all)."""
    side_min_cos: float = 0.3
    """After the direction search, edge points whose step to the grey side is more
    along the walkway than across (|cos| to the normal below this) are dropped: they
    lie on a walkway end or an occluder, not on a side edge."""
    min_blob_px: int = 4
    """Grey or grass specks of fewer pixels (8-connected) are dropped from their mask
    before the edges are found: a lone grey pixel in the grass near the feet gives four
    heavily weighted edge points off both edges, enough to turn the direction search
    (docs/gaze.md, a rendered walkway-only episode, where the pixel was the walker's
    wrist site, no longer rendered); 0 or 1 = keep every pixel."""
    max_width_error_m: float = 0.6
    """A fit whose width c_L - c_R is farther than this from width_m (4 s.d. of the
    width prior by default) is refused as not seen (extras["refused"] = "width"): its
    edges were mislabelled (fits of the default scenes lie within 0.04 m of width_m,
    refused ones collapse to 0.1 m or less)."""

    def __post_init__(self):
        for f in ("grey_sat_max", "grey_val_min", "grass_sat_min", "grass_val_min"):
            if not 0 <= getattr(self, f) <= 255:
                raise ValueError(f"{f}={getattr(self, f)}: must be in 0..255")
        if not 0 <= self.grass_hue_min <= self.grass_hue_max <= 180:
            raise ValueError(f"grass_hue_min={self.grass_hue_min}, grass_hue_max="
                             f"{self.grass_hue_max}: must satisfy 0 <= min <= max <= 180")
        if self.fallback_range_m < self.max_edge_range_m:
            raise ValueError(f"fallback_range_m={self.fallback_range_m}: must be >= "
                             f"max_edge_range_m={self.max_edge_range_m}")
        for f in ("width_m", "width_prior_sigma_m", "max_edge_range_m", "pixel_sigma_px",
                  "angle_step_deg"):
            if not getattr(self, f) > 0:
                raise ValueError(f"{f}={getattr(self, f)}: must be > 0")
        if not (self.max_curvature_per_m >= 0 and self.curvature_prior_sigma_per_m > 0
                and self.curvature_steps >= 1 and self.straight_below_sigmas >= 0
                and self.grid_points >= 3):
            raise ValueError(f"max_curvature_per_m={self.max_curvature_per_m}, "
                             f"curvature_prior_sigma_per_m={self.curvature_prior_sigma_per_m}, "
                             f"curvature_steps={self.curvature_steps}, straight_below_sigmas="
                             f"{self.straight_below_sigmas}, grid_points={self.grid_points}: "
                             "must be >= 0, > 0, >= 1, >= 0, >= 3")
        if self.min_blob_px < 0:
            raise ValueError(f"min_blob_px={self.min_blob_px}: must be >= 0")
        if not self.max_width_error_m > 0:
            raise ValueError(f"max_width_error_m={self.max_width_error_m}: must be > 0")
        if self.min_edge_points < 3:
            raise ValueError(f"min_edge_points={self.min_edge_points}: must be >= 3")
        if not 0.0 <= self.side_min_cos < 1.0:
            raise ValueError(f"side_min_cos={self.side_min_cos}: must be in [0, 1)")
        if self.max_edge_points < self.min_edge_points:
            raise ValueError(f"max_edge_points={self.max_edge_points}: must be >= "
                             f"min_edge_points={self.min_edge_points}")


def edge_points(grey: np.ndarray, grass: np.ndarray):
    """Grey/grass boundary points: (u, v) (N, 2) pixels and grey-side unit steps (N, 2)."""
    pts, side = [], []
    for a, b, s in ((grey, grass, 1.0), (grass, grey, -1.0)):
        i, j = np.nonzero(a[:, :-1] & b[:, 1:])  # horizontal neighbours
        pts.append(np.column_stack([j + 1.0, i + 0.5]))
        side.append(np.tile([-s, 0.0], (len(i), 1)))
        i, j = np.nonzero(a[:-1, :] & b[1:, :])  # vertical neighbours
        pts.append(np.column_stack([j + 0.5, i + 1.0]))
        side.append(np.tile([0.0, -s], (len(i), 1)))
    return np.concatenate(pts), np.concatenate(side)


def _drop_specks(mask: np.ndarray, min_px: int) -> np.ndarray:
    """``mask`` without its 8-connected components of fewer than ``min_px`` pixels."""
    if min_px <= 1 or not mask.any():
        return mask
    _, labels, stats, _ = cv2.connectedComponentsWithStats(mask.view(np.uint8), connectivity=8)
    small = stats[:, cv2.CC_STAT_AREA] < min_px
    small[0] = False   # label 0 is the background
    return mask & ~small[labels] if small.any() else mask


class WalkwayRoutine:
    """Fit the walkway's two edges on the ground plane; see the module docstring."""

    def __init__(self, config: WalkwayRoutineConfig = WalkwayRoutineConfig()):
        self.config = config

    def masks(self, hsv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Boolean (H, W) grey and grass masks of an HSV image."""
        c = self.config
        grey = cv2.inRange(hsv, (0, 0, c.grey_val_min), (180, c.grey_sat_max, 255)) > 0
        grass = cv2.inRange(hsv, (c.grass_hue_min, c.grass_sat_min, c.grass_val_min),
                            (c.grass_hue_max, 255, 255)) > 0
        return _drop_specks(grey, c.min_blob_px), _drop_specks(grass, c.min_blob_px)

    def measure(self, rgb: np.ndarray, intrinsics: Mapping, cam_position, cam_rot, *,
                heading_prior_rad: float = 0.0, hsv: np.ndarray | None = None) -> Measurement:
        """(offset_m, heading_rad) of the avatar relative to the walkway, or not seen.

        rgb: (H, W, 3) uint8; intrinsics dict; cam_position (3,) m and cam_rot (3, 3)
        ground-from-camera; heading_prior_rad picks the walkway direction branch.
        """
        rgb, pos, rot, hsv = prepare_frame(rgb, intrinsics, cam_position, cam_rot, hsv)
        uv, side = edge_points(*self.masks(hsv))
        c = self.config
        if len(uv) < c.min_edge_points:
            return Measurement.not_seen(n_edge_points=len(uv))
        p, ok = backproject(uv[:, 0], uv[:, 1], intrinsics, pos, rot)
        q, ok2 = backproject(uv[:, 0] + side[:, 0], uv[:, 1] + side[:, 1], intrinsics, pos, rot)
        rng = np.where(ok & ok2, np.hypot(*(p - pos[:2]).T), np.inf)
        ok = rng < c.max_edge_range_m
        far = ok.sum() < c.min_edge_points
        if far:
            ok = rng < c.fallback_range_m
        if ok.sum() < c.min_edge_points:
            return Measurement.not_seen(n_edge_points=int(ok.sum()))
        idx = np.flatnonzero(ok)
        if len(idx) > c.max_edge_points:
            idx = idx[np.linspace(0, len(idx) - 1, c.max_edge_points).astype(int)]
        p, g, uv = p[idx], q[idx] - p[idx], uv[idx]
        jac = backproject_jacobian(uv[:, 0], uv[:, 1], intrinsics, pos, rot)
        cov = c.pixel_sigma_px**2 * jac @ np.transpose(jac, (0, 2, 1))  # (N, 2, 2)
        fit = self._fit(p, g, cov)
        if fit is None:
            return Measurement.not_seen(n_edge_points=len(p))
        theta, kappa, c_l, c_r, cov4, n_l, n_r = fit
        if abs((c_l - c_r) - c.width_m) > c.max_width_error_m:
            return Measurement.not_seen(n_edge_points=len(p), refused="width",
                                        width_m=c_l - c_r)
        # choose the direction branch nearest the prior: heading = -theta (walked the other
        # way the reference circle turns the other way and left and right swap)
        if abs(wrap_angle(-theta - heading_prior_rad)) > abs(wrap_angle(-(theta + np.pi) - heading_prior_rad)):
            theta, kappa, c_l, c_r, n_l, n_r = theta + np.pi, -kappa, -c_r, -c_l, n_r, n_l
        value = np.array([-(c_l + c_r) / 2.0, float(wrap_angle(-theta))])
        a = np.array([[0.0, 0.0, -0.5, -0.5], [-1.0, 0.0, 0.0, 0.0]])
        cov2 = a @ cov4 @ a.T + np.diag([c.min_sigma_offset_m**2,
                                         np.deg2rad(c.min_sigma_heading_deg)**2])
        flags = frozenset({"one_edge"} if min(n_l, n_r) < 3 else ()) | frozenset(
            {"far_edges"} if far else ())
        extras = {"n_edge_points": len(p), "n_left": n_l, "n_right": n_r,
                  "width_m": c_l - c_r, "theta_rad": theta, "c_left_m": c_l, "c_right_m": c_r,
                  "curvature_per_m": kappa,
                  "edge_lines_px": self._edge_lines_px(theta, kappa, c_l, c_r, intrinsics,
                                                       pos, rot)}
        return Measurement(value=value, covariance=cov2, seen=True, flags=flags, extras=extras)

    def _fit(self, p, g, cov):
        """Grid search + weighted Gauss-Newton of two concentric edges (module docstring).

        p: (N, 2) ground points, g: (N, 2) steps towards the grey side, cov: (N, 2, 2).
        Returns (theta, kappa, c_left, c_right, cov (4, 4) of (theta, kappa, c_l, c_r),
        n_left, n_right).
        """
        c = self.config
        thetas = np.deg2rad(np.arange(0.0, 180.0, c.angle_step_deg))
        if c.max_curvature_per_m > 0:
            half = c.max_curvature_per_m * (np.arange(1, c.curvature_steps + 1)
                                            / c.curvature_steps) ** 2
            kappas = np.concatenate([-half[::-1], [0.0], half])
        else:
            kappas = np.zeros(1)
        tt, kk = np.meshgrid(thetas, kappas, indexing="ij")
        tt, kk = tt.ravel(), kk.ravel()                                   # (G,)
        sub = np.arange(len(p))
        if len(p) > c.grid_points:   # the search on an even subsample, the fit on all
            sub = np.linspace(0, len(p) - 1, c.grid_points).astype(int)
        ps, gs, cs = p[sub], g[sub], cov[sub]
        d, ga, gb = _distance_parts(ps, tt[:, None], kk[:, None])        # (G, n) each
        ct, st = np.cos(tt)[:, None], np.sin(tt)[:, None]
        along_g = gs[:, 0] * ct + gs[:, 1] * st                           # t.g, n.g (G, n)
        across_g = -gs[:, 0] * st + gs[:, 1] * ct
        right = ga * along_g + gb * across_g > 0  # grey on the +d (left) side -> right edge
        # point variance across the edge, along the straight normal (weights only)
        var = st**2 * cs[:, 0, 0] - 2 * st * ct * cs[:, 0, 1] + ct**2 * cs[:, 1, 1] + 1e-6
        w = 1.0 / var
        cost = np.zeros(len(tt))
        for grp in (right, ~right):
            wg = w * grp
            sw = wg.sum(1) + 1e-12
            mean = (wg * d).sum(1) / sw
            cost += (wg * (d - mean[:, None])**2).sum(1)
        cost += (kk / c.curvature_prior_sigma_per_m) ** 2
        k = int(np.argmin(cost))
        theta, kappa = tt[k], kk[k]
        _, grad = signed_distance(p, theta, kappa)
        is_right = np.einsum("ni,ni->n", grad, g) > 0
        across = np.abs(np.einsum("ni,ni->n", grad, g)) / (np.linalg.norm(g, axis=1) + 1e-12)
        keep = across >= c.side_min_cos
        if keep.sum() < c.min_edge_points:
            return None
        for iters in (3, 2):  # fit, trim 3-sigma outliers, refit once
            sol = self._gauss_newton(theta, kappa, p[keep], is_right[keep], cov[keep], iters)
            if sol is None:
                return None
            theta, kappa, c_l, c_r, cov4, res = sol
            new_keep = keep.copy()
            new_keep[keep] = np.abs(res) < 3.0 * max(1.0, np.sqrt(np.mean(res**2)))
            if new_keep.sum() < c.min_edge_points or new_keep.sum() == keep.sum():
                break
            keep = new_keep
        if kappa != 0 and abs(kappa) < c.straight_below_sigmas * np.sqrt(cov4[1, 1]):
            sol = self._gauss_newton(theta, 0.0, p[keep], is_right[keep], cov[keep], 3,
                                     straight=True)
            if sol is not None:
                theta, kappa, c_l, c_r, cov4, _ = sol
        n_r = int((is_right & keep).sum())
        return theta, kappa, c_l, c_r, cov4, int(keep.sum()) - n_r, n_r

    def _gauss_newton(self, theta, kappa, p, is_right, cov, iters: int = 4,
                      straight: bool = False):
        """Weighted LS of (theta, kappa, c_l, c_r): point residuals d(p) - c_side, the width
        prior (c_l - c_r = width_m) and the curvature prior (kappa = 0); kappa stays 0 when
        max_curvature_per_m is 0 or ``straight``. Returns them, their covariance (4, 4) and the normalised
        point residuals."""
        c = self.config
        curved = c.max_curvature_per_m > 0 and not straight
        k = 4 if curved else 3
        right = is_right.astype(float)
        d, _ = signed_distance(p, theta, kappa)
        c_r = np.median(d[is_right]) if is_right.any() else np.median(d) - c.width_m
        c_l = np.median(d[~is_right]) if (~is_right).any() else c_r + c.width_m
        for _ in range(iters):
            d, grad = signed_distance(p, theta, kappa)
            sig = np.sqrt(np.einsum("ni,nij,nj->n", grad, cov, grad) + 1e-6)
            jac = np.zeros((len(p) + 1 + curved, k))
            d_theta, d_kappa = distance_derivatives(p, theta, kappa)
            jac[:len(p), 0] = d_theta
            jac[:len(p), k - 2] = right - 1.0
            jac[:len(p), k - 1] = -right
            jac[len(p), k - 2:] = [1.0, -1.0]
            res = np.append(d - np.where(is_right, c_r, c_l), (c_l - c_r) - c.width_m)
            sig_all = np.append(sig, c.width_prior_sigma_m)
            if curved:
                jac[:len(p), 1] = d_kappa
                jac[-1, 1] = 1.0
                res = np.append(res, kappa)
                sig_all = np.append(sig_all, c.curvature_prior_sigma_per_m)
            jw, rw = jac / sig_all[:, None], res / sig_all
            try:
                cov_k = np.linalg.inv(jw.T @ jw)
            except np.linalg.LinAlgError:
                return None
            delta = -cov_k @ (jw.T @ rw)
            theta, c_l, c_r = theta + delta[0], c_l + delta[k - 2], c_r + delta[k - 1]
            if curved:
                kappa = float(np.clip(kappa + delta[1], -2 * c.max_curvature_per_m,
                                      2 * c.max_curvature_per_m))
            if np.abs(delta).max() < 1e-7:
                break
        d, grad = signed_distance(p, theta, kappa)
        sig = np.sqrt(np.einsum("ni,nij,nj->n", grad, cov, grad) + 1e-6)
        res = (d - np.where(is_right, c_r, c_l)) / sig
        chi2 = max(1.0, float(np.mean(res**2)))
        cov4 = np.zeros((4, 4))
        idx = [0, 1, 2, 3] if curved else [0, 2, 3]
        cov4[np.ix_(idx, idx)] = cov_k * chi2
        return theta, kappa, c_l, c_r, cov4, res

    @staticmethod
    def _edge_lines_px(theta, kappa, c_l, c_r, intr, pos, rot, near_m=1.0, far_m=15.0, k=8):
        """Pixel polylines (2, k, 2) [edge L/R, near..far, (u, v)] of the fitted edges: k
        points of each edge circle from near_m to far_m (along it, at most a quarter turn)
        ahead of the camera."""
        out = []
        if abs(kappa) > 1e-9:   # at most a quarter turn of a tight circle
            far_m = min(far_m, max(near_m + 1.0, np.pi / 2 / abs(kappa)))
        for cc in (c_l, c_r):
            pts = _edge_points(theta, kappa, cc, pos[:2], np.linspace(near_m, far_m, k))
            out.append(project(np.c_[pts, np.zeros(k)], intr, pos, rot))
        return np.array(out)


def _distance_parts(p, theta, kappa):
    """(d, grad.t, grad.n) of :func:`signed_distance`, without building the gradient."""
    ct, st = np.cos(theta), np.sin(theta)
    a = p[..., 0] * ct + p[..., 1] * st
    b = -p[..., 0] * st + p[..., 1] * ct
    q = np.sqrt((1 - kappa * b) ** 2 + (kappa * a) ** 2)
    return (2 * b - kappa * (a * a + b * b)) / (1 + q), -kappa * a / q, (1 - kappa * b) / q


def distance_derivatives(p: np.ndarray, theta: float, kappa: float):
    """(dd/dtheta, dd/dkappa) (N,) each of :func:`signed_distance`: turning the frame by
    theta moves (a, b) by (b, -a), so dd/dtheta = (grad.t) b - (grad.n) a = -a / q;
    dd/dkappa = (-(a^2 + b^2)(1 + q) - (2b - kappa(a^2 + b^2)) dq/dkappa) / (1 + q)^2,
    dq/dkappa = (kappa a^2 - (1 - kappa b) b) / q."""
    ct, st = np.cos(theta), np.sin(theta)
    a = p[:, 0] * ct + p[:, 1] * st
    b = -p[:, 0] * st + p[:, 1] * ct
    r2 = a * a + b * b
    q = np.sqrt((1 - kappa * b) ** 2 + (kappa * a) ** 2)
    dq = (kappa * a * a - (1 - kappa * b) * b) / q
    return -a / q, (-r2 * (1 + q) - (2 * b - kappa * r2) * dq) / (1 + q) ** 2


def signed_distance(p: np.ndarray, theta, kappa):
    """Signed distance d (left +) of ground points p (N, 2) from the circle through the
    origin with direction theta and curvature kappa (a line for kappa = 0), and its
    gradient (unit; n at the origin). theta, kappa: scalars or (G, 1) arrays → (G, N).

    d = (2 b - kappa (a^2 + b^2)) / (1 + q), q = sqrt((1 - kappa b)^2 + kappa^2 a^2),
    a = p.t, b = p.n: the circle's 1/kappa - |p - centre| without cancellation.
    grad d = (-kappa a t + (1 - kappa b) n) / q."""
    ct, st = np.cos(theta), np.sin(theta)
    d, ga, gb = _distance_parts(p, theta, kappa)
    grad = np.stack([ga * ct - gb * st, ga * st + gb * ct], axis=-1)
    return d, grad


def _edge_points(theta, kappa, level, start, s):
    """Ground points (k, 2) of the level set d = level of the reference circle, at arc
    lengths s along it from its point nearest ``start`` (2,)."""
    t = np.array([np.cos(theta), np.sin(theta)])
    n = np.array([-t[1], t[0]])
    if abs(kappa) < 1e-9:
        base = level * n
        foot = base + t * (t @ (start - base))
        return foot + s[:, None] * t
    centre = n / kappa
    rho = abs(1.0 / kappa - level)        # the level set's radius about the centre
    v = start - centre
    # along t at the origin: counter-clockwise about the centre for kappa > 0
    ang = np.arctan2(v[1], v[0]) + np.sign(kappa) * s / rho
    return centre + rho * np.stack([np.cos(ang), np.sin(ang)], axis=1)
