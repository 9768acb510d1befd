"""Kalman trackers: uncertainty growth and shrinkage, efference-copy prediction, gating."""
import numpy as np
import pytest

from modules.perception.tracking import (ObjectTracker, TrackerConfig, WalkwayTracker,
                                         check_horizon, polar_to_xy, wrap)
from modules.perception.measurement import Measurement

FORWARD_M = 1.3 * 0.3


def _meas(value, sd=(0.1, 0.02)):
    return Measurement(value=np.asarray(value, float), covariance=np.diag(np.square(sd)),
                       seen=True)


def _ego(avatar_xy, heading, obj_xy):
    """Exact (x, y) of a world point in the avatar ground frame."""
    d = np.asarray(obj_xy) - avatar_xy
    c, s = np.cos(heading), np.sin(heading)
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


def _walk(rng, n_steps):
    """Commanded (turn_rad, forward_m) of a random walk with turns up to 15 deg."""
    return [(np.deg2rad(rng.choice([-15, -7.5, 0, 7.5, 15])), FORWARD_M) for _ in range(n_steps)]


def test_object_covariance_grows_without_measurements():
    tr = ObjectTracker(TrackerConfig(field_deg=180.0))  # random turns: keep it in the field
    tr.reset(np.array([8.0, 1.0]), np.eye(2) * 0.01)
    traces, dets = [np.trace(tr.cov)], [np.linalg.det(tr.cov)]
    for turn, fwd in _walk(np.random.default_rng(0), 12):
        tr.predict(turn, fwd)
        traces.append(np.trace(tr.cov))
        dets.append(np.linalg.det(tr.cov))
    assert not tr.lost
    assert np.all(np.diff(traces) > 0) and np.all(np.diff(dets) > 0)


def test_walkway_covariance_grows_without_measurements():
    tr = WalkwayTracker()
    tr.reset(np.array([0.3, 0.1]), np.diag([0.01, 0.001]))
    dets, var_h = [np.linalg.det(tr.cov)], [tr.cov[1, 1]]
    for turn, fwd in _walk(np.random.default_rng(1), 12):
        tr.predict(turn, fwd)
        dets.append(np.linalg.det(tr.cov))
        var_h.append(tr.cov[1, 1])
    assert np.all(np.diff(dets) > 0) and np.all(np.diff(var_h) > 0)


@pytest.mark.parametrize("kind", ["object", "walkway"])
def test_covariance_shrinks_with_measurements(kind):
    if kind == "object":
        tr, truth = ObjectTracker(), np.array([6.0, -1.0])
        tr.reset(truth + 0.3, np.eye(2) * 0.5)
        measure = lambda: _meas([np.hypot(*truth), np.arctan2(truth[1], truth[0])])  # noqa: E731
    else:
        tr, truth = WalkwayTracker(), np.array([0.4, 0.05])
        tr.reset(truth + [0.3, 0.1], np.diag([0.3, 0.05]))
        measure = lambda: _meas(truth, sd=(0.1, 0.03))  # noqa: E731
    for _ in range(5):
        before = tr.cov
        tr.update(measure())
        after = tr.cov
        assert np.all(np.linalg.eigvalsh(before - after) > -1e-12)  # Loewner: P_post <= P_prior
        assert np.trace(after) < np.trace(before)
    assert tr.reacquisitions == 0
    err = tr.estimate() - (np.array([np.hypot(*truth), np.arctan2(truth[1], truth[0])])
                           if kind == "object" else truth)
    assert np.all(np.abs(err) < [0.1, 0.05])


def test_static_object_stays_put_while_walking_and_turning():
    """Efference copy: with exactly the commanded motion the estimate equals the geometry."""
    rng = np.random.default_rng(3)
    obj = np.array([9.0, 2.5])
    xy, heading = np.zeros(2), 0.2
    tr = ObjectTracker()
    tr.reset(_ego(xy, heading, obj), np.eye(2) * 0.01)
    for turn, fwd in _walk(rng, 15):
        heading += turn
        xy = xy + fwd * np.array([np.cos(heading), np.sin(heading)])
        tr.predict(turn, fwd)
        np.testing.assert_allclose(tr.mean, _ego(xy, heading, obj), atol=1e-9)
        d, a = tr.polar()
        exact = _ego(xy, heading, obj)
        assert d == pytest.approx(np.hypot(*exact)) and a == pytest.approx(np.arctan2(exact[1], exact[0]))


