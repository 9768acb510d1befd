"""The walkway world without MuJoCo: B episodes stepped together, pure numpy.

In privileged and truth perception nothing looks at the body: the avatar's root moves
kinematically (``avatar.kinematics``), the scene is a ``scenes.layout.Layout`` and the
rewards need only which props the footprint touched. ``KinematicWalkway`` computes all
of that for B independent episodes at once (B = 1 for one run), exactly as
``scenes.task.WalkwayTask`` does with MuJoCo:

* the same random streams: the environment seed feeds a ``RandomState`` whose first draw
  seeds the layout and whose second seeds the heading noise (composer's reset order);
* the same root path: ``avatar.kinematics.advance_root``, the heading MuJoCo would
  report: ``avatar.kinematics.body_heading``;
* the footprint (vertical cylinder of radius ``body_radius_m``, 0 .. 1.8 m) tested at
  every path point against every geom of the props — here as 2-D disc tests, which is
  exact for the vertical cylinders (and spheres) the prop templates are made of
  (``prop_discs`` refuses anything else; ``support_reason`` says why);
* rewards (Eq. 12): litter ``litter_reward`` per object touched (then removed),
  obstacle ``obstacle_reward`` for a step touching none, walkway ``walkway_reward`` for a
  step ending on it; G = the sum over the ACTIVE modules;
* ground truth: the ``scenes.layout`` conventions (nearest present litter / obstacle
  within the object field, walkway offset and heading), vectorised over runs with the
  arithmetic of ``scenes.layout`` so the values are bit-identical (a walkway with arcs:
  its runs' walkway truth and on-walkway test call ``scenes.layout`` itself, once per
  layout for all the runs on it — ``walkway_tangents``, ``on_walkway``).

MuJoCo's distance query and the disc test can disagree only when the footprint grazes
a prop within ~1e-8 m (MuJoCo's convex solver is not exact there); the equivalence test
(tests/scenes/test_kinematic_equivalence.py) counts such cases.
"""
from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from avatar.kinematics import advance_root, body_heading
from modules.constants import MODULES
from modules.frames import wrap_angle
from scenes import fastlayout, layout as layout_lib

FOOTPRINT_HALF_HEIGHT_M = 0.9
"""Half height of the avatar's footprint cylinder (it stands on the ground: 0 .. 1.8 m)."""
_ORIENTATION_ATTRS = ("quat", "euler", "axisangle", "xyaxes", "zaxis", "fromto")


class UnsupportedProp(ValueError):
    """A prop template whose geoms are not vertical cylinders / spheres placed by pos."""


@dataclasses.dataclass(frozen=True)
class PropDiscs:
    """The ground discs of one prop template's geoms that can touch the footprint."""

    offsets: np.ndarray
    """(g, 2) disc centres relative to the prop's ground position, metres."""
    radii: np.ndarray
    """(g,) disc radii, metres."""


def _floats(text: str | None, default) -> np.ndarray:
    return np.array(default if text is None else [float(v) for v in text.split()], float)


