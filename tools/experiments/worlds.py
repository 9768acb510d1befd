"""What the episode loop (``tools.experiments.episode``) steps: worlds and adapters.

Every piece speaks the loop's batched contract — B runs, arrays indexed [run, module]
in MODULES order, states -1 for an inactive module:

* worlds: ``KinematicWorld`` (``scenes.kinematic``, no MuJoCo; B >= 1; a
  ``avatar.puppet.SkeletonPuppet`` poses the body of recorded steps) and ``MujocoWorld``
  (``scenes.make_env``: the reference, and the only world that renders; B = 1);
* ``PerceptionList``: B scalar ``modules.perception.PerceptionModel`` (rendered mode, and
  the reference of ``modules.perception.batch.PerceptionBatch``);
* ``PolicyList``: B dict-based ``tools.experiments.episode.Policy`` (e.g. a fixed policy,
  or ``ModularAgent`` as the reference of ``modules.agent_batch.AgentBatch``).
"""
from __future__ import annotations

import numpy as np

from modules.constants import MODULES, OBJECT_TRUTH_KEYS, TRUTH_KEYS
from scenes.kinematic import KinematicWalkway, StepOutcome


def _index_of(name: str | None) -> int:
    return -1 if name is None else MODULES.index(name)


class _OnKinematicWalkway:
    """The loop's view of a ``scenes.kinematic.KinematicWalkway`` (``self.walkway``): the
    worlds built on it read poses, ground truth and objects from it alone."""

    walkway: KinematicWalkway

    def pose(self):
        return self.walkway.pose()

    def truth(self) -> np.ndarray:
        return self.walkway.truth()

    def objects(self) -> list:
        return self.walkway.objects()


class KinematicWorld(_OnKinematicWalkway):
    """B walkway episodes without MuJoCo (``scenes.kinematic.KinematicWalkway``)."""

    renders = False

    def __init__(self, spec, task_config, avatar_config) -> None:
        self.walkway = KinematicWalkway(spec, task_config, avatar_config)
        self.avatar_config = avatar_config
        self._puppet = None

    def reset(self, setups) -> list:
        return self.walkway.reset([s.env_seed for s in setups], [s.active for s in setups])

    def step(self, actions) -> StepOutcome:
        return self.walkway.step(actions)

    @property
    def puppet(self):
        if self._puppet is None:
            from avatar.puppet import SkeletonPuppet  # noqa: PLC0415 (MuJoCo: recordings only)
            self._puppet = SkeletonPuppet(self.avatar_config)
        return self._puppet

    def skeleton_parents(self) -> np.ndarray:
        return self.puppet.parents

    def body(self, b: int) -> tuple[np.ndarray, np.ndarray]:
        """Run b's (body origins (n_bodies, 3), eye position (3,)) now (posed puppet)."""
        w = self.walkway
        return self.puppet.pose(xy=w.xy[b], heading_rad=float(w.heading[b]),
                                phase=float(w.phase[b]), amplitude=float(w.amplitude[b]))

    def close(self) -> None:
        self._puppet = None


class RenderedWorld(_OnKinematicWalkway):
    """One walkway episode for rendered perception: the MuJoCo-free world
    (``scenes.kinematic``) decides everything; a ``scenes.pooled.PooledScene`` (compiled
    once, props moved per episode) only shows it to the egocentric camera. Bit-identical
    to ``MujocoWorld`` (same layouts, paths, rewards, body poses, hence images)."""

    renders = True

    def __init__(self, spec, task_config, avatar_config) -> None:
        from avatar.camera import EgoCamera, apply_fast_render_settings  # noqa: PLC0415
        from avatar.walker import Avatar  # noqa: PLC0415
        from scenes.pooled import PooledScene  # noqa: PLC0415

        self.walkway = KinematicWalkway(spec, task_config, avatar_config)
        self.avatar = Avatar(avatar_config)
        self.scene = PooledScene(spec, self.avatar)
        self.physics = self.scene.physics
        apply_fast_render_settings(self.physics.model)
        self.ego = EgoCamera(self.physics, self.avatar, width=128, height=96)
        bodies = self.avatar.walker.mjcf_model.find_all("body")
        self._body_ids = np.asarray(self.physics.bind(bodies).element_id)
        where = {int(b): i for i, b in enumerate(self._body_ids)}
        self._parents = np.array([where.get(int(p), -1) for p in
                                  self.physics.model.body_parentid[self._body_ids]])
        self.frame = None
        self._gaze = None

    def close(self) -> None:
        self.ego.close()

    def reset(self, setups, *, renders: bool = True) -> list:
        del renders
        if len(setups) != 1:
            raise ValueError(f"RenderedWorld plays one episode at a time, got {len(setups)}")
        layouts = self.walkway.reset([s.env_seed for s in setups], [s.active for s in setups])
        self.scene.set_layout(layouts[0])
        self.ego.reload_model()   # the ground plane was resized
        self._gaze = None
        self._pose_body()
        return layouts

    def _pose_body(self) -> None:
        w = self.walkway
        self.avatar.set_state(self.physics, xy=w.xy[0], heading_rad=float(w.heading[0]),
                              phase=float(w.phase[0]), amplitude=float(w.amplitude[0]),
                              gaze_target=self._gaze)

    def step(self, actions) -> StepOutcome:
        out = self.walkway.step(actions)
        for i in np.flatnonzero(out.litter_hit[0]):
            self.scene.arena.remove(self.physics, "litter", int(i))
        return out

    def render_fn(self, name: str, target_ground_xyz: np.ndarray):
        """Turn the eye to the target (ground frame), render; ``make_render_fn``'s contract."""
        from modules.frames import ground_to_world, pose_in_ground  # noqa: PLC0415

        del name
        xy, heading = self.walkway.pose()
        self._gaze = ground_to_world(target_ground_xyz, xy[0], float(heading[0]))
        self._pose_body()
        rgb = self.ego.render()
        pos_world, rot_world = self.ego.pose_world()
        pos, rot = pose_in_ground(pos_world, rot_world, xy[0], float(heading[0]))
        self.frame = (rgb, self.ego.intrinsics(), pos_world, rot_world)
        return rgb, self.ego.intrinsics(), pos, rot

    def skeleton_parents(self) -> np.ndarray:
        return self._parents

    def body(self, b: int) -> tuple[np.ndarray, np.ndarray]:
        del b
        self._pose_body()
        return self.physics.data.xpos[self._body_ids].copy(), self.avatar.head_xyz(self.physics)


