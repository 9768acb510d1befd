"""The walkway's root motion, rewards and ground truth for batches of poses — pure numpy.

What one decision step of the simulator does to the avatar's root and what the task
observes and pays, without MuJoCo (the reference implementations: ``avatar/walker.py``
``Avatar.step`` and ``scenes/task.py`` ``WalkwayTask``; ``scenes/layout.py`` for the
ground-truth conventions; ``tests/modules/test_irl_kinematics.py`` holds them equal):

* turn: heading += radians(command_deg + N(0, heading_noise_var_deg2)), wrapped;
* walk: the root moves ``speed_m_s * step_s`` (1.3 m/s × 0.3 s = 0.39 m) straight along the
  new heading, through ``path_substeps + 1`` path points from start to end;
* litter: every present litter object whose centre comes within ``body_radius_m +
  object_radius_m`` (0.25 + 0.2 m) of a path point is picked up (unit reward each) and
  removed — the task's footprint cylinder intersecting the prop cylinder;
* obstacle: unit reward when no obstacle centre comes that close to any path point;
* walkway: unit reward when the end point is on the walkway (``scenes.layout.on_walkway``).

Batches: ``B`` worlds (layouts) × ``K`` poses each; every array carries both axes.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from modules.discretize import object_state, walkway_state
from modules.frames import wrap_angle


@dataclasses.dataclass(frozen=True, kw_only=True)
class Motion:
    """The avatar's kinematics (the defaults are ``avatar.AvatarConfig``'s, held equal by a
    test: this pure copy exists because ``avatar`` imports MuJoCo)."""

    speed_m_s: float = 1.3
    """walking speed along the heading, metres per second"""
    step_s: float = 0.3
    """duration of one decision step, seconds"""
    heading_noise_var_deg2: float = 1.0
    """variance of the Gaussian noise added to each heading change, deg²"""
    path_substeps: int = 10
    """sub-intervals of the root path tested for intersections per step"""
    body_radius_m: float = 0.25
    """radius of the avatar's ground footprint, metres"""

    def __post_init__(self) -> None:
        for name in ("speed_m_s", "step_s", "body_radius_m"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"{name}={getattr(self, name)!r}: must be a finite number > 0")
        if not self.heading_noise_var_deg2 >= 0:
            raise ValueError(f"heading_noise_var_deg2={self.heading_noise_var_deg2!r}: must be >= 0")
        if self.path_substeps < 1:
            raise ValueError(f"path_substeps={self.path_substeps!r}: must be >= 1")

    @property
    def forward_m(self) -> float:
        return self.speed_m_s * self.step_s


@dataclasses.dataclass(frozen=True, eq=False)
class Worlds:
    """``B`` layouts stacked, objects padded (``*_valid`` False on padding)."""

    centerline: np.ndarray
    """(B, V, 2) float64 centre-line vertices (every layout of one config has the same V)."""
    width_m: float
    litter_xy: np.ndarray
    """(B, L, 2) float64 litter centres."""
    litter_valid: np.ndarray
    """(B, L) bool: a real object (not padding)."""
    obstacle_xy: np.ndarray
    """(B, O, 2)"""
    obstacle_valid: np.ndarray
    """(B, O) bool"""
    object_radius_m: float

    @classmethod
    def from_layouts(cls, layouts) -> "Worlds":
        """Stack ``scenes.layout.Layout`` objects of one config."""
        layouts = list(layouts)
        shapes = {lay.centerline.shape for lay in layouts}
        if len(shapes) != 1:
            raise ValueError(f"centre lines of shapes {sorted(shapes)}: stack layouts of one config")
        if len({lay.width_m for lay in layouts}) != 1 or len({lay.object_radius_m for lay in layouts}) != 1:
            raise ValueError("layouts differ in width_m or object_radius_m: stack layouts of one config")

        def pad(kind):
            arrays = [getattr(lay, f"{kind}_xy") for lay in layouts]
            n = max([len(a) for a in arrays] + [1])
            xy = np.zeros((len(arrays), n, 2))
            valid = np.zeros((len(arrays), n), bool)
            for b, a in enumerate(arrays):
                xy[b, :len(a)], valid[b, :len(a)] = a, True
            return xy, valid

        (lxy, lv), (oxy, ov) = pad("litter"), pad("obstacle")
        return cls(centerline=np.stack([lay.centerline for lay in layouts]),
                   width_m=layouts[0].width_m, litter_xy=lxy, litter_valid=lv,
                   obstacle_xy=oxy, obstacle_valid=ov,
                   object_radius_m=layouts[0].object_radius_m)

    def take(self, index) -> "Worlds":
        """The worlds at ``index`` (an index array or slice over B)."""
        return Worlds(centerline=self.centerline[index], width_m=self.width_m,
                      litter_xy=self.litter_xy[index], litter_valid=self.litter_valid[index],
                      obstacle_xy=self.obstacle_xy[index], obstacle_valid=self.obstacle_valid[index],
                      object_radius_m=self.object_radius_m)


