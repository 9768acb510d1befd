"""Procedural sidewalk layout and its ground truth — pure numpy, no MuJoCo.

A layout is a walkway centre line (a polyline in the ground plane, world frame, z up,
metres), its width, and litter / obstacle centres placed on and beside it with a minimum
separation. The ground-truth functions below implement the shared conventions:

* egocentric object state (Fig. 7 of the paper): ``distance_m`` from the avatar root
  projected to the ground to the object centre, ``angle_rad`` = bearing relative to the
  avatar heading, wrapped to (-pi, pi], positive = to the LEFT;
* walkway state: ``offset_m`` = signed lateral distance from the centre line, positive =
  LEFT of it looking along the walkway; ``heading_rad`` = avatar heading minus walkway
  tangent direction, wrapped, positive = turned left.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from modules.frames import wrap_angle
from modules.errors import UserError

MAX_LENGTH_M = 2000.0
"""Longest walkway a spec may ask for (bounded work: one build stays within seconds)."""
MAX_PIECES = 200
"""Most straight pieces of the centre line (``ceil(length_m / segment_length_m)``); each
is one walkway geom, rebuilt every episode (~4 ms each on the 2-core machines)."""
MAX_OBJECTS = 200
"""Most litter objects, and most obstacles, per episode (each is a prop, ~15 ms per episode
rebuild each; the paper has 35-40 of each)."""
PLACEMENT_ATTEMPTS = 200
"""Rejection-sampling draws per object before a layout is declared unplaceable."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class LayoutConfig:
    """Walkway shape, object counts and placement for :func:`generate_layout`."""

    length_m: float = 150.0
    """Walkway length along its centre line; 325 steps x 0.3 s x 1.3 m/s = 127 m, plus margin."""
    width_m: float = 2.0
    """Walkway width."""
    segment_length_m: float = 10.0
    """Length of one straight piece of the centre-line polyline."""
    max_turn_deg: float = 0.0
    """Largest heading change between consecutive pieces (0 = straight walkway)."""
    max_heading_deg: float = 30.0
    """Largest deviation of the walkway direction from +x, so turns never loop back."""
    litter_count: tuple[int, int] = (35, 40)
    """Inclusive range [min, max] of litter objects per episode."""
    obstacle_count: tuple[int, int] = (35, 40)
    """Inclusive range [min, max] of obstacles per episode."""
    object_radius_m: float = 0.2
    """Ground footprint radius of one litter object or obstacle."""
    band_m: float = 2.0
    """Objects are placed at lateral offsets within +-band_m of the centre line."""
    min_separation_m: float = 0.8
    """Smallest centre-to-centre distance between any two objects (>= 2 x radius)."""
    start_along_m: float = 1.0
    """Start position of the avatar, measured along the centre line."""
    start_offset_m: float = 0.0
    """Start lateral offset from the centre line (positive = left)."""
    start_heading_deg: float = 0.0
    """Start heading relative to the walkway direction (positive = left)."""
    start_clear_m: float = 3.0
    """No object is placed closer than this (along the walkway) ahead of the start."""
    end_margin_m: float = 2.0
    """No object is placed within this distance of the walkway's far end."""

    def __post_init__(self) -> None:
        for name in ("length_m", "width_m", "segment_length_m", "object_radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise UserError(f"{name}={value!r}: must be a finite number > 0")
        for name in ("max_turn_deg", "max_heading_deg", "band_m", "start_clear_m",
                     "end_margin_m", "start_along_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise UserError(f"{name}={value!r}: must be a finite number >= 0")
        if self.max_heading_deg >= 90:
            raise UserError(f"max_heading_deg={self.max_heading_deg!r}: must be < 90")
        for name in ("litter_count", "obstacle_count"):
            lo_hi = getattr(self, name)
            if (len(lo_hi) != 2 or not all(isinstance(v, (int, np.integer)) for v in lo_hi)
                    or lo_hi[0] < 0 or lo_hi[0] > lo_hi[1]):
                raise UserError(f"{name}={lo_hi!r}: must be [min, max] integers "
                                 "with 0 <= min <= max")
        if self.min_separation_m < 2 * self.object_radius_m:
            raise UserError(f"min_separation_m={self.min_separation_m!r}: must be >= "
                             f"2 x object_radius_m = {2 * self.object_radius_m}")
        if self.start_along_m + self.start_clear_m + self.end_margin_m >= self.length_m:
            raise UserError(f"length_m={self.length_m!r}: must exceed start_along_m + "
                             "start_clear_m + end_margin_m")
        if abs(self.start_offset_m) > self.band_m + self.width_m:
            raise UserError(f"start_offset_m={self.start_offset_m!r}: must be within "
                             "+-(band_m + width_m)")
        if self.length_m > MAX_LENGTH_M:
            raise UserError(f"length_m={self.length_m!r}: must be <= {MAX_LENGTH_M:g}")
        if not self.length_m / self.segment_length_m <= MAX_PIECES:
            raise UserError(f"segment_length_m={self.segment_length_m!r}: makes "
                            f"{self.length_m / self.segment_length_m:.3g} pieces of a "
                            f"{self.length_m:g} m walkway; at most "
                            f"{MAX_PIECES}, i.e. segment_length_m >= "
                            f"{self.length_m / MAX_PIECES:.4g}")
        for name in ("litter_count", "obstacle_count"):
            if getattr(self, name)[1] > MAX_OBJECTS:
                raise UserError(f"{name}={list(getattr(self, name))!r}: at most {MAX_OBJECTS} "
                                "per episode")

    @property
    def n_pieces(self) -> int:
        """Straight pieces of the centre line."""
        return max(1, math.ceil(self.length_m / self.segment_length_m))

    def max_objects_that_fit(self) -> float:
        """An upper bound on how many objects ``min_separation_m`` apart fit in the placement
        band (densest disc packing of the band widened by half a separation each side)."""
        d = self.min_separation_m
        along = self.length_m - self.end_margin_m - self.start_along_m - self.start_clear_m
        fit = (along + d) * (2 * self.band_m + d) * 2 / (math.sqrt(3) * d * d)
        return math.floor(fit) if math.isfinite(fit) else math.inf


def check_placement(cfg: LayoutConfig, *, seed: int = 0) -> None:
    """Raise ``UserError`` unless the largest object counts of ``cfg`` can be placed: the
    packing bound of :meth:`LayoutConfig.max_objects_that_fit`, then one trial layout with
    a quarter of the attempt budget (so a real episode, with the full budget, very rarely
    fails). Bounded work: at most ``PLACEMENT_ATTEMPTS / 4`` draws per object."""
    n = cfg.litter_count[1] + cfg.obstacle_count[1]
    fit = cfg.max_objects_that_fit()
    if n > fit:
        raise UserError(f"cannot place up to {n} objects (litter_count + obstacle_count) "
                        f"{cfg.min_separation_m:g} m apart in the placement band: at most {fit} "
                        "fit; lower the counts or min_separation_m, or widen band_m")
    rng = np.random.default_rng(seed)
    _place_objects(cfg, make_centerline(cfg, rng), n, rng,
                   attempts_per_object=PLACEMENT_ATTEMPTS // 4)


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Layout:
    """One generated scene, world frame (metres, radians)."""

    centerline: np.ndarray
    """(n, 2) float64 polyline vertices, n >= 2, from the walkway start to its end."""
    width_m: float
    """Walkway width."""
    litter_xy: np.ndarray
    """(n_litter, 2) float64 litter centres on the ground."""
    obstacle_xy: np.ndarray
    """(n_obstacle, 2) float64 obstacle centres on the ground."""
    object_radius_m: float
    """Footprint radius of every object."""
    start_xy: np.ndarray
    """(2,) avatar start position."""
    start_heading: float
    """Avatar start heading, world yaw (0 = +x, counter-clockwise)."""

    def on_walkway(self, xy: np.ndarray) -> np.ndarray:
        """See :func:`on_walkway`; ``xy`` (2,) or (n, 2) → bool () or (n,)."""
        return on_walkway(self.centerline, self.width_m, xy)

    def walkway_pose(self, xy: np.ndarray, heading_rad: float) -> tuple[float, float]:
        """See :func:`walkway_pose`."""
        return walkway_pose(self.centerline, xy, heading_rad)

    def bounds(self, margin_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned ground box (lo (2,), hi (2,)) holding walkway and objects."""
        pts = np.concatenate([self.centerline, self.litter_xy, self.obstacle_xy])
        pad = self.width_m / 2 + self.object_radius_m + margin_m
        return pts.min(axis=0) - pad, pts.max(axis=0) + pad


def make_centerline(cfg: LayoutConfig, rng: np.random.Generator) -> np.ndarray:
    """(n, 2) polyline of length ``cfg.length_m`` starting at the origin along +x.

    Each piece turns by U(-max_turn, +max_turn) relative to the previous one, the total
    direction staying within +-max_heading of +x.
    """
    n_pieces = cfg.n_pieces
    lengths = np.full(n_pieces, cfg.length_m / n_pieces)
    max_turn, max_heading = np.radians(cfg.max_turn_deg), np.radians(cfg.max_heading_deg)
    headings = np.zeros(n_pieces)
    for i in range(1, n_pieces):
        turn = rng.uniform(-max_turn, max_turn) if max_turn > 0 else 0.0
        headings[i] = np.clip(headings[i - 1] + turn, -max_heading, max_heading)
    steps = lengths[:, None] * np.stack([np.cos(headings), np.sin(headings)], axis=1)
    return np.concatenate([np.zeros((1, 2)), np.cumsum(steps, axis=0)])


def point_at(centerline: np.ndarray, along_m, offset_m) -> tuple[np.ndarray, np.ndarray]:
    """Ground points at arc length ``along_m`` and lateral ``offset_m`` (left +).

    Args: centerline (n, 2); along_m, offset_m broadcastable arrays (k,).
    Returns: xy (k, 2) and the walkway tangent yaw there (k,) in radians.
    """
    seg = np.diff(centerline, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    along = np.atleast_1d(np.asarray(along_m, dtype=float))
    idx = np.clip(np.searchsorted(cum, along, side="right") - 1, 0, len(seg) - 1)
    t = (along - cum[idx]) / seg_len[idx]
    tangent = seg[idx] / seg_len[idx, None]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    xy = centerline[idx] + t[:, None] * seg[idx] + np.asarray(offset_m, dtype=float)[..., None] * normal
    return xy, np.arctan2(tangent[:, 1], tangent[:, 0])


def _place_objects(cfg: LayoutConfig, centerline: np.ndarray, n: int,
                   rng: np.random.Generator,
                   attempts_per_object: int = PLACEMENT_ATTEMPTS) -> np.ndarray:
    """(n, 2) object centres: uniform along/lateral, rejection for min separation."""
    lo = cfg.start_along_m + cfg.start_clear_m
    hi = cfg.length_m - cfg.end_margin_m
    placed = np.empty((0, 2))
    attempts = 0
    while len(placed) < n:
        attempts += 1
        if attempts > attempts_per_object * max(n, 1):
            raise UserError(
                f"cannot place {n} objects {cfg.min_separation_m} m apart in a "
                f"{hi - lo:.1f} m x {2 * cfg.band_m} m band: lower the counts or "
                "min_separation_m, or widen band_m")
        xy, _ = point_at(centerline, rng.uniform(lo, hi), rng.uniform(-cfg.band_m, cfg.band_m))
        if len(placed) and np.min(np.linalg.norm(placed - xy, axis=1)) < cfg.min_separation_m:
            continue
        placed = np.concatenate([placed, xy])
    return placed


def generate_layout(cfg: LayoutConfig, rng: np.random.Generator) -> Layout:
    """Draw one layout: centre line, counts in the configured ranges, object centres.

    Litter and obstacles share one placement pool, so every pair of objects keeps
    ``cfg.min_separation_m``; which ones are litter is a random split. Same ``rng``
    state → identical layout.
    """
    centerline = make_centerline(cfg, rng)
    n_litter = int(rng.integers(cfg.litter_count[0], cfg.litter_count[1] + 1))
    n_obstacle = int(rng.integers(cfg.obstacle_count[0], cfg.obstacle_count[1] + 1))
    xy = _place_objects(cfg, centerline, n_litter + n_obstacle, rng)
    order = rng.permutation(len(xy))
    start_xy, tangent = point_at(centerline, cfg.start_along_m, cfg.start_offset_m)
    return Layout(
        centerline=centerline, width_m=cfg.width_m,
        litter_xy=xy[order[:n_litter]], obstacle_xy=xy[order[n_litter:]],
        object_radius_m=cfg.object_radius_m, start_xy=start_xy[0],
        start_heading=float(wrap_angle(tangent[0] + np.radians(cfg.start_heading_deg))))


def egocentric(avatar_xy: np.ndarray, heading_rad: float,
               objects_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (k,) in metres and bearings (k,) in (-pi, pi], left positive, of objects (k, 2)."""
    delta = np.asarray(objects_xy, dtype=float).reshape(-1, 2) - np.asarray(avatar_xy, dtype=float)
    distance = np.hypot(delta[:, 0], delta[:, 1])
    angle = wrap_angle(np.arctan2(delta[:, 1], delta[:, 0]) - heading_rad)
    return distance, angle


def nearest_object(avatar_xy: np.ndarray, heading_rad: float, objects_xy: np.ndarray,
                   present: np.ndarray | None = None,
                   max_abs_angle_rad: float = math.pi) -> tuple[float, float, int]:
    """(distance_m, angle_rad, index) of the nearest present object.

    ``present`` (k,) bool masks removed objects out; objects whose bearing exceeds
    ``max_abs_angle_rad`` in magnitude are ignored (pi = all, pi/2 = the half-plane
    ahead). With no object left returns (inf, 0.0, -1).
    """
    distance, angle = egocentric(avatar_xy, heading_rad, objects_xy)
    if max_abs_angle_rad < math.pi:
        ahead = np.abs(angle) <= max_abs_angle_rad
        present = ahead if present is None else ahead & np.asarray(present, dtype=bool)
    if present is not None:
        distance = np.where(np.asarray(present, dtype=bool), distance, np.inf)
    if distance.size == 0 or not np.isfinite(distance.min()):
        return math.inf, 0.0, -1
    i = int(np.argmin(distance))
    return float(distance[i]), float(angle[i]), i


def _project(centerline: np.ndarray, xy: np.ndarray):
    """Nearest centre-line point of each of xy (k, 2): (distance, signed offset, segment, t_raw)."""
    a, seg = centerline[:-1], np.diff(centerline, axis=0)
    seg_len2 = np.sum(seg**2, axis=1)
    rel = xy[:, None, :] - a[None]                                  # (k, m, 2)
    t_raw = np.sum(rel * seg[None], axis=2) / seg_len2[None]        # (k, m)
    t = np.clip(t_raw, 0.0, 1.0)
    foot = a[None] + t[..., None] * seg[None]
    d2 = np.sum((xy[:, None, :] - foot) ** 2, axis=2)
    j = np.argmin(d2, axis=1)
    k = np.arange(len(xy))
    cross = seg[j, 0] * rel[k, j, 1] - seg[j, 1] * rel[k, j, 0]
    dist = np.sqrt(d2[k, j])
    return dist, np.where(cross >= 0, dist, -dist), j, t_raw[k, j]


def walkway_tangent(centerline: np.ndarray, xy: np.ndarray) -> tuple[float, float]:
    """(signed offset_m, tangent yaw) of the walkway at its point nearest ``xy`` (2,).

    On a piece: the piece's direction. Where the nearest point is a bend vertex (the outer
    side of a bend, where the walkway's edge is the arc of the bend's cylinder around the
    vertex) the local direction is the tangent of that arc: perpendicular to xy - vertex,
    turning continuously from the incoming to the outgoing piece's direction (exactly
    on the vertex: their bisector). Offset positive = left of that direction.
    """
    pt = np.asarray(xy, dtype=float).reshape(1, 2)
    _, offset, j, t_raw = _project(centerline, pt)
    j, t, m = int(j[0]), float(t_raw[0]), len(centerline) - 1
    seg = np.diff(centerline, axis=0)
    vertex = j + 1 if (t >= 1.0 and j < m - 1) else j if (t <= 0.0 and j > 0) else None
    if vertex is None:
        return float(offset[0]), math.atan2(seg[j][1], seg[j][0])
    d = pt[0] - centerline[vertex]
    unit = seg / np.linalg.norm(seg, axis=-1, keepdims=True)
    along = unit[vertex - 1] + unit[vertex]
    dist = float(np.hypot(d[0], d[1]))
    if dist < 1e-12:
        return 0.0, math.atan2(along[1], along[0])
    tangent = np.array([-d[1], d[0]]) / dist
    if tangent @ along < 0:
        tangent = -tangent
    side = tangent[0] * d[1] - tangent[1] * d[0]   # > 0: xy left of the tangent
    return (dist if side > 0 else -dist), math.atan2(tangent[1], tangent[0])


def walkway_pose(centerline: np.ndarray, xy: np.ndarray,
                 heading_rad: float) -> tuple[float, float]:
    """(offset_m, heading_rad) of an avatar at ``xy`` (2,) with world yaw ``heading_rad``.

    offset: signed distance to the nearest centre-line point, positive = left of it;
    heading: avatar yaw minus the walkway's local direction there (``walkway_tangent``:
    the piece's direction, or at a bend vertex the tangent of the bend's arc), wrapped,
    left positive.
    """
    offset, yaw = walkway_tangent(centerline, xy)
    return offset, float(wrap_angle(heading_rad - yaw))


def on_walkway(centerline: np.ndarray, width_m: float, xy: np.ndarray) -> np.ndarray:
    """Whether ground points are on the walkway surface: within width/2 of the centre
    line and not beyond its two ends. ``xy`` (2,) → bool (); (k, 2) → bool (k,)."""
    pts = np.asarray(xy, dtype=float)
    flat = pts.reshape(-1, 2)
    dist, _, j, t_raw = _project(centerline, flat)
    n_seg = len(centerline) - 1
    beyond = ((j == 0) & (t_raw < 0)) | ((j == n_seg - 1) & (t_raw > 1))
    inside = (dist <= width_m / 2) & ~beyond
    return inside.reshape(pts.shape[:-1]) if pts.ndim > 1 else inside[0]