class MujocoWorld:
    """One walkway episode in MuJoCo (``scenes.make_env``): the reference world, and the
    one that renders the egocentric camera (``render_fn``)."""

    def __init__(self, scene, task_config) -> None:
        from scenes import make_env  # noqa: PLC0415

        self.env = make_env(scene, seed=0, task_config=task_config)
        self.task = self.env.task
        self.ego = None
        self.render_fn = None
        self.frame = None  # (rgb, intrinsics, cam_pos_world, cam_R_world) of the last render
        self._bodies = None
        self.renders = False

    def close(self) -> None:
        self._close_ego()
        self.env.close()

    def _close_ego(self) -> None:
        if self.ego is not None:
            self.ego.close()
            self.ego = None

    def reset(self, setups, *, renders: bool = False) -> list:
        if len(setups) != 1:
            raise ValueError(f"MujocoWorld plays one episode at a time, got {len(setups)}")
        setup = setups[0]
        self.task.set_active(setup.active)
        self.env.random_state.seed(setup.env_seed)
        self.env.reset()
        self._bodies = None
        self.renders = renders
        if renders:
            self._make_ego()
        return [self.task.arena.layout]

    def _make_ego(self) -> None:
        from avatar.camera import EgoCamera, apply_fast_render_settings  # noqa: PLC0415
        from tools.experiments.render import make_render_fn  # noqa: PLC0415

        self._close_ego()
        apply_fast_render_settings(self.env.physics.model)
        self.ego = EgoCamera(self.env.physics, self.task.avatar, width=128, height=96)
        render = make_render_fn(self.env, self.ego)

        def render_fn(*args, **kwargs):
            frame = render(*args, **kwargs)
            self.frame = (frame[0], frame[1], *self.ego.pose_world())
            return frame
        self.render_fn = render_fn

    def pose(self):
        physics, avatar = self.env.physics, self.task.avatar
        return avatar.xy(physics)[None], np.array([avatar.heading_rad(physics)])

    def truth(self) -> np.ndarray:
        gt = self.task.ground_truth(self.env.physics)
        return np.array([[np.asarray(gt[TRUTH_KEYS[m]], float) for m in MODULES]])

    def objects(self) -> list:
        """[(litter (k, 2), obstacle (k, 2))]: every present object's egocentric (distance_m,
        angle_rad) (``scenes.layout.egocentric_objects``; privileged foveal measurements)."""
        from scenes.layout import egocentric_objects  # noqa: PLC0415

        physics, task = self.env.physics, self.task
        layout, avatar = task.arena.layout, task.avatar
        pose = (avatar.xy(physics), avatar.heading_rad(physics))
        return [(egocentric_objects(*pose, layout.litter_xy, task.litter_present),
                 egocentric_objects(*pose, layout.obstacle_xy))]

    def step(self, actions) -> StepOutcome:
        timestep = self.env.step(np.int64(np.asarray(actions).reshape(())))
        task, layout = self.task, self.task.arena.layout
        hits = task.last_hits
        litter = np.zeros((1, len(layout.litter_xy)), bool)
        obstacle = np.zeros((1, len(layout.obstacle_xy)), bool)
        litter[0, hits["litter"]] = True
        obstacle[0, hits["obstacle"]] = True
        info = task.last_step_info
        rewards = task.module_rewards
        return StepOutcome(G=np.array([float(timestep.reward)]),
                           rewards=np.array([[rewards[m] for m in MODULES]]),
                           heading_change_deg=np.array([info.heading_change_deg]),
                           path=info.path_xy[None], on_walkway=np.array([task.last_on_walkway]),
                           litter_hit=litter, obstacle_hit=obstacle)

    def _skeleton(self) -> tuple:
        """(walker bodies, parent index per body) of the compiled model (cached per episode)."""
        if self._bodies is None:
            physics = self.env.physics
            bodies = self.task.avatar.walker.mjcf_model.find_all("body")
            ids = np.asarray(physics.bind(bodies).element_id)
            where = {int(b): i for i, b in enumerate(ids)}
            parents = np.array([where.get(int(p), -1) for p in physics.model.body_parentid[ids]])
            self._bodies = (bodies, parents)
        return self._bodies

    def skeleton_parents(self) -> np.ndarray:
        return self._skeleton()[1]

    def body(self, b: int) -> tuple[np.ndarray, np.ndarray]:
        del b
        physics = self.env.physics
        return (np.asarray(physics.bind(self._skeleton()[0]).xpos).copy(),
                self.task.avatar.head_xyz(physics))


