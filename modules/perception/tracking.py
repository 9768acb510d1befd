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
NEAREST object within the field (|bearing| <= ``field_deg``, the paper's +-50 deg), whose
identity changes when the tracked one is picked up, leaves the field, or a closer one
appears. The tracker follows one object and re-initialises from a measurement (mean =
measured point, covariance = the measurement's) instead of fusing it when
  * the tracker is ``lost`` (never initialised — every episode starts lost —,
    ``mark_lost()`` was called, the tracked object was predicted to be picked up: within
    ``pickup_radius_m`` of the root when ``pickup`` is on (litter), to leave the field:
    its bearing crossed +-``field_deg``, or to be passed: x crossed -``behind_m``), or
  * the measurement fails the Mahalanobis gate: (z - x)^T (P + R)^-1 (z - x) >
    ``gate_chi2`` (99 % of chi^2 with 2 dof by default), i.e. it is another object.
A lost tracker's mean is ``prior_xy_m`` (what the module acts on: "no object known",
the far distance bin) and its belief for Eq. 11 is spread over the field within
``search_range_m``, so its uncertainty — and its claim on gaze — is large until a
fixation finds an object. The walkway tracker uses the same gate (a direction branch
flip or a bend re-initialises it). ``reacquisitions`` counts gate re-inits.

Identity uncertainty (``ObjectTracker.p_other``). A foveal fixation inspects only part of
the field, so the tracker cannot know that no closer object has come into range. Model:
unseen objects of the class are a Poisson process of density ``object_density_per_m2``;
``unknown_area_m2`` is the area of the "closer region" (distance < the tracked one's,
|bearing| <= field) not verified empty. Each step it grows by the area that enters it
(forward * 2 d sin(field) through its far arc, plus |turn| d^2 / 2 swept by its edge),
capped at the region's area field * d^2; each fixation clears the share ``coverage`` of
it that the foveal window inspected (modules/perception/fovea.py). Then

    p_other = 1 - exp(-object_density_per_m2 * unknown_area_m2)      (1 when lost)

is the chance that another object is now the nearest (for a lost tracker: that an
object is in the field at all — after a search found none, "no object" is known and the
area grows again only as new ground comes into range). ``sample`` mixes it in: a share
p_other of the belief samples lies in the closer region (uniform in distance and bearing) (Eq. 11 sees it), and
a fixation either looks at the tracked object or, with probability p_other, searches: the periphery sends the eye to the nearest object of the class it sees
(modules/perception/core.py), and the object found there re-acquires or confirms the
track (``observe``; a search inspects the whole field, so it clears unknown_area_m2).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from modules.errors import UserError
from modules.perception.measurement import Measurement


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrackerConfig:
    """Process noise, gate and priors of the object and walkway trackers."""
    turn_sd_deg: float = 1.0
    """S.d. of the actual heading change around the commanded one, per step, degrees
    (the avatar's own heading noise is N(0, 1 deg^2))."""
    forward_sd_frac: float = 0.02
    """S.d. of the distance walked per step as a fraction of the commanded forward_m."""
    lateral_sd_m: float = 0.0
    """S.d. of the unknown sideways component of a step, metres (efference-copy error)."""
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
    prior_xy_m: tuple[float, float] = (25.0, 0.0)
    """Belief mean of a lost object tracker, avatar ground frame, metres: the state the
    module acts on while it knows no object — the last distance bin (>= 20 m), what the
    truth gives when no object is in the field."""
    prior_sd_m: float = 3.0
    """Belief s.d. (each axis) of a lost object tracker, metres."""
    pickup_radius_m: float = 0.45
    """With pickup on, an object predicted this close to the root is taken as collected."""
    behind_m: float = 1.0
    """An object predicted more than this far behind the avatar (x < -behind_m) is passed."""
    field_deg: float = 50.0
    """The module's object is the nearest one at most this many degrees off the heading
    (the paper's state: "angles ... smaller than 50 deg"); a tracked object predicted to
    cross it is lost."""
    object_density_per_m2: float = 0.06
    """Density of unseen objects of one class for the identity hazard, per m^2 (the default
    scene: ~37 objects per class over ~140 m x 4 m)."""
    search_range_m: float = 10.0
    """A lost tracker looks for its object within this distance (uniform over the field)."""
    walkway_prior_sd: tuple[float, float] = (1.0, 0.5)
    """Belief s.d. of a lost walkway tracker: (offset_m, heading_rad); mean (0, 0)."""

    def __post_init__(self):
        for f in ("turn_sd_deg", "forward_sd_frac", "lateral_sd_m", "drift_sd_m_per_m",
                  "drift_sd_m_per_step", "bend_sd_deg_per_m", "offset_sd_m_per_m",
                  "pickup_radius_m", "behind_m", "object_density_per_m2"):
            v = getattr(self, f)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{f}={v!r}: must be a finite number >= 0")
        if not 0 < self.field_deg <= 180:
            raise ValueError(f"field_deg={self.field_deg!r}: must be in (0, 180]")
        for f in ("gate_chi2", "prior_sd_m", "search_range_m"):
            v = getattr(self, f)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{f}={v!r}: must be a finite number > 0")
        if len(self.prior_xy_m) != 2 or not np.all(np.isfinite(self.prior_xy_m)):
            raise ValueError(f"prior_xy_m={self.prior_xy_m!r}: must be two finite numbers")
        if len(self.walkway_prior_sd) != 2 or not all(v > 0 for v in self.walkway_prior_sd):
            raise ValueError(f"walkway_prior_sd={self.walkway_prior_sd!r}: must be two numbers > 0")


def check_horizon(horizon) -> None:
    """Raise ``UserError`` (a ``ValueError``: one line for the CLI) unless ``horizon``
    (the gaze horizon, steps) is an integer >= 1."""
    if isinstance(horizon, bool) or int(horizon) != horizon or horizon < 1:
        raise UserError(f"gaze_horizon={horizon!r}: must be an integer >= 1")


def grown_cov(p, last_q, horizon: int = 1):
    """The covariance after ``horizon`` - 1 more unattended steps like the last one:
    p + (horizon - 1) last_q (the gaze horizon's extension of Eq. 11; module docstring of
    ``modules.perception.gaze``). Any shapes that broadcast: one tracker's (2, 2) or the
    batch's (B, 3, 2, 2); horizon 1 returns ``p`` itself."""
    check_horizon(horizon)
    return p if horizon == 1 else p + (horizon - 1) * last_q


def wrap(a):
    """Wrap radians to [-pi, pi)."""
    return (np.asarray(a, float) + np.pi) % (2.0 * np.pi) - np.pi


def _rot(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def region_area(field_rad: float, d: float) -> float:
    """Area (m^2) of the field sector (|bearing| <= field_rad) closer than d metres."""
    return field_rad * d * d


def identity_p_other(density_per_m2: float, unknown_area_m2: float) -> float:
    """p_other = 1 - exp(-density * unknown area): the chance that an unseen object lies in
    the unverified part of the closer region (module docstring, identity)."""
    return float(1.0 - np.exp(-density_per_m2 * unknown_area_m2))


def grown_unknown(area_m2: float, d: float, forward_m: float, turn_rad: float,
                  field_rad: float) -> float:
    """Unverified area after a step: + the area entering the closer region of radius d
    (forward * 2 d sin(field) through its far arc, |turn| d^2 / 2 swept by its edge),
    capped at the region's area field * d^2."""
    grown = area_m2 + forward_m * 2.0 * d * np.sin(min(field_rad, np.pi / 2)) \
        + abs(turn_rad) * d * d / 2.0
    return float(min(grown, region_area(field_rad, d)))


def observed_unknown(area_m2: float, d: float, *, acquired: bool, searched: bool,
                     coverage: float, field_rad: float) -> float:
    """Unverified area after a fixation that saw an object at distance d: a search
    inspected the whole field (0); a foveal look cleared the share ``coverage``; a newly
    acquired object starts from its whole closer region."""
    keep = 0.0 if searched else 1.0 - float(np.clip(coverage, 0.0, 1.0))
    if acquired:
        return region_area(field_rad, d) * keep
    return min(area_m2 * keep, region_area(field_rad, d))


def closer_region(rng: np.random.Generator, n: int, radius_m: float,
                  field_rad: float) -> np.ndarray:
    """(n, 2) (distance_m, angle_rad) uniform in distance (< radius_m) and bearing (within
    +-field_rad): where another, closer object may be (draws: random(n), uniform(n))."""
    out = np.empty((int(n), 2))
    out[:, 0] = radius_m * rng.random(int(n))
    out[:, 1] = rng.uniform(-field_rad, field_rad, int(n))
    return out


def polar_to_xy(value: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance, angle) (2,) with covariance (2, 2) -> ground point (2,) and its covariance."""
    d, a = float(value[0]), float(value[1])
    c, s = np.cos(a), np.sin(a)
    jac = np.array([[c, -d * s], [s, d * c]])
    return np.array([d * c, d * s]), jac @ np.asarray(cov, float) @ jac.T


@dataclasses.dataclass(frozen=True)
class BeliefDraw:
    """The random numbers of n belief samples (``_Tracker.draw``)."""
    normals: np.ndarray
    """(n, 2) standard normals of the Gaussian belief."""
    other: np.ndarray | None = None
    """(n,) bool: the samples that are another, closer object (None: none are)."""
    closer: np.ndarray | None = None
    """(other.sum(), 2) (distance_m, angle_rad) of those samples."""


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
        self.last_q = np.zeros((2, 2))
        """Process noise the last ``predict`` added (zeros after a reset or a loss): what
        one more unattended step adds to the covariance (``sample``'s horizon)."""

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
        self.last_q = np.zeros((2, 2))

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

    def horizon_cov(self, horizon: int = 1) -> np.ndarray:
        """(2, 2) the covariance after ``horizon`` - 1 more unattended steps like the last:
        P + (horizon - 1) last_q (the mean is not moved; horizon 1: P)."""
        return grown_cov(self.kf.P, self.last_q, horizon)

    def _gaussian(self, normals: np.ndarray, cov: np.ndarray) -> np.ndarray:
        """(n, 2) points of N(mean, cov) from standard ``normals`` (n, 2) (Cholesky with a
        tiny jitter)."""
        chol = np.linalg.cholesky(cov + 1e-12 * np.eye(2))
        return self.mean + normals @ chol.T

    def _post_update(self) -> None:
        pass

    def draw(self, rng: np.random.Generator, n: int) -> BeliefDraw:
        """The random numbers of n belief samples (``samples_from`` turns them into samples
        of any covariance, so beliefs grown by different steps share them): standard
        normals (n, 2), then (object trackers) the identity draws."""
        return BeliefDraw(rng.standard_normal((int(n), 2)))

    def samples_from(self, draw: BeliefDraw, cov: np.ndarray, *,
                     identity: bool = True) -> np.ndarray:
        """(n, 2) belief samples in state coordinates (see estimate) of the Gaussian
        N(mean, cov) from ``draw``; ``identity`` False: ignore the identity draws (a belief
        whose object is known, as right after a look)."""
        raise NotImplementedError

    def sample(self, rng: np.random.Generator, n: int, horizon: int = 1) -> np.ndarray:
        """(n, 2) samples of the belief in state coordinates (see estimate), its covariance
        grown to ``horizon`` (``horizon_cov``)."""
        return self.samples_from(self.draw(rng, n), self.horizon_cov(horizon))

    def estimate(self) -> np.ndarray:
        """(2,) belief mean in state coordinates (what the module discretises)."""
        raise NotImplementedError


class ObjectTracker(_Tracker):
    """Position (x, y) of one litter / obstacle object in the avatar ground frame, and the
    chance ``p_other`` that another object has become the nearest (module docstring)."""

    def __init__(self, config: TrackerConfig = TrackerConfig(), *, pickup: bool = False):
        """pickup: the object disappears when reached (litter); see the module docstring."""
        super().__init__(config)
        self.pickup = pickup
        self.unknown_area_m2 = 0.0
        """Area of the closer region not verified empty, m^2 (identity hazard)."""
        self.reset(None, None)

    _value_name = "xy"   # reset(xy, cov): the object's (x, y) in the avatar ground frame, m

    def reset(self, value, cov) -> None:
        """Start from the point ``value`` (identity certain: p_other = 0), or lost if None."""
        super().reset(value, cov)
        if value is not None:
            self.unknown_area_m2 = 0.0

    def mark_lost(self) -> None:
        """Forget the tracked object: belief = the broad prior, the whole field within
        search_range_m unverified; the next measurement re-inits."""
        self._set(self.config.prior_xy_m, np.eye(2) * self.config.prior_sd_m**2)
        self.lost = True
        self.unknown_area_m2 = self._region_area(self.config.search_range_m)

    @property
    def field_rad(self) -> float:
        return float(np.deg2rad(self.config.field_deg))

    def _region_area(self, d: float) -> float:
        """Area (m^2) of the field sector closer than d."""
        return region_area(self.field_rad, d)

    @property
    def p_other(self) -> float:
        """Probability that the module's object is not the tracked one (lost: that there
        is an object in the field within search_range_m at all)."""
        return identity_p_other(self.config.object_density_per_m2, self.unknown_area_m2)

    def _grow_unknown(self, d: float, forward_m: float, turn_rad: float) -> None:
        """Area entering the closer region of radius d this step, capped at its area."""
        self.unknown_area_m2 = grown_unknown(self.unknown_area_m2, d, forward_m, turn_rad,
                                             self.field_rad)

    def predict(self, turn_rad: float, forward_m: float, lateral_m: float = 0.0) -> None:
        """Propagate with the avatar's commanded turn (rad, left +), walk (m) and sideways
        step (m, left +) this step; the identity hazard grows (module docstring)."""
        c = self.config
        f = np.abs(float(forward_m))
        rot = _rot(-float(turn_rad))
        if self.lost:  # the prior does not move with the avatar; new objects may enter
            self._set(self.config.prior_xy_m, np.eye(2) * self.config.prior_sd_m**2)
            self._grow_unknown(c.search_range_m, f, float(turn_rad))
            return
        p = rot @ self.mean
        perp = np.array([-p[1], p[0]])  # d p / d(-turn) direction, length |p|
        q = (np.deg2rad(c.turn_sd_deg) ** 2 * np.outer(perp, perp)
             + np.diag([(c.forward_sd_frac * f) ** 2, c.lateral_sd_m**2])
             + np.eye(2) * (c.drift_sd_m_per_m**2 * f + c.drift_sd_m_per_step**2))
        x0, a0 = self.kf.x[0, 0], float(np.arctan2(p[1], p[0]))
        self.kf.predict(u=np.array([[float(forward_m)], [float(lateral_m)]]),
                        B=-np.eye(2), F=rot, Q=q)
        self.last_q = q
        x, y = self.mean
        d, a = float(np.hypot(x, y)), float(np.arctan2(y, x))
        field = self.field_rad
        # only a crossing counts: an object measured already behind / outside stays tracked
        if ((self.pickup and d < c.pickup_radius_m) or (x0 >= -c.behind_m > x)
                or (abs(a0) <= field < abs(a))):
            self.mark_lost()
            return
        self._grow_unknown(d, f, float(turn_rad))

    def update(self, m: Measurement) -> bool:
        """Fuse a (distance_m, angle_rad) measurement; False if it was not seen (skipped).

        Re-initialises instead of fusing when lost or outside the gate (module docstring).
        """
        if not m.seen or not np.all(np.isfinite(m.value)) or not np.all(np.isfinite(m.covariance)):
            return False
        z, r = polar_to_xy(m.value, m.covariance)
        self._fuse(z, r + 1e-12 * np.eye(2))
        return True

    def observe(self, m: Measurement, *, coverage: float, searched: bool) -> str:
        """Outcome of a foveal fixation; returns "fused", "acquired", "missed" or "empty".

        m: the nearest object of the class inside the window (or not seen); coverage: the
        share of the closer region the window inspected (fovea.field_coverage); searched:
        the eye was sent by the periphery to the nearest object of the class it saw in
        the field (modules/perception/core.py), so the field has been inspected. A
        tracked object not found where it was looked for is lost ("missed"); a search
        that finds nothing leaves the tracker lost ("empty").
        """
        if not (m.seen and np.all(np.isfinite(m.value))):
            self.mark_lost()
            if searched:  # the periphery saw none in the field: "no object" is known
                self.unknown_area_m2 = 0.0
                return "empty"
            return "missed"
        was_lost, before = self.lost, self.reacquisitions
        self.update(m)
        acquired = was_lost or self.reacquisitions > before
        self.unknown_area_m2 = observed_unknown(self.unknown_area_m2, self.polar()[0],
                                                acquired=acquired, searched=searched,
                                                coverage=coverage, field_rad=self.field_rad)
        return "acquired" if acquired else "fused"

    def _closer_region(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, 2) (distance_m, angle_rad) of the closer region: the field sector closer than
        the tracked object (within search_range_m when lost), uniform in distance and
        bearing (the nearest of a Poisson process lies nearer than a uniform-area draw)."""
        radius = self.config.search_range_m if self.lost else self.polar()[0]
        return closer_region(rng, n, radius, self.field_rad)

    def search_point(self, rng: np.random.Generator) -> np.ndarray:
        """(2,) ground (x, y) of a point drawn from the closer region."""
        d, a = self._closer_region(rng, 1)[0]
        return np.array([d * np.cos(a), d * np.sin(a)])

    def polar(self) -> tuple[float, float]:
        """(distance_m, angle_rad) of the belief mean."""
        x, y = self.mean
        return float(np.hypot(x, y)), float(np.arctan2(y, x))

    def estimate(self) -> np.ndarray:
        return np.array(self.polar())

    def sample_polar(self, rng: np.random.Generator, n: int, horizon: int = 1) -> np.ndarray:
        """(n, 2) (distance_m, angle_rad) of n samples of the Gaussian position belief
        (covariance ``horizon_cov(horizon)``)."""
        return self.samples_from(BeliefDraw(rng.standard_normal((int(n), 2))),
                                 self.horizon_cov(horizon))

    def draw(self, rng: np.random.Generator, n: int) -> BeliefDraw:
        """Standard normals (n, 2), then which samples are another, closer object (a share
        p_other: random(n) < p_other) and where (``_closer_region``)."""
        normals = rng.standard_normal((int(n), 2))
        other = rng.random(int(n)) < self.p_other
        if not other.any():
            return BeliefDraw(normals)
        return BeliefDraw(normals, other, self._closer_region(rng, int(other.sum())))

    def samples_from(self, draw: BeliefDraw, cov: np.ndarray, *,
                     identity: bool = True) -> np.ndarray:
        """(n, 2) (distance_m, angle_rad): a share p_other of them from the closer region
        (all when lost), the rest from the Gaussian belief N(mean, cov) (module docstring;
        ``sample``: cov grown to the horizon, the identity hazard not extrapolated)."""
        xy = self._gaussian(draw.normals, cov)
        out = np.column_stack([np.hypot(xy[:, 0], xy[:, 1]), np.arctan2(xy[:, 1], xy[:, 0])])
        if identity and draw.other is not None:
            out[draw.other] = draw.closer
        return out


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

    def predict(self, turn_rad: float, forward_m: float, lateral_m: float = 0.0) -> None:
        """heading += turn; offset += forward sin(heading) + lateral cos(heading) (EKF;
        module docstring); lateral_m = the sideways step component, left +."""
        c = self.config
        f, lat = float(forward_m), float(lateral_m)
        o, h = self.mean
        h2 = h + float(turn_rad)
        jac = np.array([[1.0, f * np.cos(h2) - lat * np.sin(h2)], [0.0, 1.0]])
        g_turn = np.array([f * np.cos(h2), 1.0])
        q = (np.deg2rad(c.turn_sd_deg) ** 2 * np.outer(g_turn, g_turn)
             + np.diag([(np.sin(h2) * c.forward_sd_frac * f) ** 2 + c.offset_sd_m_per_m**2 * abs(f)
                        + (np.cos(h2) * c.lateral_sd_m) ** 2,
                        np.deg2rad(c.bend_sd_deg_per_m) ** 2 * abs(f)]))
        self.kf.predict(F=jac, Q=q)
        self.kf.x = np.array([[o + f * np.sin(h2) + lat * np.cos(h2)], [float(wrap(h2))]])
        self.last_q = q

    def observe(self, m: Measurement, *, coverage: float = 1.0, searched: bool = False) -> str:
        """Outcome of a fixation (same contract as ObjectTracker.observe; the walkway is
        always where the eye looks): "acquired", "fused" or "empty" (not seen, kept)."""
        del coverage, searched
        was_lost, before = self.lost, self.reacquisitions
        if not self.update(m):
            return "empty"
        return "acquired" if was_lost or self.reacquisitions > before else "fused"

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

    def samples_from(self, draw: BeliefDraw, cov: np.ndarray, *,
                     identity: bool = True) -> np.ndarray:
        """(n, 2) (offset_m, heading_rad) samples of N(mean, cov), heading wrapped (no
        identity draws: the walkway is always where the eye looks)."""
        s = self._gaussian(draw.normals, cov)
        s[:, 1] = wrap(s[:, 1])
        return s
