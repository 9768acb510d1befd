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

A centre line is either the random polyline of ``segment_length_m`` / ``max_turn_deg`` or
an explicit list of :class:`WalkwayPiece` s: straights (optionally starting with a sharp
corner) and arcs of constant curvature (U-turns included). An arc is carried as a polyline
whose vertices lie exactly on the circle, each chord tagged with the arc's signed
curvature (``Layout.curvature``); the ground truth treats such a chord as the circular
arc through its two vertices, so offset and heading are exact on curves (the MJCF
approximates the arc by boxes on the chords and cylinders at their vertices).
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
PIECE_KINDS = ("straight", "arc")
"""Kinds of an explicit walkway piece (``[[walkway.piece]] kind``)."""
ARC_CHORD_M = 1.0
"""Longest chord of an arc's polyline (the MJCF box per chord sits at most
chord^2 / (8 radius) inside the true arc: 1.25 cm for a 10 m radius)."""
ARC_CHORD_DEG = 6.0
"""Largest heading change over one chord of an arc."""
MAX_CORNER_DEG = 150.0
"""Sharpest corner (``turn_deg`` of a straight piece) allowed; sharper corners fold the
walkway onto itself — make a U-turn an arc."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class WalkwayPiece:
    """One piece of an explicit walkway centre line (``[[walkway.piece]]`` in a spec)."""

    kind: str
    """"straight" or "arc"."""
    length_m: float
    """Length along the centre line, metres (> 0)."""
    turn_deg: float = 0.0
    """Heading change, degrees, positive = left. Straight: a sharp corner at the piece's
    start (|turn| <= MAX_CORNER_DEG; the walkway bends around a cylinder there). Arc: the
    heading change over its length at constant curvature, radius = length_m / turn in
    radians (|turn| <= 360; 180 = a U-turn)."""

    def __post_init__(self) -> None:
        if self.kind not in PIECE_KINDS:
            raise UserError(f"kind={self.kind!r}: unknown piece kind; allowed: "
                            f"{', '.join(PIECE_KINDS)}")
        if not (math.isfinite(self.length_m) and self.length_m > 0):
            raise UserError(f"length_m={self.length_m!r}: must be a finite number > 0")
        limit = MAX_CORNER_DEG if self.kind == "straight" else 360.0
        if not (math.isfinite(self.turn_deg) and abs(self.turn_deg) <= limit):
            raise UserError(f"turn_deg={self.turn_deg!r}: a {self.kind} piece's turn must be "
                            f"within +-{limit:g} degrees")

    @property
    def curvature_per_m(self) -> float:
        """Signed curvature (1/m, positive = turning left); 0 for a straight."""
        return math.radians(self.turn_deg) / self.length_m if self.kind == "arc" else 0.0

    @property
    def n_chords(self) -> int:
        """Polyline chords of the piece (1 for a straight)."""
        if self.kind == "straight" or self.turn_deg == 0:
            return 1
        return max(math.ceil(self.length_m / ARC_CHORD_M),
                   math.ceil(abs(self.turn_deg) / ARC_CHORD_DEG))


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
    pieces: tuple[WalkwayPiece, ...] = ()
    """Explicit centre line (straights and arcs from the start along +x); empty = the
    random polyline of segment_length_m / max_turn_deg. length_m must equal their total."""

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
        if self.pieces:
            self._check_pieces()

    def _check_pieces(self) -> None:
        """Explicit pieces: total length, chord budget, arc radii, no self-overlap."""
        total = sum(p.length_m for p in self.pieces)
        if not math.isclose(self.length_m, total, rel_tol=1e-9, abs_tol=1e-9):
            raise UserError(f"length_m={self.length_m!r}: must equal the pieces' total "
                            f"length {total:g} (or be left out)")
        chords = sum(p.n_chords for p in self.pieces)
        if chords > MAX_PIECES:
            raise UserError(f"pieces={len(self.pieces)} pieces: make {chords} walkway boxes; "
                            f"at most {MAX_PIECES} (arcs use one box per {ARC_CHORD_M:g} m or "
                            f"{ARC_CHORD_DEG:g} deg)")
        for i, p in enumerate(self.pieces):
            if p.curvature_per_m and 1 / abs(p.curvature_per_m) <= self.width_m / 2:
                raise UserError(f"pieces=#{i + 1}: arc radius {1 / abs(p.curvature_per_m):.3g} m "
                                f"(length_m {p.length_m:g} / turn_deg {p.turn_deg:g}); must be "
                                f"> width_m / 2 = {self.width_m / 2:g} m")
        line, curv = pieces_centerline(self.pieces)
        pts, s = _samples(line, curv, 0.25)
        d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
        close = (d < self.width_m) & (np.abs(s[:, None] - s[None]) > math.pi * self.width_m / 2 + 0.5)
        if close.any():
            i, j = np.argwhere(close)[0]
            raise UserError(f"pieces={len(self.pieces)} pieces: the walkway overlaps itself "
                            f"(along {s[i]:.1f} m and {s[j]:.1f} m are {d[i, j]:.2f} m apart, "
                            f"less than width_m {self.width_m:g}); allowed: a centre line "
                            "whose parts stay a width apart")

    @property
    def n_pieces(self) -> int:
        """Straight pieces (chords) of the centre line."""
        if self.pieces:
            return sum(p.n_chords for p in self.pieces)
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
    centerline, curvature = make_walkway(cfg, rng)
    _place_objects(cfg, centerline, n, rng, attempts_per_object=PLACEMENT_ATTEMPTS // 4,
                   curvature=curvature)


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
    curvature: np.ndarray | None = None
    """(n - 1,) signed curvature (1/m, left +) of each centre-line chord: 0 = a straight
    piece, else the chord stands for the circular arc through its two vertices. None = a
    polyline of straight pieces only."""

    def on_walkway(self, xy: np.ndarray) -> np.ndarray:
        """See :func:`on_walkway`; ``xy`` (2,) or (n, 2) → bool () or (n,)."""
        return on_walkway(self.centerline, self.width_m, xy, self.curvature)

    def walkway_pose(self, xy: np.ndarray, heading_rad: float) -> tuple[float, float]:
        """See :func:`walkway_pose`."""
        return walkway_pose(self.centerline, xy, heading_rad, self.curvature)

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


def make_walkway(cfg: LayoutConfig, rng: np.random.Generator
                 ) -> tuple[np.ndarray, np.ndarray | None]:
    """(centre line (n, 2), chord curvature (n - 1,) or None): ``cfg.pieces`` when given
    (no draw from ``rng``), else :func:`make_centerline` and None."""
    if cfg.pieces:
        return pieces_centerline(cfg.pieces)
    return make_centerline(cfg, rng), None


def pieces_centerline(pieces) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) vertices and (n - 1,) chord curvatures of explicit pieces from the origin
    along +x. An arc of curvature k and length L becomes m equal chords whose vertices lie
    on its circle: vertex i at heading h0 + k L i / m, chord i along the heading at its
    middle, of length 2 sin(k L / 2m) / k."""
    pts, curv = [np.zeros(2)], []
    heading = 0.0
    for p in pieces:
        if p.kind == "straight":
            heading += math.radians(p.turn_deg)
            pts.append(pts[-1] + p.length_m * np.array([math.cos(heading), math.sin(heading)]))
            curv.append(0.0)
            continue
        k, m = p.curvature_per_m, p.n_chords
        if k == 0:
            pts.append(pts[-1] + p.length_m * np.array([math.cos(heading), math.sin(heading)]))
            curv.append(0.0)
            continue
        dphi = k * p.length_m / m
        chord = 2 * math.sin(abs(dphi) / 2) / abs(k)
        for _ in range(m):
            mid = heading + dphi / 2
            pts.append(pts[-1] + chord * np.array([math.cos(mid), math.sin(mid)]))
            curv.append(k)
            heading += dphi
    return np.array(pts), np.array(curv)


