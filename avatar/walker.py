"""The avatar: dm_control's CMU humanoid walking kinematically on heading commands.

Frames: world z up, ground z = 0, heading 0 = +x, counter-clockwise positive. The CMU
humanoid's local frame is y-up, z-forward; ``UPRIGHT_QUAT`` (dm_control's
``walker.upright_pose``) stands it up facing +x.

Motion is purely kinematic: every call sets the free joint and the gait joints' qpos,
zeroes the walker's qvel and runs ``mj_forward``. Nothing relies on ``physics.step``. If a
Task steps the physics (composer does, ``n_sub_steps`` times per control step), gravity
and contacts move the body; the Task must then call ``Avatar.apply_pose(physics)`` in its
``after_step`` (or ``after_substep``) hook to re-impose the avatar's state, which lives
in the ``Avatar`` object (``xy``/heading/gait phase/gaze), not in the physics.
"""
from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
from dm_control import mjcf
from dm_control.locomotion.walkers import cmu_humanoid

from avatar import gait
from avatar.kinematics import UPRIGHT_QUAT, AvatarConfig, advance_root
from modules.frames import wrap_angle

WALKER_GEOM_GROUP = 2
"""Geom group of every walker geom; the egocentric render disables it (and group 1)."""
_FOOT_GEOM_MARKERS = ("foot", "toes")
_ROOT_Z_GUESS_M = 1.19  # typical root height while walking


@dataclasses.dataclass(frozen=True)
class StepInfo:
    """What one decision step did."""

    heading_change_deg: float
    """Actual heading change applied (command + noise), degrees, positive = left."""
    path_xy: np.ndarray
    """(path_substeps + 1, 2) float64 world root ground positions, start to end."""


