"""The walkway episode loop — the one loop that train, eval-gaze and the train benchmark drive.

Step t of an episode (DESIGN.md): perception.step (gaze, look, see) → module states s_t →
action a_t (the policy, e.g. softmax over Σ Q, Eq. 9) → [learn the previous transition
(s_{t-1}, a_{t-1}, G_{t-1}, s_t, a_t)] → env.step(a_t) → G_t (Eq. 12), individual rewards →
perception.predict_motion. After the last env step one more perception step gives the
bootstrap pair (s_T, a_T) of the last transition (episodes end by truncation).

Who decides what: the caller gives each episode an ``EpisodeSetup`` (active modules,
random streams, perception config) and a ``Policy`` (acts, and learns or not); the runner
owns the environment, the egocentric camera and the behaviour statistics, and hands one
``StepRecord`` per step to the sink (Rerun) and to ``on_step``.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Protocol

import numpy as np

from modules.constants import N_ACTIONS, TRUTH_KEYS
from modules.perception import PerceptionConfig, make_perception


class Policy(Protocol):
    """What the loop asks of an agent. ``modules.agent.ModularAgent`` is one."""

    def q_tables(self) -> dict[str, np.ndarray]:
        """{module: (441, 5) Q table} of the active modules (for Eq. 11 gaze)."""

    def r_hat_tables(self) -> dict[str, np.ndarray]:
        """{module: (441, 5) reward estimates r̂} of the active modules ({} if it has none)."""

    def act(self, states: dict[str, int], rng: np.random.Generator) -> int:
        """Action index 0..4 for the module states."""

    def learn(self, states, action, G, individual, next_states, next_action):
        """One credit + SARSA step (or nothing, for a fixed policy)."""


class RandomHeadings:
    """Uniformly random headings (a baseline) while ``agent`` still learns from them."""

    def __init__(self, agent) -> None:
        self.agent = agent

    def q_tables(self) -> dict[str, np.ndarray]:
        return self.agent.q_tables()

    def r_hat_tables(self) -> dict[str, np.ndarray]:
        return self.agent.r_hat_tables()

    def act(self, states, rng) -> int:
        del states
        return int(rng.integers(N_ACTIONS))

    def learn(self, *args):
        return self.agent.learn(*args)


@dataclasses.dataclass(frozen=True)
class EpisodeSetup:
    """Everything random or chosen about one episode."""

    episode: int
    """Episode index (the Rerun ``episode`` timeline; the step timeline is episode * steps + t)."""
    active: tuple[str, ...]
    """Active modules, canonical order: summed into G (Eq. 12), perceived, acting."""
    env_seed: np.ndarray
    """(4,) uint32 seed of the environment's random state (layout, heading noise)."""
    perception: PerceptionConfig
    """Perception mode, gaze scheduler and noise levels of this episode."""
    perception_rng: np.random.Generator
    """Perception noise and gaze ties."""
    policy_rng: np.random.Generator
    """Action draws."""
    steps: int | None = None
    """Decision steps (None: the task's episode_steps)."""


@dataclasses.dataclass(frozen=True)
class StepRecord:
    """One decision step, as the loop saw it: what the sink logs and ``on_step`` receives.

    Positions are world metres; angles radians unless named ``_deg``. ``body_xyz`` and
    ``frame`` are filled only when the step is recorded (they cost a MuJoCo read).
    """

    episode: int
    t: int
    step: int
    """Global decision step: episode * episode_steps + t."""
    perception: object
    """The ``modules.perception.PerceptionStep`` that chose the fixation this step."""
    states: dict[str, int]
    action: int
    heading_change_deg: float
    """Applied heading change (command + noise)."""
    G: float
    """Global reward of the active modules (Eq. 12)."""
    individual: dict[str, float]
    """True per-module rewards — evaluation only, never shown to the learner."""
    litter_removed: tuple[int, ...]
    obstacles_hit: tuple[int, ...]
    on_walkway: bool
    avatar_xy: np.ndarray
    heading_rad: float
    head_xyz: np.ndarray
    beliefs: dict[str, tuple[np.ndarray, np.ndarray]]
    q_tables: Mapping[str, np.ndarray]
    """{module: (441, 5)} the policy acted with (views; do not modify)."""
    r_hat: dict[str, float] | None = None
    """{module: r̂(s, a)} of this step's pair before learning (recorded steps, learners only)."""
    body_xyz: np.ndarray | None = None
    """(n_bodies, 3) walker body positions (recorded steps only)."""
    frame: tuple | None = None
    """(rgb (H, W, 3), intrinsics, cam_pos_world (3,), cam_R_world (3, 3)) of the frame
    perception saw this step (rendered mode, recorded steps), else None."""


