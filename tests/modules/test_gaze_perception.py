"""Perception: privileged noise, one measurement per step, gaze targets, rendered-mode plumbing."""
import numpy as np
import pytest

from modules.discretize import object_state, walkway_state
from modules.frames import ground_to_world
from modules.perception.core import Perception, PerceptionConfig
from modules.perception.measurement import Measurement

TRUTH = {"litter": np.array([5.0, 0.3]), "obstacle": np.array([3.0, -0.4]),
         "walkway": np.array([0.5, 0.1])}
Q = {m: np.zeros((441, 5)) for m in TRUTH}


def _perception(**kw):
    return Perception(PerceptionConfig(**kw), rng=np.random.default_rng(0))


def test_privileged_noise_matches_config_and_covariance():
    p = _perception(noise=2.0, gaze="round-robin")
    p.reset(("obstacle",), TRUTH)
    vals, covs = [], []
    for _ in range(3000):
        vals.append(p.step(Q, truth=TRUTH).measurement.value)
        covs.append(p.step(Q, truth=TRUTH).measurement.covariance)
    c = PerceptionConfig()
    sd = 2.0 * np.array([c.distance_sd_m + c.distance_sd_frac * 3.0, np.deg2rad(c.angle_sd_deg)])
    np.testing.assert_allclose(np.std(vals, axis=0), sd, rtol=0.05)
    assert np.all(np.abs(np.mean(vals, axis=0) - TRUTH["obstacle"]) < 4 * sd / np.sqrt(3000))
    np.testing.assert_allclose(covs[0], np.diag(sd**2))


def test_only_the_fixated_module_is_measured():
    p = _perception(gaze="round-robin")
    p.reset(("litter", "obstacle", "walkway"), TRUTH)
    for _ in range(4):
        p.predict_motion(0.0, 0.39)
    before = {m: np.trace(c) for m, (_, c) in p.beliefs().items()}
    ps = p.step(Q, truth=TRUTH)
    after = {m: np.trace(c) for m, (_, c) in p.beliefs().items()}
    assert ps.fixated == "litter"
    assert after["litter"] < before["litter"]
    assert after["obstacle"] == before["obstacle"] and after["walkway"] == before["walkway"]
    p.predict_motion(0.1, 0.39)
    grown = {m: np.trace(c) for m, (_, c) in p.beliefs().items()}
    assert all(grown[m] > after[m] for m in grown)


def test_states_are_the_discretised_truth_without_noise():
    p = _perception(noise=0.0)
    p.reset(("litter", "obstacle", "walkway"), TRUTH)
    s = p.states()
    assert s["litter"] == object_state(*TRUTH["litter"])
    assert s["obstacle"] == object_state(*TRUTH["obstacle"])
    assert s["walkway"] == walkway_state(*TRUTH["walkway"])


def test_walk_keeps_static_object_state_with_exact_efference_copy():
    p = _perception(noise=0.0)
    obj, xy, heading = np.array([8.0, 1.0]), np.zeros(2), 0.0
    p.reset(("obstacle",), {"obstacle": np.array([np.hypot(*obj), np.arctan2(obj[1], obj[0])])})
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

    def measure(self, name, rgb, intrinsics, cam_pos, cam_rot, *, heading_prior_rad=0.0):
        self.calls.append((name, heading_prior_rad))
        return Measurement(value=TRUTH[name] + 0.01, covariance=np.eye(2) * 1e-3, seen=True)


def test_rendered_mode_looks_at_the_estimated_target():
    vision = FakeVision()
    p = Perception(PerceptionConfig(mode="rendered", gaze="round-robin"),
                   rng=np.random.default_rng(1), vision=vision)
    p.reset(("litter", "walkway"), TRUTH)
    targets = {}

    def render_fn(name, target):
        targets[name] = np.array(target)
        return np.zeros((4, 4, 3), np.uint8), {}, np.zeros(3), np.eye(3)

    expect_litter = p.target_ground_xyz("litter")
    ps = p.step(Q, render_fn=render_fn, pose_world=(np.array([10.0, 2.0]), np.pi / 2))
    assert ps.fixated == "litter" and ps.image is not None
    d, a = TRUTH["litter"]
    np.testing.assert_allclose(targets["litter"], [d * np.cos(a), d * np.sin(a), 0.25], atol=0.5)
    np.testing.assert_allclose(targets["litter"], expect_litter)
    np.testing.assert_allclose(ps.target_world_xyz, [10 - expect_litter[1], 2 + expect_litter[0], 0.25])
    p.step(Q, render_fn=render_fn)
    assert [c[0] for c in vision.calls] == ["litter", "walkway"]
    assert vision.calls[1][1] == pytest.approx(p.trackers["walkway"].mean[1], abs=0.2)


def test_walkway_target_is_ahead_on_the_centre_line():
    p = _perception(noise=0.0)
    p.reset(("walkway",), {"walkway": np.array([0.5, 0.0])})
    np.testing.assert_allclose(p.target_ground_xyz("walkway"), [3.0, -0.5, 0.0], atol=1e-3)
    p.reset(("walkway",), {"walkway": np.array([0.0, 0.2])})  # turned left of the walkway
    np.testing.assert_allclose(p.target_ground_xyz("walkway"),
                               [3 * np.cos(0.2), -3 * np.sin(0.2), 0.0], atol=1e-3)


def test_lost_litter_after_pickup_is_fixated_and_reacquired():
    p = _perception(gaze="uncertainty")
    rng = np.random.default_rng(2)
    q = {"litter": rng.normal(size=(441, 5)), "walkway": np.zeros((441, 5))}
    p.reset(("litter", "walkway"), {"litter": np.array([0.8, 0.0]), "walkway": TRUTH["walkway"]})
    p.predict_motion(0.0, 0.39)
    assert p.trackers["litter"].lost  # walked onto it: collected
    ps = p.step(q, truth={"litter": np.array([4.0, 0.5]), "walkway": TRUTH["walkway"]})
    assert ps.fixated == "litter" and not p.trackers["litter"].lost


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
    with pytest.raises(ValueError, match="active="):
        p.reset(("litter", "food"), TRUTH)
