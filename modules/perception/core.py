"""Perception of the active modules: trackers + gaze scheduler + foveal measurements.

Per decision step (DESIGN.md loop, steps 1-4), ``Perception.step``:
  1 gaze: the scheduler picks ONE active module b (Eq. 11 for "uncertainty");
  2 look: the eye turns to b's target — the tracked object's estimated centre, or (with
      probability p_other: modules/perception/tracking.py, identity)
      a search: the periphery sends the eye to the nearest object of b's class it sees
      in the field (its position with a large error, ``periphery_sd_deg`` /
      ``periphery_sd_frac``; nothing peripheral is measured); the walkway: a point on
      the estimated centre line ``look_ahead_m`` ahead;
  3 see, FOVEAL: only what lies within ``fovea_deg`` of the line of sight is measured
      (modules/perception/fovea.py) — the nearest object of b's class inside the window
      and inside the field (+-``tracker.field_deg``):
      "privileged": its ground-truth (distance, angle) plus Gaussian noise (s.d. per
      quantity times ``noise``; the measurement covariance is that noise), found among
      ``truth[OBJECT_TRUTH_KEYS[b]]``, every present object of the class;
      "rendered": ``render_fn(b, target_ground_xyz)`` turns the eye and renders; b's
      visual routine keeps only detections inside the window around the optical axis
      (the walkway routine fits both edges over the frame: the walkway is always where
      it looks);
  4 b's tracker fuses it, re-acquires (a nearer or another object), or — the object not
      where it was looked for — becomes lost; every other module gets NO measurement;
  5 ``states()`` discretises every belief mean (441 states each).
After the avatar moved, ``predict_motion(turn_rad, forward_m)`` propagates all trackers
with the commanded motion (efference copy). Unattended uncertainty grows by the
efference-copy error, scaled by ``growth``: the turn, stride and sideways step passed to
the trackers are perturbed by ``turn_sd_deg``, ``forward_sd_frac`` and ``lateral_sd_m``
(on top of the avatar's own 1 deg heading noise); the trackers' process noise matches,
so the filters stay consistent. Defaults sized from the state bins (modules.discretize):
an object's bearing drifts by hypot(3 deg, 0.12 m / d) per step, 3.8 deg at 3 m and
3.1 deg at 10 m against 4.8 deg angle bins (one bin after 1.6-2.4 unfixated steps); the
walkway offset by 0.12 m per step against 0.19 m bins (one bin after 2.5 steps).
``noise`` scales only the foveal measurement noise. No episode starts from the truth:
``reset`` starts every tracker lost, and the first fixations find the targets.

Pure: no MuJoCo here — rendering is the caller's callback (tools/experiments/render.py).
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

import numpy as np

from modules.constants import MODULES, OBJECT_TRUTH_KEYS
from modules.discretize import module_state, object_state, walkway_state
from modules.frames import ground_to_world, wrap_angle
from modules.perception.fovea import OBJECT_CENTRE_Z_M, field_coverage, foveal_nearest
from modules.perception.gaze import GAZE_NAMES, TRUTH_GAZE_NAMES, check_price, make_gaze
from modules.perception.tracking import (ObjectTracker, TrackerConfig, WalkwayTracker,
                                         check_horizon, closer_region)
from modules.perception.measurement import Measurement

PERCEPTION_MODES = ("truth", "privileged", "rendered")
"""The names of ``modules.perception.MODES`` (kept here so configs validate without it)."""

RenderFn = Callable[[str, np.ndarray], tuple]
"""render_fn(module_name, target_ground_xyz (3,)) -> (rgb (H, W, 3) uint8, intrinsics dict,
cam_position (3,), cam_rot (3, 3) ground-from-camera), camera pose in the avatar ground frame."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class PerceptionConfig:
    """Measurement source, gaze scheduler and noise levels of the modules' perception."""
    mode: str = "privileged"
    """"privileged" (truth + Gaussian noise), "rendered" (egocentric image + routines) or
    "truth" (the discretised noiseless ground truth, no gaze: modules.perception.truth)."""
    gaze: str = "uncertainty"
    """Gaze scheduler: "uncertainty" (Eq. 11), "round-robin" or "random"."""
    n_samples: int = 32
    """Belief samples per module for the Eq. 11 expectation."""
    expectation: str = "samples"
    """Eq. 11 Q^E: "samples" (mean over belief samples) or "mean" (state of the belief mean)."""
    gaze_horizon: int = 1
    """Eq. 11 prices each belief as it will be after this many unattended steps: covariance
    + (gaze_horizon - 1) x the last step's process noise (modules.perception.gaze); 1 = the
    paper's one-step Eq. 11. Only the "uncertainty" scheduler reads it."""
    gaze_price: str = "loss"
    """What the "uncertainty" scheduler prices (modules.perception.gaze.GAZE_PRICES): "loss"
    = Eq. 11 (each belief's loss at the horizon), "gain" = the loss a look avoids over the
    gaze_horizon steps until the next look (an extension; needs expectation="samples")."""
    noise: float = 1.0
    """Multiplies the foveal measurement noise s.d.s below (privileged mode)."""
    distance_sd_m: float = 0.1
    """Privileged distance noise s.d. at distance 0, metres (times noise)."""
    distance_sd_frac: float = 0.05
    """Privileged distance noise s.d. growth per metre of distance (times noise)."""
    angle_sd_deg: float = 2.0
    """Privileged bearing noise s.d., degrees (times noise)."""
    offset_sd_m: float = 0.1
    """Privileged walkway offset noise s.d., metres (times noise)."""
    heading_sd_deg: float = 3.0
    """Privileged walkway heading noise s.d., degrees (times noise)."""
    growth: float = 1.0
    """Multiplies the efference-copy error below: how fast unattended beliefs drift and
    their uncertainty grows (default sized so that 1-3 unfixated steps cost one bin)."""
    turn_sd_deg: float = 3.0
    """Efference-copy error of the turn per step, degrees (times growth)."""
    forward_sd_frac: float = 0.1
    """Efference-copy error of the stride per step, fraction of forward_m (times growth)."""
    lateral_sd_m: float = 0.12
    """Efference-copy error of the sideways step component per step, metres (times growth)."""
    avatar_turn_sd_deg: float = 1.0
    """The avatar's own heading noise per step, degrees (AvatarConfig: 1 deg^2)."""
    fovea_deg: float = 12.0
    """Radius of the foveal window around the line of sight, degrees: only objects within
    it are measured (the rendered frame is 96 deg wide; an object at 10 m is 2.3 deg wide)."""
    periphery_sd_deg: float = 5.0
    """Bearing error of the peripheral view that sends the eye to the nearest object of a
    searching module, degrees (it only aims the saccade; nothing peripheral is measured)."""
    periphery_sd_frac: float = 0.2
    """Distance error of that peripheral view, fraction of the distance."""
    eye_height_m: float = 1.55
    """Privileged mode: height of the eye above the ground for the foveal window, metres."""
    look_ahead_m: float = 3.0
    """Walkway fixation target: this far ahead along the estimated centre line, metres."""
    tracker: TrackerConfig = TrackerConfig()
    """Tracker gate, field, identity hazard and priors (its turn_sd_deg, forward_sd_frac
    and lateral_sd_m are combined with the avatar + efference-copy error)."""

    def __post_init__(self):
        if self.mode not in PERCEPTION_MODES:
            raise ValueError(f"mode={self.mode!r}: must be one of {', '.join(PERCEPTION_MODES)}")
        if self.gaze not in GAZE_NAMES:
            raise ValueError(f"gaze={self.gaze!r}: must be one of {', '.join(GAZE_NAMES)}")
        if self.gaze in TRUTH_GAZE_NAMES and self.mode == "rendered":
            raise ValueError(f"gaze={self.gaze!r}: it reads the true states, so it needs "
                             "mode='privileged' (or 'truth'), not 'rendered'")
        if self.n_samples < 1:
            raise ValueError(f"n_samples={self.n_samples!r}: must be an integer >= 1")
        if self.expectation not in ("samples", "mean"):
            raise ValueError(f"expectation={self.expectation!r}: must be 'samples' or 'mean'")
        check_horizon(self.gaze_horizon)
        check_price(self.gaze_price, self.expectation)
        for f in ("noise", "distance_sd_m", "distance_sd_frac", "angle_sd_deg", "offset_sd_m",
                  "heading_sd_deg", "growth", "turn_sd_deg", "forward_sd_frac", "lateral_sd_m",
                  "avatar_turn_sd_deg", "periphery_sd_deg", "periphery_sd_frac"):
            v = getattr(self, f)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{f}={v!r}: must be a finite number >= 0")
        for f in ("look_ahead_m", "eye_height_m"):
            if not getattr(self, f) > 0:
                raise ValueError(f"{f}={getattr(self, f)!r}: must be > 0")
        if not 0 < self.fovea_deg <= 90:
            raise ValueError(f"fovea_deg={self.fovea_deg!r}: must be in (0, 90]")

    def tracker_config(self) -> TrackerConfig:
        """The trackers' config with the combined heading / stride / sideways error of this
        growth level."""
        g = self.growth
        turn = np.hypot(self.avatar_turn_sd_deg, g * self.turn_sd_deg)
        return dataclasses.replace(
            self.tracker, turn_sd_deg=float(turn),
            forward_sd_frac=float(np.hypot(self.tracker.forward_sd_frac, g * self.forward_sd_frac)),
            lateral_sd_m=float(np.hypot(self.tracker.lateral_sd_m, g * self.lateral_sd_m)))


