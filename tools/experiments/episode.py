"""One episode of the walkway experiment: env + perception + agent (+ Rerun logging).

Step t of an episode (DESIGN.md): perception.step (gaze, look, see, predict) → module
states s_t → action a_t (softmax, Eq. 9) → [learn the previous transition with
(s_{t-1}, a_{t-1}, G_{t-1}, s_t, a_t)] → env.step(a_t) → G_t, individual rewards →
perception.predict_motion. After the last env step one more perception step gives the
bootstrap pair (s_T, a_T) of the last transition (episodes end by truncation).
"""
from __future__ import annotations

import math

import numpy as np

from modules.agent import ModularAgent, reward_estimates
from modules.constants import MODULES
from scenes.task import TaskConfig
from tools.experiments import runstate as ts
from modules.perception.truth import make_perception, truth_from_observation


class EpisodeRunner:
    """Owns the environment; ``run_episode(e)`` plays and learns one episode, returns its row."""

    def __init__(self, cfg, agent: ModularAgent, sink=None, *, on_step=None,
                 progress=None) -> None:
        from scenes import make_env  # noqa: PLC0415

        self.cfg, self.agent, self.sink = cfg, agent, sink
        self.on_step, self.progress = on_step, progress
        rewards = cfg.reward_values
        self.task_config = TaskConfig(episode_steps=cfg.episode_steps,
                                      litter_reward=rewards["litter"],
                                      obstacle_reward=rewards["obstacle"],
                                      walkway_reward=rewards["walkway"],
                                      object_field_deg=cfg.object_field_deg)
        self.env = make_env(cfg.scene, seed=0, task_config=self.task_config)
        self.task = self.env.task
        avatar_cfg = self.task.avatar.config
        self.forward_m = avatar_cfg.speed_m_s * avatar_cfg.step_s
        self.step_s = avatar_cfg.step_s
        self.actions_deg = self.task_config.actions_deg
        self.ego = None
        self.render_fn = None
        self.last_frame = None  # (rgb, intrinsics, cam_pos, cam_R) of the last render
        self.last_pose = None   # world (cam_pos, cam_R) of that render
        self.timing = None  # bench: dict of accumulated seconds, or None

    def close(self) -> None:
        self._close_ego()
        self.env.close()

    def _close_ego(self) -> None:
        if self.ego is not None:
            self.ego.close()
            self.ego = None

    def _start(self, episode: int, rng_states):
        env_rng, agent_rng, perc_rng = ts.restore_generators(self.cfg.seed, episode, rng_states)
        active = self.agent.draw_active(agent_rng)
        self.agent.begin_episode(episode, active)
        self.task.set_active(active)
        self.env.random_state.seed(env_rng.integers(0, 2**32, size=4, dtype=np.uint64)
                                   .astype(np.uint32))
        timestep = self.env.reset()
        perception = make_perception(self.cfg.perception, self.cfg.gaze, perc_rng)
        if self.cfg.perception == "rendered":
            self._make_ego()
        truth = truth_from_observation(timestep.observation)
        perception.reset(self.agent.active, {m: truth[m] for m in self.agent.active})
        return agent_rng, perception, truth

    def _make_ego(self) -> None:
        from avatar.camera import EgoCamera, apply_fast_render_settings  # noqa: PLC0415
        from tools.experiments.render import make_render_fn  # noqa: PLC0415

        self._close_ego()
        apply_fast_render_settings(self.env.physics.model)
        self.ego = EgoCamera(self.env.physics, self.task.avatar)
        render = make_render_fn(self.env, self.ego)

        def render_fn(*args, **kwargs):
            frame = render(*args, **kwargs)
            self.last_frame, self.last_pose = frame, self.ego.pose_world()
            return frame
        self.render_fn = render_fn

    def _perceive(self, perception, truth, agent_rng):
        rendered = self.cfg.perception == "rendered"
        physics, avatar = self.env.physics, self.task.avatar
        ps = perception.step(self.agent.q_tables(), truth=None if rendered else truth,
                             render_fn=self.render_fn if rendered else None,
                             pose_world=(avatar.xy(physics), avatar.heading_rad(physics)))
        states = perception.states()
        if self.cfg.policy == "random":
            action = int(agent_rng.integers(len(self.actions_deg)))
        else:
            action = self.agent.act(states, agent_rng)
        return ps, states, action

    def run_episode(self, episode: int, rng_states=None) -> dict:
        """Play and learn episode ``episode``; returns its summary row."""
        agent_rng, perception, truth = self._start(episode, rng_states)
        log = self.sink is not None and self.sink.records(episode)
        if log:
            self.sink.begin_episode(self, episode)
        stats = _EpisodeStats(self.agent.active, self.task.arena.layout)
        ps, states, action = self._perceive(perception, truth, agent_rng)
        for t in range(self.cfg.episode_steps):
            timestep = self.env.step(np.int64(action))
            G = float(timestep.reward)
            individual = self.task.module_rewards
            truth = truth_from_observation(timestep.observation)
            stats.add(self.task, ps, G, individual)
            if log:  # before the next perception step: its frame is still this step's
                self.sink.log_step(self, episode, t, ps, states, action, G, individual,
                                   perception)
            perception.predict_motion(math.radians(self.actions_deg[action]), self.forward_m)
            next_ps, next_states, next_action = self._perceive(perception, truth, agent_rng)
            self.agent.learn(states, action, G, individual, next_states, next_action)
            ps, states, action = next_ps, next_states, next_action
            if self.on_step is not None:
                self.on_step(episode, t)
        row = stats.row(episode, self.agent, self.task)
        row["tau"] = self.agent.tau
        est = reward_estimates(self.agent, self.cfg.reward_values)
        row["normalised_rms_error"] = {m: est[m]["normalised_rms_error"] for m in MODULES}
        row["mean_estimate_on_paid"] = {m: est[m]["mean_estimate_on_paid"] for m in MODULES}
        if self.sink is not None:
            self.sink.log_episode_row(episode, row)
        return row


NEAR_M = 1.0
"""An obstacle whose centre comes within this distance of the avatar's path is "passed near"
(a hit needs < body radius + object radius = 0.45 m): the exposure that obstacle hits are
normalised by, so that walkers that stay among the obstacles and walkers that leave them
can be compared."""


class _EpisodeStats:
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

    def add(self, task, ps, G, individual) -> None:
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
        name = getattr(ps, "fixated", None) or "none"
        self.fixations[name] = self.fixations.get(name, 0) + 1

    def row(self, episode: int, agent, task) -> dict:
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