def prop_discs(template: str | Path, footprint_height_m: float = 2 * FOOTPRINT_HALF_HEIGHT_M
               ) -> PropDiscs:
    """Discs of the geoms of an MJCF prop template (``assets/templates/litter.xml``).

    Supported: geoms of type cylinder (vertical) or sphere, placed by ``pos`` in the
    worldbody or in bodies placed by ``pos`` only; no defaults classes, no rotations.
    Geoms that cannot reach the footprint's height range are dropped. Raises
    ``UnsupportedProp`` naming what is not supported.
    """
    root = ET.parse(template).getroot()
    if root.find("default") is not None or root.find("include") is not None:
        raise UnsupportedProp(f"{template}: <default>/<include> elements")
    offsets, radii = [], []

    def walk(element, base: np.ndarray) -> None:
        for child in element:
            if child.tag not in ("body", "geom"):
                continue
            bad = [a for a in (*_ORIENTATION_ATTRS, "class", "childclass") if a in child.attrib]
            if bad:
                raise UnsupportedProp(f"{template}: {child.tag} {child.get('name')!r} has {bad[0]}")
            pos = base + _floats(child.get("pos"), [0.0, 0.0, 0.0])
            if child.tag == "body":
                walk(child, pos)
                continue
            kind, size = child.get("type", "sphere"), _floats(child.get("size"), [])
            if kind == "cylinder" and size.size >= 2:
                lo, hi = pos[2] - size[1], pos[2] + size[1]
            elif kind == "sphere" and size.size >= 1:
                if not 0.0 <= pos[2] <= footprint_height_m:
                    raise UnsupportedProp(f"{template}: sphere {child.get('name')!r} centre "
                                          "outside the footprint's height range")
                lo = hi = pos[2]
            else:
                raise UnsupportedProp(f"{template}: geom {child.get('name')!r} of type {kind!r}")
            if hi >= 0.0 and lo <= footprint_height_m:
                offsets.append(pos[:2])
                radii.append(size[0])

    walk(root.find("worldbody") if root.find("worldbody") is not None else root, np.zeros(3))
    return PropDiscs(offsets=np.array(offsets, float).reshape(-1, 2), radii=np.array(radii, float))


def support_reason(spec) -> str | None:
    """None if ``spec``'s props can be simulated without MuJoCo, else why not."""
    try:
        for kind in ("litter", "obstacle"):
            prop_discs(spec.templates[kind])
    except (UnsupportedProp, ET.ParseError, OSError) as exc:
        return str(exc)
    return None


@dataclasses.dataclass(frozen=True)
class StepOutcome:
    """What one decision step did in each of the B runs."""

    G: np.ndarray
    """(B,) global reward of the active modules (Eq. 12)."""
    rewards: np.ndarray
    """(B, 3) true reward of each module (MODULES order; evaluation only)."""
    heading_change_deg: np.ndarray
    """(B,) applied heading change, command + noise, degrees."""
    path: np.ndarray
    """(B, path_substeps + 1, 2) root ground positions from the step's start to its end."""
    on_walkway: np.ndarray
    """(B,) bool: the step ended on the walkway."""
    litter_hit: np.ndarray
    """(B, max litter) bool: litter collected this step (layout index order)."""
    obstacle_hit: np.ndarray
    """(B, max obstacles) bool: obstacles touched this step."""

    def hits(self, b: int) -> dict[str, list[int]]:
        """Run ``b``'s touched litter / obstacle indices (``WalkwayTask.last_hits``)."""
        return {"litter": np.flatnonzero(self.litter_hit[b]).tolist(),
                "obstacle": np.flatnonzero(self.obstacle_hit[b]).tolist()}


