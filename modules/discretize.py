"""Module state discretisation: continuous measurements -> one of 21 x 21 = 441 states.

Litter / obstacle (paper, "Learning walkway navigation"): the distance to the nearest
object is scaled logarithmically, d' = log(1 + d / d0_m), and cut into n_bins bins from
0 to infinity: bins 0 .. n_bins-2 split [0, d_max_m) uniformly in d', the last bin is
[d_max_m, inf). The signed angle (positive = left) is cut into n_bins equal bins over
the field of view (-fov_half_deg, +fov_half_deg); bin (n_bins-1)/2 is centred on 0.
Outside the field of view the angle is CLAMPED into the edge bins (bin 0 = at or beyond
-fov_half_deg to the right, bin n_bins-1 = at or beyond +fov_half_deg to the left), so
an object behind the avatar reads as "hard right/left"; angles are first wrapped to
[-pi, pi). Object state = distance_bin * n_bins + angle_bin.

Walkway: offset (positive = avatar left of the centre line) in n_bins equal bins over
[-offset_max_m, offset_max_m], clamped outside; relative heading over the whole circle
[-pi, pi) in n_bins equal bins, the centre bin centred on 0 (no clamping: all walking
directions; bins 0 and n_bins-1 are neighbours). Walkway state = offset_bin * n_bins +
heading_bin. All bins are left-closed [lo, hi). Everything is vectorised and pure numpy.
"""
from __future__ import annotations

import dataclasses
import functools

import numpy as np

from modules.constants import MODULES
from modules.frames import wrap_angle


@dataclasses.dataclass(frozen=True, kw_only=True)
class ObjectBinsConfig:
    """Distance/angle binning of the litter and obstacle module states."""
    n_bins: int = 21
    """Bins per dimension (odd, so that one angle bin is centred straight ahead)."""
    d0_m: float = 1.0
    """Scale of the log distance d' = log(1 + d / d0_m), metres."""
    d_max_m: float = 20.0
    """Start of the last, open distance bin [d_max_m, inf), metres."""
    fov_half_deg: float = 50.0
    """Half field of view covered by the angle bins, degrees."""

    def __post_init__(self):
        if self.n_bins < 3 or self.n_bins % 2 == 0:
            raise ValueError(f"n_bins={self.n_bins}: must be an odd integer >= 3")
        for f in ("d0_m", "d_max_m"):
            if not getattr(self, f) > 0:
                raise ValueError(f"{f}={getattr(self, f)}: must be > 0")
        if not 0 < self.fov_half_deg <= 180:
            raise ValueError(f"fov_half_deg={self.fov_half_deg}: must be in (0, 180]")


@dataclasses.dataclass(frozen=True, kw_only=True)
class WalkwayBinsConfig:
    """Offset/heading binning of the walkway module state."""
    n_bins: int = 21
    """Bins per dimension (odd, so that one bin is centred on 0)."""
    offset_max_m: float = 2.0
    """Offsets are binned over [-offset_max_m, offset_max_m] and clamped outside, metres."""

    def __post_init__(self):
        if self.n_bins < 3 or self.n_bins % 2 == 0:
            raise ValueError(f"n_bins={self.n_bins}: must be an odd integer >= 3")
        if not self.offset_max_m > 0:
            raise ValueError(f"offset_max_m={self.offset_max_m}: must be > 0")


def _finite(x, name: str) -> np.ndarray:
    x = np.asarray(x, float)
    if np.isnan(x).any():
        raise ValueError(f"{name} contains NaN: discretise only seen measurements")
    return x


@functools.lru_cache(maxsize=64)
def _cached(edges_fn, config) -> np.ndarray:
    """``edges_fn(config)`` computed once per (frozen, hashable) config, read-only."""
    edges = edges_fn(config)
    edges.setflags(write=False)
    return edges