def nearest_in_field(polar, field_rad: float) -> np.ndarray | None:
    """(2,) the nearest of objects ``polar`` (k, 2) (distance_m, angle_rad) with |angle| <=
    field_rad, or None: what the periphery sends the eye to in privileged mode."""
    polar = np.asarray(polar, float).reshape(-1, 2)
    inside = polar[np.abs(polar[:, 1]) <= field_rad]
    return inside[np.argmin(inside[:, 0])] if len(inside) else None


def peripheral_target(config: PerceptionConfig, rng: np.random.Generator, polar,
                      search_radius_m: float, field_rad: float) -> np.ndarray:
    """(3,) saccade target of a search, avatar ground frame: the object ``polar`` (2,)
    (distance_m, angle_rad) seen peripherally (bearing error ``periphery_sd_deg``, distance
    error ``periphery_sd_frac``; draws standard_normal(2)), or, if the periphery sees none
    (None / not finite), a point of the region where the object may be
    (``tracking.closer_region`` within search_radius_m: the tracked distance, or
    search_range_m when lost)."""
    if polar is None or not np.all(np.isfinite(polar)):
        d, a = closer_region(rng, 1, search_radius_m, field_rad)[0]
        return np.array([d * np.cos(a), d * np.sin(a), OBJECT_CENTRE_Z_M])
    e = rng.standard_normal(2)
    d = polar[0] * max(0.1, 1.0 + config.periphery_sd_frac * e[0])
    a = polar[1] + np.deg2rad(config.periphery_sd_deg) * e[1]
    return np.array([d * np.cos(a), d * np.sin(a), OBJECT_CENTRE_Z_M])


