"""The walkway task: heading-change actions, per-module rewards, global reward G (Eq. 12).

One control step = one 300 ms decision step of the kinematic avatar. Rewards, exactly as
the paper's results state (all configurable):

* litter: intersecting a litter object gives ``litter_reward`` (4) and removes it;
* obstacle: a step without intersecting any obstacle gives ``obstacle_reward`` (1), a step
  that intersects one gives 0;
* walkway: a step ending on the walkway gives ``walkway_reward`` (0.8).

Intersections are MuJoCo distance queries (``mj_geomDistance``) between the avatar's
footprint — a vertical cylinder of radius ``Avatar.body_radius_m`` on a mocap body moved
along the step's path substeps — and every geom of the props. The reward returned to the
agent is G = sum of the rewards of the ACTIVE modules (Eq. 12).

What the agent sees and what only the evaluation sees are kept apart:

* observations (``task_observables``, all bounded): ``litter_state``, ``obstacle_state``,
  ``walkway_state`` — each module's state 0..440, its ground truth discretised without
  noise (``modules.discretize.module_state``, default bins), for all three modules whether
  active or not; ``active_modules`` (3,) int8 0/1 in ``MODULES`` order; and, with
  ``TaskConfig.ego_image``, ``ego_image`` (H, W, 3) uint8.
* evaluation only, never an observation: ``evaluation(physics)`` (the per-module rewards,
  the continuous ground truth, the litter left, the step count), ``ground_truth(physics)``,
  ``module_rewards``, ``last_hits``, ``last_on_walkway``, ``last_step_info``. The learners
  of the paper never see the individual rewards (they learn from G, Eq. 13-15); keeping
  them out of the timestep means no agent can consume them by accident.
"""
from __future__ import annotations

import math

import mujoco
import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable
from dm_env import specs

from modules.constants import MODULES, N_STATES, TRUTH_KEYS, check_modules
from modules.discretize import module_state
from scenes import layout as layout_lib
from scenes.kinematic import FOOTPRINT_HALF_HEIGHT_M as _FOOTPRINT_HALF_HEIGHT_M
from scenes.task_config import TaskConfig

__all__ = ["TaskConfig", "WalkwayTask"]

_REMOVED_Z_M = -10.0
_HIDDEN_GROUP = 5


class _BoundedObservable(observable.Generic):
    """A ``Generic`` observable that declares its bounded spec (composer then exposes it)."""

    def __init__(self, raw_observation_callable, spec: specs.BoundedArray) -> None:
        super().__init__(raw_observation_callable)
        self._spec = spec
        self.enabled = True

    @property
    def array_spec(self) -> specs.BoundedArray:
        return self._spec


