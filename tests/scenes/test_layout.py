"""Pure layout generation and ground truth (numpy only, milliseconds)."""
import math

import numpy as np
import pytest

from scenes import layout as lay
from scenes.layout import (LayoutConfig, egocentric, generate_layout, make_centerline,
                           nearest_object, on_walkway, walkway_pose)


def _layout(seed, **kw):
    return generate_layout(LayoutConfig(**kw), np.random.default_rng(seed))


def test_same_seed_identical_different_seed_differs():
    a, b, c = _layout(7), _layout(7), _layout(8)
    for name in ("centerline", "litter_xy", "obstacle_xy", "start_xy"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert (a.litter_xy.shape != c.litter_xy.shape
            or not np.allclose(a.litter_xy, c.litter_xy))


@pytest.mark.parametrize("seed", range(5))
def test_counts_in_range_and_separation_kept(seed):
    cfg = LayoutConfig(litter_count=(35, 40), obstacle_count=(30, 33), max_turn_deg=10.0)
    lay = generate_layout(cfg, np.random.default_rng(seed))
    assert 35 <= len(lay.litter_xy) <= 40 and 30 <= len(lay.obstacle_xy) <= 33
    pts = np.concatenate([lay.litter_xy, lay.obstacle_xy])
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(len(pts)) * 1e9
    assert d.min() >= cfg.min_separation_m
    # every object within the placement band of the centre line
    for p in pts:
        offset, _ = walkway_pose(lay.centerline, p, 0.0)
        assert abs(offset) <= cfg.band_m + 1e-9


def test_counts_drawn_across_whole_range():
    seen = {len(_layout(s, litter_count=(2, 4), obstacle_count=(0, 0)).litter_xy) for s in range(40)}
    assert seen == {2, 3, 4}


def test_default_walkway_is_long_enough_and_straight():
    lay = _layout(0)
    seg = np.linalg.norm(np.diff(lay.centerline, axis=0), axis=1).sum()
    assert seg == pytest.approx(150.0)
    assert seg > 325 * 0.3 * 1.3 + lay.start_xy[0]
    np.testing.assert_allclose(lay.centerline[:, 1], 0.0)
    np.testing.assert_allclose(lay.start_xy, [1.0, 0.0])
    assert lay.start_heading == 0.0


def test_turns_stay_within_max_heading():
    cfg = LayoutConfig(max_turn_deg=15.0, max_heading_deg=20.0)
    line = make_centerline(cfg, np.random.default_rng(3))
    yaw = np.degrees(np.arctan2(*np.diff(line, axis=0).T[::-1]))
    assert np.abs(yaw).max() <= 20.0 + 1e-9 and np.ptp(yaw) > 1.0


def test_egocentric_sign_convention():
    # avatar at origin facing +y: an object at +x is to the RIGHT (negative angle)
    dist, ang = egocentric(np.zeros(2), math.pi / 2, np.array([[2.0, 0.0], [0.0, -3.0], [-1.0, 1.0]]))
    np.testing.assert_allclose(dist, [2.0, 3.0, math.sqrt(2)])
    np.testing.assert_allclose(ang, [-math.pi / 2, math.pi, math.pi / 4])


def test_nearest_object_respects_present_mask():
    objs = np.array([[1.0, 0.0], [5.0, 0.0]])
    assert nearest_object(np.zeros(2), 0.0, objs)[2] == 0
    d, a, i = nearest_object(np.zeros(2), 0.0, objs, present=np.array([False, True]))
    assert (d, a, i) == (5.0, 0.0, 1)
    d, a, i = nearest_object(np.zeros(2), 0.0, objs, present=np.zeros(2, bool))
    assert math.isinf(d) and i == -1


def test_walkway_pose_and_on_walkway():
    line = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 10.0]])
    off, head = walkway_pose(line, np.array([5.0, 0.7]), 0.2)
    assert off == pytest.approx(0.7) and head == pytest.approx(0.2)
    off, head = walkway_pose(line, np.array([15.0, 5.0 - 1.0]), math.pi / 4)  # right of 2nd piece
    assert off == pytest.approx(-1 / math.sqrt(2)) and head == pytest.approx(0.0)
    pts = np.array([[5.0, 0.9], [5.0, 1.1], [-0.5, 0.0], [20.5, 10.0], [10.0, 0.0]])
    np.testing.assert_array_equal(on_walkway(line, 2.0, pts), [True, False, False, False, True])
    assert on_walkway(line, 2.0, np.array([5.0, -0.5])).shape == ()