@dataclasses.dataclass(frozen=True)
class EpisodeStart:
    """What the sink needs at an episode's start."""

    episode: int
    step: int
    layout: object
    """The ``scenes.layout.Layout`` of this episode."""
    skeleton_parents: np.ndarray
    """(n_bodies,) index of each walker body's parent in ``StepRecord.body_xyz`` (-1: root)."""
    step_s: float


class EpisodeRunner:
    """Owns the environment; ``run_episode(setup, policy)`` plays one episode, returns its row.

    ``task_config``: a ``scenes.task.TaskConfig``; ``sink``: an object with
    ``records(episode)``, ``begin_episode(EpisodeStart)``, ``log_step(StepRecord)`` (e.g.
    ``tools.recording.train.TrainSink``) or None; ``on_step(StepRecord)`` is called after every
    decision step (tests use it to interrupt a run, benchmarks to time steps).
    """

    def __init__(self, scene, task_config, *, sink=None,
                 on_step: Callable[[StepRecord], None] | None = None) -> None:
        from scenes import make_env  # noqa: PLC0415

        self.sink, self.on_step = sink, on_step
        self.env = make_env(scene, seed=0, task_config=task_config)
        self.task = self.env.task
        avatar_cfg = self.task.avatar.config
        self.forward_m = avatar_cfg.speed_m_s * avatar_cfg.step_s
        self.step_s = avatar_cfg.step_s
        self.actions_deg = task_config.actions_deg
        self.episode_steps = task_config.episode_steps
        self.ego = None
        self.render_fn = None
        self._vision = None
        self._frame = None  # (rgb, intrinsics, cam_pos_world, cam_R_world) of the last render
        self._bodies = None

    def close(self) -> None:
        self._close_ego()
        self.env.close()

    def _close_ego(self) -> None:
        if self.ego is not None:
            self.ego.close()
            self.ego = None

    # --- episode start ---------------------------------------------------------------
    def begin(self, setup: EpisodeSetup):
        """Reset the scene and perception for ``setup``; returns the perception."""
        self.task.set_active(setup.active)
        self.env.random_state.seed(setup.env_seed)
        self.env.reset()
        self._bodies = None
        perception = make_perception(setup.perception, setup.perception_rng)
        if perception.renders:
            self._make_ego()
            perception.vision = self.vision
        perception.reset(setup.active, {m: v for m, v in self.truth().items()
                                        if m in setup.active})
        return perception

    @property
    def vision(self):
        """The visual routines with the scene's colour classes (made on first use)."""
        if self._vision is None:
            from modules.vision import VisualRoutines  # noqa: PLC0415
            from scenes.appearance import vision_config  # noqa: PLC0415

            self._vision = VisualRoutines(vision_config(self.task.arena.spec))
        return self._vision

    def truth(self) -> dict[str, np.ndarray]:
        """{module: (2,) ground truth} now (evaluation only; the truth/privileged input)."""
        gt = self.task.ground_truth(self.env.physics)
        return {m: np.asarray(gt[k], float) for m, k in TRUTH_KEYS.items()}

    def _make_ego(self) -> None:
        from avatar.camera import EgoCamera, apply_fast_render_settings  # noqa: PLC0415
        from tools.experiments.render import make_render_fn  # noqa: PLC0415

        self._close_ego()
        apply_fast_render_settings(self.env.physics.model)
        self.ego = EgoCamera(self.env.physics, self.task.avatar, width=128, height=96)
        render = make_render_fn(self.env, self.ego)

        def render_fn(*args, **kwargs):
            frame = render(*args, **kwargs)
            self._frame = (frame[0], frame[1], *self.ego.pose_world())
            return frame
        self.render_fn = render_fn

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

    # --- the loop --------------------------------------------------------------------
    def _perceive(self, perception, policy, rng):
        physics, avatar = self.env.physics, self.task.avatar
        ps = perception.step(policy.q_tables(),
                             truth=None if perception.renders else self.truth(),
                             render_fn=self.render_fn if perception.renders else None,
                             pose_world=(avatar.xy(physics), avatar.heading_rad(physics)))
        states = perception.states()
        return ps, states, policy.act(states, rng)

    def run_episode(self, setup: EpisodeSetup, policy: Policy) -> dict:
        """Play (and, if the policy learns, learn) one episode; returns its behaviour row."""
        perception = self.begin(setup)
        episode, steps = setup.episode, setup.steps or self.episode_steps
        log = self.sink is not None and self.sink.records(episode)
        if log:
            self.sink.begin_episode(EpisodeStart(
                episode=episode, step=episode * self.episode_steps,
                layout=self.task.arena.layout, skeleton_parents=self._skeleton()[1],
                step_s=self.step_s))
        stats = EpisodeStats(setup.active, self.task.arena.layout)
        rng = setup.policy_rng
        ps, states, action = self._perceive(perception, policy, rng)
        for t in range(steps):
            timestep = self.env.step(np.int64(action))
            G = float(timestep.reward)
            individual = self.task.module_rewards
            stats.add(self.task, ps, G)
            if log or self.on_step is not None:
                record = self._record(episode, t, ps, states, action, G, individual,
                                      perception, policy, full=log)
                if log:  # before the next perception step: its frame is still this step's
                    self.sink.log_step(record)
            perception.predict_motion(math.radians(self.actions_deg[action]), self.forward_m)
            next_ps, next_states, next_action = self._perceive(perception, policy, rng)
            policy.learn(states, action, G, individual, next_states, next_action)
            ps, states, action = next_ps, next_states, next_action
            if self.on_step is not None:
                self.on_step(record)
        return stats.row(episode, self.task)

    def _record(self, episode, t, ps, states, action, G, individual, perception, policy, *,
                full: bool) -> StepRecord:
        physics, task, avatar = self.env.physics, self.task, self.task.avatar
        hits = task.last_hits
        body_xyz = np.asarray(physics.bind(self._skeleton()[0]).xpos).copy() if full else None
        return StepRecord(
            episode=episode, t=t, step=episode * self.episode_steps + t, perception=ps,
            states=dict(states), action=int(action),
            heading_change_deg=float(task.last_step_info.heading_change_deg), G=G,
            individual=dict(individual), litter_removed=tuple(hits["litter"]),
            obstacles_hit=tuple(hits["obstacle"]), on_walkway=bool(task.last_on_walkway),
            avatar_xy=avatar.xy(physics), heading_rad=avatar.heading_rad(physics),
            head_xyz=avatar.head_xyz(physics), beliefs=perception.beliefs(),
            q_tables=policy.q_tables(), body_xyz=body_xyz,
            r_hat={m: float(tab[states[m], action]) for m, tab in policy.r_hat_tables().items()}
            if full else None,
            frame=self._frame if (full and perception.renders) else None)