def pad_points(arrays: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(B, n_max, 2) points padded with zeros, and the (B, n_max) mask of real ones."""
    n = max([len(a) for a in arrays] + [0])
    out = np.zeros((len(arrays), n, 2))
    valid = np.zeros((len(arrays), n), bool)
    for b, a in enumerate(arrays):
        out[b, :len(a)] = a
        valid[b, :len(a)] = True
    return out, valid


def _segments(centerline: np.ndarray):
    """(starts (B, m, 2), pieces (B, m, 2), squared lengths (B, m)) of B centre lines."""
    seg = np.diff(centerline, axis=1)
    return centerline[:, :-1], seg, np.sum(seg**2, axis=2)


def _project(centerline: np.ndarray, xy: np.ndarray, segments=None):
    """``scenes.layout._project`` of one point per run: centerline (B, n, 2), xy (B, 2) →
    (distance (B,), signed offset (B,), segment (B,), t_raw (B,)); same arithmetic.
    ``segments``: ``_segments(centerline)``, if computed already."""
    a, seg, seg_len2 = segments or _segments(centerline)
    rel = xy[:, None, :] - a                                        # (B, m, 2)
    prod = rel * seg
    t_raw = (prod[..., 0] + prod[..., 1]) / seg_len2                # np.sum over the 2 axes
    t = np.minimum(np.maximum(t_raw, 0.0), 1.0)                     # = np.clip(t_raw, 0, 1)
    foot = a + t[..., None] * seg
    sq = (xy[:, None, :] - foot) ** 2
    d2 = sq[..., 0] + sq[..., 1]
    j = np.argmin(d2, axis=1)
    k = np.arange(len(xy))
    cross = seg[k, j, 0] * rel[k, j, 1] - seg[k, j, 1] * rel[k, j, 0]
    dist = np.sqrt(d2[k, j])
    return dist, np.where(cross >= 0, dist, -dist), j, t_raw[k, j]


def nearest_objects(xy: np.ndarray, heading_rad: np.ndarray, objects_xy: np.ndarray,
                    present: np.ndarray, max_abs_angle_rad: float) -> np.ndarray:
    """``scenes.layout.nearest_object`` per run and kind: (B, K, 2) [distance_m, angle_rad],
    (inf, 0) when none. xy (B, 2), heading (B,), objects_xy (B, K, n, 2), present (B, K, n)."""
    delta = objects_xy - xy[:, None, None, :]
    distance = np.hypot(delta[..., 0], delta[..., 1])
    ahead = max_abs_angle_rad < math.pi
    if ahead:   # the field needs every bearing; else only the nearest object's
        angle = np.asarray(wrap_angle(np.arctan2(delta[..., 1], delta[..., 0])
                                      - heading_rad[:, None, None])).reshape(distance.shape)
        present = present & (np.abs(angle) <= max_abs_angle_rad)
    distance = np.where(present, distance, np.inf)
    out = np.zeros(distance.shape[:2] + (2,))
    out[..., 0] = np.inf
    if distance.shape[2]:
        i = np.argmin(distance, axis=2)[..., None]
        nearest = np.take_along_axis(distance, i, axis=2)[..., 0]
        found = np.isfinite(nearest)
        out[found, 0] = nearest[found]
        if ahead:
            out[found, 1] = np.take_along_axis(angle, i, axis=2)[..., 0][found]
        else:
            d = np.take_along_axis(delta, i[..., None], axis=2)[:, :, 0][found]   # (k, 2)
            h = np.broadcast_to(heading_rad[:, None], found.shape)[found]
            out[found, 1] = np.asarray(wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - h)).reshape(-1)
    return out


class KinematicWalkway:
    """B walkway episodes without MuJoCo (module docstring).

    ``spec``: a ``scenes.spec.SceneSpec``; ``task_config``: a ``scenes.task.TaskConfig``
    (rewards, actions, object field); ``avatar_config``: an ``avatar.kinematics.AvatarConfig``.
    ``reset(env_seeds, active)`` starts B episodes (``start(layouts, active)`` on given
    layouts; ``set_pose`` puts the avatars anywhere, as the irl sampler does);
    ``step(actions)`` plays one decision step of each; ``truth()`` and ``pose()`` read the
    state in between.
    """

    def __init__(self, spec, task_config, avatar_config) -> None:
        reason = support_reason(spec)
        if reason is not None:
            raise UnsupportedProp(reason)
        self.spec, self.task_config, self.avatar_config = spec, task_config, avatar_config
        self._discs = {kind: prop_discs(spec.templates[kind]) for kind in ("litter", "obstacle")}
        self._actions_deg = np.asarray(task_config.actions_deg, float)
        self._noise_sd_deg = math.sqrt(avatar_config.heading_noise_var_deg2)
        self._field_rad = math.radians(task_config.object_field_deg)
        self.B = 0

    # --- episode start ---------------------------------------------------------------
    def reset(self, env_seeds, active) -> list:
        """Start one episode per run; env_seeds: B (4,) uint32 seeds (``EpisodeSetup``),
        active: B tuples of module names. Returns the B layouts."""
        layouts, rngs = [], []
        for seed in env_seeds:
            state = np.random.RandomState(np.asarray(seed, np.uint32))
            layout_seed = state.randint(0, 2**32, size=4)   # SidewalkArena.regenerate
            layouts.append(fastlayout.generate_layout(self.spec.layout,
                                                      np.random.default_rng(layout_seed)))
            rngs.append(np.random.default_rng(state.randint(0, 2**32, size=4)))
        return self.start(layouts, active, rngs)

    def start(self, layouts, active, noise_rngs=None) -> list:
        """Start B runs on given ``scenes.layout.Layout`` s (one may serve many runs), each
        at its layout's start pose; ``noise_rngs``: B ``numpy.random.Generator`` s of the
        heading noise (None: every ``step`` gets its ``noise_deg``). Returns the layouts."""
        self.B = len(layouts)
        self.layouts, self._rngs = list(layouts), noise_rngs
        self.active = np.array([[m in a for m in MODULES] for a in active], bool)
        lengths = {len(lay.centerline) for lay in self.layouts}
        if len(lengths) != 1:
            raise ValueError(f"centre lines of {sorted(lengths)} vertices: a batch needs one count")
        self._centerline = np.stack([lay.centerline for lay in self.layouts])
        # runs whose walkway has arcs: their truth and on-walkway test are scenes.layout's
        # (runs sharing one layout are handled together: one projection for all of them)
        groups: dict[int, list[int]] = {}
        for b, lay in enumerate(self.layouts):
            if lay.curvature is not None and np.any(lay.curvature):
                groups.setdefault(id(lay), []).append(b)
        self._curved = [np.array(runs) for runs in groups.values()]
        self._is_curved = np.zeros(self.B, bool)
        for runs in self._curved:
            self._is_curved[runs] = True
        self._segments = _segments(self._centerline)
        seg = self._segments[1]
        # walkway_pose's math.atan2 of the nearest piece (the C library's; numpy's differs)
        yaw = {}   # one list per distinct layout (a layout may serve many runs)
        for b, lay in enumerate(self.layouts):
            if id(lay) not in yaw:
                yaw[id(lay)] = [math.atan2(s[1], s[0]) for s in seg[b].tolist()]
        self._seg_yaw = np.array([yaw[id(lay)] for lay in self.layouts])
        self._width = np.array([lay.width_m for lay in self.layouts])
        self.litter_xy, self._litter_valid = pad_points([lay.litter_xy for lay in self.layouts])
        self.obstacle_xy, self._obstacle_valid = pad_points(
            [lay.obstacle_xy for lay in self.layouts])
        self.litter_present = self._litter_valid.copy()
        n = max(self.litter_xy.shape[1], self.obstacle_xy.shape[1])
        self._objects = np.zeros((self.B, 2, n, 2))   # litter, obstacles, padded to one n
        self._objects[:, 0, :self.litter_xy.shape[1]] = self.litter_xy
        self._objects[:, 1, :self.obstacle_xy.shape[1]] = self.obstacle_xy
        self._present = np.zeros((self.B, 2, n), bool)
        self._present[:, 1, :self.obstacle_xy.shape[1]] = self._obstacle_valid
        self._set_discs()
        self.xy = np.stack([np.asarray(lay.start_xy, float) for lay in self.layouts])
        self.heading = np.array([wrap_angle(float(lay.start_heading)) for lay in self.layouts])
        self.phase = np.zeros(self.B)
        self.amplitude = np.zeros(self.B)
        self._body_heading = body_heading(self.heading)
        self._truth = None
        self._objects_polar = None
        self._projection = _project(self._centerline, self.xy, self._segments)
        return self.layouts

    def set_pose(self, xy, heading_rad, litter_present=None) -> None:
        """Put the B avatars at ground positions xy (B, 2) with internal headings (B,)
        (``heading``; the truth reads ``body_heading`` of them, as after a step), and set
        which litter is left, (B, max litter) bool (None: all of it). For sampling
        transitions from arbitrary poses (``tools.experiments.irl_world``)."""
        self.xy = np.array(xy, float).reshape(self.B, 2)
        self.heading = np.array(heading_rad, float).reshape(self.B)
        self.litter_present = (self._litter_valid.copy() if litter_present is None
                               else np.asarray(litter_present, bool) & self._litter_valid)
        self._body_heading = body_heading(self.heading)
        self._truth = None
        self._projection = _project(self._centerline, self.xy, self._segments)

    def _set_discs(self) -> None:
        """Disc centres (B, G, 2) of all props, object-major, litter first; their touch
        radii (G,) and, per disc, its kind (0 litter, 1 obstacle) and object index."""
        centres, reach, kind, owner = [], [], [], []
        for k, (xy, discs) in enumerate(((self.litter_xy, self._discs["litter"]),
                                         (self.obstacle_xy, self._discs["obstacle"]))):
            n, g = xy.shape[1], len(discs.radii)
            centres.append((xy[:, :, None, :] + discs.offsets[None, None]).reshape(self.B, -1, 2))
            reach.append(np.tile(discs.radii + self.avatar_config.body_radius_m, n))
            kind.append(np.full(n * g, k))
            owner.append(np.repeat(np.arange(n), g))
        self._centres = np.concatenate(centres, axis=1)
        self._reach = np.concatenate(reach)
        self._disc_kind, self._disc_owner = np.concatenate(kind), np.concatenate(owner)
        stride = self.avatar_config.speed_m_s * self.avatar_config.step_s
        # a disc farther than this from a step's start cannot be touched during the step
        self._near = stride + self._reach + 1e-6

    # --- state -----------------------------------------------------------------------
    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(xy (B, 2), heading (B,)): root ground positions and the body heading MuJoCo
        reports (``Avatar.xy`` / ``Avatar.heading_rad``); copies."""
        return self.xy.copy(), self._body_heading.copy()

    def truth(self) -> np.ndarray:
        """(B, 3, 2) ground truth per module (MODULES order; ``WalkwayTask.ground_truth``'s
        nearest_litter, nearest_obstacle, walkway), evaluation only; a copy."""
        if self._truth is None:
            xy, heading = self.xy, self._body_heading
            truth = np.empty((self.B, len(MODULES), 2))
            self._present[:, 0, :self.litter_xy.shape[1]] = self.litter_present
            truth[:, :2] = nearest_objects(xy, heading, self._objects, self._present,
                                           self._field_rad)
            _, offset, j, t_raw = self._projection
            offset, yaw = offset.copy(), self._seg_yaw[np.arange(self.B), j]
            # nearest point a bend vertex (the outer side of a bend): the arc's tangent
            # (scenes.layout.walkway_tangent itself, for these runs only)
            n_pieces = self._centerline.shape[1] - 1
            for b in np.flatnonzero((((t_raw >= 1.0) & (j < n_pieces - 1))
                                     | ((t_raw <= 0.0) & (j > 0))) & ~self._is_curved):
                offset[b], yaw[b] = layout_lib.walkway_tangent(self._centerline[b], xy[b])
            for runs in self._curved:   # arcs: the exact truth on the circle
                lay = self.layouts[runs[0]]
                offset[runs], yaw[runs] = layout_lib.walkway_tangents(
                    lay.centerline, xy[runs], lay.curvature)
            truth[:, 2, 0] = offset
            truth[:, 2, 1] = wrap_angle(heading - yaw)
            self._truth = truth
        return self._truth.copy()

    def objects(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per run (litter (k, 2), obstacle (k, 2)) float64 (distance_m, angle_rad) of every
        present object, egocentric, in layout order (``scenes.layout.egocentric_objects``,
        as ``worlds.MujocoWorld.objects``): the source of privileged foveal measurements
        (evaluation only); cached until the next step."""
        if self._objects_polar is None:
            delta = self._objects - self.xy[:, None, None, :]               # (B, 2, n, 2)
            distance = np.hypot(delta[..., 0], delta[..., 1])
            angle = np.asarray(wrap_angle(np.arctan2(delta[..., 1], delta[..., 0])
                                          - self._body_heading[:, None, None])
                               ).reshape(distance.shape)
            polar = np.stack([distance, angle], -1)
            self._present[:, 0, :self.litter_xy.shape[1]] = self.litter_present
            present = self._present
            self._objects_polar = [(polar[b, 0][present[b, 0]], polar[b, 1][present[b, 1]])
                                   for b in range(self.B)]
        return self._objects_polar

    def on_walkway(self) -> np.ndarray:
        """(B,) bool: ``scenes.layout.on_walkway`` of the avatars' positions."""
        dist, _, j, t_raw = self._projection
        n_seg = self._centerline.shape[1] - 1
        beyond = ((j == 0) & (t_raw < 0)) | ((j == n_seg - 1) & (t_raw > 1))
        on = (dist <= self._width / 2) & ~beyond
        for runs in self._curved:
            lay = self.layouts[runs[0]]
            on[runs] = layout_lib.on_walkway(lay.centerline, lay.width_m, self.xy[runs],
                                             lay.curvature)
        return on

    # --- one decision step -----------------------------------------------------------
    def step(self, actions, noise_deg=None) -> StepOutcome:
        """Turn (command + N(0, var) noise), walk, touch, collect, reward (module docstring).
        ``noise_deg`` (B,): the heading noise of this step, degrees (None: drawn from the
        runs' noise generators)."""
        actions = np.asarray(actions, int).reshape(self.B)
        if ((actions < 0) | (actions >= len(self._actions_deg))).any():
            raise ValueError(f"actions={actions.tolist()!r}: must be integers in "
                             f"[0, {len(self._actions_deg) - 1}]")
        if noise_deg is not None:
            noise = np.asarray(noise_deg, float).reshape(self.B)
        elif self._rngs is None:
            raise ValueError("step: runs started without noise generators need noise_deg")
        else:
            noise = np.array([rng.normal(0.0, self._noise_sd_deg) for rng in self._rngs])
        change_deg = self._actions_deg[actions] + noise
        self.heading, path, self.phase = advance_root(self.xy, self.heading, self.phase,
                                                      change_deg, self.avatar_config)
        self.amplitude[:] = 1.0
        self.xy = path[:, -1].copy()
        self._body_heading = body_heading(self.heading)
        self._truth = None
        self._objects_polar = None
        self._projection = _project(self._centerline, self.xy, self._segments)
        litter_hit, obstacle_hit = self._touched(path)
        litter_hit &= self.litter_present
        obstacle_hit &= self._obstacle_valid
        self.litter_present &= ~litter_hit
        on = self.on_walkway()
        cfg = self.task_config
        rewards = np.empty((self.B, len(MODULES)))
        rewards[:, 0] = cfg.litter_reward * litter_hit.sum(axis=1)
        rewards[:, 1] = np.where(obstacle_hit.any(axis=1), 0.0, cfg.obstacle_reward)
        rewards[:, 2] = np.where(on, cfg.walkway_reward, 0.0)
        G = np.where(self.active, rewards, 0.0).sum(axis=1)
        return StepOutcome(G=G, rewards=rewards, heading_change_deg=change_deg, path=path,
                           on_walkway=on, litter_hit=litter_hit, obstacle_hit=obstacle_hit)

    def _touched(self, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(B, n_litter), (B, n_obstacle) bool: props whose discs the footprint overlaps
        at a path point (every point tested against the discs near the step's start)."""
        litter = np.zeros(self.litter_xy.shape[:2], bool)
        obstacle = np.zeros(self.obstacle_xy.shape[:2], bool)
        if not self._centres.shape[1]:
            return litter, obstacle
        start = path[:, 0, None, :] - self._centres                    # (B, G, 2)
        b, g = np.nonzero(np.hypot(start[..., 0], start[..., 1]) < self._near)
        if b.size:
            delta = path[b] - self._centres[b, g][:, None, :]           # (K, P, 2)
            hit = (np.hypot(delta[..., 0], delta[..., 1]) < self._reach[g][:, None]).any(axis=1)
            b, g = b[hit], g[hit]
            kind, owner = self._disc_kind[g], self._disc_owner[g]
            litter[b[kind == 0], owner[kind == 0]] = True
            obstacle[b[kind == 1], owner[kind == 1]] = True
        return litter, obstacle
