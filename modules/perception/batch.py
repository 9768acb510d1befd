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
from modules.discretize import angle_edges, distance_edges, heading_edges, offset_edges
from modules.frames import ground_to_world, wrap_angle
from modules.perception.core import OBJECT_CENTRE_Z_M, PerceptionConfig, PerceptionStep
from modules.perception.gaze import _TIE_TOL
from modules.perception.tracking import wrap
from modules.perception.measurement import Measurement

_W = MODULES.index("walkway")
_OBJ = slice(0, 2)
assert MODULES[_OBJ] == ("litter", "obstacle") and _W == 2  # slots: objects, then walkway
_EYE = np.eye(2)


_DIST, _ANGLE = distance_edges(), angle_edges()
_OFFSET, _HEADING = offset_edges(), heading_edges()


def _bins(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """``modules.discretize._bin``: left-closed bin index of x in edges, clamped."""
    return np.minimum(np.maximum(np.searchsorted(edges, x, side="right") - 1, 0), len(edges) - 2)


def _states(samples: np.ndarray) -> np.ndarray:
    """(..., 3, n, 2) per-module values (distance, angle) / (offset, heading) → states:
    ``modules.discretize.object_state`` / ``walkway_state`` (default bins, the modules'
    ``STATE_FN``) in one pass over all modules (tests/modules/test_perception_batch.py)."""
    if np.isnan(samples).any():
        raise ValueError("samples contain NaN: discretise only seen measurements")
    angle = wrap_angle(samples[..., 1])
    n = len(_DIST) - 1
    out = np.empty(samples.shape[:-1], int)
    out[..., _OBJ, :] = (_bins(np.maximum(samples[..., _OBJ, :, 0], 0.0), _DIST) * n
                         + _bins(angle[..., _OBJ, :], _ANGLE))
    heading = angle[..., _W, :]
    heading = np.where(heading == np.pi, -np.pi, heading)   # +pi is bin 0's -pi
    out[..., _W, :] = (_bins(samples[..., _W, :, 0], _OFFSET) * (len(_OFFSET) - 1)
                       + _bins(heading, _HEADING))
    return out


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
        self._n = config.n_samples if config.gaze == "uncertainty" else 0
        c, t = config, self.tc
        self._turn_noise = np.deg2rad(c.noise * c.turn_sd_deg)
        self._fwd_noise = c.noise * c.forward_sd_frac
        self._k_turn = np.deg2rad(t.turn_sd_deg) ** 2
        self._drift = t.drift_sd_m_per_m**2
        self._drift_step = t.drift_sd_m_per_step**2
        self._offset_drift = t.offset_sd_m_per_m**2
        self._bend = np.deg2rad(t.bend_sd_deg_per_m) ** 2
        self._walk_sd = c.noise * np.array([c.offset_sd_m, np.deg2rad(c.heading_sd_deg)])
        self._angle_sd = c.noise * np.deg2rad(c.angle_sd_deg)
        prior_p = np.stack([np.eye(2) * t.prior_sd_m**2] * 2 + [np.diag(np.square(t.walkway_prior_sd))])
        self._prior_x = np.array([t.prior_xy_m, t.prior_xy_m, [0.0, 0.0]], float)
        self._prior_p = _sym(prior_p)

    # --- episode start ---------------------------------------------------------------
    def reset(self, active, truth: np.ndarray) -> None:
        """New episodes: active (B, 3) bool; truth (B, 3, 2) — each active module starts
        from one noisy measurement of it (privileged), or is the truth (truth mode)."""
        self.active = np.asarray(active, bool).reshape(self.B, len(MODULES))
        self._names = [np.flatnonzero(a) for a in self.active]
        self._truth = np.array(truth, float)
        if self.mode == "truth":
            return
        self.x = np.broadcast_to(self._prior_x, (self.B, 3, 2)).copy()
        self.P = np.broadcast_to(self._prior_p, (self.B, 3, 2, 2)).copy()
        self.lost = np.ones((self.B, 3), bool)
        self._turn = np.zeros(self.B, int)
        self._n_samples = [2 * self._n * len(n) for n in self._names]
        finite = np.isfinite(self._truth).all(axis=2) & self.active
        draws = [rng.standard_normal(2 * int(f.sum()) + k)
                 for rng, f, k in zip(self.rngs, finite, self._n_samples)]
        rows = np.arange(self.B)
        for i in range(len(MODULES)):   # one reset measurement per module, in module order
            offset = 2 * finite[:, :i].sum(axis=1)
            normals = np.array([d[o:o + 2] if f else np.zeros(2)
                                for d, o, f in zip(draws, offset.tolist(), finite[:, i])])
            module = np.full(self.B, i)
            z, cov, _ = self._measure(module, np.where(finite[:, i, None], self._truth[:, i], 0.0),
                                      normals)
            self._fuse(rows[finite[:, i]], module[finite[:, i]], z[finite[:, i]],
                       cov[finite[:, i]])
        self._set_samples(draws, 2 * finite.sum(axis=1))

    def _set_samples(self, draws, offsets) -> None:
        """Gaze samples (B, 3, n, 2) of the next step from each run's draw (after offset)."""
        if not self._n:
            return
        self._normals = np.zeros((self.B, 3, self._n, 2))
        for b, (d, o, k) in enumerate(zip(draws, np.asarray(offsets).tolist(), self._n_samples)):
            names = self._names[b]
            self._normals[b, names] = d[o:o + k].reshape(len(names), self._n, 2)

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

    def _fuse(self, rows: np.ndarray, module: np.ndarray, z: np.ndarray, r: np.ndarray) -> None:
        """``_Tracker._fuse`` of tracker ``module[k]`` of run ``rows[k]`` with the point z[k]
        of covariance r[k] (re-initialise if lost or outside the gate, else update)."""
        if not rows.size:
            return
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

    # --- one decision step -----------------------------------------------------------
    def step(self, q: np.ndarray, *, truth: np.ndarray, render_fn=None,
             pose_world=None) -> BatchStep:
        """Gaze, measure, fuse (``Perception.step``). q: (B, 3, 441, 5) Q tables (rows of
        inactive modules unused); truth: (B, 3, 2) ground truth now."""
        del pose_world
        if truth is not None:
            self._truth = np.array(truth, float)
        if self.mode == "truth":
            return BatchStep(self, np.full(self.B, -1), {})
        losses = None
        if self.config.gaze == "uncertainty":
            fixated, losses = self._choose_uncertainty(q)
        elif self.config.gaze == "round-robin":
            fixated = np.array([n[t % len(n)] for n, t in zip(self._names, self._turn.tolist())])
            self._turn += 1
        else:
            fixated = np.array([n[int(rng.integers(len(n)))] for n, rng in
                                zip(self._names, self.rngs)])
        rows = np.arange(self.B)
        extras = {"target_state": self.x[rows, fixated], "losses": losses}
        if self.renders:
            seen, z, cov, extras["measurement"] = self._look(fixated, render_fn)
            draws = [rng.standard_normal(2 + k) for rng, k in zip(self.rngs, self._n_samples)]
            self._motion_normals = np.array([d[:2] for d in draws])
            offsets = np.full(self.B, 2)
        else:
            value = self._truth[rows, fixated]
            seen = np.isfinite(value).all(axis=1)
            seen_list = seen.tolist()
            draws = [rng.standard_normal(4 + k if s else 2 + k)
                     for rng, s, k in zip(self.rngs, seen_list, self._n_samples)]
            normals = np.array([d[:2] if s else (0.0, 0.0) for d, s in zip(draws, seen_list)])
            self._motion_normals = np.array([d[2:4] if s else d[:2]
                                             for d, s in zip(draws, seen_list)])
            z, cov, raw = self._measure(fixated, np.where(seen[:, None], value, 0.0), normals)
            extras["measurement"] = [(raw[0][b], raw[1][b], None) for b in range(self.B)]
            offsets = 2 * seen.astype(int) + 2
        extras["seen"] = seen
        self._fuse(rows[seen], fixated[seen], z[seen], cov[seen])
        self._set_samples(draws, offsets)
        return BatchStep(self, fixated, extras)

    @property
    def vision(self):
        if self._vision is None:
            from modules.vision import VisualRoutines  # noqa: PLC0415 (cv2 only when rendering)
            self._vision = VisualRoutines()
        return self._vision

    def _look(self, fixated: np.ndarray, render_fn):
        """Rendered measurements: turn the eye to each run's target, render, measure with
        the fixated module's visual routine (``Perception.step``'s rendered branch)."""
        if render_fn is None:
            raise ValueError("render_fn=None: rendered mode needs a render callback")
        seen = np.zeros(self.B, bool)
        z, cov, raw = np.zeros((self.B, 2)), np.tile(np.eye(2), (self.B, 1, 1)), []
        for b, i in enumerate(fixated.tolist()):
            target = self._target(i, self.x[b, i])
            image, intrinsics, cam_pos, cam_rot = render_fn(MODULES[i], target)
            prior = float(self.x[b, _W, 1]) if self.active[b, _W] else 0.0
            m = self.vision.measure(MODULES[i], image, intrinsics, cam_pos, cam_rot,
                                    heading_prior_rad=prior)
            raw.append((m, image))
            if m.seen and np.all(np.isfinite(m.value)) and np.all(np.isfinite(m.covariance)):
                seen[b] = True
                z[b], cov[b] = m.value, m.covariance
        point, r = self._to_state(fixated, z, cov)
        return seen, point, r, raw

    def _choose_uncertainty(self, q: np.ndarray):
        """Eq. 11 losses (B, 3) (-inf where inactive) and the fixated module per run."""
        chol = np.linalg.cholesky(self.P + 1e-12 * _EYE)
        pts = self.x[:, :, None, :] + np.matmul(self._normals, np.swapaxes(chol, -1, -2))
        vals = pts.copy()
        vals[:, _OBJ] = _polar(pts[:, _OBJ])
        vals[:, _W, :, 1] = wrap(pts[:, _W, :, 1])
        samples = _states(vals)                                         # (B, 3, n)
        rows = np.arange(self.B)[:, None, None]
        per_sample = q[rows, np.arange(3)[None, :, None], samples]       # (B, 3, n, 5)
        if self.config.expectation == "samples":
            q_e = per_sample.mean(axis=2)
        else:
            q_e = q[np.arange(self.B)[:, None], np.arange(3)[None], self._mean_states()]
        q_e = np.where(self.active[..., None], q_e, 0.0)
        total = q_e.sum(axis=1)                                         # (B, 5)
        baseline = total.max(axis=1)
        best = _max_last(per_sample + (total[:, None] - q_e)[:, :, None, :])
        losses = np.where(self.active, best.mean(axis=2) - baseline[:, None], -np.inf)
        top = losses >= losses.max(axis=1, keepdims=True) - _TIE_TOL
        fixated = np.argmax(top, axis=1)
        for b in np.flatnonzero(top.sum(axis=1) > 1):   # ties: the scalar gaze's rng.choice
            fixated[b] = int(self.rngs[b].choice(np.flatnonzero(top[b])))
        return fixated, losses

    def _mean_states(self) -> np.ndarray:
        """(B, 3) states of the belief means (``Perception.states``), -1 where inactive."""
        vals = self.x.copy()
        vals[:, _OBJ] = _polar(self.x[:, _OBJ])
        return _states(vals[:, :, None, :])[..., 0]

    def predict_motion(self, turn_rad: np.ndarray, forward_m: float) -> None:
        """Propagate every tracker with each run's noisy efference copy (B,) of the turn."""
        if self.mode == "truth":
            return
        normals = self._motion_normals
        turn = np.asarray(turn_rad, float) + self._turn_noise * normals[:, 0]
        fwd = float(forward_m) * (1.0 + self._fwd_noise * normals[:, 1])
        self._predict_objects(turn, fwd)
        self._predict_walkway(turn, fwd)

    def _predict_objects(self, turn: np.ndarray, fwd: np.ndarray) -> None:
        t = self.tc
        f = np.abs(fwd)
        rot = _rot(-turn)[:, None]                                        # (B, 1, 2, 2)
        x, P = self.x[:, _OBJ], self.P[:, _OBJ]
        p = np.matmul(rot, x[..., None])[..., 0]
        perp = np.stack([-p[..., 1], p[..., 0]], -1)
        q = self._k_turn * (perp[..., :, None] * perp[..., None, :])
        q[..., 0, 0] += _pow2(t.forward_sd_frac * f)[:, None]
        q = q + _EYE * (self._drift * f + self._drift_step)[:, None, None, None]
        x0 = x[..., 0]
        new_x = p + np.stack([-fwd, 0.0 * fwd], -1)[:, None]
        new_p = 1.0 * np.matmul(np.matmul(rot, P), np.swapaxes(rot, -1, -2)) + q
        crossed = (x0 >= -t.behind_m) & (-t.behind_m > new_x[..., 0])
        picked = np.zeros_like(crossed)
        picked[:, MODULES.index("litter")] = (np.hypot(new_x[:, 0, 0], new_x[:, 0, 1])
                                              < t.pickup_radius_m)
        lost = self.lost[:, _OBJ] | crossed | picked
        self.x[:, _OBJ] = np.where(lost[..., None], self._prior_x[_OBJ], new_x)
        self.P[:, _OBJ] = np.where(lost[..., None, None], self._prior_p[_OBJ], new_p)
        self.lost[:, _OBJ] = lost

    def _predict_walkway(self, turn: np.ndarray, fwd: np.ndarray) -> None:
        t = self.tc
        o, h = self.x[:, _W, 0], self.x[:, _W, 1]
        h2 = h + turn
        fc = fwd * np.cos(h2)
        jac = np.zeros((self.B, 2, 2))
        jac[:, 0, 0], jac[:, 0, 1], jac[:, 1, 1] = 1.0, fc, 1.0
        g = np.stack([fc, np.ones(self.B)], -1)
        q = self._k_turn * (g[:, :, None] * g[:, None, :])
        q[:, 0, 0] += (_pow2(np.sin(h2) * t.forward_sd_frac * fwd)
                       + self._offset_drift * np.abs(fwd))
        q[:, 1, 1] += self._bend * np.abs(fwd)
        self.P[:, _W] = 1.0 * np.matmul(np.matmul(jac, self.P[:, _W]),
                                        np.swapaxes(jac, -1, -2)) + q
        self.x[:, _W, 0] = o + fwd * np.sin(h2)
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
        target = self._target(i, ex["target_state"][b])
        image = None
        if self.renders:
            m, image = ex["measurement"][b]
        elif ex["seen"][b]:
            z, cov, _ = ex["measurement"][b]
            m = Measurement(value=z.copy(), covariance=cov.copy(), seen=True)
        else:
            m = Measurement.not_seen(reason="no object")
        losses = {} if ex["losses"] is None else {
            MODULES[k]: float(ex["losses"][b, k]) for k in self._names[b]}
        world = None if pose_world is None else ground_to_world(target, *pose_world)
        return PerceptionStep(fixated=MODULES[i], measurement=m, target_ground_xyz=target,
                              target_world_xyz=world, losses=losses, image=image)
