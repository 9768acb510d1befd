"""Perception of the active modules: trackers + gaze scheduler + measurement source.

Per decision step (DESIGN.md loop, steps 1-4), ``Perception.step``:
  1 gaze: the scheduler picks ONE active module b (Eq. 11 for "uncertainty");
  2 look + see: a measurement for b only —
      "privileged": the ground-truth state plus Gaussian noise (s.d. per quantity, times
      ``noise``); the measurement covariance is that noise;
      "rendered": ``render_fn(b, target_ground_xyz)`` turns the eye to b's estimated
      target (an object's estimated centre, or a point on the estimated walkway centre
      line ``look_ahead_m`` ahead) and renders; b's visual routine measures the frame;
  3 b's tracker fuses it (or re-acquires, modules/tracking.py); the others keep their
      prediction (uncertainty grows in ``predict_motion``);
  4 ``states()`` discretises every belief mean (441 states each).
After the avatar moved, ``predict_motion(turn_rad, forward_m)`` propagates all trackers
with the commanded motion (efference copy). Its error model: the avatar's own heading
noise (1 deg s.d.) plus, scaled by ``noise``, an internal efference-copy error (the
commanded turn and stride passed to the trackers are perturbed by ``turn_sd_deg`` and
``forward_sd_frac``); the trackers' process noise matches both, so the filters stay
consistent. ``noise`` is the single knob of the Fig. 3B noise sweep.

Pure: no MuJoCo here — rendering is the caller's callback (tools/gaze_render.py).
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

import numpy as np

from modules.constants import MODULES
from modules.discretize import object_state, walkway_state
from modules.frames import ground_to_world, wrap_angle
from modules.perception.gaze import GAZE_NAMES, make_gaze
from modules.perception.tracking import ObjectTracker, TrackerConfig, WalkwayTracker
from modules.perception.measurement import Measurement

OBJECT_CENTRE_Z_M = 0.25
"""Height of an object's centre (cylinders of height 0.5 m): where the eye looks."""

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
    noise: float = 1.0
    """Multiplies every noise s.d. below (privileged measurements, efference-copy error)."""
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
    turn_sd_deg: float = 2.0
    """Efference-copy error of the turn per step, degrees (times noise)."""
    forward_sd_frac: float = 0.1
    """Efference-copy error of the stride per step, fraction of forward_m (times noise)."""
    avatar_turn_sd_deg: float = 1.0
    """The avatar's own heading noise per step, degrees (AvatarConfig: 1 deg^2)."""
    look_ahead_m: float = 3.0
    """Walkway fixation target: this far ahead along the estimated centre line, metres."""
    tracker: TrackerConfig = TrackerConfig()
    """Tracker gate, drift and priors (its turn_sd_deg / forward_sd_frac are overridden
    by the combined avatar + efference-copy error)."""

    def __post_init__(self):
        if self.mode not in PERCEPTION_MODES:
            raise ValueError(f"mode={self.mode!r}: must be one of {', '.join(PERCEPTION_MODES)}")
        if self.gaze not in GAZE_NAMES:
            raise ValueError(f"gaze={self.gaze!r}: must be one of {', '.join(GAZE_NAMES)}")
        if self.n_samples < 1:
            raise ValueError(f"n_samples={self.n_samples!r}: must be an integer >= 1")
        if self.expectation not in ("samples", "mean"):
            raise ValueError(f"expectation={self.expectation!r}: must be 'samples' or 'mean'")
        for f in ("noise", "distance_sd_m", "distance_sd_frac", "angle_sd_deg", "offset_sd_m",
                  "heading_sd_deg", "turn_sd_deg", "forward_sd_frac", "avatar_turn_sd_deg"):
            v = getattr(self, f)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{f}={v!r}: must be a finite number >= 0")
        if not self.look_ahead_m > 0:
            raise ValueError(f"look_ahead_m={self.look_ahead_m!r}: must be > 0")

    def tracker_config(self) -> TrackerConfig:
        """The trackers' config with the combined heading / stride error of this noise level."""
        turn = np.hypot(self.avatar_turn_sd_deg, self.noise * self.turn_sd_deg)
        return dataclasses.replace(self.tracker, turn_sd_deg=float(turn),
                                   forward_sd_frac=float(np.hypot(self.tracker.forward_sd_frac,
                                                                  self.noise * self.forward_sd_frac)))