def _bin(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Left-closed bin index of x in edges (n+1,), clamped to 0..n-1."""
    # np.minimum(np.maximum()) = np.clip for ints, at half its call overhead
    return np.minimum(np.maximum(np.searchsorted(edges, x, side="right") - 1, 0), len(edges) - 2)


def distance_edges(config: ObjectBinsConfig = ObjectBinsConfig()) -> np.ndarray:
    """Distance bin edges (n_bins + 1,) metres: 0, ..., d_max_m, inf."""
    k = config.n_bins - 1
    e = config.d0_m * np.expm1(np.linspace(0.0, np.log1p(config.d_max_m / config.d0_m), k + 1))
    e[0], e[-1] = 0.0, config.d_max_m
    return np.r_[e, np.inf]


def angle_edges(config: ObjectBinsConfig = ObjectBinsConfig()) -> np.ndarray:
    """Angle bin edges (n_bins + 1,) radians over [-fov_half, +fov_half]."""
    h = np.deg2rad(config.fov_half_deg)
    return np.linspace(-h, h, config.n_bins + 1)


def distance_bin(distance_m, config: ObjectBinsConfig = ObjectBinsConfig()) -> np.ndarray:
    """Log-distance bin (int, same shape) of distances >= 0 (inf allowed -> last bin)."""
    d = _finite(distance_m, "distance_m")
    if (d < 0).any():
        raise ValueError(f"distance_m min {d.min()}: must be >= 0")
    return _bin(d, _cached(distance_edges, config))


def angle_bin(angle_rad, config: ObjectBinsConfig = ObjectBinsConfig()) -> np.ndarray:
    """Angle bin (int); outside the field of view clamped to bin 0 (right) / n-1 (left)."""
    a = wrap_angle(_finite(angle_rad, "angle_rad"))
    return _bin(a, _cached(angle_edges, config))


def object_state(distance_m, angle_rad, config: ObjectBinsConfig = ObjectBinsConfig()) -> np.ndarray:
    """Object module state distance_bin * n_bins + angle_bin, in 0 .. n_bins**2 - 1."""
    return distance_bin(distance_m, config) * config.n_bins + angle_bin(angle_rad, config)


def offset_edges(config: WalkwayBinsConfig = WalkwayBinsConfig()) -> np.ndarray:
    """Offset bin edges (n_bins + 1,) metres over [-offset_max_m, offset_max_m]."""
    return np.linspace(-config.offset_max_m, config.offset_max_m, config.n_bins + 1)


def heading_edges(config: WalkwayBinsConfig = WalkwayBinsConfig()) -> np.ndarray:
    """Heading bin edges (n_bins + 1,) radians from -pi to pi; centre bin centred on 0."""
    return np.linspace(-np.pi, np.pi, config.n_bins + 1)


def offset_bin(offset_m, config: WalkwayBinsConfig = WalkwayBinsConfig()) -> np.ndarray:
    """Offset bin (int), clamped to 0 .. n_bins-1 outside [-offset_max_m, offset_max_m]."""
    return _bin(_finite(offset_m, "offset_m"), _cached(offset_edges, config))


def heading_bin(heading_rad, config: WalkwayBinsConfig = WalkwayBinsConfig()) -> np.ndarray:
    """Heading bin (int) of any angle (wrapped; +pi and -pi share bin 0)."""
    h = wrap_angle(_finite(heading_rad, "heading_rad"))
    h = np.where(h == np.pi, -np.pi, h)  # the edges run over [-pi, pi): +pi is bin 0's -pi
    return _bin(h, _cached(heading_edges, config))


def walkway_state(offset_m, heading_rad, config: WalkwayBinsConfig = WalkwayBinsConfig()) -> np.ndarray:
    """Walkway module state offset_bin * n_bins + heading_bin, in 0 .. n_bins**2 - 1."""
    return offset_bin(offset_m, config) * config.n_bins + heading_bin(heading_rad, config)


def module_state(name: str, value) -> int:
    """Discrete state 0..440 of module ``name`` from its (2,) value: [distance_m, angle_rad]
    for litter / obstacle (``object_state``), [offset_m, heading_rad] for the walkway
    (``walkway_state``); default bins."""
    value = np.asarray(value, float)
    if name == "walkway":
        return int(walkway_state(value[0], value[1]))
    return int(object_state(value[0], value[1]))


def module_states(values) -> np.ndarray:
    """States (..., 3) int of every module at once from values (..., 3, 2) in ``MODULES``
    order (litter, obstacle: [distance_m, angle_rad]; walkway: [offset_m, heading_rad]):
    ``object_state`` of both object modules in one call (a negative distance counts as 0),
    ``walkway_state`` of the walkway, vectorised over any leading axes; default bins."""
    v = np.asarray(values, float)
    if v.shape[-2:] != (len(MODULES), 2):
        raise ValueError(f"values shape {v.shape}: must end in ({len(MODULES)}, 2)")
    out = np.empty(v.shape[:-1], int)
    out[..., _OBJECTS] = object_state(np.maximum(v[..., _OBJECTS, 0], 0.0), v[..., _OBJECTS, 1])
    out[..., _WALKWAY] = walkway_state(v[..., _WALKWAY, 0], v[..., _WALKWAY, 1])
    return out


_OBJECTS, _WALKWAY = slice(0, 2), MODULES.index("walkway")
assert MODULES[_OBJECTS] == ("litter", "obstacle") and _WALKWAY == 2


def state_bin_distance(states_a, states_b, n_bins: int = 21) -> np.ndarray:
    """Chebyshev distance in bins (..., 3) int between two arrays of module states (..., 3)
    in ``MODULES`` order: max(|first bin difference|, |second bin difference|), where the
    walkway's heading bins wrap (bins 0 and n_bins-1 are neighbours); 0 = same state."""
    a, b = np.asarray(states_a), np.asarray(states_b)
    if a.shape != b.shape or a.shape[-1:] != (len(MODULES),):
        raise ValueError(f"states shapes {a.shape}, {b.shape}: must be equal and end in "
                         f"{len(MODULES)}")
    (fa, sa), (fb, sb) = split_state(a, n_bins), split_state(b, n_bins)
    second = np.abs(sa - sb)
    second[..., _WALKWAY] = np.minimum(second[..., _WALKWAY], n_bins - second[..., _WALKWAY])
    return np.maximum(np.abs(fa - fb), second)


def split_state(state, n_bins: int = 21) -> tuple[np.ndarray, np.ndarray]:
    """(first_bin, second_bin) of a state index: (distance, angle) or (offset, heading)."""
    s = np.asarray(state)
    if ((s < 0) | (s >= n_bins * n_bins)).any():
        raise ValueError(f"state range [{s.min()}, {s.max()}]: must be in 0..{n_bins**2 - 1}")
    return s // n_bins, s % n_bins


def object_bin_centres(config: ObjectBinsConfig = ObjectBinsConfig()) -> tuple[np.ndarray, np.ndarray]:
    """Representative distance (m) and angle (rad) per bin, (n_bins,) each, for plots.

    Distance: the centre in d' (log scale); the open last bin gets d_max_m * 1.5.
    """
    e = distance_edges(config)
    lo, hi = np.log1p(e[:-1] / config.d0_m), np.log1p(e[1:] / config.d0_m)
    d = config.d0_m * np.expm1(0.5 * (lo + hi))
    d[-1] = 1.5 * config.d_max_m
    a = angle_edges(config)
    return d, 0.5 * (a[:-1] + a[1:])


def walkway_bin_centres(config: WalkwayBinsConfig = WalkwayBinsConfig()) -> tuple[np.ndarray, np.ndarray]:
    """Representative offset (m) and heading (rad) per bin, (n_bins,) each."""
    o, h = offset_edges(config), heading_edges(config)
    return 0.5 * (o[:-1] + o[1:]), 0.5 * (h[:-1] + h[1:])