NEAR_M = 1.0
"""An obstacle whose centre comes within this distance of the avatar's path is "passed near"
(a hit needs < body radius + object radius = 0.45 m): the exposure that obstacle hits are
normalised by, so that walkers that stay among the obstacles and walkers that leave them
can be compared."""


class EpisodeStats:
    """Per-episode behaviour metrics (evaluation only)."""

    def __init__(self, active, layout) -> None:
        self.active = tuple(active)
        self.start_xy = np.asarray(layout.start_xy, float).copy()
        self.obstacle_xy = np.asarray(layout.obstacle_xy, float).reshape(-1, 2)
        self.obstacle_min_m = np.full(len(self.obstacle_xy), np.inf)
        self.G = 0.0
        self.litter = 0
        self.obstacle_steps = 0
        self.obstacles_hit: set[int] = set()
        self.on_walkway = 0
        self.steps = 0
        self.path_m = 0.0
        self.fixations: dict[str, int] = {}

    def add(self, task, ps, G) -> None:
        hits = task.last_hits
        self.G += G
        self.litter += len(hits["litter"])
        self.obstacle_steps += bool(hits["obstacle"])
        self.obstacles_hit.update(hits["obstacle"])
        path = task.last_step_info.path_xy
        if len(self.obstacle_xy):
            d = np.linalg.norm(path[:, None, :] - self.obstacle_xy[None], axis=2).min(axis=0)
            np.minimum(self.obstacle_min_m, d, out=self.obstacle_min_m)
        self.path_m += float(np.linalg.norm(path[-1] - path[0]))
        self.on_walkway += task.last_on_walkway
        self.steps += 1
        name = ps.fixated or "none"
        self.fixations[name] = self.fixations.get(name, 0) + 1

    def row(self, episode: int, task) -> dict:
        end_xy = task.last_step_info.path_xy[-1]
        near = int((self.obstacle_min_m < NEAR_M).sum())
        return {
            "episode": episode, "active": list(self.active), "return_G": self.G,
            "litter_collected": self.litter, "obstacle_hit_steps": self.obstacle_steps,
            "obstacles_hit": len(self.obstacles_hit),
            "obstacles_passed_near": near,
            "obstacle_hit_fraction": len(self.obstacles_hit) / near if near else None,
            "on_walkway_fraction": self.on_walkway / max(self.steps, 1),
            "distance_walked_m": self.path_m,
            "net_displacement_m": float(np.linalg.norm(end_xy - self.start_xy)),
            "fixation_shares": {k: v / max(self.steps, 1) for k, v in
                                sorted(self.fixations.items())},
        }
