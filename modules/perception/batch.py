"""Perception of B runs at once (privileged, truth, and rendered with B = 1), pure numpy.

``PerceptionBatch`` is ``modules.perception.core.Perception`` (privileged and rendered
modes, every gaze scheduler) and ``modules.perception.truth.GroundTruthPerception``
vectorised over runs (rendered mode measures each run's frame with its visual routine):
the trackers' filterpy arithmetic (predict, gate, Joseph-form update), the Eq. 11 gaze
losses and the discretisation, with arrays (B, 3, ...) indexed [run, module] in MODULES
order. Every run keeps its own Generator and draws from it exactly the numbers, in the
order, that the scalar classes draw, so run b of a batch is bit-identical to the scalar
perception of that run (tests/modules/test_perception_batch.py) — and to itself in any
other batch. What that takes:

* 2×2 products, solves, inverses and Choleskys go through ``np.matmul`` / ``np.linalg``
  on stacks (numpy calls BLAS/LAPACK per matrix, as the scalar code does: BLAS fuses
  multiply-adds, so a hand-written 2×2 product would differ in the last bit), 1-D dot
  products through ``np.vecdot``;
* the two per-step squares the scalar code takes of a Python / numpy scalar (``x ** 2`` is
  the C library's pow there, not x·x) are taken the same way;
* the draws of one step are merged into one call per run (numpy's Generator fills arrays
  sequentially): measurement noise, the efference-copy noise of ``predict_motion`` and the
  next step's gaze samples.

Inactive modules occupy their slot with a lost tracker that nothing reads.
"""
from __future__ import annotations

import numpy as np

from modules.constants import MODULES
from modules.discretize import module_states
from modules.frames import ground_to_world, wrap_angle
from modules.perception.core import (OBJECT_CENTRE_Z_M, PerceptionConfig, PerceptionStep,
                                     nearest_in_field, peripheral_target)
from modules.perception.fovea import field_coverage, foveal_nearest
from modules.perception.gaze import (HORIZON_GAZE_NAMES, SAMPLING_GAZE_NAMES,
                                     TRUTH_GAZE_NAMES, _TIE_TOL)
from modules.perception.tracking import (closer_region, grown_cov, grown_unknown,
                                         identity_p_other, observed_unknown, region_area,
                                         wrap)
from modules.perception.measurement import Measurement

_W = MODULES.index("walkway")
_OBJ = slice(0, 2)
assert MODULES[_OBJ] == ("litter", "obstacle") and _W == 2  # slots: objects, then walkway
_EYE = np.eye(2)


def _states(samples: np.ndarray) -> np.ndarray:
    """(..., 3, n, 2) per-module values (distance, angle) / (offset, heading) → states (..., 3,
    n): ``modules.discretize.module_states`` (default bins, the modules' ``STATE_FN``) over
    the sample axis."""
    return np.swapaxes(module_states(np.swapaxes(samples, -3, -2)), -1, -2)


def _eq11(per_sample: np.ndarray, q_e: np.ndarray) -> np.ndarray:
    """(B, 3) Eq. 11 losses (``gaze.eq11_losses``) from the Q of the belief samples
    (B, 3, n, 5) and the modules' Q^E (B, 3, 5) (zeros where inactive)."""
    total = q_e.sum(axis=1)
    best = _max_last(per_sample + (total[:, None] - q_e)[:, :, None, :])
    return best.mean(axis=2) - total.max(axis=1)[:, None]


def _max_last(x: np.ndarray) -> np.ndarray:
    """``x.max(axis=-1)`` as a chain of elementwise maxima (exact; a reduction over a
    short last axis costs ~10x more)."""
    out = x[..., 0]
    for k in range(1, x.shape[-1]):
        out = np.maximum(out, x[..., k])
    return out


def _polar(xy: np.ndarray) -> np.ndarray:
    """(..., 2) ground points → (..., 2) (distance, angle), as ObjectTracker.polar."""
    return np.stack([np.hypot(xy[..., 0], xy[..., 1]), np.arctan2(xy[..., 1], xy[..., 0])], -1)


