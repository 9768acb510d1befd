"""Perception: foveal privileged noise, one measurement per step, gaze targets, rendered plumbing."""
import numpy as np
import pytest

from modules.discretize import object_state, walkway_state
from modules.frames import ground_to_world
from modules.perception.core import Perception, PerceptionConfig
from modules.perception.measurement import Measurement

NEAREST = {"litter": np.array([5.0, 0.3]), "obstacle": np.array([3.0, -0.4]),
           "walkway": np.array([0.5, 0.1])}
TRUTH = {**NEAREST, "litter_objects": np.array([[5.0, 0.3], [9.0, -0.2]]),
         "obstacle_objects": np.array([[3.0, -0.4], [7.0, 0.5]])}
"""Privileged input as episode.EpisodeRunner.truth() gives it: nearest per module + all objects."""
Q = {m: np.zeros((441, 5)) for m in NEAREST}


def _perception(**kw):
    return Perception(PerceptionConfig(**kw), rng=np.random.default_rng(0))


def _acquire(p, truth=TRUTH, steps=12):
    """Fixate (round-robin) until no tracker is lost."""
    for _ in range(steps):
        p.step(Q, truth=truth)
        if not any(t.lost for t in p.trackers.values()):
            return
    raise AssertionError("trackers not acquired")


def test_privileged_noise_matches_config_and_covariance():
    p = _perception(noise=2.0, gaze="round-robin")
    p.reset(("obstacle",))
    vals, covs = [], []
    for _ in range(3000):
        m = p.step(Q, truth=TRUTH).measurement
        if m.seen:  # (a fixation that lost its target measures nothing)
            vals.append(m.value)
            covs.append(m.covariance)
    assert len(vals) > 2900
    c = PerceptionConfig()
    sd = 2.0 * np.array([c.distance_sd_m + c.distance_sd_frac * 3.0, np.deg2rad(c.angle_sd_deg)])
    np.testing.assert_allclose(np.std(vals, axis=0), sd, rtol=0.05)
    assert np.all(np.abs(np.mean(vals, axis=0) - NEAREST["obstacle"]) < 4 * sd / np.sqrt(len(vals)))
    np.testing.assert_allclose(covs[0], np.diag(sd**2))


def test_only_the_fixated_module_is_measured():
    """A fixation on one module leaves the others' covariance growing (Done-when)."""
    p = _perception(gaze="round-robin", growth=0.5)
    p.reset(("litter", "obstacle", "walkway"))
    _acquire(p)
    while p.gaze._turn % 3:  # next fixation: litter
        p.step(Q, truth=TRUTH)
    for _ in range(4):
        p.predict_motion(0.0, 0.0)  # standing still (TRUTH does not move): beliefs still drift
    before = {m: np.trace(c) for m, (_, c) in p.beliefs().items()}
    ps = p.step(Q, truth=TRUTH)
    after = {m: np.trace(c) for m, (_, c) in p.beliefs().items()}
    assert ps.fixated == "litter" and ps.measurement.seen
    assert after["litter"] < before["litter"]
    assert after["obstacle"] == before["obstacle"] and after["walkway"] == before["walkway"]
    for _ in range(3):
        p.predict_motion(0.1, 0.39)
        grown = {m: np.trace(c) for m, (_, c) in p.beliefs().items()}
        assert all(grown[m] > after[m] for m in grown)
        after = grown


def test_growth_scales_the_unattended_drift_and_noise_only_the_measurement():
    lo, hi = PerceptionConfig(growth=0.5).tracker_config(), PerceptionConfig(growth=2.0).tracker_config()
    assert hi.turn_sd_deg > lo.turn_sd_deg and hi.lateral_sd_m == pytest.approx(4 * lo.lateral_sd_m)
    assert PerceptionConfig(noise=3.0).tracker_config() == PerceptionConfig().tracker_config()
    spread = {}
    for g in (0.5, 2.0):
        p = Perception(PerceptionConfig(growth=g), rng=np.random.default_rng(5))
        p.reset(("walkway",))
        p.trackers["walkway"].reset(np.array([0.0, 0.0]), np.diag([1e-4, 1e-4]))
        for _ in range(6):
            p.predict_motion(0.0, 0.39)
        spread[g] = np.sqrt(p.beliefs()["walkway"][1][0, 0])
    assert spread[2.0] > 3 * spread[0.5]  # x4 growth error (+ the fixed avatar / bend terms)
    # growth 1: the offset s.d. reaches one 0.19 m bin within 1-3 unfixated steps
    bin_m, sd1 = 4.0 / 21, PerceptionConfig().lateral_sd_m
    assert 1 <= (bin_m / sd1) ** 2 <= 3