@pytest.mark.parametrize("kw", [dict(litter_count=(5, 3)), dict(width_m=0.0),
                                dict(min_separation_m=0.1), dict(length_m=5.0),
                                dict(max_heading_deg=95.0)])
def test_bad_config_raises_naming_field(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        LayoutConfig(**kw)


def test_impossible_placement_is_a_value_error():
    with pytest.raises(ValueError, match="cannot place"):
        _layout(0, length_m=10.0, litter_count=(60, 60), band_m=0.5)


def test_nearest_object_in_a_field_of_view():
    # behind (1 m), at 60 deg left (2 m), straight ahead (3 m); heading +x
    objs = np.array([[-1.0, 0.0], [1.0, np.sqrt(3.0)], [3.0, 0.0]])
    assert nearest_object(np.zeros(2), 0.0, objs)[2] == 0                      # all
    assert nearest_object(np.zeros(2), 0.0, objs, None, np.pi / 2)[2] == 1     # ahead
    d, a, i = nearest_object(np.zeros(2), 0.0, objs, None, np.radians(45.0))
    assert i == 2 and d == 3.0 and a == 0.0
    present = np.array([True, False, True])
    assert nearest_object(np.zeros(2), 0.0, objs, present, np.pi / 2)[2] == 2
    assert nearest_object(np.zeros(2), np.pi, objs, present, np.pi / 2)[2] == 0  # turned round


# --- curved walkways: ground truth at bends (issue 17), hand-computed -----------------------
_L_TURN = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])   # 10 m east, then 90 deg left


@pytest.mark.parametrize("xy, yaw_deg, offset, heading_deg", [
    ((5.0, 0.5), 0.0, 0.5, 0.0),                    # on the first piece, left of it
    ((10.5, 5.0), 90.0, -0.5, 0.0),                 # on the second piece, right of it
    ((11.0, -1.0), 0.0, -math.sqrt(2), -45.0),      # outer side of the bend: arc tangent 45 deg
    ((10.0 + math.sqrt(3) / 2, -0.5), 60.0, -1.0, 0.0),  # arc point at 30 deg: tangent 60 deg
    ((10.0, 0.0), 45.0, 0.0, 0.0),                  # on the vertex: the bisector
    ((9.5, 0.4), 0.0, 0.4, 0.0),                    # inner side, nearer the first piece
])
def test_walkway_pose_on_a_bend_hand_computed(xy, yaw_deg, offset, heading_deg):
    got = lay.walkway_pose(_L_TURN, np.array(xy), math.radians(yaw_deg))
    assert got[0] == pytest.approx(offset, abs=1e-12)
    assert math.degrees(got[1]) == pytest.approx(heading_deg, abs=1e-9)


def test_heading_truth_is_continuous_round_the_outer_side_of_a_bend():
    # walking the outer edge of the bend's arc (radius 1 m round the vertex) tangentially,
    # the true heading stays 0 and the offset -1 m all the way from piece to piece
    for a in np.linspace(-90.0, 0.0, 19):
        xy = np.array([10.0, 0.0]) + np.array([math.cos(math.radians(a)), math.sin(math.radians(a))])
        offset, heading = lay.walkway_pose(_L_TURN, xy, math.radians(a + 90.0))
        assert offset == pytest.approx(-1.0) and heading == pytest.approx(0.0, abs=1e-9)
