"""modules.frames: the one wrap_angle and the avatar ground frame."""
import math

import numpy as np

from modules.frames import ground_to_world, pose_in_ground, wrap_angle, yaw_matrix


def test_wrap_angle_range_and_hand_values():
    w = wrap_angle(np.array([-math.pi, math.pi, 3 * math.pi, -0.1, 7.0]))
    np.testing.assert_allclose(w, [math.pi, math.pi, math.pi, -0.1, 7.0 - 2 * math.pi])
    assert isinstance(wrap_angle(0.5), float)


def test_wrap_angle_keeps_values_inside_bit_exact():
    a = np.random.default_rng(0).uniform(-math.pi, math.pi, 1000)[1:]
    assert np.array_equal(wrap_angle(a), a)
    np.testing.assert_allclose(wrap_angle(a + 4 * math.pi), a, rtol=0, atol=1e-13)


def test_ground_to_world_and_back():
    xy, heading = np.array([2.0, -1.0]), math.radians(90.0)
    # 1 m ahead of an avatar facing +y is world (2, 0)
    np.testing.assert_allclose(ground_to_world([1.0, 0.0, 0.3], xy, heading), [2.0, 0.0, 0.3],
                               atol=1e-12)
    pos, rot = pose_in_ground(np.array([2.0, 0.0, 1.5]), yaw_matrix(heading), xy, heading)
    np.testing.assert_allclose(pos, [1.0, 0.0, 1.5], atol=1e-12)
    np.testing.assert_allclose(rot, np.eye(3), atol=1e-12)
