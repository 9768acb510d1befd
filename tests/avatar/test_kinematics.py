"""Pure root motion (avatar.kinematics) against the MuJoCo avatar, and the skeleton puppet."""
import math

import numpy as np
import pytest

from avatar.floor_scene import build_floor_physics
from avatar.kinematics import advance_root, body_heading
from avatar.puppet import SkeletonPuppet
from avatar.walker import Avatar, AvatarConfig
from modules.frames import wrap_angle


def test_advance_root_hand_computed_step():
    cfg = AvatarConfig(speed_m_s=1.0, step_s=0.5, path_substeps=2, stride_period_s=2.0)
    heading, path, phase = advance_root(np.array([[1.0, 2.0]]), np.array([0.0]),
                                        np.array([0.9]), np.array([90.0]), cfg)
    assert heading[0] == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(path[0], [[1.0, 2.0], [1.0, 2.25], [1.0, 2.5]], atol=1e-15)
    assert phase[0] == pytest.approx(0.15)   # 0.9 + 0.5 / 2.0, wrapped


def test_advance_root_wraps_heading_to_minus_pi_pi():
    cfg = AvatarConfig()
    heading, _, _ = advance_root(np.zeros((2, 2)), np.array([3.0, -3.0]), np.zeros(2),
                                 np.array([30.0, -30.0]), cfg)
    np.testing.assert_allclose(heading, wrap_angle(np.array([3.0, -3.0]) + np.radians([30, -30])))
    assert np.all(np.abs(heading) <= math.pi)


def test_body_heading_is_bit_identical_to_the_physics_heading():
    avatar = Avatar()
    physics = build_floor_physics(avatar)
    rng = np.random.default_rng(0)
    headings = wrap_angle(rng.uniform(-4, 4, 1500))
    mujoco_says = []
    for h in headings:
        avatar.reset(physics, xy=np.zeros(2), heading_rad=float(h))
        mujoco_says.append(avatar.heading_rad(physics))
    mujoco_says = np.array(mujoco_says)
    assert np.array_equal(body_heading(headings), mujoco_says)
    assert (mujoco_says != headings).sum() > 100   # the round trip does move the last bit


def test_avatar_step_path_matches_advance_root():
    avatar = Avatar()
    physics = build_floor_physics(avatar)
    avatar.reset(physics, xy=np.array([0.5, -0.25]), heading_rad=0.3)
    info = avatar.step(physics, 7.5, np.random.default_rng(1))
    _, path, _ = advance_root(np.array([[0.5, -0.25]]), np.array([0.3]), np.zeros(1),
                              np.array([info.heading_change_deg]), avatar.config)
    assert np.array_equal(info.path_xy, path[0])
    assert np.array_equal(avatar.xy(physics), path[0, -1])


def test_puppet_poses_the_bodies_exactly_as_the_walking_avatar():
    avatar = Avatar()
    physics = build_floor_physics(avatar)
    avatar.reset(physics, xy=np.array([2.0, 1.0]), heading_rad=-0.4)
    puppet = SkeletonPuppet(avatar.config)
    bodies = avatar.walker.mjcf_model.find_all("body")
    rng = np.random.default_rng(2)
    for _ in range(5):
        avatar.step(physics, float(rng.choice([-15, 0, 15])), rng)
        body_xyz, head_xyz = puppet.pose(xy=avatar._xy, heading_rad=avatar._heading_rad,
                                         phase=avatar.gait_phase, amplitude=1.0)
        assert np.array_equal(body_xyz, physics.bind(bodies).xpos)
        assert np.array_equal(head_xyz, avatar.head_xyz(physics))
    assert puppet.parents[0] == -1 and (puppet.parents[1:] >= 0).all()