def test_states_are_the_discretised_truth_without_noise():
    p = _perception(noise=0.0, gaze="round-robin")
    p.reset(("litter", "obstacle", "walkway"), TRUTH)
    _acquire(p)
    s = p.states()
    assert s["litter"] == object_state(*NEAREST["litter"])
    assert s["obstacle"] == object_state(*NEAREST["obstacle"])
    assert s["walkway"] == walkway_state(*NEAREST["walkway"])


def test_walk_keeps_static_object_state_with_exact_efference_copy():
    p = _perception(noise=0.0, growth=0.0)
    obj, xy, heading = np.array([8.0, 1.0]), np.zeros(2), 0.0
    p.reset(("obstacle",))
    polar = np.array([np.hypot(*obj), np.arctan2(obj[1], obj[0])])
    _acquire(p, {"obstacle_objects": polar[None]})
    for turn in np.deg2rad([7.5, 7.5, 0, -15, 0, 15]):
        heading += turn
        xy = xy + 0.39 * np.array([np.cos(heading), np.sin(heading)])
        p.predict_motion(turn, 0.39)
    d = obj - xy
    truth = (np.hypot(*d), np.arctan2(d[1], d[0]) - heading)
    assert p.states()["obstacle"] == object_state(*truth)
    mean = p.beliefs()["obstacle"][0]
    np.testing.assert_allclose(ground_to_world([*mean, 0.0], xy, heading)[:2], obj, atol=1e-9)


class FakeVision:
    def __init__(self):
        self.calls = []

    def measure(self, name, rgb, intrinsics, cam_pos, cam_rot, *, heading_prior_rad=0.0,
                **window):
        self.calls.append((name, heading_prior_rad, window))
        return Measurement(value=NEAREST[name] + 0.01, covariance=np.eye(2) * 1e-3, seen=True)


def _xy(polar):
    return np.array([polar[0] * np.cos(polar[1]), polar[0] * np.sin(polar[1])])


def test_rendered_mode_looks_at_the_estimated_target():
    vision = FakeVision()
    p = Perception(PerceptionConfig(mode="rendered", gaze="round-robin"),
                   rng=np.random.default_rng(1), vision=vision)
    p.reset(("litter", "walkway"))
    p.trackers["litter"].reset(_xy(NEAREST["litter"]), np.eye(2) * 0.01)  # tracked, p_other 0
    p.trackers["walkway"].reset(NEAREST["walkway"], np.eye(2) * 0.01)
    targets = []

    def render_fn(name, target):
        targets.append((name, np.array(target)))
        return np.zeros((4, 4, 3), np.uint8), {}, np.zeros(3), np.eye(3)

    expect_litter = p.target_ground_xyz("litter")
    ps = p.step(Q, render_fn=render_fn, pose_world=(np.array([10.0, 2.0]), np.pi / 2))
    assert ps.fixated == "litter" and ps.image is not None and not ps.searched
    assert len(targets) == 1
    np.testing.assert_allclose(targets[0][1], [*_xy(NEAREST["litter"]), 0.25], atol=1e-9)
    np.testing.assert_allclose(targets[0][1], expect_litter)
    np.testing.assert_allclose(ps.target_world_xyz, [10 - expect_litter[1], 2 + expect_litter[0], 0.25])
    assert vision.calls[0][2]["fovea_rad"] == pytest.approx(np.deg2rad(PerceptionConfig().fovea_deg))
    p.step(Q, render_fn=render_fn)
    assert [c[0] for c in vision.calls] == ["litter", "walkway"]
    assert vision.calls[1][1] == pytest.approx(p.trackers["walkway"].mean[1], abs=0.2)