def nearest(xy, heading, objects_xy, present, max_abs_angle_rad: float = math.pi):
    """Distance (B, K) and bearing (B, K) of the nearest present object, as
    ``scenes.layout.nearest_object``: (inf, 0) when none; objects beyond
    ``max_abs_angle_rad`` off the heading are ignored.

    xy (B, K, 2), heading (B, K), objects_xy (B, N, 2), present (B, K, N) or (B, 1, N) bool.
    """
    delta = objects_xy[:, None, :, :] - xy[:, :, None, :]
    distance = np.hypot(delta[..., 0], delta[..., 1])
    angle = wrap_angle(np.arctan2(delta[..., 1], delta[..., 0]) - heading[..., None])
    present = np.broadcast_to(present, distance.shape)
    if max_abs_angle_rad < math.pi:
        present = present & (np.abs(angle) <= max_abs_angle_rad)
    distance = np.where(present, distance, np.inf)
    i = np.argmin(distance, axis=-1)[..., None]
    d = np.take_along_axis(distance, i, -1)[..., 0]
    a = np.where(np.isfinite(d), np.take_along_axis(angle, i, -1)[..., 0], 0.0)
    return d, a


def _project(centerline, xy):
    """As ``scenes.layout._project``, batched: (distance, signed offset, segment, t_raw, seg)
    of xy (B, K, 2) on centre lines (B, V, 2); each (B, K), seg (B, K, 2)."""
    a, seg = centerline[:, :-1], np.diff(centerline, axis=1)            # (B, m, 2)
    seg_len2 = np.sum(seg**2, axis=-1)                                   # (B, m)
    rel = xy[:, :, None, :] - a[:, None]                                 # (B, K, m, 2)
    t_raw = np.sum(rel * seg[:, None], axis=-1) / seg_len2[:, None]      # (B, K, m)
    t = np.clip(t_raw, 0.0, 1.0)
    foot = a[:, None] + t[..., None] * seg[:, None]
    d2 = np.sum((xy[:, :, None, :] - foot) ** 2, axis=-1)
    j = np.argmin(d2, axis=-1)                                           # (B, K)
    take = lambda arr: np.take_along_axis(arr, j[..., None], -1)[..., 0]  # noqa: E731
    seg_j = np.take_along_axis(seg, j[..., None].repeat(2, -1), 1)      # (B, K, 2)
    rel_j = np.stack([take(rel[..., 0]), take(rel[..., 1])], axis=-1)
    cross = seg_j[..., 0] * rel_j[..., 1] - seg_j[..., 1] * rel_j[..., 0]
    dist = np.sqrt(take(d2))
    return dist, np.where(cross >= 0, dist, -dist), j, take(t_raw), seg_j


def walkway_pose(worlds: Worlds, xy, heading):
    """(offset_m, heading_rad) (B, K) each, as ``scenes.layout.walkway_pose`` (bend
    vertices included)."""
    _, offset, j, t_raw, seg = _project(worlds.centerline, xy)
    yaw = np.arctan2(seg[..., 1], seg[..., 0])
    cl = worlds.centerline
    m = cl.shape[1] - 1
    vertex = np.where((t_raw >= 1.0) & (j < m - 1), j + 1, np.where((t_raw <= 0.0) & (j > 0), j, -1))
    at = vertex >= 0
    if at.any():  # nearest point on a bend vertex: the tangent of the bend's arc
        v = np.clip(vertex, 1, max(m - 1, 1))
        segs = np.diff(cl, axis=1)
        unit = segs / np.linalg.norm(segs, axis=-1, keepdims=True)
        gather = lambda arr, idx: np.take_along_axis(arr, idx[..., None].repeat(2, -1), 1)  # noqa: E731
        d = xy - gather(cl, v)
        along = gather(unit, v - 1) + gather(unit, v)
        dist = np.hypot(d[..., 0], d[..., 1])
        safe = np.where(dist < 1e-12, 1.0, dist)
        tangent = np.stack([-d[..., 1], d[..., 0]], axis=-1) / safe[..., None]
        tangent = np.where((np.sum(tangent * along, axis=-1) < 0)[..., None], -tangent, tangent)
        side = tangent[..., 0] * d[..., 1] - tangent[..., 1] * d[..., 0]
        on_vertex = dist < 1e-12
        yaw_v = np.where(on_vertex, np.arctan2(along[..., 1], along[..., 0]),
                         np.arctan2(tangent[..., 1], tangent[..., 0]))
        off_v = np.where(on_vertex, 0.0, np.where(side > 0, dist, -dist))
        yaw, offset = np.where(at, yaw_v, yaw), np.where(at, off_v, offset)
    return offset, wrap_angle(heading - yaw)