def _yaw_quat(yaw_rad: float) -> np.ndarray:
    return np.array([math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    mujoco.mju_mulQuat(out, a, b)
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors (numpy's formula; np.cross costs ~20 µs a call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


_UP = np.array([0.0, 0.0, 1.0])


def look_rotation(forward_world: np.ndarray) -> np.ndarray:
    """(3, 3) world-from-camera rotation of a camera looking along ``forward_world``.

    MuJoCo camera axes: x right, y up, looking along -z; no roll (x stays horizontal).
    """
    f = np.asarray(forward_world, dtype=np.float64)
    f = f / np.linalg.norm(f)
    right = _cross(f, _UP)
    if np.linalg.norm(right) < 1e-6:  # looking straight up/down: any horizontal right
        right = np.array([0.0, -1.0, 0.0])
    right /= np.linalg.norm(right)
    up = _cross(right, f)
    return np.stack([right, up, -f], axis=1)


@dataclasses.dataclass(frozen=True, eq=False)
class _Addresses:
    """MuJoCo array addresses of the walker in one compiled model (``physics.bind`` is
    slow; ``apply_pose`` runs several times per decision step)."""

    model: object          # the MjModel these belong to (held, so identity is safe)
    joint_qpos: np.ndarray  # (n,) qpos address of each walker joint, Avatar._joints order
    joint_dof: np.ndarray
    free_qpos: int         # the attachment frame's free joint
    free_dof: int
    head_ry: int           # qpos addresses of the head joints
    head_rx: int
    head_body: int
    camera: int
    root_body: int
    foot_geoms: np.ndarray
    foot_half_length: np.ndarray  # capsule half lengths (0 for spheres) of the foot geoms
    foot_radius: np.ndarray


class Avatar:
    """The CMU humanoid walking kinematically; attach ``walker`` to an arena first."""

    def __init__(self, config: AvatarConfig = AvatarConfig()) -> None:
        self.config = config
        self.walker = cmu_humanoid.CMUHumanoidPositionControlledV2020(name="walker")
        for geom in self.walker.mjcf_model.find_all("geom"):
            geom.group = WALKER_GEOM_GROUP
        self._joints = self.walker.mjcf_model.find_all("joint")
        names = [joint.name for joint in self._joints]
        self._gait_index = np.array([names.index(name) for name in gait.GAIT_JOINTS])
        self._foot_geoms = [g for g in self.walker.mjcf_model.find_all("geom")
                            if any(m in (g.name or "") for m in _FOOT_GEOM_MARKERS)]
        head = self.walker.egocentric_camera.parent
        self._head_joints = {name: head.find("joint", name) for name in ("headrx", "headry")}
        self._xy = np.zeros(2)
        self._heading_rad = 0.0
        self._phase = 0.0
        self._amplitude = 0.0
        self._gaze_target: np.ndarray | None = None
        self._addr: _Addresses | None = None

    def _addresses(self, physics) -> _Addresses:
        """The walker's addresses in ``physics``' model, recomputed after a recompile."""
        model = physics.model.ptr
        if self._addr is not None and self._addr.model is model:
            return self._addr
        ids = np.atleast_1d(physics.bind(self._joints).element_id)
        if not np.isin(physics.model.jnt_type[ids], (mujoco.mjtJoint.mjJNT_HINGE,
                                                      mujoco.mjtJoint.mjJNT_SLIDE)).all():
            raise ValueError("walker joints must be hinge or slide joints (one qpos each)")
        free = mjcf.get_frame_freejoint(self.walker.mjcf_model)
        if free is None:
            raise ValueError("the walker must be attached to the arena with a free joint")
        free_id = int(physics.bind(free).element_id)
        head_id = {k: int(physics.bind(j).element_id) for k, j in self._head_joints.items()}
        self._addr = _Addresses(
            model=model, joint_qpos=physics.model.jnt_qposadr[ids].copy(),
            joint_dof=physics.model.jnt_dofadr[ids].copy(),
            free_qpos=int(physics.model.jnt_qposadr[free_id]),
            free_dof=int(physics.model.jnt_dofadr[free_id]),
            head_ry=int(physics.model.jnt_qposadr[head_id["headry"]]),
            head_rx=int(physics.model.jnt_qposadr[head_id["headrx"]]),
            head_body=int(physics.bind(self.walker.egocentric_camera.parent).element_id),
            camera=int(physics.bind(self.walker.egocentric_camera).element_id),
            root_body=int(physics.bind(self.walker.root_body).element_id),
            foot_geoms=np.atleast_1d(physics.bind(self._foot_geoms).element_id).copy(),
            **self._foot_sizes(physics))
        return self._addr

    def _foot_sizes(self, physics) -> dict:
        ids = np.atleast_1d(physics.bind(self._foot_geoms).element_id)
        size = physics.model.geom_size[ids]
        capsule = physics.model.geom_type[ids] == int(mujoco.mjtGeom.mjGEOM_CAPSULE)
        return {"foot_half_length": np.where(capsule, size[:, 1], 0.0),
                "foot_radius": size[:, 0].copy()}

    @property
    def body_radius_m(self) -> float:
        """Radius of the avatar's ground footprint, metres."""
        return self.config.body_radius_m

    @property
    def gait_phase(self) -> float:
        """Current gait phase in [0, 1) (0 = left heel strike)."""
        return self._phase

    # --- state -----------------------------------------------------------------------
    def reset(self, physics, *, xy: np.ndarray, heading_rad: float) -> None:
        """Stand upright (feet together, arms down) at world ``xy`` (2,) facing ``heading_rad``."""
        xy = np.asarray(xy, dtype=np.float64)
        if xy.shape != (2,) or not np.all(np.isfinite(xy)):
            raise ValueError(f"xy={xy!r}: must be a finite array of shape (2,)")
        if not math.isfinite(heading_rad):
            raise ValueError(f"heading_rad={heading_rad!r}: must be finite")
        self._xy = xy.copy()
        self._heading_rad = wrap_angle(float(heading_rad))
        self._phase = 0.0
        self._amplitude = 0.0
        self._gaze_target = None
        self.apply_pose(physics)

    def step(self, physics, heading_change_deg: float, rng: np.random.Generator) -> StepInfo:
        """One decision step: turn by the command + N(0, var) noise, then walk step_s.

        The turn happens at the start of the step; the root then moves
        ``speed_m_s * step_s`` metres in a straight line along the new heading while the
        gait advances by ``step_s / stride_period_s`` cycles. Ends with ``apply_pose``.
        """
        if not math.isfinite(heading_change_deg):
            raise ValueError(f"heading_change_deg={heading_change_deg!r}: must be finite")
        cfg = self.config
        noise_deg = rng.normal(0.0, math.sqrt(cfg.heading_noise_var_deg2))
        actual_deg = float(heading_change_deg + noise_deg)
        heading, path, phase = advance_root(self._xy[None], np.array([self._heading_rad]),
                                            np.array([self._phase]), np.array([actual_deg]), cfg)
        self._heading_rad, self._phase = float(heading[0]), float(phase[0])
        path = path[0]
        self._xy = path[-1].copy()
        self._amplitude = 1.0
        self.apply_pose(physics)
        return StepInfo(heading_change_deg=actual_deg, path_xy=path)

    def set_state(self, physics, *, xy: np.ndarray, heading_rad: float, phase: float,
                  amplitude: float, gaze_target: np.ndarray | None) -> None:
        """Impose a kinematic state computed elsewhere (``scenes.kinematic``) and pose the
        body: root ``xy`` (2,), internal heading, gait phase and amplitude, gaze target
        (world (3,), None = look ahead). Ends with ``apply_pose``."""
        self._xy = np.array(xy, dtype=np.float64)
        self._heading_rad = float(heading_rad)
        self._phase, self._amplitude = float(phase), float(amplitude)
        self._gaze_target = None if gaze_target is None else np.array(gaze_target, float)
        self.apply_pose(physics)

    def apply_pose(self, physics) -> None:
        """Impose the avatar's kinematic state on ``physics``; zero its qvel; mj_forward.

        Sets every walker joint (gait joints for the current phase, others 0), places the
        root at ``xy`` facing the heading with the pelvis height chosen so the lowest foot
        point is at z = 0, turns the head/eye camera to the current gaze, then
        ``mj_forward``.
        """
        model, data = physics.model.ptr, physics.data.ptr
        a = self._addresses(physics)
        qpos = np.zeros(len(self._joints))
        qpos[self._gait_index] = gait.joint_vector(self._phase, self._amplitude)
        data.qpos[a.joint_qpos] = qpos
        data.qvel[a.joint_dof] = 0.0
        quat = _quat_mul(_yaw_quat(self._heading_rad), UPRIGHT_QUAT)
        quat /= np.linalg.norm(quat)  # as Entity.set_pose normalises it
        # A fixed first guess keeps apply_pose idempotent (head angles use the eye height).
        position = np.array([self._xy[0], self._xy[1], _ROOT_Z_GUESS_M])
        data.qpos[a.free_qpos:a.free_qpos + 3] = position
        data.qpos[a.free_qpos + 3:a.free_qpos + 7] = quat
        data.qvel[a.free_dof:a.free_dof + 6] = 0.0
        # mj_camlight after mj_kinematics: head_xyz reads the eye camera's position
        mujoco.mj_kinematics(model, data)  # eye position (approximate height) for the head
        mujoco.mj_camlight(model, data)
        self._set_head_joints(physics, self._gaze_direction(physics))
        mujoco.mj_kinematics(model, data)
        position[2] -= self._lowest_foot_z(physics)
        data.qpos[a.free_qpos:a.free_qpos + 3] = position
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        self._aim_camera(physics, self._gaze_direction(physics))
        mujoco.mj_forward(model, data)

    def _lowest_foot_z(self, physics) -> float:
        """Lowest world z of the foot and toe geoms (capsules/spheres), metres."""
        a = self._addresses(physics)
        data = physics.data.ptr
        z = data.geom_xpos[a.foot_geoms, 2]
        axis_z = np.abs(data.geom_xmat[a.foot_geoms, 8])  # z of each geom's local z axis
        return float(np.min(z - axis_z * a.foot_half_length - a.foot_radius))

    # --- queries ---------------------------------------------------------------------
    def xy(self, physics) -> np.ndarray:
        """(2,) float64 world ground position of the root (pelvis projected to z = 0)."""
        return physics.data.ptr.xpos[self._addresses(physics).root_body, :2].copy()

    def heading_rad(self, physics) -> float:
        """World yaw of the walking direction (root local +z), 0 = +x, CCW positive."""
        rot = physics.data.ptr.xmat[self._addresses(physics).root_body]
        return math.atan2(rot[5], rot[2])

    def head_xyz(self, physics) -> np.ndarray:
        """(3,) float64 world position of the egocentric camera, metres."""
        return physics.data.ptr.cam_xpos[self._addresses(physics).camera].copy()

    def geom_ids(self, physics) -> np.ndarray:
        """(n,) int array of the MuJoCo geom ids of all walker geoms."""
        return np.asarray(physics.bind(self.walker.mjcf_model.find_all("geom")).element_id)

    def camera_id(self, physics) -> int:
        """MuJoCo id of the egocentric camera."""
        return int(physics.bind(self.walker.egocentric_camera).element_id)

    # --- gaze ------------------------------------------------------------------------
    def look_at(self, physics, target_xyz: np.ndarray) -> None:
        """Point the head and eye camera so its optical axis passes through ``target_xyz``.

        The gaze stays on that world point through later steps until ``look_ahead``.
        """
        target = np.asarray(target_xyz, dtype=np.float64)
        if target.shape != (3,) or not np.all(np.isfinite(target)):
            raise ValueError(f"target_xyz={target!r}: must be a finite array of shape (3,)")
        self._gaze_target = target.copy()
        self.apply_pose(physics)

    def look_ahead(self, physics) -> None:
        """Default gaze: along the heading, pitched ``ego_pitch_deg``, no roll."""
        self._gaze_target = None
        self.apply_pose(physics)

    def _gaze_direction(self, physics) -> np.ndarray:
        """(3,) unit world gaze direction from the eye to the current gaze target."""
        if self._gaze_target is None:
            pitch = math.radians(self.config.ego_pitch_deg)
            h = self._heading_rad
            return np.array([math.cos(h) * math.cos(pitch), math.sin(h) * math.cos(pitch),
                             math.sin(pitch)])
        delta = self._gaze_target - self.head_xyz(physics)
        norm = np.linalg.norm(delta)
        if norm < 1e-6:
            return self._gaze_direction_ahead()
        return delta / norm

    def _gaze_direction_ahead(self) -> np.ndarray:
        h = self._heading_rad
        return np.array([math.cos(h), math.sin(h), 0.0])

    def _set_head_joints(self, physics, direction: np.ndarray) -> None:
        """Turn the head part of the way (``head_follow_fraction``) towards ``direction``."""
        frac = self.config.head_follow_fraction
        yaw = wrap_angle(math.atan2(direction[1], direction[0]) - self._heading_rad)
        pitch = math.asin(float(np.clip(direction[2], -1.0, 1.0)))
        a, qpos = self._addresses(physics), physics.data.ptr.qpos
        qpos[a.head_ry] = np.clip(frac * yaw, -0.52, 0.52)
        qpos[a.head_rx] = np.clip(-frac * pitch, -0.34, 0.78)

    def _aim_camera(self, physics, direction: np.ndarray) -> None:
        """Set the eye camera's head-relative orientation so it looks along ``direction``."""
        a = self._addresses(physics)
        rot_head = physics.data.ptr.xmat[a.head_body].reshape(3, 3)
        rot_local = rot_head.T @ look_rotation(direction)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, rot_local.reshape(-1))
        physics.model.ptr.cam_quat[a.camera] = quat