@dataclasses.dataclass(frozen=True, kw_only=True)
class PerceptionStep:
    """What one perception step did."""
    fixated: str | None = None
    """The module that got the fixation and the measurement (None: nothing fixated)."""
    searched: bool = False
    """The eye looked at a search point (identity uncertainty / lost), not the tracked target."""
    outcome: str | None = None
    """The fixated tracker's ``observe`` result: "fused", "acquired", "missed", "empty"."""
    measurement: Measurement | None = None
    """Its measurement (value (2,), covariance (2, 2); seen False if nothing found)."""
    target_ground_xyz: np.ndarray | None = None
    """(3,) gaze target in the avatar ground frame, metres."""
    target_world_xyz: np.ndarray | None = None
    """(3,) gaze target in the world, when the caller gave pose_world; else None."""
    losses: dict = dataclasses.field(default_factory=dict)
    """Eq. 11 losses per module ("uncertainty" gaze only)."""
    image: np.ndarray | None = None
    """The rendered frame (rendered mode), else None."""


def _object_states(s: np.ndarray) -> np.ndarray:
    return object_state(np.maximum(s[:, 0], 0.0), s[:, 1])


def _walkway_states(s: np.ndarray) -> np.ndarray:
    return walkway_state(s[:, 0], s[:, 1])