def _arcs(centerline: np.ndarray, curvature: np.ndarray):
    """Per chord: turn phi (m,), start tangent (m, 2), end tangent (m, 2), circle centre
    (m, 2) (nan for straight chords) and length along the true path (m,)."""
    seg = np.diff(centerline, axis=0)
    c = np.linalg.norm(seg, axis=1)
    u = seg / c[:, None]
    k = np.asarray(curvature, dtype=float)
    curved = k != 0
    phi = np.where(curved, 2 * np.arcsin(np.clip(k * c / 2, -1.0, 1.0)), 0.0)
    def rot(v, a):
        return np.stack([np.cos(a) * v[:, 0] - np.sin(a) * v[:, 1],
                         np.sin(a) * v[:, 0] + np.cos(a) * v[:, 1]], axis=1)
    t0, t1 = rot(u, -phi / 2), rot(u, phi / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(curved, 1.0 / np.where(curved, k, 1.0), np.nan)
        centre = centerline[:-1] + inv[:, None] * np.stack([-t0[:, 1], t0[:, 0]], axis=1)
        length = np.where(curved, phi / np.where(curved, k, 1.0), c)
    return phi, t0, t1, centre, length


def _samples(centerline, curvature, step_m: float):
    """Points every <= step_m along the true path and their along distances."""
    _, _, _, _, length = _arcs(centerline, curvature)
    total = float(length.sum())
    s = np.linspace(0.0, total, max(2, math.ceil(total / step_m) + 1))
    xy, _ = point_at(centerline, s, 0.0, curvature)
    return xy, s


def point_at(centerline: np.ndarray, along_m, offset_m,
             curvature: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Ground points at arc length ``along_m`` and lateral ``offset_m`` (left +).

    Args: centerline (n, 2); along_m, offset_m broadcastable arrays (k,); curvature: the
    chords' (``Layout.curvature``; None = straight pieces).
    Returns: xy (k, 2) and the walkway tangent yaw there (k,) in radians.
    """
    if curvature is not None and np.any(curvature):
        return _point_at_curved(centerline, along_m, offset_m, curvature)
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


def _point_at_curved(centerline, along_m, offset_m, curvature):
    """:func:`point_at` along straight chords and exact arcs (a chord's arc: its start
    tangent rotated by k s after s metres, the point on the circle there)."""
    phi, t0, _, centre, length = _arcs(centerline, curvature)
    cum = np.concatenate([[0.0], np.cumsum(length)])
    along = np.atleast_1d(np.asarray(along_m, dtype=float))
    idx = np.clip(np.searchsorted(cum, along, side="right") - 1, 0, len(length) - 1)
    s = along - cum[idx]
    k = np.asarray(curvature, dtype=float)[idx]
    yaw0 = np.arctan2(t0[idx, 1], t0[idx, 0])
    yaw = yaw0 + k * s
    tangent = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    curved = k != 0
    base = centerline[idx] + s[:, None] * t0[idx]
    if curved.any():
        r = 1.0 / k[curved]
        n0 = np.stack([-t0[idx[curved], 1], t0[idx[curved], 0]], axis=1)
        ang = yaw[curved] - yaw0[curved]
        # centre + rot(start - centre, ang), start - centre = -r n0
        v = -r[:, None] * n0
        base[curved] = centre[idx[curved]] + np.stack(
            [np.cos(ang) * v[:, 0] - np.sin(ang) * v[:, 1],
             np.sin(ang) * v[:, 0] + np.cos(ang) * v[:, 1]], axis=1)
    xy = base + np.asarray(offset_m, dtype=float)[..., None] * normal
    return xy, np.asarray(wrap_angle(yaw)).reshape(-1)


def _place_objects(cfg: LayoutConfig, centerline: np.ndarray, n: int,
                   rng: np.random.Generator,
                   attempts_per_object: int = PLACEMENT_ATTEMPTS,
                   curvature: np.ndarray | None = None) -> np.ndarray:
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
        xy, _ = point_at(centerline, rng.uniform(lo, hi), rng.uniform(-cfg.band_m, cfg.band_m),
                         curvature)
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
    centerline, curvature = make_walkway(cfg, rng)
    n_litter = int(rng.integers(cfg.litter_count[0], cfg.litter_count[1] + 1))
    n_obstacle = int(rng.integers(cfg.obstacle_count[0], cfg.obstacle_count[1] + 1))
    xy = _place_objects(cfg, centerline, n_litter + n_obstacle, rng, curvature=curvature)
    order = rng.permutation(len(xy))
    start_xy, tangent = point_at(centerline, cfg.start_along_m, cfg.start_offset_m, curvature)
    return Layout(
        centerline=centerline, width_m=cfg.width_m,
        litter_xy=xy[order[:n_litter]], obstacle_xy=xy[order[n_litter:]],
        object_radius_m=cfg.object_radius_m, start_xy=start_xy[0],
        start_heading=float(wrap_angle(tangent[0] + np.radians(cfg.start_heading_deg))),
        curvature=curvature)


def egocentric(avatar_xy: np.ndarray, heading_rad: float,
               objects_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (k,) in metres and bearings (k,) in (-pi, pi], left positive, of objects (k, 2)."""
    delta = np.asarray(objects_xy, dtype=float).reshape(-1, 2) - np.asarray(avatar_xy, dtype=float)
    distance = np.hypot(delta[:, 0], delta[:, 1])
    angle = wrap_angle(np.arctan2(delta[:, 1], delta[:, 0]) - heading_rad)
    return distance, angle


def egocentric_objects(avatar_xy: np.ndarray, heading_rad: float, objects_xy: np.ndarray,
                       present: np.ndarray | None = None) -> np.ndarray:
    """(k', 2) float64 (distance_m, angle_rad) of the present objects of (k, 2), in layout
    order (``present`` (k,) bool masks removed ones out; None = all); see ``egocentric``."""
    distance, angle = egocentric(avatar_xy, heading_rad, objects_xy)
    polar = np.column_stack([distance, angle])
    return polar if present is None else polar[np.asarray(present, dtype=bool)]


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


def _chords(centerline: np.ndarray, xy: np.ndarray):
    """Each of xy (k, 2) against every straight chord: (seg (m, 2), rel (k, m, 2) = xy −
    chord start, t_raw (k, m) the unclipped foot parameter, d2 (k, m) squared distance)."""
    a, seg = centerline[:-1], np.diff(centerline, axis=0)
    seg_len2 = np.sum(seg**2, axis=1)
    rel = xy[:, None, :] - a[None]                                  # (k, m, 2)
    t_raw = np.sum(rel * seg[None], axis=2) / seg_len2[None]        # (k, m)
    t = np.clip(t_raw, 0.0, 1.0)
    foot = a[None] + t[..., None] * seg[None]
    d2 = np.sum((xy[:, None, :] - foot) ** 2, axis=2)
    return seg, rel, t_raw, d2


def _project(centerline: np.ndarray, xy: np.ndarray):
    """Nearest centre-line point of each of xy (k, 2): (distance, signed offset, segment, t_raw)."""
    seg, rel, t_raw, d2 = _chords(centerline, xy)
    j = np.argmin(d2, axis=1)
    k = np.arange(len(xy))
    cross = seg[j, 0] * rel[k, j, 1] - seg[j, 1] * rel[k, j, 0]
    dist = np.sqrt(d2[k, j])
    return dist, np.where(cross >= 0, dist, -dist), j, t_raw[k, j]


def _project_curved(centerline: np.ndarray, xy: np.ndarray, curvature: np.ndarray):
    """:func:`_project` with curved chords taken as their arcs: (distance, signed offset,
    chord, t_raw, tangent (k, 2)); t_raw of an arc chord is its angle parameter (0 at the
    start vertex, 1 at the end), outside [0, 1] where the nearest point is a vertex."""
    k = np.asarray(curvature, dtype=float)
    curved = np.flatnonzero(k)
    if not len(curved):
        dist, offset, j, t_raw = _project(centerline, xy)
        seg = np.diff(centerline, axis=0)
        return dist, offset, j, t_raw, (seg / np.linalg.norm(seg, axis=1, keepdims=True))[j]
    phi, t0, t1, centre, _ = _arcs(centerline, curvature)
    seg, rel, t_all, d2 = _chords(centerline, xy)                   # (P, m, ...)
    unit = seg / np.linalg.norm(seg, axis=1, keepdims=True)
    a = centerline[:-1]
    # arcs: the angle of xy about the centre, measured from the start vertex
    radius = 1.0 / np.abs(k[curved])
    va = a[curved] - centre[curved]                                  # (c, 2)
    v = xy[:, None, :] - centre[curved][None]                        # (P, c, 2)
    ang = np.arctan2(va[None, :, 0] * v[..., 1] - va[None, :, 1] * v[..., 0],
                     va[None, :, 0] * v[..., 0] + va[None, :, 1] * v[..., 1])
    sigma = ang / phi[curved][None]
    r = np.hypot(v[..., 0], v[..., 1])
    inside = (sigma >= 0.0) & (sigma <= 1.0)
    end = np.where(sigma > 0.5, 1.0, 0.0)[..., None]
    vertex = centerline[:-1][curved][None] * (1 - end) + centerline[1:][curved][None] * end
    d2_end = np.sum((xy[:, None, :] - vertex) ** 2, axis=2)
    d2[:, curved] = np.where(inside, (r - radius[None]) ** 2, d2_end)
    t_all[:, curved] = sigma
    j = np.argmin(d2, axis=1)
    rows = np.arange(len(xy))
    dist = np.sqrt(d2[rows, j])
    t_raw = t_all[rows, j]
    cross = seg[j, 0] * rel[rows, j, 1] - seg[j, 1] * rel[rows, j, 0]
    offset = np.where(cross >= 0, dist, -dist)
    tangent = unit[j].copy()
    pos = {c: i for i, c in enumerate(curved)}
    for row in np.flatnonzero(k[j] != 0):
        c = pos[int(j[row])]
        vv = v[row, c]
        sign = math.copysign(1.0, k[j[row]])
        if inside[row, c] and r[row, c] > 0:
            tangent[row] = sign * np.array([-vv[1], vv[0]]) / r[row, c]
            offset[row] = sign * (radius[c] - r[row, c])
        else:
            tangent[row] = t0[j[row]] if t_raw[row] < 0.5 else t1[j[row]]
            offset[row] = math.copysign(dist[row], tangent[row][0] * (xy[row, 1] - vertex[row, c, 1])
                                        - tangent[row][1] * (xy[row, 0] - vertex[row, c, 0]))
    return dist, offset, j, t_raw, tangent


def walkway_tangent(centerline: np.ndarray, xy: np.ndarray,
                    curvature: np.ndarray | None = None) -> tuple[float, float]:
    """(signed offset_m, tangent yaw) of the walkway at its point nearest ``xy`` (2,).

    On a piece: the piece's direction; on an arc (a chord with ``curvature`` != 0) the
    circle's tangent at the foot of xy, perpendicular to xy - centre, and offset = the
    signed radial distance sign(k) (R - |xy - centre|). Where the nearest point is a bend
    vertex (the outer side of a sharp bend, where the walkway's edge is the arc of the
    bend's cylinder around the vertex) the local direction is the tangent of that arc:
    perpendicular to xy - vertex, turning continuously from the incoming to the outgoing
    direction (exactly on the vertex: their bisector). Offset positive = left of that
    direction.
    """
    offset, yaw = walkway_tangents(centerline, np.asarray(xy, dtype=float).reshape(1, 2),
                                   curvature)
    return float(offset[0]), float(yaw[0])


def walkway_tangents(centerline: np.ndarray, xy: np.ndarray,
                     curvature: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`walkway_tangent` of many points xy (k, 2) of one walkway: offsets (k,) and
    tangent yaws (k,), each bit-identical to the one-point call (one projection for all)."""
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    curved = curvature is not None and np.any(curvature)
    if curved:
        _, offset, j, t_raw, tangent = _project_curved(centerline, pts, curvature)
        _, t0, t1, _, _ = _arcs(centerline, curvature)
    else:
        _, offset, j, t_raw = _project(centerline, pts)
    m = len(centerline) - 1
    seg = np.diff(centerline, axis=0)
    unit = seg / np.linalg.norm(seg, axis=-1, keepdims=True)
    offsets, yaws = np.empty(len(pts)), np.empty(len(pts))
    for i in range(len(pts)):
        ji, t = int(j[i]), float(t_raw[i])
        vertex = ji + 1 if (t >= 1.0 and ji < m - 1) else ji if (t <= 0.0 and ji > 0) else None
        if vertex is None:
            direction = tangent[i] if curved else seg[ji]
            offsets[i], yaws[i] = float(offset[i]), math.atan2(direction[1], direction[0])
            continue
        d = pts[i] - centerline[vertex]
        if curved:
            incoming, outgoing = t1[vertex - 1], t0[vertex]
        else:
            incoming, outgoing = unit[vertex - 1], unit[vertex]
        along = incoming + outgoing
        dist = float(np.hypot(d[0], d[1]))
        if dist < 1e-12:
            offsets[i], yaws[i] = 0.0, math.atan2(along[1], along[0])
            continue
        tan = np.array([-d[1], d[0]]) / dist
        if tan @ along < 0:
            tan = -tan
        side = tan[0] * d[1] - tan[1] * d[0]   # > 0: the point is left of the tangent
        offsets[i], yaws[i] = (dist if side > 0 else -dist), math.atan2(tan[1], tan[0])
    return offsets, yaws


def walkway_pose(centerline: np.ndarray, xy: np.ndarray, heading_rad: float,
                 curvature: np.ndarray | None = None) -> tuple[float, float]:
    """(offset_m, heading_rad) of an avatar at ``xy`` (2,) with world yaw ``heading_rad``.

    offset: signed distance to the nearest centre-line point, positive = left of it;
    heading: avatar yaw minus the walkway's local direction there (``walkway_tangent``:
    the piece's direction, an arc's tangent, or at a bend vertex the tangent of the bend's
    arc), wrapped, left positive.
    """
    offset, yaw = walkway_tangent(centerline, xy, curvature)
    return offset, float(wrap_angle(heading_rad - yaw))


def on_walkway(centerline: np.ndarray, width_m: float, xy: np.ndarray,
               curvature: np.ndarray | None = None) -> np.ndarray:
    """Whether ground points are on the walkway surface: within width/2 of the centre
    line (its arcs exactly, given ``curvature``) and not beyond its two ends.
    ``xy`` (2,) → bool (); (k, 2) → bool (k,)."""
    pts = np.asarray(xy, dtype=float)
    flat = pts.reshape(-1, 2)
    if curvature is not None and np.any(curvature):
        dist, _, j, t_raw, _ = _project_curved(centerline, flat, curvature)
    else:
        dist, _, j, t_raw = _project(centerline, flat)
    n_seg = len(centerline) - 1
    beyond = ((j == 0) & (t_raw < 0)) | ((j == n_seg - 1) & (t_raw > 1))
    inside = (dist <= width_m / 2) & ~beyond
    return inside.reshape(pts.shape[:-1]) if pts.ndim > 1 else inside[0]