@dataclasses.dataclass(frozen=True, kw_only=True)
class PerceptionStep:
    """What one perception step did."""
    fixated: str | None = None
    """The module that got the fixation and the measurement (None: nothing fixated)."""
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
                              expectation=config.expectation)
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
        """New episode: trackers for the active modules, initialised from truth when given.

        active: module names; truth: {name: (2,) (distance_m, angle_rad) or (offset_m,
        heading_rad)} — privileged start (as a first noisy measurement); None = lost (prior).
        """
        bad = [m for m in active if m not in MODULES]
        if bad or not active:
            raise ValueError(f"active={tuple(active)!r}: must be distinct names from {MODULES}")
        self.active = tuple(m for m in MODULES if m in active)
        c = self._tracker_config
        self.trackers = {m: (WalkwayTracker(c) if m == "walkway" else
                             ObjectTracker(c, pickup=(m == "litter"))) for m in self.active}
        self.gaze.reset()
        if truth is not None:
            for m in self.active:
                if m in truth:
                    self.trackers[m].update(self._privileged(m, truth[m]))

    def step(self, q_tables: Mapping[str, np.ndarray], *,
             truth: Mapping[str, np.ndarray] | None = None, render_fn: RenderFn | None = None,
             pose_world: tuple | None = None) -> PerceptionStep:
        """Gaze, look, see, fuse for one decision step (module docstring).

        q_tables: {name: (441, 5)} for (at least) the active modules; truth: privileged
        states (required in privileged mode); render_fn: required in rendered mode;
        pose_world: optional (avatar_xy (2,), heading_rad) to fill target_world_xyz.
        """
        missing = [m for m in self.active if m not in q_tables]
        if missing:
            raise ValueError(f"q_tables lacks {missing}: need every active module {self.active}")
        b = self.gaze.choose(self.active, self.trackers, q_tables, STATE_FN, self.rng)
        target = self.target_ground_xyz(b)
        image = None
        if self.config.mode == "privileged":
            if truth is None or b not in truth:
                raise ValueError(f"truth={truth!r}: privileged mode needs the state of {b!r}")
            m = self._privileged(b, truth[b])
        else:
            if render_fn is None:
                raise ValueError("render_fn=None: rendered mode needs a render callback")
            image, intrinsics, cam_pos, cam_rot = render_fn(b, target)
            prior = float(self.trackers["walkway"].mean[1]) if "walkway" in self.trackers else 0.0
            m = self.vision.measure(b, image, intrinsics, cam_pos, cam_rot, heading_prior_rad=prior)
        self.trackers[b].update(m)
        world = None if pose_world is None else ground_to_world(target, *pose_world)
        losses = dict(getattr(self.gaze, "last_losses", {}))
        return PerceptionStep(fixated=b, measurement=m, target_ground_xyz=target,
                              target_world_xyz=world, losses=losses, image=image)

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
        """After the avatar moved: all trackers predict with the (noisy) efference copy."""
        c = self.config
        turn = float(turn_rad) + np.deg2rad(c.noise * c.turn_sd_deg) * self.rng.standard_normal()
        fwd = float(forward_m) * (1.0 + c.noise * c.forward_sd_frac * self.rng.standard_normal())
        for t in self.trackers.values():
            t.predict(turn, fwd)

    def target_ground_xyz(self, name: str) -> np.ndarray:
        """(3,) where the eye looks for module name, avatar ground frame, metres.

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
