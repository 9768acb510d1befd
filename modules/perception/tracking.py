"""Kalman trackers of the module states (filterpy ``KalmanFilter``), pure numpy.

Frames and signs follow BRIEF_COMMON.md. The avatar ground frame has its origin at the
root projected on z = 0, x along the heading, y to the left.

ObjectTracker (litter, obstacle): state = (x, y) metres of the tracked object in the
avatar ground frame. The object is static in the world, so between two decision steps
only the avatar moves: the avatar turns by ``turn_rad`` (left positive) at the start of
the step and then walks ``forward_m`` along the new heading (avatar/walker.py). The
prediction uses that commanded motion (efference copy):

    p' = R(-turn) p - (forward, 0)                       (linear: F = R(-turn), B u)

with process noise from the error of the efference copy: a heading error of s.d.
``turn_sd_deg`` moves the object perpendicular to its bearing by |p| * dtheta, a stride
error of s.d. ``forward_sd_frac * forward_m`` moves it along x, plus an isotropic
``drift_sd_m_per_m`` per metre walked and ``drift_sd_m_per_step``. Measurements are
(distance_m, angle_rad) with covariance C; they enter as the Cartesian point
z = d (cos a, sin a) with covariance J C J^T, J = d z / d (d, a).

WalkwayTracker: state = (offset_m, heading_rad) (offset positive = avatar left of the
centre line, heading = avatar heading minus the walkway tangent, positive = turned left).
The prediction (extended-Kalman linearisation of a straight walkway):

    heading' = heading + turn,    offset' = offset + forward * sin(heading')

F = [[1, forward cos(heading')], [0, 1]]; the heading error enters both rows, the stride
error the offset row, and bends of the walkway add ``bend_sd_deg_per_m`` of heading
noise per metre walked. Heading residuals are wrapped to [-pi, pi).

Re-acquisition (which object a litter/obstacle tracker follows). The module state is the
NEAREST object, whose identity changes when the tracked one is picked up, passed, or a
closer one appears. The tracker follows one object and re-initialises from a
measurement (mean = measured point, covariance = the measurement's) instead of fusing
it when
  * the tracker is ``lost`` (never initialised, ``mark_lost()`` was called, the tracked
    object was predicted to be picked up: within ``pickup_radius_m`` of the root when
    ``pickup`` is on (litter), or passed behind: x crossed -``behind_m`` this step; an
    object measured when already behind is kept, so that a privileged "nearest object"
    behind the avatar does not re-trigger), or
  * the measurement fails the Mahalanobis gate: (z - x)^T (P + R)^-1 (z - x) >
    ``gate_chi2`` (99 % of chi^2 with 2 dof by default), i.e. it is another object.
A lost tracker's belief is a broad prior (``prior_xy_m``, ``prior_sd_m``: "some object
a few metres ahead"), so its uncertainty — and its claim on gaze — is large until a
fixation re-acquires an object. The walkway tracker uses the same gate (a direction
branch flip or a bend re-initialises it). ``reacquisitions`` counts gate re-inits.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from modules.perception.measurement import Measurement


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrackerConfig:
    """Process noise, gate and priors of the object and walkway trackers."""
    turn_sd_deg: float = 1.0
    """S.d. of the actual heading change around the commanded one, per step, degrees
    (the avatar's own heading noise is N(0, 1 deg^2))."""
    forward_sd_frac: float = 0.02
    """S.d. of the distance walked per step as a fraction of the commanded forward_m."""
    drift_sd_m_per_m: float = 0.02
    """Extra isotropic position noise of a tracked object per metre walked, metres."""
    drift_sd_m_per_step: float = 0.01
    """Extra isotropic position noise of a tracked object per step, metres."""
    bend_sd_deg_per_m: float = 0.5
    """Walkway heading noise per metre walked (unmodelled bends), degrees."""
    offset_sd_m_per_m: float = 0.01
    """Walkway offset noise per metre walked, metres."""
    gate_chi2: float = 9.21
    """Mahalanobis gate (squared) above which a measurement re-initialises the tracker."""
    prior_xy_m: tuple[float, float] = (4.0, 0.0)
    """Belief mean of a lost object tracker, avatar ground frame, metres."""
    prior_sd_m: float = 3.0
    """Belief s.d. (each axis) of a lost object tracker, metres."""
    pickup_radius_m: float = 0.45
    """With pickup on, an object predicted this close to the root is taken as collected."""
    behind_m: float = 1.0
    """An object predicted more than this far behind the avatar (x < -behind_m) is passed."""
    walkway_prior_sd: tuple[float, float] = (1.0, 0.5)
    """Belief s.d. of a lost walkway tracker: (offset_m, heading_rad); mean (0, 0)."""

    def __post_init__(self):
        for f in ("turn_sd_deg", "forward_sd_frac", "drift_sd_m_per_m", "drift_sd_m_per_step",
                  "bend_sd_deg_per_m", "offset_sd_m_per_m", "pickup_radius_m", "behind_m"):
            v = getattr(self, f)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{f}={v!r}: must be a finite number >= 0")
        for f in ("gate_chi2", "prior_sd_m"):
            v = getattr(self, f)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{f}={v!r}: must be a finite number > 0")
        if len(self.prior_xy_m) != 2 or not np.all(np.isfinite(self.prior_xy_m)):
            raise ValueError(f"prior_xy_m={self.prior_xy_m!r}: must be two finite numbers")
        if len(self.walkway_prior_sd) != 2 or not all(v > 0 for v in self.walkway_prior_sd):
            raise ValueError(f"walkway_prior_sd={self.walkway_prior_sd!r}: must be two numbers > 0")


def wrap(a):
    """Wrap radians to [-pi, pi)."""
    return (np.asarray(a, float) + np.pi) % (2.0 * np.pi) - np.pi


def _rot(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def polar_to_xy(value: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance, angle) (2,) with covariance (2, 2) -> ground point (2,) and its covariance."""
    d, a = float(value[0]), float(value[1])
    c, s = np.cos(a), np.sin(a)
    jac = np.array([[c, -d * s], [s, d * c]])
    return np.array([d * c, d * s]), jac @ np.asarray(cov, float) @ jac.T


class _Tracker:
    """Shared filterpy plumbing: a 2-D state, identity measurement model, gating."""

    def __init__(self, config: TrackerConfig):
        self.config = config
        from filterpy.kalman import KalmanFilter  # noqa: PLC0415 (scipy: ~1 s, only when tracking)

        self.kf = KalmanFilter(dim_x=2, dim_z=2)
        self.kf.H = np.eye(2)
        self.lost = True
        self.reacquisitions = 0
        """Re-initialisations from a measurement that failed the gate (another object)."""
        self.last_mahalanobis2 = np.nan
        """Squared Mahalanobis distance of the last measurement (nan before any)."""

    @property
    def mean(self) -> np.ndarray:
        """(2,) belief mean in the tracker's state coordinates."""
        return self.kf.x[:, 0].copy()

    @property
    def cov(self) -> np.ndarray:
        """(2, 2) belief covariance."""
        return self.kf.P.copy()

    _value_name = "value"

    def reset(self, value: np.ndarray | None, cov: np.ndarray | None) -> None:
        """Start from ``value`` (2,) in state coordinates with ``cov`` (2, 2) (1e-4 I if
        None), or lost (the prior) if ``value`` is None."""
        self.reacquisitions = 0
        if value is None:
            self.mark_lost()
            return
        value = np.asarray(value, float)
        if value.shape != (2,) or not np.all(np.isfinite(value)):
            raise ValueError(f"{self._value_name}={value!r}: must be a finite array of shape (2,)")
        self._set(self._state_of(value), np.eye(2) * 1e-4 if cov is None else cov)
        self.lost = False

    def _state_of(self, value: np.ndarray) -> np.ndarray:
        return value

    def mark_lost(self) -> None:
        raise NotImplementedError

    def _set(self, x, cov) -> None:
        self.kf.x = np.asarray(x, float).reshape(2, 1).copy()
        self.kf.P = 0.5 * (np.asarray(cov, float) + np.asarray(cov, float).T)

    def _fuse(self, z: np.ndarray, r: np.ndarray) -> bool:
        """Gate and fuse the point z (2,) with covariance r; True if it re-initialised."""
        y = self._residual(z)
        s = self.kf.P + r
        self.last_mahalanobis2 = float(y @ np.linalg.solve(s, y))
        if self.lost or self.last_mahalanobis2 > self.config.gate_chi2:
            self.reacquisitions += int(not self.lost)
            self._set(z, r + 1e-9 * np.eye(2))
            self.lost = False
            return True
        self.kf.update((self.mean + y).reshape(2, 1), R=r)
        self._post_update()
        return False

    def _residual(self, z: np.ndarray) -> np.ndarray:
        return z - self.mean

    def _gaussian(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, 2) samples of N(mean, cov) (Cholesky with a tiny jitter)."""
        chol = np.linalg.cholesky(self.kf.P + 1e-12 * np.eye(2))
        return self.mean + rng.standard_normal((int(n), 2)) @ chol.T

    def _post_update(self) -> None:
        pass

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, 2) samples of the belief in state coordinates (see estimate)."""
        raise NotImplementedError

    def estimate(self) -> np.ndarray:
        """(2,) belief mean in state coordinates (what the module discretises)."""
        raise NotImplementedError


class ObjectTracker(_Tracker):
    """Position (x, y) of one litter / obstacle object in the avatar ground frame."""

    def __init__(self, config: TrackerConfig = TrackerConfig(), *, pickup: bool = False):
        """pickup: the object disappears when reached (litter); see the module docstring."""
        super().__init__(config)
        self.pickup = pickup
        self.reset(None, None)

    _value_name = "xy"   # reset(xy, cov): the object's (x, y) in the avatar ground frame, m

    def mark_lost(self) -> None:
        """Forget the tracked object: belief = the broad prior; the next measurement re-inits."""
        self._set(self.config.prior_xy_m, np.eye(2) * self.config.prior_sd_m**2)
        self.lost = True

    def predict(self, turn_rad: float, forward_m: float) -> None:
        """Propagate with the avatar's commanded turn (rad, left +) and walk (m) this step."""
        c = self.config
        f = np.abs(float(forward_m))
        rot = _rot(-float(turn_rad))
        if self.lost:  # the prior is "somewhere ahead": it does not move with the avatar
            self.mark_lost()
            return
        p = rot @ self.mean
        perp = np.array([-p[1], p[0]])  # d p / d(-turn) direction, length |p|
        q = (np.deg2rad(c.turn_sd_deg) ** 2 * np.outer(perp, perp)
             + np.diag([(c.forward_sd_frac * f) ** 2, 0.0])
             + np.eye(2) * (c.drift_sd_m_per_m**2 * f + c.drift_sd_m_per_step**2))
        x0 = self.kf.x[0, 0]
        self.kf.predict(u=np.array([[float(forward_m)]]), B=np.array([[-1.0], [0.0]]),
                        F=rot, Q=q)
        x, y = self.mean
        # only a crossing counts: an object measured already behind stays tracked
        if (self.pickup and np.hypot(x, y) < c.pickup_radius_m) or (x0 >= -c.behind_m > x):
            self.mark_lost()

    def update(self, m: Measurement) -> bool:
        """Fuse a (distance_m, angle_rad) measurement; False if it was not seen (skipped).

        Re-initialises instead of fusing when lost or outside the gate (module docstring).
        """
        if not m.seen or not np.all(np.isfinite(m.value)) or not np.all(np.isfinite(m.covariance)):
            return False
        z, r = polar_to_xy(m.value, m.covariance)
        self._fuse(z, r + 1e-12 * np.eye(2))
        return True

    def polar(self) -> tuple[float, float]:
        """(distance_m, angle_rad) of the belief mean."""
        x, y = self.mean
        return float(np.hypot(x, y)), float(np.arctan2(y, x))

    def estimate(self) -> np.ndarray:
        return np.array(self.polar())

    def sample_polar(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, 2) (distance_m, angle_rad) of n samples of the Gaussian position belief."""
        xy = self._gaussian(rng, n)
        return np.column_stack([np.hypot(xy[:, 0], xy[:, 1]), np.arctan2(xy[:, 1], xy[:, 0])])

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return self.sample_polar(rng, n)


class WalkwayTracker(_Tracker):
    """(offset_m, heading_rad) of the avatar relative to the walkway."""

    def __init__(self, config: TrackerConfig = TrackerConfig()):
        super().__init__(config)
        self.reset(None, None)

    _value_name = "value"   # reset(value, cov): (offset_m, heading_rad)

    def _state_of(self, value: np.ndarray) -> np.ndarray:
        return np.array([value[0], wrap(value[1])])

    def mark_lost(self) -> None:
        """Belief = the broad prior (0, 0) with s.d. walkway_prior_sd; next measurement re-inits."""
        self._set([0.0, 0.0], np.diag(np.square(self.config.walkway_prior_sd)))
        self.lost = True

    def predict(self, turn_rad: float, forward_m: float) -> None:
        """heading += turn; offset += forward * sin(heading) (EKF; module docstring)."""
        c = self.config
        f = float(forward_m)
        o, h = self.mean
        h2 = h + float(turn_rad)
        jac = np.array([[1.0, f * np.cos(h2)], [0.0, 1.0]])
        g_turn = np.array([f * np.cos(h2), 1.0])
        q = (np.deg2rad(c.turn_sd_deg) ** 2 * np.outer(g_turn, g_turn)
             + np.diag([(np.sin(h2) * c.forward_sd_frac * f) ** 2 + c.offset_sd_m_per_m**2 * abs(f),
                        np.deg2rad(c.bend_sd_deg_per_m) ** 2 * abs(f)]))
        self.kf.predict(F=jac, Q=q)
        self.kf.x = np.array([[o + f * np.sin(h2)], [float(wrap(h2))]])

    def update(self, m: Measurement) -> bool:
        """Fuse an (offset_m, heading_rad) measurement; False if not seen (skipped)."""
        if not m.seen or not np.all(np.isfinite(m.value)) or not np.all(np.isfinite(m.covariance)):
            return False
        self._fuse(np.asarray(m.value, float), np.asarray(m.covariance, float) + 1e-12 * np.eye(2))
        return True

    def _residual(self, z: np.ndarray) -> np.ndarray:
        y = z - self.mean
        y[1] = wrap(y[1])
        return y

    def _post_update(self) -> None:
        self.kf.x[1, 0] = wrap(self.kf.x[1, 0])

    def estimate(self) -> np.ndarray:
        return self.mean

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, 2) (offset_m, heading_rad) samples, heading wrapped."""
        s = self._gaussian(rng, n)
        s[:, 1] = wrap(s[:, 1])
        return s