def on_walkway(worlds: Worlds, xy) -> np.ndarray:
    """(B, K) bool, as ``scenes.layout.on_walkway``."""
    dist, _, j, t_raw, _ = _project(worlds.centerline, xy)
    n_seg = worlds.centerline.shape[1] - 1
    beyond = ((j == 0) & (t_raw < 0)) | ((j == n_seg - 1) & (t_raw > 1))
    return (dist <= worlds.width_m / 2) & ~beyond


def move(xy, heading, command_deg, noise_deg, motion: Motion = Motion()):
    """One step of ``Avatar.step``: turn by command + noise (degrees), walk ``forward_m``.

    xy (B, K, 2), heading, command_deg, noise_deg (B, K). Returns the new heading (B, K)
    and the path (B, K, path_substeps + 1, 2) from start to end.
    """
    new_heading = wrap_angle(heading + np.radians(command_deg + noise_deg))
    direction = np.stack([np.cos(new_heading), np.sin(new_heading)], axis=-1)
    fractions = np.linspace(0.0, 1.0, motion.path_substeps + 1)[:, None]
    path = xy[:, :, None, :] + fractions * motion.forward_m * direction[:, :, None, :]
    return new_heading, path


def hits(path, objects_xy, reach_m: float) -> np.ndarray:
    """(B, K, N) bool: object centres (B, N, 2) within ``reach_m`` of a path point.

    Exact for the path's evenly spaced points: the nearest of them to an object is the
    one at the rounded projection of the object on the path.
    """
    p0, p1 = path[:, :, 0, :], path[:, :, -1, :]
    n = path.shape[2] - 1
    seg = p1 - p0
    rel = objects_xy[:, None, :, :] - p0[:, :, None, :]                  # (B, K, N, 2)
    len2 = np.maximum(np.sum(seg**2, axis=-1), 1e-300)[..., None]
    t = np.clip(np.sum(rel * seg[:, :, None, :], axis=-1) / len2, 0.0, 1.0)
    k = np.rint(t * n).astype(int)
    point = np.take_along_axis(path, k[..., None].repeat(2, -1), 2)     # (B, K, N, 2)
    d = np.hypot(objects_xy[:, None, :, 0] - point[..., 0], objects_xy[:, None, :, 1] - point[..., 1])
    return d < reach_m


@dataclasses.dataclass(frozen=True, eq=False)
class StepOutcome:
    """What one batched step did: unit rewards and the new ground truth (B, K) each."""

    heading: np.ndarray
    xy: np.ndarray
    """(B, K, 2) end of the path"""
    litter_present: np.ndarray
    """(B, K, L) litter left after the pick-ups"""
    rewards: dict[str, np.ndarray]
    """module -> (B, K) unit reward (litter: objects picked up; obstacle: 1 without a hit;
    walkway: 1 on the walkway at the end)"""


def step(worlds: Worlds, xy, heading, litter_present, command_deg, noise_deg,
         motion: Motion = Motion()) -> StepOutcome:
    """One decision step of the task for (B, K) poses; ``litter_present`` (B, K, L)."""
    new_heading, path = move(xy, heading, command_deg, noise_deg, motion)
    reach = motion.body_radius_m + worlds.object_radius_m
    picked = hits(path, worlds.litter_xy, reach) & litter_present
    bumped = hits(path, worlds.obstacle_xy, reach) & worlds.obstacle_valid[:, None, :]
    end = path[:, :, -1, :]
    return StepOutcome(
        heading=new_heading, xy=end, litter_present=litter_present & ~picked,
        rewards={"litter": picked.sum(-1).astype(float),
                 "obstacle": (~bumped.any(-1)).astype(float),
                 "walkway": on_walkway(worlds, end).astype(float)})


def ground_truth(worlds: Worlds, xy, heading, litter_present,
                 max_abs_angle_rad: float = math.pi) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """module -> the (2,) ground truth of ``WalkwayTask.ground_truth`` as two (B, K) arrays:
    litter / obstacle (distance_m, angle_rad) of the nearest, walkway (offset_m, heading_rad)."""
    obstacles = worlds.obstacle_valid[:, None, :]
    return {"litter": nearest(xy, heading, worlds.litter_xy, litter_present, max_abs_angle_rad),
            "obstacle": nearest(xy, heading, worlds.obstacle_xy, obstacles, max_abs_angle_rad),
            "walkway": walkway_pose(worlds, xy, heading)}


def states(truth: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, np.ndarray]:
    """module -> (B, K) int discretised state 0..440 (``modules.discretize``)."""
    out = {}
    for name, (u, v) in truth.items():
        fn = walkway_state if name == "walkway" else object_state
        out[name] = fn(u, v).astype(np.int64)
    return out
