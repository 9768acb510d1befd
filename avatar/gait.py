"""Walking gait of the CMU humanoid as a pure function of gait phase (numpy only).

The gait is a periodic joint-angle pattern for one stride (two steps). ``phase`` is in
[0, 1): 0 is the LEFT heel strike, 0.5 the RIGHT heel strike. Angles are expressed first
in anatomical terms (hip / knee / ankle flexion, shoulder / elbow flexion, radians,
positive = flexion, i.e. thigh/arm forward, knee/elbow bent, toes up) and then mapped to
the CMU humanoid's joints with ``joint_angles``, which returns ``{joint_name: qpos}``.

The neutral pose and the joint signs were measured on
``cmu_humanoid.CMUHumanoidPositionControlledV2020`` (dm_control 1.0.52): in the model's
zero pose the legs are abducted ~20 deg and the arms stretched out (T-pose); the neutral
below puts the legs vertical under the hips with feet flat and the arms hanging down.
Because the joint chains of both sides are mirror images, the flexion signs happen to be
the same on both sides.
"""
from __future__ import annotations

import functools
import math

import numpy as np

# Standing pose: legs vertical under the hips, feet flat, arms hanging at the sides.
NEUTRAL_POSE: dict[str, float] = {
    "lfemurrz": -0.3491, "lfemurrx": -0.1514, "lfootrx": 0.095,
    "rfemurrz": 0.3491, "rfemurrx": -0.1514, "rfootrx": 0.095,
    "lhumerusrz": 1.39, "lhumerusrx": -0.58,
    "rhumerusrz": -1.39, "rhumerusrx": -0.58,
    "lradiusrx": 0.25, "rradiusrx": 0.25,
    "lhandrx": 0.5, "rhandrx": 0.5,
    "lowerbackrx": -0.16,
}

# qpos = neutral + sign * anatomical angle, per side ("l" / "r").
_FLEXION_JOINTS: dict[str, tuple[str, float]] = {
    "hip": ("femurrx", -1.0),       # negative femurrx swings the thigh forward
    "knee": ("tibiarx", 1.0),       # positive bends the knee
    "ankle": ("footrx", -1.0),      # positive footrx points the toes down
    "shoulder": ("humerusrx", 1.0),  # positive swings the (hanging) arm forward
    "elbow": ("radiusrx", 1.0),     # positive bends the elbow
}

# Joints the gait drives (neutral joints plus the flexion joints), in a fixed order.
GAIT_JOINTS: tuple[str, ...] = tuple(sorted(
    set(NEUTRAL_POSE) | {side + joint for side in "lr" for joint, _ in _FLEXION_JOINTS.values()}
))

HIP_MEAN_RAD = 0.10
"""Mean hip flexion over a stride."""
HIP_AMPLITUDE_RAD = 0.35
"""Hip flexion amplitude: +0.45 rad peak just before heel strike, -0.25 rad at push-off."""
HIP_LEAD = 0.04
"""Phase by which hip flexion peaks before heel strike (late swing)."""
SHOULDER_AMPLITUDE_RAD = 0.30
"""Arm swing amplitude, in opposition to the leg of the same side."""


def _bump(phase: float, centre: float, width: float) -> float:
    """Periodic Gaussian bump on the unit circle of phase; 1 at ``centre``."""
    d = (phase - centre + 0.5) % 1.0 - 0.5
    return math.exp(-0.5 * (d / width) ** 2)


def leg_flexion(phase: float) -> tuple[float, float, float]:
    """Sagittal (hip, knee, ankle) flexion in radians of one leg at ``phase`` in [0, 1).

    Phase 0 is this leg's heel strike: hip flexed, knee almost straight. Stance runs to
    ~0.6 (small knee flexion at loading, ankle plantar-flexion at push-off), swing from
    ~0.6 to 1 (knee flexed ~63 deg at 0.70, toes up to clear the ground). Shape chosen
    by a sweep for a ~4.5 cm pelvis bob and little stance-foot sliding with the
    kinematic root moving at constant speed.
    """
    hip = HIP_MEAN_RAD + HIP_AMPLITUDE_RAD * math.cos(2.0 * math.pi * (phase + HIP_LEAD))
    knee = 0.05 + 0.25 * _bump(phase, 0.13, 0.07) + 1.05 * _bump(phase, 0.70, 0.11)
    ankle = 0.05 - 0.20 * _bump(phase, 0.60, 0.06) + 0.15 * _bump(phase, 0.80, 0.10)
    return hip, knee, ankle


def arm_flexion(phase: float) -> tuple[float, float]:
    """(shoulder, elbow) flexion in radians of the arm on the side whose leg is at ``phase``.

    The arm swings in opposition to its own leg: back when the same-side leg is forward.
    """
    shoulder = -SHOULDER_AMPLITUDE_RAD * math.cos(2.0 * math.pi * phase)
    elbow = 0.10 + 0.25 * max(shoulder, 0.0) / SHOULDER_AMPLITUDE_RAD
    return shoulder, elbow


def anatomical_angles(phase: float, amplitude: float = 1.0) -> dict[str, float]:
    """Anatomical flexion angles ``{"l_hip": rad, ..., "r_elbow": rad}`` at ``phase``.

    ``amplitude`` in [0, 1] scales the motion (0 = standing still, 1 = full walk).
    The right side runs half a stride behind the left.
    """
    out: dict[str, float] = {}
    for side, side_phase in (("l", phase % 1.0), ("r", (phase + 0.5) % 1.0)):
        hip, knee, ankle = leg_flexion(side_phase)
        shoulder, elbow = arm_flexion(side_phase)
        for name, value in (("hip", hip), ("knee", knee), ("ankle", ankle),
                            ("shoulder", shoulder), ("elbow", elbow)):
            out[f"{side}_{name}"] = amplitude * value
    return out


def joint_angles(phase: float, amplitude: float = 1.0) -> dict[str, float]:
    """CMU-humanoid joint qpos ``{joint_name: rad}`` (names without the ``walker/`` prefix).

    Keys are exactly ``GAIT_JOINTS``; joints not listed keep 0.
    """
    angles = anatomical_angles(phase, amplitude)
    qpos = {name: NEUTRAL_POSE.get(name, 0.0) for name in GAIT_JOINTS}
    for side in "lr":
        for anat, (joint, sign) in _FLEXION_JOINTS.items():
            qpos[side + joint] += sign * angles[f"{side}_{anat}"]
    return qpos


@functools.lru_cache(maxsize=1024)
def joint_vector(phase: float, amplitude: float = 1.0) -> np.ndarray:
    """``joint_angles`` as a float64 array of shape (len(GAIT_JOINTS),) in that order
    (read-only; cached: every episode walks the same sequence of phases from 0)."""
    angles = joint_angles(phase, amplitude)
    vector = np.array([angles[name] for name in GAIT_JOINTS], dtype=np.float64)
    vector.setflags(write=False)
    return vector