def _rot(theta: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def _sym(cov: np.ndarray) -> np.ndarray:
    return 0.5 * (cov + np.swapaxes(cov, -1, -2))


def _pow2(values: np.ndarray) -> np.ndarray:
    """x ** 2 of scalars (C pow), as the scalar trackers compute it per step."""
    return np.array([v ** 2 for v in values.ravel().tolist()]).reshape(values.shape)


class BatchStep:
    """What one perception step did in each run; ``record(b)`` = run b's PerceptionStep."""

    def __init__(self, owner: "PerceptionBatch", fixated: np.ndarray, extras: dict) -> None:
        self.fixated = fixated
        """(B,) module index fixated per run (MODULES order), -1 for none (truth mode)."""
        self._owner, self._extras = owner, extras

    @property
    def eq11_losses(self) -> np.ndarray | None:
        """(B, 3) Eq. 11's loss_b of each module this step (nan where inactive), or None
        (not a sampling scheduler)."""
        return self._extras.get("eq11_losses")

    @property
    def realised_losses(self) -> np.ndarray | None:
        """(B, 3) the clairvoyant's realised loss*_b of the same belief samples (nan where
        inactive), or None (privileged mode with a sampling scheduler only). Where beliefs
        are calibrated, its mean over steps equals ``eq11_losses``' (expectation="samples")."""
        return self._extras.get("realised_losses")

    def record(self, b: int, pose_world=None) -> PerceptionStep:
        """Run b's ``PerceptionStep``; pose_world (xy (2,), heading) fills target_world_xyz."""
        return self._owner._record(self, b, pose_world)


class PerceptionBatch:
    """Privileged / truth perception of B runs (module docstring); same protocol as
    ``modules.perception.PerceptionModel`` with arrays: states (B, 3), -1 = inactive."""

    def __init__(self, config: PerceptionConfig, rngs, *, vision=None) -> None:
        """rngs: one Generator per run; vision: a ``modules.vision.VisualRoutines`` for
        rendered mode (made on first use if None)."""
        self.config, self.mode, self.rngs = config, config.mode, list(rngs)
        self.renders = config.mode == "rendered"
        self._vision = vision
        self.B = len(self.rngs)
        self.tc = config.tracker_config()
        self._n = config.n_samples if config.gaze in SAMPLING_GAZE_NAMES else 0
        self._horizon = config.gaze_horizon if config.gaze in HORIZON_GAZE_NAMES else 1
        self._gain = config.gaze in HORIZON_GAZE_NAMES and config.gaze_price == "gain"
        c, t = config, self.tc
        self._turn_sd = np.deg2rad(c.turn_sd_deg)
        self._k_turn = np.deg2rad(t.turn_sd_deg) ** 2
        self._lat2 = t.lateral_sd_m**2
        self._drift = t.drift_sd_m_per_m**2
        self._drift_step = t.drift_sd_m_per_step**2
        self._offset_drift = t.offset_sd_m_per_m**2
        self._bend = np.deg2rad(t.bend_sd_deg_per_m) ** 2
        self._walk_sd = c.noise * np.array([c.offset_sd_m, np.deg2rad(c.heading_sd_deg)])
        self._angle_sd = c.noise * np.deg2rad(c.angle_sd_deg)
        self._field = float(np.deg2rad(t.field_deg))       # ObjectTracker.field_rad
        self._fovea = np.deg2rad(c.fovea_deg)
        self._coverage = field_coverage(np.deg2rad(c.fovea_deg), np.deg2rad(t.field_deg))
        self._search_area = region_area(self._field, t.search_range_m)
        prior_p = np.stack([np.eye(2) * t.prior_sd_m**2] * 2 + [np.diag(np.square(t.walkway_prior_sd))])
        self._prior_x = np.array([t.prior_xy_m, t.prior_xy_m, [0.0, 0.0]], float)
        self._prior_p = _sym(prior_p)
        self._objects = None

    # --- episode start ---------------------------------------------------------------
    def reset(self, active, truth: np.ndarray) -> None:
        """New episodes: active (B, 3) bool; truth (B, 3, 2). Every tracker starts lost (the
        prior; no episode starts from the truth) with its whole field unverified (identity);
        truth mode: the states are the truth."""
        self.active = np.asarray(active, bool).reshape(self.B, len(MODULES))
        self._names = [np.flatnonzero(a) for a in self.active]
        self._truth = np.array(truth, float)
        if self.mode == "truth":
            return
        self.x = np.broadcast_to(self._prior_x, (self.B, 3, 2)).copy()
        self.P = np.broadcast_to(self._prior_p, (self.B, 3, 2, 2)).copy()
        self.lost = np.ones((self.B, 3), bool)
        self.area = np.full((self.B, 2), self._search_area)
        """(B, 2) ``ObjectTracker.unknown_area_m2`` of the object slots, m^2."""
        self.last_q = np.zeros((self.B, 3, 2, 2))
        """(B, 3, 2, 2) ``_Tracker.last_q``: the process noise of the last prediction."""
        self._turn = np.zeros(self.B, int)

    def p_other(self, b: int, i: int) -> float:
        """Run b's ``ObjectTracker.p_other`` of object module i (identity hazard)."""
        return identity_p_other(self.tc.object_density_per_m2, float(self.area[b, i]))

    def _radius(self, b: int, i: int) -> float:
        """Radius of object tracker (b, i)'s closer region (``ObjectTracker._closer_region``)."""
        if self.lost[b, i]:
            return self.tc.search_range_m
        return float(np.hypot(self.x[b, i, 0], self.x[b, i, 1]))

    def identity(self, b: int) -> dict[str, float]:
        """Run b's {object module: p_other} (``Perception.identity``)."""
        return {MODULES[i]: self.p_other(b, i) for i in self._names[b] if i != _W}

    # --- measurements and the Kalman update ----------------------------------------------
    def _measure(self, module: np.ndarray, value: np.ndarray, normals: np.ndarray):
        """Privileged measurements of ``module`` (B,) per run (``Perception._privileged``):
        their tracker-frame points and covariances (``_to_state``), and the raw
        (value (B, 2), covariance (B, 2, 2)) of ``Measurement``."""
        c = self.config
        walk = (module == _W)[:, None]
        sd_obj = np.stack([c.noise * (c.distance_sd_m + c.distance_sd_frac * value[:, 0]),
                           np.full(len(value), self._angle_sd)], -1)
        sd = np.where(walk, self._walk_sd, sd_obj)
        z = value + sd * normals
        z[:, 0] = np.where(walk[:, 0], z[:, 0], np.abs(z[:, 0]))
        z[:, 1] = wrap_angle(z[:, 1])
        var = np.maximum(sd, 1e-4) ** 2
        cov = np.zeros((len(value), 2, 2))
        cov[:, 0, 0], cov[:, 1, 1] = var[:, 0], var[:, 1]
        return (*self._to_state(module, z, cov), (z, cov))

    @staticmethod
    def _to_state(module: np.ndarray, z: np.ndarray, cov: np.ndarray):
        """Measurements (value (B, 2), covariance (B, 2, 2)) as the trackers fuse them:
        objects' (distance, angle) as the ground point and J C J^T (``polar_to_xy``), the
        walkway's as they are; both plus 1e-12 I (``ObjectTracker`` / ``WalkwayTracker.update``)."""
        walk = (module == _W)[:, None]
        d, a = z[:, 0], z[:, 1]
        co, si = np.cos(a), np.sin(a)
        jac = np.empty((len(z), 2, 2))
        jac[:, 0, 0], jac[:, 0, 1], jac[:, 1, 0], jac[:, 1, 1] = co, -d * si, si, d * co
        point = np.stack([d * co, d * si], -1)
        cov_xy = np.matmul(np.matmul(jac, cov), np.swapaxes(jac, -1, -2))
        return np.where(walk, z, point), np.where(walk[..., None], cov, cov_xy) + 1e-12 * _EYE

    def _fuse(self, rows: np.ndarray, module: np.ndarray, z: np.ndarray,
              r: np.ndarray) -> np.ndarray:
        """``_Tracker._fuse`` of tracker ``module[k]`` of run ``rows[k]`` with the point z[k]
        of covariance r[k] (re-initialise if lost or outside the gate, else update);
        returns (k,) bool: re-initialised."""
        if not rows.size:
            return np.zeros(0, bool)
        walk = module == _W
        x, P, lost = self.x[rows, module], self.P[rows, module], self.lost[rows, module]
        y = z - x
        y[:, 1] = np.where(walk, wrap(y[:, 1]), y[:, 1])
        s = P + r
        mahal = np.vecdot(y, np.linalg.solve(s, y[..., None])[..., 0])
        reinit = lost | (mahal > self.tc.gate_chi2)
        new_x, new_p = z.copy(), _sym(r + 1e-9 * _EYE)
        keep = ~reinit
        if keep.any():  # filterpy KalmanFilter.update with H = I (its products by I are exact)
            xk, pk, rk = x[keep], P[keep], r[keep]
            yk = (xk + y[keep]) - xk
            gain = np.matmul(pk, np.linalg.inv(pk + rk))
            xu = xk + np.matmul(gain, yk[..., None])[..., 0]
            i_kh = _EYE - gain
            pu = (np.matmul(np.matmul(i_kh, pk), np.swapaxes(i_kh, -1, -2))
                  + np.matmul(np.matmul(gain, rk), np.swapaxes(gain, -1, -2)))
            xu[:, 1] = np.where(walk[keep], wrap(xu[:, 1]), xu[:, 1])
            new_x[keep], new_p[keep] = xu, pu
        self.x[rows, module], self.P[rows, module] = new_x, new_p
        self.lost[rows, module] = False
        return reinit

    # --- one decision step -----------------------------------------------------------
    def step(self, q: np.ndarray, *, truth: np.ndarray, objects=None, render_fn=None,
             pose_world=None) -> BatchStep:
        """Gaze, look, see foveally, fuse (``Perception.step``). q: (B, 3, 441, 5) Q tables
        (rows of inactive modules unused); truth: (B, 3, 2) ground truth now; objects
        (privileged mode): per run a pair (litter (k, 2), obstacle (k, 2)) of (distance_m,
        angle_rad) of every present object of the class (``scenes.layout.egocentric_objects``),
        the source of the foveal measurements."""
        del pose_world
        if truth is not None:
            self._truth = np.array(truth, float)
        if objects is not None:
            self._objects = objects
        if self.mode == "truth":
            return BatchStep(self, np.full(self.B, -1), {})
        losses = eq11 = realised = None
        if self.config.gaze in SAMPLING_GAZE_NAMES:
            fixated, losses, eq11, realised = self._choose_uncertainty(
                q, self.config.gaze in TRUTH_GAZE_NAMES)
        elif self.config.gaze == "round-robin":
            fixated = np.array([n[t % len(n)] for n, t in zip(self._names, self._turn.tolist())])
            self._turn += 1
        elif self.config.gaze == "walkway-only":
            fixated = np.array([_W if self.active[b, _W] else n[0]
                                for b, n in enumerate(self._names)])
        else:
            fixated = np.array([n[int(rng.integers(len(n)))] for n, rng in
                                zip(self._names, self.rngs)])
        rows = np.arange(self.B)
        extras = {"losses": losses, "eq11_losses": eq11, "realised_losses": realised}
        if self.renders:
            seen, fuses, z, cov, searched, targets, extras["measurement"] = self._look(
                fixated, render_fn)
        else:
            seen, values, normals, searched, targets = self._look_privileged(fixated)
            fuses = seen
            z, cov, raw = self._measure(fixated, values, normals)
            extras["measurement"] = [(raw[0][b], raw[1][b], None) for b in range(self.B)]
        extras["seen"], extras["searched"], extras["target"] = seen, searched, targets
        was_lost = self.lost[rows, fixated].copy()
        reinit = np.zeros(self.B, bool)
        reinit[fuses] = self._fuse(rows[fuses], fixated[fuses], z[fuses], cov[fuses])
        extras["outcome"] = self._observe(fixated, seen, fuses, reinit, was_lost, searched)
        return BatchStep(self, fixated, extras)

    def _look_privileged(self, fixated: np.ndarray):
        """Per run (its own draws, in the scalar order): search or not (p_other), the gaze
        target, the nearest object of the class inside the foveal window (``Perception.
        _privileged_look`` / ``_privileged_fovea``) and its measurement noise draw.
        Returns seen (B,), values (B, 2), normals (B, 2), searched (B,), targets (B, 3)."""
        if self._objects is None and (fixated != _W).any():
            raise ValueError("objects=None: privileged mode needs every present object's "
                             "(distance, angle) per class to measure foveally")
        c = self.config
        seen, searched = np.zeros(self.B, bool), np.zeros(self.B, bool)
        values, normals, targets = np.zeros((self.B, 2)), np.zeros((self.B, 2)), np.zeros((self.B, 3))
        for b, i in enumerate(fixated.tolist()):
            rng = self.rngs[b]
            if i == _W:
                targets[b] = self._target(i, self.x[b, i])
                value = self._truth[b, _W]
                ok = bool(np.all(np.isfinite(value)))
            else:
                polar = np.asarray(self._objects[b][i], float).reshape(-1, 2)
                searched[b] = rng.random() < self.p_other(b, i)
                if searched[b]:
                    targets[b] = peripheral_target(c, rng, nearest_in_field(polar, self._field),
                                                   self._radius(b, i), self._field)
                else:
                    targets[b] = self._target(i, self.x[b, i])
                k = foveal_nearest(polar, targets[b], eye_height_m=c.eye_height_m,
                                   fovea_rad=self._fovea, field_rad=self._field)
                ok = k >= 0
                value = polar[k] if ok else None
            if ok:
                seen[b], values[b], normals[b] = True, value, rng.standard_normal(2)
        return seen, values, normals, searched, targets

    def _observe(self, fixated, seen, fuses, reinit, was_lost, searched) -> list[str]:
        """The trackers' ``observe`` after the fusion: per run the outcome ("fused",
        "acquired", "missed", "empty"), a missed object lost, the identity hazard's
        unverified area updated (``tracking.observed_unknown``)."""
        out = []
        for b, i in enumerate(fixated.tolist()):
            acquired = bool(reinit[b]) if fuses[b] else bool(was_lost[b])
            if i == _W:
                out.append("empty" if not fuses[b] else "acquired" if acquired else "fused")
                continue
            if not seen[b]:
                self.x[b, i], self.P[b, i], self.lost[b, i] = self._prior_x[i], self._prior_p[i], True
                self.area[b, i] = 0.0 if searched[b] else self._search_area
                out.append("empty" if searched[b] else "missed")
                continue
            d = float(np.hypot(self.x[b, i, 0], self.x[b, i, 1]))
            self.area[b, i] = observed_unknown(float(self.area[b, i]), d, acquired=acquired,
                                               searched=bool(searched[b]),
                                               coverage=self._coverage, field_rad=self._field)
            out.append("acquired" if acquired else "fused")
        return out

    @property
    def vision(self):
        if self._vision is None:
            from modules.vision import VisualRoutines  # noqa: PLC0415 (cv2 only when rendering)
            self._vision = VisualRoutines()
        return self._vision

    def _look(self, fixated: np.ndarray, render_fn):
        """Rendered measurements (``Perception._rendered_look`` and the rendered branch of
        ``Perception.step``): per run search or not, turn the eye, render, measure with the
        fixated module's visual routine inside the foveal window."""
        if render_fn is None:
            raise ValueError("render_fn=None: rendered mode needs a render callback")
        c = self.config
        seen, fuses = np.zeros(self.B, bool), np.zeros(self.B, bool)
        searched, targets = np.zeros(self.B, bool), np.zeros((self.B, 3))
        z, cov, raw = np.zeros((self.B, 2)), np.tile(np.eye(2), (self.B, 1, 1)), []
        for b, i in enumerate(fixated.tolist()):
            name, rng = MODULES[i], self.rngs[b]
            searched[b] = i != _W and rng.random() < self.p_other(b, i)
            if searched[b]:
                target = peripheral_target(c, rng, None, self._radius(b, i), self._field)
                frame = render_fn(name, target)
                periphery = self.vision.measure(name, *frame, field_rad=self._field)
                if periphery.seen:
                    target = peripheral_target(c, rng, np.asarray(periphery.value, float),
                                               self._radius(b, i), self._field)
                    frame = render_fn(name, target)
            else:
                target = self._target(i, self.x[b, i])
                frame = render_fn(name, target)
            targets[b] = target
            image, intrinsics, cam_pos, cam_rot = frame
            prior = float(self.x[b, _W, 1]) if self.active[b, _W] else 0.0
            kw = {} if i == _W else {"fovea_rad": self._fovea, "field_rad": self._field}
            m = self.vision.measure(name, image, intrinsics, cam_pos, cam_rot,
                                    heading_prior_rad=prior, **kw)
            raw.append((m, image))
            seen[b] = m.seen and bool(np.all(np.isfinite(m.value)))
            if seen[b] and np.all(np.isfinite(m.covariance)):
                fuses[b] = True
                z[b], cov[b] = m.value, m.covariance
        point, r = self._to_state(fixated, z, cov)
        return seen, fuses, point, r, searched, targets, raw

    def _draw_samples(self):
        """Eq. 11's belief samples per run, drawn as ``UncertaintyGaze.choose`` draws them
        (``ObjectTracker.sample`` / ``WalkwayTracker.sample``, active modules in order):
        the Gaussian normals (B, 3, n, 2), and the (run, module, mask, closer-region
        values) that replace a share p_other of an object module's samples."""
        n = self._n
        normals = np.zeros((self.B, 3, n, 2))
        swaps = []
        for b, rng in enumerate(self.rngs):
            for i in self._names[b].tolist():
                normals[b, i] = rng.standard_normal((n, 2))
                if i == _W:
                    continue
                other = rng.random(n) < self.p_other(b, i)
                if other.any():
                    swaps.append((b, i, other, closer_region(rng, int(other.sum()),
                                                             self._radius(b, i), self._field)))
        return normals, swaps

    def _choose_uncertainty(self, q: np.ndarray, clairvoyant: bool = False):
        """(fixated module per run, the scheduler's losses (B, 3) (-inf where inactive), Eq.
        11's losses (B, 3), and — privileged mode only, else None — the clairvoyant's
        realised losses*_b (B, 3) of the same belief samples; nan where inactive).
        ``clairvoyant``: fixate by the realised losses (the yardstick,
        ``modules.perception.gaze.realised_losses``), else by Eq. 11's. Both come from the
        same draws, so computing both changes nothing."""
        normals, swaps = self._draw_samples()
        rows = np.arange(self.B)[:, None, None]

        def values(cov, identity=True):   # (B, 3, n, 5) Q of the samples, (B, 3, 5) mean
            chol = np.linalg.cholesky(cov + 1e-12 * _EYE)
            pts = self.x[:, :, None, :] + np.matmul(normals, np.swapaxes(chol, -1, -2))
            vals = pts.copy()
            vals[:, _OBJ] = _polar(pts[:, _OBJ])
            vals[:, _W, :, 1] = wrap(pts[:, _W, :, 1])
            for b, i, other, closer in swaps if identity else ():   # another, closer object
                vals[b, i, other] = closer
            per_sample = q[rows, np.arange(3)[None, :, None], _states(vals)]
            return per_sample, np.where(self.active[..., None], per_sample.mean(axis=2), 0.0)

        h = self._horizon   # Eq. 11 prices the beliefs grown to the horizon (gaze.py)
        gain = self._gain
        per_sample, q_sample = values(grown_cov(self.P, self.last_q, 1 if gain else h))
        realised = None
        if not self.renders:   # the truth of this step is known (privileged)
            q_now = q_sample if h == 1 or gain else values(self.P)[1]   # present Q^E
            total = q_now.sum(axis=1)                                   # (B, 5)
            true_states = _states(np.where(self.active[..., None], self._truth, 0.0)[:, :, None, :])
            row = (q[rows[..., 0], np.arange(3)[None], true_states[..., 0]]
                   + (total[:, None] - q_now))
            a_e = np.argmax(total, axis=1)
            lost = row.max(axis=2) - row[np.arange(self.B), :, a_e]
            realised = np.where(self.active, lost, np.nan)
        if self.config.expectation == "samples":
            q_e = q_sample
        else:
            q_e = q[np.arange(self.B)[:, None], np.arange(3)[None], self._mean_states()]
            q_e = np.where(self.active[..., None], q_e, 0.0)
        price = _eq11(per_sample, q_e)
        for k in range(2, h + 1) if gain else ():   # gaze.eq11_gains, the same sums
            per_sample, q_e = values(grown_cov(self.P, self.last_q, k))
            price += _eq11(per_sample, q_e)
            per_known, q_known = values(grown_cov(np.zeros_like(self.P), self.last_q, k),
                                        identity=False)
            for i in range(3):   # module i known now, the others unattended
                q_i = q_e.copy()
                q_i[:, i] = q_known[:, i]
                total = q_i.sum(axis=1)
                best = _max_last(per_known[:, i] + (total - q_known[:, i])[:, None, :])
                price[:, i] -= best.mean(axis=1) - total.max(axis=1)
        eq11 = np.where(self.active, price, np.nan)
        losses = np.where(self.active, realised if clairvoyant else eq11, -np.inf)
        top = losses >= losses.max(axis=1, keepdims=True) - _TIE_TOL
        fixated = np.argmax(top, axis=1)
        for b in np.flatnonzero(top.sum(axis=1) > 1):   # ties: the scalar gaze's rng.choice
            fixated[b] = int(self.rngs[b].choice(np.flatnonzero(top[b])))
        return fixated, losses, eq11, realised

    def _mean_states(self) -> np.ndarray:
        """(B, 3) states of the belief means (``Perception.states``), -1 where inactive."""
        vals = self.x.copy()
        vals[:, _OBJ] = _polar(self.x[:, _OBJ])
        return _states(vals[:, :, None, :])[..., 0]

    def predict_motion(self, turn_rad: np.ndarray, forward_m: float) -> None:
        """Propagate every tracker with each run's noisy efference copy (B,) of the turn,
        the stride and a sideways step (``Perception.predict_motion``: errors times growth)."""
        if self.mode == "truth":
            return
        c = self.config
        e = c.growth * np.array([rng.standard_normal(3) for rng in self.rngs])
        turn = np.asarray(turn_rad, float) + self._turn_sd * e[:, 0]
        fwd = float(forward_m) * (1.0 + c.forward_sd_frac * e[:, 1])
        lateral = c.lateral_sd_m * e[:, 2]
        self._predict_objects(turn, fwd, lateral)
        self._predict_walkway(turn, fwd, lateral)

    def _predict_objects(self, turn: np.ndarray, fwd: np.ndarray, lateral: np.ndarray) -> None:
        """``ObjectTracker.predict`` of both object slots: motion, crossings (picked up,
        passed, out of the field) and the identity hazard's growth."""
        t = self.tc
        f = np.abs(fwd)
        rot = _rot(-turn)[:, None]                                        # (B, 1, 2, 2)
        x, P = self.x[:, _OBJ], self.P[:, _OBJ]
        p = np.matmul(rot, x[..., None])[..., 0]
        perp = np.stack([-p[..., 1], p[..., 0]], -1)
        q = self._k_turn * (perp[..., :, None] * perp[..., None, :])
        q[..., 0, 0] += _pow2(t.forward_sd_frac * f)[:, None]
        q[..., 1, 1] += self._lat2
        q = q + _EYE * (self._drift * f + self._drift_step)[:, None, None, None]
        x0 = x[..., 0]
        a0 = np.arctan2(p[..., 1], p[..., 0])
        new_x = p + np.stack([-fwd, -lateral], -1)[:, None]
        new_p = 1.0 * np.matmul(np.matmul(rot, P), np.swapaxes(rot, -1, -2)) + q
        d = np.hypot(new_x[..., 0], new_x[..., 1])
        a = np.arctan2(new_x[..., 1], new_x[..., 0])
        crossed = ((x0 >= -t.behind_m) & (-t.behind_m > new_x[..., 0])
                   | (np.abs(a0) <= self._field) & (self._field < np.abs(a)))
        crossed[:, MODULES.index("litter")] |= d[:, 0] < t.pickup_radius_m
        was_lost = self.lost[:, _OBJ].copy()
        lost = was_lost | crossed
        self.x[:, _OBJ] = np.where(lost[..., None], self._prior_x[_OBJ], new_x)
        self.P[:, _OBJ] = np.where(lost[..., None, None], self._prior_p[_OBJ], new_p)
        self.last_q[:, _OBJ] = np.where(lost[..., None, None], 0.0, q)
        self.lost[:, _OBJ] = lost
        f_list, turn_list, d_list = f.tolist(), turn.tolist(), d.tolist()
        for b in range(self.B):
            for i in self._names[b].tolist():
                if i == _W:
                    continue
                if was_lost[b, i]:
                    self.area[b, i] = grown_unknown(float(self.area[b, i]), t.search_range_m,
                                                    f_list[b], turn_list[b], self._field)
                elif lost[b, i]:
                    self.area[b, i] = self._search_area
                else:
                    self.area[b, i] = grown_unknown(float(self.area[b, i]), d_list[b][i],
                                                    f_list[b], turn_list[b], self._field)

    def _predict_walkway(self, turn: np.ndarray, fwd: np.ndarray, lateral: np.ndarray) -> None:
        """``WalkwayTracker.predict`` (EKF with the sideways step)."""
        t = self.tc
        o, h = self.x[:, _W, 0], self.x[:, _W, 1]
        h2 = h + turn
        cos, sin = np.cos(h2), np.sin(h2)
        fc = fwd * cos
        jac = np.zeros((self.B, 2, 2))
        jac[:, 0, 0], jac[:, 0, 1], jac[:, 1, 1] = 1.0, fc - lateral * sin, 1.0
        g = np.stack([fc, np.ones(self.B)], -1)
        q = self._k_turn * (g[:, :, None] * g[:, None, :])
        q[:, 0, 0] += (_pow2(sin * t.forward_sd_frac * fwd) + self._offset_drift * np.abs(fwd)
                       + _pow2(cos * t.lateral_sd_m))
        q[:, 1, 1] += self._bend * np.abs(fwd)
        self.P[:, _W] = 1.0 * np.matmul(np.matmul(jac, self.P[:, _W]),
                                        np.swapaxes(jac, -1, -2)) + q
        self.last_q[:, _W] = q
        self.x[:, _W, 0] = o + fwd * sin + lateral * cos
        self.x[:, _W, 1] = wrap(h2)

    # --- reading the beliefs -----------------------------------------------------------
    def states(self) -> np.ndarray:
        """(B, 3) module states 0..440 of the active modules, -1 for inactive ones."""
        if self.mode == "truth":
            s = _states(self._truth[:, :, None, :])[..., 0]
        else:
            s = self._mean_states()
        return np.where(self.active, s, -1)

    def beliefs(self, b: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Run b's {module: (mean (2,), covariance (2, 2))} (``Perception.beliefs``)."""
        if self.mode == "truth":
            return {MODULES[i]: (self._truth[b, i].copy(), np.zeros((2, 2)))
                    for i in self._names[b]}
        return {MODULES[i]: (self.x[b, i].copy(), self.P[b, i].copy()) for i in self._names[b]}

    def _target(self, i: int, mean: np.ndarray) -> np.ndarray:
        """(3,) gaze target of module i with belief mean ``mean``, avatar ground frame
        (``Perception.target_ground_xyz``)."""
        if i == _W:
            offset, heading = mean
            tangent = np.array([np.cos(-heading), np.sin(-heading)])
            left = np.array([-tangent[1], tangent[0]])
            p = -offset * left + self.config.look_ahead_m * tangent
            return np.array([p[0], p[1], 0.0])
        return np.array([mean[0], mean[1], OBJECT_CENTRE_Z_M])

    def _record(self, step: BatchStep, b: int, pose_world) -> PerceptionStep:
        i = int(step.fixated[b])
        if i < 0:
            return PerceptionStep()
        ex = step._extras
        target = ex["target"][b].copy()
        image = None
        if self.renders:
            m, image = ex["measurement"][b]
        elif ex["seen"][b]:
            z, cov, _ = ex["measurement"][b]
            m = Measurement(value=z.copy(), covariance=cov.copy(), seen=True)
        else:
            m = Measurement.not_seen(reason="no object" if i == _W
                                     else "nothing in the foveal window")
        losses = {} if ex["losses"] is None else {
            MODULES[k]: float(ex["losses"][b, k]) for k in self._names[b]}
        world = None if pose_world is None else ground_to_world(target, *pose_world)
        return PerceptionStep(fixated=MODULES[i], searched=bool(ex["searched"][b]),
                              outcome=ex["outcome"][b], measurement=m, target_ground_xyz=target,
                              target_world_xyz=world, losses=losses, image=image)
