"""Kinematic walking of the CMU humanoid: upright pose, headings, distances, gait."""
import math

import numpy as np
import pytest

from avatar import gait
from avatar.floor_scene import build_floor_physics
from avatar.walker import Avatar, AvatarConfig

ACTIONS_DEG = (-15.0, -7.5, 0.0, 7.5, 15.0)


def _walker(config=AvatarConfig(), heading_rad=0.0):
    avatar = Avatar(config)
    physics = build_floor_physics(avatar)
    avatar.reset(physics, xy=np.array([0.5, -0.25]), heading_rad=heading_rad)
    return avatar, physics


def _xpos(physics, body):
    return physics.named.data.xpos[f"walker/{body}"].copy()


def _lowest_walker_z(physics, avatar):
    """Lowest point of every walker geom (bounding-sphere approximation is too loose,
    so use the exact capsule/sphere extents; ellipsoids/boxes by their largest size)."""
    ids = avatar.geom_ids(physics)
    model, data = physics.model, physics.data
    low = []
    for i in ids:
        size, z = model.geom_size[i], data.geom_xpos[i, 2]
        axis_z = abs(data.geom_xmat[i, 8])
        if model.geom_type[i] == 3:  # capsule
            low.append(z - axis_z * size[1] - size[0])
        elif model.geom_type[i] == 2:  # sphere
            low.append(z - size[0])
        else:
            low.append(z - np.max(size))
    return min(low)


def test_upright_after_reset():
    avatar, physics = _walker(heading_rad=1.0)
    pelvis, head = _xpos(physics, "root"), _xpos(physics, "head")
    # The CMU humanoid is ~1.9 m tall; its root (lower back) stands at ~1.19 m.
    assert 0.9 < pelvis[2] < 1.25
    assert head[2] - pelvis[2] > 0.55
    assert np.linalg.norm(head[:2] - pelvis[:2]) < 0.15  # not leaning or lying
    np.testing.assert_allclose(avatar.xy(physics), [0.5, -0.25], atol=1e-9)
    assert avatar.heading_rad(physics) == pytest.approx(1.0, abs=1e-9)
    # Standing: both feet on the ground, close to each other.
    assert abs(_lowest_walker_z(physics, avatar)) < 2e-3
    assert _xpos(physics, "lfoot")[2] == pytest.approx(_xpos(physics, "rfoot")[2], abs=5e-3)


def test_heading_changes_match_commands_within_noise():
    avatar, physics = _walker()
    rng = np.random.default_rng(3)
    errors, measured = [], []
    for k in range(300):
        command = ACTIONS_DEG[k % 5]
        before = avatar.heading_rad(physics)
        info = avatar.step(physics, command, rng)
        change = math.degrees((avatar.heading_rad(physics) - before + math.pi) % (2 * math.pi) - math.pi)
        measured.append(change - info.heading_change_deg)
        errors.append(info.heading_change_deg - command)
    errors = np.array(errors)
    np.testing.assert_allclose(measured, 0.0, atol=1e-6)  # the body really turned that much
    assert abs(errors.mean()) < 3 / math.sqrt(len(errors))  # noise mean 0, sd 1 deg
    assert 0.85 < errors.std() < 1.15


def test_zero_noise_turns_exactly():
    avatar, physics = _walker(AvatarConfig(heading_noise_var_deg2=0.0))
    rng = np.random.default_rng(0)
    for _ in range(4):
        info = avatar.step(physics, 15.0, rng)
        assert info.heading_change_deg == 15.0
    assert avatar.heading_rad(physics) == pytest.approx(math.radians(60.0), abs=1e-9)


def test_distance_per_step_is_speed_times_step():
    config = AvatarConfig(speed_m_s=1.1, step_s=0.3)
    avatar, physics = _walker(config)
    rng = np.random.default_rng(1)
    for k in range(12):
        start = avatar.xy(physics)
        info = avatar.step(physics, ACTIONS_DEG[k % 5], rng)
        end = avatar.xy(physics)
        assert np.linalg.norm(end - start) == pytest.approx(1.1 * 0.3, abs=1e-9)
        np.testing.assert_allclose(info.path_xy[0], start, atol=1e-9)
        np.testing.assert_allclose(info.path_xy[-1], end, atol=1e-9)
        assert info.path_xy.shape == (config.path_substeps + 1, 2)
        heading = avatar.heading_rad(physics)
        direction = (end - start) / np.linalg.norm(end - start)
        np.testing.assert_allclose(direction, [math.cos(heading), math.sin(heading)], atol=1e-9)


def _cycle(config=AvatarConfig(step_s=0.05), n=44):
    """Sample a walk finely (short decision steps) and record body/joint positions."""
    avatar, physics = _walker(config)
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(n):
        avatar.step(physics, 0.0, rng)
        q = {j: float(physics.named.data.qpos[f"walker/{j}"][0]) for j in gait.GAIT_JOINTS}
        rows.append(dict(q, low=_lowest_walker_z(physics, avatar), head=_xpos(physics, "head")[2],
                         pelvis=_xpos(physics, "root")[2], lfoot=_xpos(physics, "lfoot"),
                         rfoot=_xpos(physics, "rfoot"), up=_xpos(physics, "head") - _xpos(physics, "root")))
    return rows