def test_walkway_estimate_follows_exact_geometry():
    """Straight walkway along world +x (centre y = 0): offset = y, heading = yaw."""
    rng = np.random.default_rng(4)
    xy, heading = np.array([0.0, 0.4]), -0.1
    tr = WalkwayTracker()
    tr.reset(np.array([xy[1], heading]), np.diag([0.01, 0.001]))
    for turn, fwd in _walk(rng, 15):
        heading += turn
        xy = xy + fwd * np.array([np.cos(heading), np.sin(heading)])
        tr.predict(turn, fwd)
        assert tr.mean[0] == pytest.approx(xy[1], abs=1e-9)
        assert tr.mean[1] == pytest.approx(float(wrap(heading)), abs=1e-9)


def test_polar_jacobian_matches_finite_differences():
    value, cov = np.array([4.0, 0.6]), np.array([[0.04, 0.001], [0.001, 0.003]])
    z, c = polar_to_xy(value, cov)
    np.testing.assert_allclose(z, [4 * np.cos(0.6), 4 * np.sin(0.6)])
    eps = 1e-6
    jac = np.column_stack([(polar_to_xy(value + e, cov)[0] - z) / eps for e in np.eye(2) * eps])
    np.testing.assert_allclose(c, jac @ cov @ jac.T, rtol=1e-4)


def test_gate_reacquires_another_object_and_fuses_the_same_one():
    tr = ObjectTracker()
    tr.reset(np.array([5.0, 1.0]), np.eye(2) * 0.05)
    same = np.array([5.1, 0.95])
    tr.update(_meas([np.hypot(*same), np.arctan2(same[1], same[0])]))
    assert tr.reacquisitions == 0 and tr.last_mahalanobis2 < TrackerConfig().gate_chi2
    assert np.linalg.norm(tr.mean - same) < np.linalg.norm([5.0, 1.0] - same)
    other = np.array([3.0, -2.0])  # a closer object became the nearest
    m = _meas([np.hypot(*other), np.arctan2(other[1], other[0])])
    tr.update(m)
    assert tr.reacquisitions == 1 and tr.last_mahalanobis2 > TrackerConfig().gate_chi2
    np.testing.assert_allclose(tr.mean, other, atol=1e-9)
    np.testing.assert_allclose(tr.cov, polar_to_xy(m.value, m.covariance)[1], atol=1e-8)


def test_unseen_measurement_is_skipped():
    tr = ObjectTracker()
    tr.reset(np.array([5.0, 1.0]), np.eye(2) * 0.05)
    before = tr.cov
    assert tr.update(Measurement.not_seen()) is False
    np.testing.assert_array_equal(tr.cov, before)


def test_litter_picked_up_and_obstacle_passed_become_lost_then_reinit():
    litter = ObjectTracker(pickup=True)
    litter.reset(np.array([1.6, 0.0]), np.eye(2) * 0.01)
    steps = 0
    while not litter.lost:
        litter.predict(0.0, FORWARD_M)
        steps += 1
        assert steps < 10
    assert steps == 3  # 1.6 - 3 * 0.39 = 0.43 < 0.45 m
    prior_sd = TrackerConfig().prior_sd_m
    np.testing.assert_allclose(litter.cov, np.eye(2) * prior_sd**2)
    litter.update(_meas([4.0, 0.2]))  # re-acquire the next litter: no gate, not a gate re-init
    assert not litter.lost and litter.reacquisitions == 0
    np.testing.assert_allclose(litter.polar(), [4.0, 0.2], atol=1e-9)

    obstacle = ObjectTracker(pickup=False)
    obstacle.reset(np.array([0.5, 0.6]), np.eye(2) * 0.01)  # close but not on the path
    n = 0
    while not obstacle.lost:
        obstacle.predict(0.0, FORWARD_M)
        n += 1
    assert n == 4  # x = 0.5 - 4 * 0.39 = -1.06 < -1.0: passed behind
    obstacle.update(_meas([1.5, np.deg2rad(150)]))  # measured while already behind: kept
    obstacle.predict(0.0, FORWARD_M)
    assert not obstacle.lost