def test_rendered_search_turns_the_eye_to_what_the_periphery_saw():
    vision = FakeVision()
    p = Perception(PerceptionConfig(mode="rendered", gaze="round-robin"),
                   rng=np.random.default_rng(1), vision=vision)
    p.reset(("litter",))
    targets = []

    def render_fn(name, target):
        targets.append(np.array(target))
        return np.zeros((4, 4, 3), np.uint8), {}, np.zeros(3), np.eye(3)

    ps = p.step(Q, render_fn=render_fn)
    assert ps.searched and ps.outcome == "acquired" and len(targets) == 2
    assert "fovea_rad" not in vision.calls[0][2] and "fovea_rad" in vision.calls[1][2]
    # the second look goes to the peripheral detection (within its large error)
    err = np.linalg.norm(targets[1][:2] - _xy(NEAREST["litter"] + 0.01))
    assert err < 0.3 * NEAREST["litter"][0] + 0.5


def test_walkway_target_is_ahead_on_the_centre_line():
    p = _perception(noise=0.0)
    p.reset(("walkway",))
    p.trackers["walkway"].reset(np.array([0.5, 0.0]), None)
    np.testing.assert_allclose(p.target_ground_xyz("walkway"), [3.0, -0.5, 0.0], atol=1e-3)
    p.trackers["walkway"].reset(np.array([0.0, 0.2]), None)  # turned left of the walkway
    np.testing.assert_allclose(p.target_ground_xyz("walkway"),
                               [3 * np.cos(0.2), -3 * np.sin(0.2), 0.0], atol=1e-3)


def test_lost_litter_after_pickup_is_fixated_and_reacquired():
    p = _perception(gaze="uncertainty")
    rng = np.random.default_rng(2)
    q = {"litter": rng.normal(size=(441, 5)), "walkway": np.zeros((441, 5))}
    p.reset(("litter", "walkway"))
    p.trackers["litter"].reset(np.array([0.8, 0.0]), np.eye(2) * 0.01)
    p.trackers["walkway"].reset(NEAREST["walkway"], np.eye(2) * 0.01)
    p.predict_motion(0.0, 0.39)
    assert p.trackers["litter"].lost  # walked onto it: collected
    truth = {"litter_objects": np.array([[4.0, 0.5]]), "walkway": NEAREST["walkway"]}
    ps = p.step(q, truth=truth)
    assert ps.fixated == "litter" and ps.searched and ps.outcome == "acquired"
    assert not p.trackers["litter"].lost


def test_no_episode_starts_from_the_truth():
    """reset ignores the truth: every tracker starts lost, at its prior (Done-when)."""
    p = _perception(noise=0.0)
    p.reset(("litter", "obstacle", "walkway"), TRUTH)
    assert all(t.lost for t in p.trackers.values())
    assert p.states()["obstacle"] != object_state(*NEAREST["obstacle"])
    assert p.states()["walkway"] == walkway_state(0.0, 0.0)  # the prior, not the truth
    assert p.identity()["obstacle"] > 0.99  # an object may be anywhere in the field


def test_errors_are_one_line_value_errors():
    with pytest.raises(ValueError, match="mode='video'"):
        PerceptionConfig(mode="video")
    with pytest.raises(ValueError, match="gaze='x': must be one of uncertainty, round-robin, random"):
        PerceptionConfig(gaze="x")
    p = _perception()
    p.reset(("litter", "walkway"), TRUTH)
    with pytest.raises(ValueError, match="q_tables lacks"):
        p.step({"litter": Q["litter"]}, truth=TRUTH)
    with pytest.raises(ValueError, match="privileged mode needs"):
        p.step(Q, truth=None)
    p.reset(("litter",))
    with pytest.raises(ValueError, match="truth lacks 'litter_objects'"):
        p.step(Q, truth=NEAREST)
    with pytest.raises(ValueError, match="fovea_deg=0"):
        PerceptionConfig(fovea_deg=0)
    with pytest.raises(ValueError, match="gaze='clairvoyant': .* needs mode='privileged'"):
        PerceptionConfig(mode="rendered", gaze="clairvoyant")
    with pytest.raises(ValueError, match="active="):
        p.reset(("litter", "food"), TRUTH)