STATE_FN = {"litter": _object_states, "obstacle": _object_states, "walkway": _walkway_states}
"""{module: samples (n, 2) -> states (n,) int} (modules.discretize)."""


class Perception:
    """Trackers of the active modules, the gaze scheduler and the measurement source
    (modes "privileged" and "rendered" of ``modules.perception.MODES``)."""

    def __init__(self, config: PerceptionConfig = PerceptionConfig(), *,
                 rng: np.random.Generator, vision=None):
        """vision: a modules.vision.VisualRoutines for rendered mode (made lazily if None)."""
        if config.mode not in ("privileged", "rendered"):
            raise ValueError(f"mode={config.mode!r}: Perception implements privileged and "
                             "rendered (truth: modules.perception.truth)")
        self.config = config
        self.mode = config.mode
        self.renders = config.mode == "rendered"
        self.rng = rng
        self.gaze = make_gaze(config.gaze, n_samples=config.n_samples,
                              expectation=config.expectation, horizon=config.gaze_horizon,
                              price=config.gaze_price)
        self._vision = vision
        self._tracker_config = config.tracker_config()
        self.active: tuple[str, ...] = ()
        self.trackers: dict = {}

    @property
    def vision(self):
        if self._vision is None:
            from modules.vision import VisualRoutines  # noqa: PLC0415 (cv2 only when rendering)
            self._vision = VisualRoutines()
        return self._vision

    @vision.setter
    def vision(self, routines) -> None:
        """The scene's routines (``scenes.appearance.vision_config``): their colour classes
        and prop sizes come from the scene's templates."""
        self._vision = routines

    def reset(self, active, truth: Mapping[str, np.ndarray] | None = None) -> None:
        """New episode: lost trackers (the priors) for the active modules.

        active: module names. truth is ignored — no episode starts from the truth; the
        first fixations find the targets (kept for the ``PerceptionModel`` signature).
        """
        del truth
        bad = [m for m in active if m not in MODULES]
        if bad or not active:
            raise ValueError(f"active={tuple(active)!r}: must be distinct names from {MODULES}")
        self.active = tuple(m for m in MODULES if m in active)
        c = self._tracker_config
        self.trackers = {m: (WalkwayTracker(c) if m == "walkway" else
                             ObjectTracker(c, pickup=(m == "litter"))) for m in self.active}
        self.gaze.reset()

    @property
    def coverage(self) -> float:
        """Share of an object module's field one fixation inspects (fovea.field_coverage)."""
        return field_coverage(np.deg2rad(self.config.fovea_deg),
                              np.deg2rad(self._tracker_config.field_deg))

    def step(self, q_tables: Mapping[str, np.ndarray], *,
             truth: Mapping[str, np.ndarray] | None = None, render_fn: RenderFn | None = None,
             pose_world: tuple | None = None) -> PerceptionStep:
        """Gaze, look, see (foveally), fuse for one decision step (module docstring).

        q_tables: {name: (441, 5)} for (at least) the active modules; truth: privileged
        mode: {"walkway": (2,), OBJECT_TRUTH_KEYS[m]: (k, 2) (distance_m, angle_rad) of
        every present object of class m} (episode.EpisodeRunner.truth); render_fn:
        required in rendered mode; pose_world: optional (avatar_xy (2,), heading_rad) to
        fill target_world_xyz.
        """
        missing = [m for m in self.active if m not in q_tables]
        if missing:
            raise ValueError(f"q_tables lacks {missing}: need every active module {self.active}")
        true_states = None
        if self.gaze.needs_truth:
            if truth is None or any(m not in truth for m in self.active):
                raise ValueError(f"gaze={self.config.gaze!r}: truth needs every active "
                                 f"module's state {self.active}")
            true_states = {m: module_state(m, truth[m]) for m in self.active}
        b = self.gaze.choose(self.active, self.trackers, q_tables, STATE_FN, self.rng,
                             true_states=true_states)
        image = None
        if self.config.mode == "privileged":
            target, searched = self._privileged_look(b, truth)
            m = self._privileged_fovea(b, target, truth)
        else:
            if render_fn is None:
                raise ValueError("render_fn=None: rendered mode needs a render callback")
            target, searched, frame = self._rendered_look(b, render_fn)
            image, intrinsics, cam_pos, cam_rot = frame
            prior = float(self.trackers["walkway"].mean[1]) if "walkway" in self.trackers else 0.0
            kw = ({} if b == "walkway" else
                  {"fovea_rad": np.deg2rad(self.config.fovea_deg),
                   "field_rad": np.deg2rad(self._tracker_config.field_deg)})
            m = self.vision.measure(b, image, intrinsics, cam_pos, cam_rot,
                                    heading_prior_rad=prior, **kw)
        outcome = self.trackers[b].observe(m, coverage=self.coverage, searched=searched)
        world = None if pose_world is None else ground_to_world(target, *pose_world)
        losses = dict(getattr(self.gaze, "last_losses", {}))
        return PerceptionStep(fixated=b, searched=searched, outcome=outcome, measurement=m,
                              target_ground_xyz=target, target_world_xyz=world, losses=losses,
                              image=image)

    def _searches(self, name: str) -> bool:
        """An object module searches with probability p_other."""
        return name != "walkway" and self.rng.random() < self.trackers[name].p_other

    def _peripheral_target(self, polar: np.ndarray | None, name: str) -> np.ndarray:
        """(3,) saccade target of a search (``peripheral_target``)."""
        t = self.trackers[name]
        radius = t.config.search_range_m if t.lost else t.polar()[0]
        return peripheral_target(self.config, self.rng, polar, radius, t.field_rad)

    def _privileged_look(self, name: str, truth) -> tuple[np.ndarray, bool]:
        """(target (3,), searched) in privileged mode (the periphery reads the truth)."""
        if not self._searches(name):
            return self.target_ground_xyz(name), False
        nearest = nearest_in_field(self._truth_of(name, truth),
                                   np.deg2rad(self._tracker_config.field_deg))
        return self._peripheral_target(nearest, name), True

    def _rendered_look(self, name: str, render_fn: RenderFn):
        """(target, searched, frame): a search first renders towards a search point and
        sends the eye to the nearest object of the class anywhere in that frame (the
        periphery), then renders again; frame = (rgb, intrinsics, cam_pos, cam_rot)."""
        if not self._searches(name):
            target = self.target_ground_xyz(name)
            return target, False, render_fn(name, target)
        target = self._peripheral_target(None, name)
        frame = render_fn(name, target)
        seen = self.vision.measure(name, *frame,
                                   field_rad=np.deg2rad(self._tracker_config.field_deg))
        if seen.seen:
            target = self._peripheral_target(np.asarray(seen.value, float), name)
            frame = render_fn(name, target)
        return target, True, frame

    def _truth_of(self, name: str, truth):
        key = "walkway" if name == "walkway" else OBJECT_TRUTH_KEYS[name]
        if truth is None or key not in truth:
            raise ValueError(f"truth lacks {key!r}: privileged mode needs it to measure {name!r}")
        return truth[key]

    def _privileged_fovea(self, name: str, target: np.ndarray, truth) -> Measurement:
        """The nearest object of the class inside the foveal window (+ noise), or not seen;
        the walkway (always in view where the eye looks) + noise."""
        value = self._truth_of(name, truth)
        if name == "walkway":
            return self._privileged(name, value)
        polar = np.asarray(value, float).reshape(-1, 2)
        i = foveal_nearest(polar, target, eye_height_m=self.config.eye_height_m,
                           fovea_rad=np.deg2rad(self.config.fovea_deg),
                           field_rad=np.deg2rad(self._tracker_config.field_deg))
        if i < 0:
            return Measurement.not_seen(reason="nothing in the foveal window")
        return self._privileged(name, polar[i])

    def _privileged(self, name: str, value) -> Measurement:
        """Truth + N(0, sd^2) with covariance diag(sd^2); not seen if the truth is inf."""
        c, v = self.config, np.asarray(value, float)
        if not np.all(np.isfinite(v)):
            return Measurement.not_seen(reason="no object")
        if name == "walkway":
            sd = c.noise * np.array([c.offset_sd_m, np.deg2rad(c.heading_sd_deg)])
        else:
            sd = c.noise * np.array([c.distance_sd_m + c.distance_sd_frac * v[0],
                                     np.deg2rad(c.angle_sd_deg)])
        z = v + sd * self.rng.standard_normal(2)
        if name != "walkway":
            z[0] = abs(z[0])
        z[1] = wrap_angle(z[1])
        cov = np.diag(np.maximum(sd, 1e-4) ** 2)  # never exactly 0: keeps S invertible
        return Measurement(value=z, covariance=cov, seen=True)

    def predict_motion(self, turn_rad: float, forward_m: float) -> None:
        """After the avatar moved: all trackers predict with the (noisy) efference copy of
        the turn, the stride and a sideways step (errors times ``growth``)."""
        c = self.config
        e = c.growth * self.rng.standard_normal(3)
        turn = float(turn_rad) + np.deg2rad(c.turn_sd_deg) * e[0]
        fwd = float(forward_m) * (1.0 + c.forward_sd_frac * e[1])
        lateral = c.lateral_sd_m * e[2]
        for t in self.trackers.values():
            t.predict(turn, fwd, lateral)

    def target_ground_xyz(self, name: str) -> np.ndarray:
        """(3,) where the eye looks for module name's tracked target, avatar ground frame, m.

        Objects: the estimated centre (the prior point when lost); walkway: the point
        look_ahead_m ahead along the estimated centre line (avatar is offset left of it).
        """
        t = self.trackers[name]
        if name != "walkway":
            x, y = t.mean
            return np.array([x, y, OBJECT_CENTRE_Z_M])
        offset, heading = t.mean
        tangent = np.array([np.cos(-heading), np.sin(-heading)])
        left = np.array([-tangent[1], tangent[0]])
        p = -offset * left + self.config.look_ahead_m * tangent
        return np.array([p[0], p[1], 0.0])

    def states(self) -> dict[str, int]:
        """{module: state 0..440} of every active module's belief mean (modules.discretize)."""
        return {m: int(STATE_FN[m](t.estimate()[None])[0]) for m, t in self.trackers.items()}

    def beliefs(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """{module: (mean (2,), cov (2, 2))}: objects in ground-frame xy (m), walkway
        (offset_m, heading_rad)."""
        return {m: (t.mean, t.cov) for m, t in self.trackers.items()}

    def identity(self) -> dict[str, float]:
        """{object module: p_other}, the chance another object is now the nearest."""
        return {m: t.p_other for m, t in self.trackers.items() if m != "walkway"}