def test_feet_meet_the_ground_during_gait():
    rows = _cycle()
    lows = np.array([r["low"] for r in rows])
    np.testing.assert_allclose(lows, 0.0, atol=2e-3)  # stance foot touches, nothing sinks
    # Each foot is lifted during its swing and on the ground during its stance.
    for foot in ("lfoot", "rfoot"):
        z = np.array([r[foot][2] for r in rows])
        assert z.max() - z.min() > 0.12
    # Upright throughout: head above pelvis.
    assert min(r["up"][2] for r in rows) > 0.55


def test_limbs_swing_in_opposition_and_head_bobs():
    rows = _cycle()
    col = lambda name: np.array([r[name] for r in rows])
    # Hip flexion = -(femurrx - neutral), shoulder flexion = +humerusrx (gait.py signs).
    l_hip, r_hip = -col("lfemurrx"), -col("rfemurrx")
    l_arm, r_arm = col("lhumerusrx"), col("rhumerusrx")
    for angle in (l_hip, r_hip, l_arm, r_arm, col("ltibiarx"), col("rtibiarx")):
        assert np.ptp(angle) > 0.4
    assert np.corrcoef(l_hip, r_hip)[0, 1] < -0.95   # legs alternate
    assert np.corrcoef(l_hip, l_arm)[0, 1] < -0.95   # arm opposes the same-side leg
    assert np.corrcoef(l_hip, r_arm)[0, 1] > 0.95
    head = col("head")
    assert 0.01 < np.ptp(head) < 0.12  # head bobs a little


def test_stance_foot_barely_slides():
    """The stance foot's world position stays put while the body passes over it."""
    rows = _cycle()
    slides = []
    for prev, cur in zip(rows, rows[1:]):
        for foot in ("lfoot", "rfoot"):
            if prev[foot][2] < 0.09 and cur[foot][2] < 0.09:  # both samples on the ground
                slides.append(np.linalg.norm(cur[foot][:2] - prev[foot][:2]))
    assert slides, "no stance samples"
    step_m = 1.3 * 0.05
    assert np.median(slides) < 0.5 * step_m


def test_same_seed_same_trajectory():
    paths = []
    for _ in range(2):
        avatar, physics = _walker()
        rng = np.random.default_rng(42)
        rows = [avatar.step(physics, ACTIONS_DEG[k % 5], rng).path_xy for k in range(20)]
        paths.append((np.concatenate(rows), physics.data.qpos.copy()))
    np.testing.assert_array_equal(paths[0][0], paths[1][0])
    np.testing.assert_array_equal(paths[0][1], paths[1][1])
    avatar, physics = _walker()
    rng = np.random.default_rng(43)
    other = np.concatenate([avatar.step(physics, ACTIONS_DEG[k % 5], rng).path_xy for k in range(20)])
    assert not np.allclose(other, paths[0][0])


def test_apply_pose_restores_after_dynamics():
    avatar, physics = _walker()
    rng = np.random.default_rng(0)
    avatar.step(physics, 7.5, rng)
    expected = physics.data.qpos.copy()
    for _ in range(50):
        physics.step()  # gravity and contacts move the body
    assert not np.allclose(physics.data.qpos, expected)
    avatar.apply_pose(physics)
    np.testing.assert_allclose(physics.data.qpos, expected, atol=1e-12)
    assert np.all(physics.data.qvel == 0)


@pytest.mark.parametrize("field,value", [("speed_m_s", 0.0), ("step_s", -1.0),
                                         ("heading_noise_var_deg2", -1.0), ("ego_pitch_deg", -95.0),
                                         ("path_substeps", 0), ("head_follow_fraction", 2.0)])
def test_config_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        AvatarConfig(**{field: value})


def test_step_rejects_non_finite_command():
    avatar, physics = _walker()
    with pytest.raises(ValueError, match="heading_change_deg"):
        avatar.step(physics, float("nan"), np.random.default_rng(0))


def test_apply_pose_is_idempotent_while_fixating():
    avatar, physics = _walker()
    avatar.step(physics, 0.0, np.random.default_rng(0))
    avatar.look_at(physics, np.array([3.0, 2.0, 0.25]))
    qpos, cam_quat = physics.data.qpos.copy(), physics.model.cam_quat.copy()
    avatar.apply_pose(physics)
    np.testing.assert_array_equal(physics.data.qpos, qpos)
    np.testing.assert_array_equal(physics.model.cam_quat, cam_quat)
    # The head itself turned towards the target (left), not only the eye camera.
    assert float(physics.named.data.qpos["walker/headry"][0]) > 0.1
