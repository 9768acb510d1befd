"""The pure batched kinematics and ground truth of modules.irl equal scenes.layout's, and the
estimated module models behave as the walkway's geometry says."""
import math

import numpy as np
import pytest

from modules.constants import ACTIONS_DEG, N_ACTIONS
from modules.discretize import object_state, walkway_state
from modules.irl import kinematics as kin
from modules.irl.model import ModelConfig, estimate_models
from scenes import layout as lay


@pytest.fixture(scope="module")
def worlds_and_layouts():
    rng = np.random.default_rng(0)
    layouts = [lay.generate_layout(lay.LayoutConfig(max_turn_deg=15.0), rng) for _ in range(3)]
    return kin.Worlds.from_layouts(layouts), layouts


def test_batched_ground_truth_is_bit_equal_to_the_layout_functions(worlds_and_layouts):
    worlds, layouts = worlds_and_layouts
    rng = np.random.default_rng(1)
    k = 40
    xy = np.stack([np.c_[rng.uniform(-5, 155, k), rng.uniform(-6, 6, k)] for _ in layouts])
    heading = rng.uniform(-4, 4, (len(layouts), k))
    present = (rng.random((len(layouts), k, worlds.litter_xy.shape[1])) < 0.6) & worlds.litter_valid[:, None]
    for field in (math.pi, math.pi / 2):
        truth = kin.ground_truth(worlds, xy, heading, present, field)
        on = kin.on_walkway(worlds, xy)
        for b, layout in enumerate(layouts):
            n = len(layout.litter_xy)
            for i in range(k):
                d, a, _ = lay.nearest_object(xy[b, i], heading[b, i], layout.litter_xy,
                                             present[b, i, :n], field)
                assert (truth["litter"][0][b, i], truth["litter"][1][b, i]) == (d, a)
                d, a, _ = lay.nearest_object(xy[b, i], heading[b, i], layout.obstacle_xy, None, field)
                assert (truth["obstacle"][0][b, i], truth["obstacle"][1][b, i]) == (d, a)
                assert (truth["walkway"][0][b, i], truth["walkway"][1][b, i]) == layout.walkway_pose(
                    xy[b, i], heading[b, i])
                assert on[b, i] == layout.on_walkway(xy[b, i])
    st = kin.states(truth)
    np.testing.assert_array_equal(st["walkway"], walkway_state(*truth["walkway"]))
    np.testing.assert_array_equal(st["litter"], object_state(*truth["litter"]))


def test_move_turns_then_walks_0_39_m():
    heading, path = kin.move(np.zeros((1, 1, 2)), np.zeros((1, 1)), np.full((1, 1), 15.0),
                             np.full((1, 1), 0.5))
    assert heading[0, 0] == pytest.approx(math.radians(15.5))
    np.testing.assert_allclose(path[0, 0, -1], 0.39 * np.array([math.cos(math.radians(15.5)),
                                                                 math.sin(math.radians(15.5))]))
    assert path.shape == (1, 1, 11, 2)
    np.testing.assert_allclose(np.diff(path[0, 0], axis=0), np.broadcast_to(path[0, 0, 1] - path[0, 0, 0], (10, 2)),
                               atol=1e-12)


def test_hits_equal_the_brute_force_over_path_points():
    rng = np.random.default_rng(2)
    xy, heading = rng.uniform(-1, 1, (2, 30, 2)), rng.uniform(-3, 3, (2, 30))
    _, path = kin.move(xy, heading, rng.choice(ACTIONS_DEG, (2, 30)), rng.normal(0, 1, (2, 30)))
    objects = rng.uniform(-1.5, 1.5, (2, 25, 2))
    brute = (np.linalg.norm(path[:, :, :, None, :] - objects[:, None, None], axis=-1) < 0.45).any(2)
    np.testing.assert_array_equal(kin.hits(path, objects, 0.45), brute)
    assert brute.any() and not brute.all()


def test_motion_defaults_are_the_avatars():
    walker = pytest.importorskip("avatar.walker")
    cfg, pure = walker.AvatarConfig(), kin.Motion()
    for name in ("speed_m_s", "step_s", "heading_noise_var_deg2", "path_substeps", "body_radius_m"):
        assert getattr(pure, name) == getattr(cfg, name), name


@pytest.fixture(scope="module")
def small_models():
    return estimate_models(lay.LayoutConfig(), ModelConfig(layouts=6, poses_per_layout=1500, seed=3))


def test_models_are_seeded_and_normalised(small_models):
    again = estimate_models(lay.LayoutConfig(), ModelConfig(layouts=6, poses_per_layout=1500, seed=3))
    other = estimate_models(lay.LayoutConfig(), ModelConfig(layouts=6, poses_per_layout=1500, seed=4))
    for m, model in small_models.items():
        np.testing.assert_array_equal(model.transitions, again[m].transitions)
        np.testing.assert_allclose(model.transitions.sum(-1), 1.0)
        assert model.transitions.shape == (441, N_ACTIONS, 441)
        assert not np.array_equal(model.counts, other[m].counts)


def test_models_follow_the_geometry(small_models):
    centre = 10  # the angle / heading bin straight ahead
    litter, obstacle, walk = (small_models[m] for m in ("litter", "obstacle", "walkway"))
    # an object 0.36-0.84 m straight ahead (distance bins 2, 3) is within the 0.45 m reach
    # of the path whatever the action: litter picked up, obstacle hit
    reach = [d * 21 + centre for d in (2, 3)]
    assert all(litter.counts[s, 0] > 0 for s in reach)
    assert all((litter.reward[s] >= 0.9).all() for s in reach)
    assert all((obstacle.reward[s] <= 0.1).all() for s in reach if obstacle.counts[s, 0])
    # 1.5-1.9 m ahead (bin 6): out of reach this step, whatever the action
    s6 = 6 * 21 + centre
    assert (obstacle.reward[s6] == 1.0).all() and (litter.reward[s6] == 0.0).all()
    # walkway: centred and aligned stays on it; 1.8-2 m to the side (offset bin 0) is off it
    assert (walk.reward[centre * 21 + centre] == 1.0).all()
    assert (walk.reward[0 * 21 + centre] == 0.0).all()
    # an object 1.9-2.4 m straight ahead (bin 7) gets nearer (a smaller bin) when walking on
    assert litter.counts[7 * 21 + centre, 2] >= 5
    assert litter.transitions[7 * 21 + centre, 2, : 7 * 21].sum() > 0.5