class _ListStep:
    """A list of scalar ``PerceptionStep`` as the loop's batched step."""

    def __init__(self, steps) -> None:
        self.steps = steps
        self.fixated = np.array([_index_of(s.fixated) for s in steps])

    def record(self, b: int, pose_world=None):
        del pose_world  # the scalar step filled target_world_xyz already
        return self.steps[b]


class PerceptionList:
    """B scalar perception models (``modules.perception.make_perception``) as one batch."""

    takes_policy = True
    """``step`` reads each run's priced Q tables from the policy (``gaze_tables(b)``), not
    an array."""

    def __init__(self, models) -> None:
        self.models = list(models)
        self.renders = self.models[0].renders
        self.mode = self.models[0].mode

    def reset(self, active, truth: np.ndarray) -> None:
        for model, on, tr in zip(self.models, active, truth):
            names = [m for m, a in zip(MODULES, on) if a]
            model.reset(names, {m: tr[MODULES.index(m)] for m in names})

    def step(self, policy, *, truth, objects=None, render_fn=None, pose_world=None) -> _ListStep:
        """objects: per run (litter, obstacle) polar arrays, given to the scalar models as
        ``truth[OBJECT_TRUTH_KEYS[m]]`` (privileged foveal measurements)."""
        steps = []
        for b, model in enumerate(self.models):
            tr = None if truth is None else {m: truth[b, i] for i, m in enumerate(MODULES)}
            if tr is not None and objects is not None:
                tr.update({OBJECT_TRUTH_KEYS[m]: objects[b][i] for i, m in enumerate(MODULES[:2])})
            pose = None if pose_world is None else (pose_world[0][b], float(pose_world[1][b]))
            steps.append(model.step(policy.gaze_tables(b), truth=tr, render_fn=render_fn,
                                    pose_world=pose))
        return _ListStep(steps)

    def states(self) -> np.ndarray:
        out = np.full((len(self.models), len(MODULES)), -1)
        for b, model in enumerate(self.models):
            for m, s in model.states().items():
                out[b, MODULES.index(m)] = s
        return out

    def predict_motion(self, turn_rad: np.ndarray, forward_m: float) -> None:
        for model, turn in zip(self.models, np.asarray(turn_rad).tolist()):
            model.predict_motion(turn, forward_m)

    def beliefs(self, b: int) -> dict:
        return self.models[b].beliefs()


def _state_dict(row: np.ndarray) -> dict[str, int]:
    return {m: int(s) for m, s in zip(MODULES, row.tolist()) if s >= 0}


class PolicyList:
    """B dict-based policies (``episode.Policy``) as one batch."""

    def __init__(self, policies) -> None:
        self.policies = list(policies)
        self.B = len(self.policies)

    def begin_episode(self) -> None:
        pass

    def q_tables(self, b: int) -> dict[str, np.ndarray]:
        return self.policies[b].q_tables()

    def gaze_tables(self, b: int) -> dict[str, np.ndarray]:
        """Run b's tables the gaze prices: its policy's ``gaze_tables()`` if it has one,
        else its Q tables."""
        p = self.policies[b]
        return p.gaze_tables() if hasattr(p, "gaze_tables") else p.q_tables()

    def r_hat_tables(self, b: int) -> dict[str, np.ndarray]:
        return self.policies[b].r_hat_tables()

    def q_batch(self) -> np.ndarray:
        """(B, 3, 441, 5) stacked tables the gaze prices (``gaze_tables``; zeros for inactive
        modules), a copy."""
        tables = [self.gaze_tables(b) for b in range(self.B)]
        shape = next(iter(tables[0].values())).shape
        return np.stack([np.stack([t.get(m, np.zeros(shape)) for m in MODULES]) for t in tables])

    def act(self, states: np.ndarray, rngs) -> np.ndarray:
        return np.array([p.act(_state_dict(s), rng)
                         for p, s, rng in zip(self.policies, states, rngs)])

    def learn(self, states, actions, G, individual, next_states, next_actions) -> None:
        for b, p in enumerate(self.policies):
            p.learn(_state_dict(states[b]), int(actions[b]), float(G[b]),
                    dict(zip(MODULES, map(float, individual[b]))),
                    _state_dict(next_states[b]), int(next_actions[b]))