def test_samples_match_belief():
    rng = np.random.default_rng(5)
    tr = ObjectTracker()
    tr.reset(np.array([6.0, 2.0]), np.diag([0.04, 0.09]))
    s = tr.sample_polar(rng, 4000)
    assert s.shape == (4000, 2)
    xy = np.column_stack([s[:, 0] * np.cos(s[:, 1]), s[:, 0] * np.sin(s[:, 1])])
    np.testing.assert_allclose(xy.mean(0), [6.0, 2.0], atol=0.02)
    np.testing.assert_allclose(np.cov(xy.T), np.diag([0.04, 0.09]), atol=0.01)
    w = WalkwayTracker()
    w.reset(np.array([0.0, np.pi - 0.01]), np.diag([0.01, 0.01]))
    h = w.sample(rng, 1000)[:, 1]
    assert np.all((h >= -np.pi) & (h < np.pi)) and (h < 0).any()  # wraps across pi


def test_samples_from_one_draw_share_it_and_can_leave_out_the_identity_hazard():
    tr = ObjectTracker()
    tr.reset(None, None)   # lost: p_other = 0.995, the samples from the closer region
    draw = tr.draw(np.random.default_rng(5), 500)
    now = tr.samples_from(draw, tr.cov)
    assert np.array_equal(now, tr.sample(np.random.default_rng(5), 500))
    assert tr.p_other > 0.99 and np.mean(now[:, 0] <= tr.config.search_range_m) > 0.98
    known = tr.samples_from(draw, 1e-4 * np.eye(2), identity=False)   # the prior's mean
    assert np.allclose(known, tr.estimate(), atol=0.05)
    def xy(polar):
        return polar[:, :1] * np.column_stack([np.cos(polar[:, 1]), np.sin(polar[:, 1])])
    # the same normals: the belief twice as wide puts every sample twice as far out
    gauss = xy(tr.samples_from(draw, tr.cov, identity=False)) - tr.mean
    wide = xy(tr.samples_from(draw, 4 * tr.cov, identity=False)) - tr.mean
    assert np.allclose(wide, 2 * gauss, atol=1e-6) and np.abs(gauss).max() > 1.0


def test_horizon_cov_adds_the_last_steps_process_noise_per_unattended_step():
    # standing still, no stride: the walkway's prediction adds only the heading error,
    # q = diag(0, (2 deg)^2); the covariance H steps on is P + (H - 1) q (by hand)
    w = WalkwayTracker(TrackerConfig(turn_sd_deg=2.0))
    w.reset(np.array([0.2, 0.1]), np.diag([0.01, 0.02]))
    np.testing.assert_array_equal(w.horizon_cov(5), w.cov)   # no prediction yet: q = 0
    w.predict(0.0, 0.0)
    k = np.deg2rad(2.0) ** 2
    np.testing.assert_allclose(w.cov, np.diag([0.01, 0.02 + k]), rtol=1e-12)
    np.testing.assert_allclose(w.horizon_cov(3), np.diag([0.01, 0.02 + 3 * k]), rtol=1e-12)
    np.testing.assert_array_equal(w.horizon_cov(1), w.cov)
    # the samples follow the grown covariance
    h = w.sample(np.random.default_rng(0), 20000, horizon=3)
    assert np.var(h[:, 1]) == pytest.approx(0.02 + 3 * k, rel=0.05)
    # an object: last_q is what predict added; a lost tracker's prior does not grow
    o = ObjectTracker()
    o.reset(np.array([6.0, 1.0]), np.eye(2) * 0.01)
    o.predict(0.0, FORWARD_M)
    np.testing.assert_allclose(o.horizon_cov(2) - o.cov, o.last_q)
    assert np.all(np.linalg.eigvalsh(o.last_q) > 0)
    o.mark_lost()
    np.testing.assert_array_equal(o.horizon_cov(4), o.cov)
    o.predict(0.0, FORWARD_M)
    np.testing.assert_array_equal(o.horizon_cov(4), o.cov)
    for bad in (0, 1.5, True, -2):
        with pytest.raises(ValueError, match="gaze_horizon="):
            check_horizon(bad)


def test_config_validation_names_field():
    with pytest.raises(ValueError, match="turn_sd_deg=-1"):
        TrackerConfig(turn_sd_deg=-1)
