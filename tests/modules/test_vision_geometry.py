"""Pinhole geometry of modules.vision.camera (pure numpy, no rendering)."""
import numpy as np
import pytest

from modules.vision.camera import (backproject, backproject_jacobian, camera_rotation,
                                   check_intrinsics, intrinsics_from_fovy, polar_from_xy,
                                   project)

INTR = intrinsics_from_fovy(width=128, height=96, fovy_deg=80.0)


def test_intrinsics_of_mujoco_fovy():
    assert INTR["fy"] == pytest.approx(48.0 / np.tan(np.deg2rad(40.0)))
    assert (INTR["cx"], INTR["cy"]) == (64.0, 48.0)
    with pytest.raises(ValueError, match="fovy_deg"):
        intrinsics_from_fovy(width=10, height=10, fovy_deg=180.0)
    with pytest.raises(ValueError, match="match the image"):
        check_intrinsics(INTR, (120, 160, 3))


def test_rotation_is_proper_and_looks_forward_down():
    rot = camera_rotation(pitch_deg=20.0, yaw_deg=10.0, roll_deg=3.0)
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    view = -rot[:, 2]
    assert view[2] == pytest.approx(-np.sin(np.deg2rad(20.0)))
    assert np.arctan2(view[1], view[0]) == pytest.approx(np.deg2rad(10.0))


def test_project_backproject_round_trip():
    rng = np.random.default_rng(0)
    pos = np.array([0.1, -0.05, 1.6])
    rot = camera_rotation(pitch_deg=22.0, yaw_deg=-4.0, roll_deg=1.5)
    pts = np.c_[rng.uniform(1.5, 20, 50), rng.uniform(-3, 3, 50), np.zeros(50)]
    uv = project(pts, INTR, pos, rot)
    xy, ok = backproject(uv[:, 0], uv[:, 1], INTR, pos, rot)
    assert ok.all()
    np.testing.assert_allclose(xy, pts[:, :2], atol=1e-9)
    # a point at the principal axis lands in the image centre; sky pixels are invalid
    rot0 = camera_rotation(pitch_deg=20.0)
    c = pos + 5.0 * -rot0[:, 2]
    np.testing.assert_allclose(project(c, INTR, pos, rot0)[0], [64.0, 48.0], atol=1e-9)
    _, ok = backproject([64.0], [1.0], INTR, pos, rot0)
    assert not ok[0]


def test_jacobian_matches_finite_differences_and_grows_with_range():
    pos, rot = np.array([0.0, 0.0, 1.6]), camera_rotation(pitch_deg=20.0, roll_deg=2.0)
    u, v = np.array([30.0, 64.0, 100.0]), np.array([80.0, 50.0, 40.0])
    jac = backproject_jacobian(u, v, INTR, pos, rot)
    h = 1e-4
    for k, (du, dv) in enumerate(((h, 0.0), (0.0, h))):
        a, _ = backproject(u + du, v + dv, INTR, pos, rot)
        b, _ = backproject(u - du, v - dv, INTR, pos, rot)
        np.testing.assert_allclose(jac[:, :, k], (a - b) / (2 * h), rtol=1e-5, atol=1e-9)
    size = np.linalg.norm(jac, axis=(1, 2))
    assert size[0] < size[1] < size[2]  # higher rows -> farther -> larger errors


def test_polar_convention_positive_left():
    polar, cov = polar_from_xy([[2.0, 2.0], [3.0, -1.0]], np.tile(np.eye(2) * 0.01, (2, 1, 1)))
    assert polar[0, 1] == pytest.approx(np.pi / 4) and polar[1, 1] < 0
    assert polar[0, 0] == pytest.approx(np.sqrt(8))
    assert cov[0, 0, 0] == pytest.approx(0.01) and cov[0, 1, 1] == pytest.approx(0.01 / 8)


def test_ground_range_matches_backprojection():
    from modules.vision.camera import ground_range
    pos, rot = np.array([0.1, 0.0, 1.6]), camera_rotation(pitch_deg=10.0, roll_deg=5.0)
    rng = ground_range(INTR, pos, rot)
    v, u = np.mgrid[0:96, 0:128] + 0.5
    xy, ok = backproject(u.ravel(), v.ravel(), INTR, pos, rot)
    assert ok.any() and (~ok).any()
    np.testing.assert_array_equal(np.isfinite(rng).ravel(), ok)
    np.testing.assert_allclose(rng.ravel()[ok], np.hypot(*(xy[ok] - pos[:2]).T), rtol=1e-9)
