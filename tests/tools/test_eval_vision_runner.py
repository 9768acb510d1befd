"""The evaluation runner's pieces: ground truth from segmentation, determinism, targets."""
import numpy as np
import pytest

from tools.experiments.eval_vision import (EvalVisionConfig, _frame_score, picked_other, prop_geoms,
                               summarise, targets_block, visible_truth, walk_scenes)


@pytest.fixture(scope="module")
def scene():
    from avatar.camera import EgoCamera, apply_fast_render_settings
    from scenes import make_env

    env = make_env("default", seed=3)
    env.reset()
    apply_fast_render_settings(env.physics.model)
    cam = EgoCamera(env.physics, env.task.avatar, segmentation=True)
    names = [env.physics.model.id2name(g, "geom") or "" for g in range(env.physics.model.ngeom)]
    geoms = {k: prop_geoms(env, k) for k in ("litter", "obstacle")}
    geoms["walkway"] = np.array([g for g, n in enumerate(names) if n.startswith("walkway/")])
    yield env, cam, geoms
    cam.close()


@pytest.mark.render
def test_truth_is_the_nearest_visible_object_and_nothing_in_the_sky(scene):
    from scenes import layout as layout_lib

    env, cam, geoms = scene
    avatar, physics, layout = env.task.avatar, env.physics, env.task.arena.layout
    for _ in range(8):
        env.step(2)
    avatar.look_ahead(physics)
    truth = visible_truth(env, cam.render_segmentation(), geoms)
    np.testing.assert_allclose(truth["walkway"], env.task.ground_truth(physics)["walkway"])
    for kind, objs in (("litter", layout.litter_xy), ("obstacle", layout.obstacle_xy)):
        d, a = truth[kind]
        assert np.isfinite(d)
        dist, ang = layout_lib.egocentric(avatar.xy(physics), avatar.heading_rad(physics), objs)
        k = int(np.argmin(np.abs(dist - d)))
        assert abs(dist[k] - d) < 1e-9 and abs(ang[k] - a) < 1e-9
        # it is in the picture: it projects into the image (in front, within the borders)
        uv = cam.project(np.r_[objs[k], 0.25])
        assert uv is not None and -20 < uv[0] < cam.width + 20
        # no object strictly nearer is in front of the camera within the view
        nearer = np.flatnonzero(dist < d - 1e-9)
        for j in nearer:
            p = cam.project(np.r_[objs[j], 0.25])
            visible_centre = p is not None and 0 <= p[0] < cam.width and 0 <= p[1] < cam.height
            assert not visible_centre, (kind, j)
    # straight up: only sky, nothing to see
    avatar.look_at(physics, np.r_[avatar.xy(physics) + [0.3, 0.0], 60.0])
    sky = visible_truth(env, cam.render_segmentation(), geoms)
    assert all(np.isnan(v).all() for v in sky.values()), sky
    avatar.look_ahead(physics)


@pytest.mark.render
def test_same_seed_same_measurements_other_seed_other_scenes():
    cfg = EvalVisionConfig(scenes=1, frames=4, seed=11, sheet_frames=4)
    a, cost, seeds_a = walk_scenes(cfg, progress=False)
    b, _, seeds_b = walk_scenes(cfg, progress=False)
    assert seeds_a == seeds_b
    for k in ("litter", "obstacle", "walkway"):
        np.testing.assert_array_equal(a.truth[k], b.truth[k])
        np.testing.assert_array_equal(a.est[k], b.est[k])
    np.testing.assert_array_equal(a.gaze, b.gaze)
    _, _, seeds_c = walk_scenes(EvalVisionConfig(scenes=1, frames=1, seed=12), progress=False)
    assert seeds_c != seeds_a
    rep = summarise(cfg, a, cost, seeds_a)
    assert rep["n_frames"] == 4 and len(a.sheet_items()) == 4
    assert rep["cost"]["render_ms"] > 0


def _block(**metrics):
    return {"n": 10, **metrics}


def test_targets_pass_and_fail_at_the_thresholds():
    report = {
        "litter": {"fov_within_10m": _block(bin_within_1=0.95, angle_error_deg_median=2.0)},
        "obstacle": {"fov_within_10m": _block(bin_within_1=0.949, angle_error_deg_median=2.01)},
        "walkway": _block(offset_error_m_median=0.15, heading_error_deg_median=None),
    }
    t = targets_block(report)
    assert t["litter_bin_within_1"]["pass"] and t["litter_angle_error_deg_median"]["pass"]
    assert not t["obstacle_bin_within_1"]["pass"]
    assert not t["obstacle_angle_error_deg_median"]["pass"]
    assert t["walkway_offset_error_m_median"]["pass"]
    assert not t["walkway_heading_error_deg_median"]["pass"]  # nothing measured = not met
    assert t["obstacle_bin_within_1"]["measured"] == 0.949
    assert t["obstacle_bin_within_1"]["margin"] == pytest.approx(-0.001)
    assert t["litter_angle_error_deg_median"]["margin"] == pytest.approx(0.0)
    assert t["walkway_heading_error_deg_median"]["margin"] is None


def test_picked_other_names_the_gap_to_the_object_the_estimate_matches():
    visible = np.array([[3.0, 0.3], [3.2, -0.3], [8.0, 0.0]])  # nearest first
    assert np.isnan(picked_other(np.array([3.05, 0.29]), visible))       # the right one
    assert picked_other(np.array([3.1, -0.31]), visible) == pytest.approx(0.2)
    assert picked_other(np.array([7.5, 0.01]), visible) == pytest.approx(5.0)
    assert np.isnan(picked_other(np.array([9.0, 1.0]), visible[:1]))     # nothing else visible


def test_frame_score_flags_misses_and_large_errors():
    truth = {"litter": np.array([3.0, 0.1]), "obstacle": np.array([30.0, 0.0]),
             "walkway": np.array([0.1, 0.0])}
    good = {"litter": np.array([3.0, 0.1 + np.deg2rad(1.0)]), "obstacle": np.zeros(2),
            "walkway": np.array([0.1, 0.0])}
    seen = {"litter": True, "obstacle": False, "walkway": True}
    assert _frame_score(good, seen, truth) == pytest.approx(0.5)  # 1 deg of 2 deg
    assert _frame_score(good, {**seen, "litter": False}, truth) > 5
    assert _frame_score({**good, "walkway": np.array([0.4, 0.0])}, seen, truth) > 1.9


def test_config_rejects_bad_values_naming_the_field():
    for kwargs, field in (({"scenes": 0}, "scenes"), ({"frames": 326}, "frames"),
                          ({"width": 2}, "width"), ({"sheet_frames": 0}, "sheet_frames"),
                          ({"seed": -1}, "seed")):
        with pytest.raises(ValueError, match=field):
            EvalVisionConfig(**kwargs)
