"""The pure gait function: periodic, left/right half a cycle apart, standing at amplitude 0."""
import numpy as np
import pytest

from avatar import gait

PHASES = np.linspace(0.0, 1.0, 41)[:-1]


def test_gait_is_periodic_and_sides_are_half_a_cycle_apart():
    for phase in PHASES:
        np.testing.assert_allclose(gait.joint_vector(phase), gait.joint_vector(phase + 1.0),
                                   atol=1e-12)
        a, b = gait.anatomical_angles(phase), gait.anatomical_angles(phase + 0.5)
        for part in ("hip", "knee", "ankle", "shoulder", "elbow"):
            assert a[f"l_{part}"] == pytest.approx(b[f"r_{part}"], abs=1e-12)


def test_amplitude_zero_is_the_neutral_standing_pose():
    angles = gait.joint_angles(0.37, amplitude=0.0)
    assert set(angles) == set(gait.GAIT_JOINTS)
    for name, value in angles.items():
        assert value == pytest.approx(gait.NEUTRAL_POSE.get(name, 0.0), abs=1e-12)


def test_swing_knee_flexes_more_than_stance_knee_and_arms_oppose_legs():
    knee = np.array([gait.leg_flexion(p)[1] for p in PHASES])
    stance, swing = knee[PHASES < 0.55], knee[(PHASES > 0.62) & (PHASES < 0.85)]
    assert swing.min() > stance.max()
    hip = np.array([gait.leg_flexion(p)[0] for p in PHASES])
    shoulder = np.array([gait.arm_flexion(p)[0] for p in PHASES])
    assert np.corrcoef(hip, shoulder)[0, 1] < -0.9