class WalkwayTask(composer.Task):
    """Walk the sidewalk; one control step is one decision step of the avatar."""

    def __init__(self, arena, avatar, config: TaskConfig = TaskConfig()) -> None:
        """Args: arena: a ``SidewalkArena``; avatar: an ``avatar.Avatar``; config."""
        self._arena, self._avatar, self.config = arena, avatar, config
        self._walker_frame = arena.add_free_entity(avatar.walker)
        self._footprint = self._add_footprint(arena, avatar.body_radius_m)
        for light in avatar.walker.mjcf_model.find_all("light"):
            light.active = False  # the walker's tracking spotlight washes out the walkway
        flag = arena.mjcf_model.option.flag
        for name in ("gravity", "contact", "constraint", "actuation", "spring", "damper"):
            setattr(flag, name, "disable")  # kinematic world: physics steps are no-ops
        step_s = avatar.config.step_s
        self.set_timesteps(control_timestep=step_s, physics_timestep=step_s)
        self._active = check_modules(config.active_modules)
        self._rng = np.random.default_rng(0)
        self._ego = None
        self._reset_counters()
        self._truth_cache = None
        self._task_observables = self._make_observables()

    @staticmethod
    def _add_footprint(arena, radius_m: float):
        body = arena.mjcf_model.worldbody.add("body", name="avatar_footprint", mocap=True)
        return body.add("geom", name="avatar_footprint", type="cylinder",
                        size=[radius_m, _FOOTPRINT_HALF_HEIGHT_M],
                        pos=[0, 0, _FOOTPRINT_HALF_HEIGHT_M], rgba=[0, 0, 0, 0],
                        contype=0, conaffinity=0, group=_HIDDEN_GROUP)

    def _reset_counters(self) -> None:
        self._steps = 0
        self._module_rewards = np.zeros(len(MODULES))
        self._hits = {"litter": [], "obstacle": []}
        self._on_walkway = False
        self._litter_present = np.ones(0, dtype=bool)

    # --- configuration ---------------------------------------------------------------
    @property
    def root_entity(self):
        return self._arena

    @property
    def arena(self):
        return self._arena

    @property
    def avatar(self):
        return self._avatar

    @property
    def walker_frame(self):
        """The walker's attachment frame (the body carrying its free joint)."""
        return self._walker_frame

    def set_active(self, modules) -> None:
        """Choose the modules whose rewards make up G from now on (names from MODULES)."""
        self._active = check_modules(modules)

    @property
    def active_modules(self) -> tuple[str, ...]:
        return self._active

    def action_spec(self, physics):
        del physics
        return specs.DiscreteArray(num_values=len(self.config.actions_deg), dtype=np.int64,
                                   name="heading_change")

    # --- observations ----------------------------------------------------------------
    @property
    def task_observables(self):
        return self._task_observables

    def _make_observables(self) -> dict:
        """What the agent may see (module docstring); every spec is bounded."""
        obs = {f"{m}_state": _BoundedObservable(
            lambda p, m=m: np.int64(self._state(p, m)),
            specs.BoundedArray((), np.int64, 0, N_STATES - 1, name=f"{m}_state"))
            for m in MODULES}
        obs["active_modules"] = _BoundedObservable(
            lambda p: np.array([m in self._active for m in MODULES], dtype=np.int8),
            specs.BoundedArray((len(MODULES),), np.int8, 0, 1, name="active_modules"))
        if self.config.ego_image:
            shape = (self.config.image_height, self.config.image_width, 3)
            obs["ego_image"] = _BoundedObservable(
                lambda p: self._ego.render(),
                specs.BoundedArray(shape, np.uint8, 0, 255, name="ego_image"))
        return obs

    def _state(self, physics, module: str) -> int:
        return module_state(module, self.ground_truth(physics)[TRUTH_KEYS[module]])

    def module_states(self, physics) -> dict[str, int]:
        """{module: state 0..440}: the noiseless states of the observation, as ints."""
        return {m: self._state(physics, m) for m in MODULES}

    def evaluation(self, physics) -> dict:
        """Evaluation-only quantities after the last step (never part of an observation).

        Returns ``module_rewards`` {module: float} (each module's reward on the last step,
        0 after a reset), ``active_modules`` tuple of names, ``litter_remaining`` int,
        ``step`` int (decision steps taken this episode), and the ``ground_truth`` arrays
        ``nearest_litter``, ``nearest_obstacle``, ``walkway`` (2,) float64 and
        ``on_walkway`` () bool. The Gymnasium adapter returns this dict as ``info``.
        """
        return {"module_rewards": self.module_rewards, "active_modules": self._active,
                "litter_remaining": int(self._litter_present.sum()), "step": self._steps,
                **self.ground_truth(physics)}

    def ground_truth(self, physics) -> dict[str, np.ndarray]:
        """Evaluation-only continuous state of the avatar (see scenes.layout conventions).

        The observed module states are these values discretised; the values themselves
        are for evaluation, the truth stand-in and privileged perception.

        Returns float64 arrays: nearest_litter (2,) [distance_m, angle_rad] over litter
        still present (inf, 0 when none); nearest_obstacle (2,); walkway (2,)
        [offset_m, heading_rad]; on_walkway () bool.
        """
        layout = self._arena.layout
        xy, heading = self._avatar.xy(physics), self._avatar.heading_rad(physics)
        # the three state observables ask for it once each per step: compute it once
        key = (id(layout), xy.tobytes(), float(heading), self._litter_present.tobytes())
        if self._truth_cache is not None and self._truth_cache[0] == key:
            return {k: v.copy() for k, v in self._truth_cache[1].items()}
        truth = self._compute_truth(layout, xy, heading)
        self._truth_cache = (key, truth)
        return {k: v.copy() for k, v in truth.items()}

    def _compute_truth(self, layout, xy, heading) -> dict[str, np.ndarray]:
        field = math.radians(self.config.object_field_deg)
        lit = layout_lib.nearest_object(xy, heading, layout.litter_xy, self._litter_present,
                                        field)
        obs = layout_lib.nearest_object(xy, heading, layout.obstacle_xy, None, field)
        return {"nearest_litter": np.array(lit[:2]), "nearest_obstacle": np.array(obs[:2]),
                "walkway": np.array(layout.walkway_pose(xy, heading)),
                "on_walkway": np.array(layout.on_walkway(xy))}

    # --- episode hooks ---------------------------------------------------------------
    def initialize_episode_mjcf(self, random_state) -> None:
        self._arena.regenerate(random_state)

    def after_compile(self, physics, random_state) -> None:
        del random_state
        self._litter_present = np.ones(len(self._arena.layout.litter_xy), dtype=bool)
        self._footprint_id = int(physics.bind(self._footprint).element_id)
        body_id = physics.model.name2id(self._footprint.parent.full_identifier, "body")
        self._footprint_mocap = int(physics.model.body_mocapid[body_id])
        self._prop_geoms = {}
        for kind in ("litter", "obstacle"):
            ids, owner = [], []
            for i, prop in enumerate(self._arena.props(kind)):
                gids = physics.bind(prop.geoms).element_id
                ids.extend(int(g) for g in np.atleast_1d(gids))
                owner.extend([i] * np.atleast_1d(gids).size)
            self._prop_geoms[kind] = (np.array(ids, dtype=int), np.array(owner, dtype=int))
        if self.config.ego_image:
            self._make_ego_camera(physics)

    def _make_ego_camera(self, physics) -> None:
        from avatar.camera import EgoCamera, apply_fast_render_settings  # noqa: PLC0415

        apply_fast_render_settings(physics.model)
        if self._ego is not None and hasattr(self._ego, "close"):
            self._ego.close()
        self._ego = EgoCamera(physics, self._avatar, width=self.config.image_width,
                              height=self.config.image_height)

    def initialize_episode(self, physics, random_state) -> None:
        self._rng = np.random.default_rng(random_state.randint(0, 2**32, size=4))
        self._reset_counters()
        layout = self._arena.layout
        self._litter_present = np.ones(len(layout.litter_xy), dtype=bool)
        self._avatar.reset(physics, xy=layout.start_xy, heading_rad=layout.start_heading)
        self._move_footprint(physics, layout.start_xy)

    def before_step(self, physics, action, random_state) -> None:
        del random_state
        index = int(np.asarray(action).reshape(()))
        if not 0 <= index < len(self.config.actions_deg):
            raise ValueError(f"action={index!r}: must be an integer in "
                             f"[0, {len(self.config.actions_deg) - 1}]")
        info = self._avatar.step(physics, self.config.actions_deg[index], self._rng)
        self.last_step_info = info
        self._hits = {kind: self._intersections(physics, kind, info.path_xy)
                      for kind in ("litter", "obstacle")}
        self._remove_litter(physics, self._hits["litter"])
        cfg = self.config
        self._on_walkway = bool(self._arena.layout.on_walkway(self._avatar.xy(physics)))
        self._module_rewards = np.array([
            cfg.litter_reward * len(self._hits["litter"]),
            0.0 if self._hits["obstacle"] else cfg.obstacle_reward,
            cfg.walkway_reward if self._on_walkway else 0.0])
        self._steps += 1

    def after_step(self, physics, random_state) -> None:
        del random_state
        self._avatar.apply_pose(physics)  # undo anything physics.step did to the body

    def get_reward(self, physics) -> float:
        """G = sum of the rewards of the active modules this step (Eq. 12)."""
        del physics
        return float(sum(r for m, r in zip(MODULES, self._module_rewards) if m in self._active))

    def should_terminate_episode(self, physics) -> bool:
        del physics
        return self._steps >= self.config.episode_steps

    def get_discount(self, physics) -> float:
        del physics
        return 1.0  # episodes end only by truncation

    # --- evaluation accessors --------------------------------------------------------
    @property
    def module_rewards(self) -> dict[str, float]:
        """Each module's reward on the last step (evaluation only)."""
        return dict(zip(MODULES, map(float, self._module_rewards)))

    @property
    def litter_present(self) -> np.ndarray:
        """(n_litter,) bool: litter objects not yet collected this episode."""
        return self._litter_present.copy()

    @property
    def last_hits(self) -> dict[str, list[int]]:
        """Indices (layout order) of the litter / obstacles intersected on the last step."""
        return {k: list(v) for k, v in self._hits.items()}

    @property
    def last_on_walkway(self) -> bool:
        """Whether the last step ended on the walkway (what the walkway reward pays for)."""
        return self._on_walkway

    @property
    def steps(self) -> int:
        return self._steps

    # --- intersections ---------------------------------------------------------------
    def _move_footprint(self, physics, xy: np.ndarray) -> None:
        physics.data.mocap_pos[self._footprint_mocap] = [xy[0], xy[1], 0.0]
        mujoco.mj_kinematics(physics.model.ptr, physics.data.ptr)

    def _intersections(self, physics, kind: str, path_xy: np.ndarray) -> list[int]:
        """Layout indices of props of ``kind`` the footprint intersects at any path point."""
        gids, owner = self._prop_geoms[kind]
        if kind == "litter" and gids.size:
            keep = self._litter_present[owner]
            gids, owner = gids[keep], owner[keep]
        if gids.size == 0:
            return []
        reach = physics.model.geom_rbound[gids] + self._avatar.body_radius_m + 0.05
        gxy = physics.data.geom_xpos[gids, :2]
        near = np.linalg.norm(path_xy[:, None, :] - gxy[None], axis=2) < reach[None]  # (P, G)
        hit: set[int] = set()
        m, d = physics.model.ptr, physics.data.ptr
        for p in np.flatnonzero(near.any(axis=1)):
            self._move_footprint(physics, path_xy[p])
            for g in np.flatnonzero(near[p]):
                if owner[g] not in hit and mujoco.mj_geomDistance(
                        m, d, self._footprint_id, int(gids[g]), 0.1, None) < 0:
                    hit.add(int(owner[g]))
        self._move_footprint(physics, path_xy[-1])
        return sorted(hit)

    def _remove_litter(self, physics, indices: list[int]) -> None:
        """Mark collected litter and move it below the ground, out of sight and reach."""
        if not indices:
            return
        frames = self._arena.prop_frames("litter")
        for i in indices:
            self._litter_present[i] = False
            body = physics.bind(frames[i])
            body.pos = [body.pos[0], body.pos[1], _REMOVED_Z_M]
        mujoco.mj_kinematics(physics.model.ptr, physics.data.ptr)
