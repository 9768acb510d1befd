"""Rerun logging of ``walter train`` through ``tools.recording.sink.RerunSink``.

Every episode's metrics go to ``episode/<metric>`` on the ``episode`` timeline. Step
data (scene, avatar, gaze ray, egocentric image, modules, action, rewards) is logged
only for the episodes ``records(e)`` selects (``record_every``: episode 0 and every
k-th), to keep paper-scale recordings small. Richer sink methods (``log_scene``,
``log_avatar``, ...) are called only if the sink has them. The ``step`` timeline counts
decision steps over the whole run (episode * episode_steps + t).

On resume the earlier recording is copied into the new ``run.rrd`` first, so the file
holds the whole run.
"""
from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from modules.constants import MODULES


def open_sink(out: Path, config: dict, *, resume: bool):
    """A ``TrainSink`` writing ``out/run.rrd`` (None if rerun cannot be imported)."""
    from tools.recording.sink import RerunSink  # noqa: PLC0415

    path = out / "run.rrd"
    previous = None
    if resume and path.is_file():
        previous = out / ".run.previous.rrd"
        os.replace(path, previous)
    sink = RerunSink(path, application_id="walter_train",
                     recording_id=f"walter-train-seed{config['seed']}",
                     image_every=config["image_every"])
    if previous is not None:
        _copy_previous(sink, previous)
    else:
        sink.log_config(config)
    return TrainSink(sink, config)


def _copy_previous(sink, previous: Path) -> None:
    import rerun as rr  # noqa: PLC0415 (tools/ may import rerun)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rr.send_chunks(rr.chunk.RrdReader(previous).stream(), recording=sink.rec)
        sink.flush()
    except Exception as exc:  # noqa: BLE001 — keep the old file rather than fail the run
        keep = previous.with_name("run.before-resume.rrd")
        os.replace(previous, keep)
        warnings.warn(f"could not copy {previous.name} into run.rrd ({exc}); kept as {keep.name}")
        return
    previous.unlink()


def _has(obj, name: str) -> bool:
    return callable(getattr(obj, name, None))


class TrainSink:
    """Adapter from the training loop to ``RerunSink``."""

    def __init__(self, sink, config: dict) -> None:
        self.sink = sink
        self.every = int(config["record_every"])
        self.steps = int(config["episode_steps"])
        self.step_s = 0.3
        self._parents = None

    def records(self, episode: int) -> bool:
        return self.every > 0 and episode % self.every == 0

    def close(self) -> None:
        self.sink.close()

    def begin_episode(self, runner, episode: int) -> None:
        sink, layout = self.sink, runner.task.arena.layout
        self.step_s = runner.step_s
        sink.set_time(step=episode * self.steps, episode=episode,
                      sim_time_s=episode * self.steps * self.step_s)
        if _has(sink, "log_scene"):
            sink.log_scene(layout.centerline, layout.width_m, layout.litter_xy,
                           layout.obstacle_xy, object_radius_m=layout.object_radius_m)
        walker = runner.task.avatar.walker
        physics = runner.env.physics
        bodies = walker.mjcf_model.find_all("body")
        ids = np.asarray(physics.bind(bodies).element_id)
        parent_id = physics.model.body_parentid[ids]
        where = {int(b): i for i, b in enumerate(ids)}
        self._bodies = bodies
        self._parents = np.array([where.get(int(p), -1) for p in parent_id])

    def log_step(self, runner, episode, t, ps, states, action, G, individual, perception):
        sink, physics, task = self.sink, runner.env.physics, runner.task
        step = episode * self.steps + t
        sink.set_time(step=step, sim_time_s=(step + 1) * self.step_s)
        if _has(sink, "log_rewards"):
            sink.log_rewards(G, individual)
            sink.log_action(action, float(task.last_step_info.heading_change_deg))
        else:
            sink.log_scalars({"reward/G": G, "action/index": action})
        if _has(sink, "log_litter_removed"):
            for i in task.last_hits["litter"]:
                sink.log_litter_removed(i)
        if _has(sink, "log_avatar"):
            xyz = np.asarray(physics.bind(self._bodies).xpos)
            avatar = task.avatar
            sink.log_avatar(xyz, self._parents, avatar.xy(physics), avatar.heading_rad(physics),
                            episode=episode)
        target = getattr(ps, "target_world_xyz", None)
        if target is not None and _has(sink, "log_gaze"):
            sink.log_gaze(task.avatar.head_xyz(physics), np.asarray(target, float), ps.fixated)
        if runner.last_frame is not None and _has(sink, "log_ego_image") \
                and sink.wants_image(step):
            # the frame the perception saw this step, posed where the eye was then
            sink.log_ego_image(step, runner.last_frame[0], runner.ego.intrinsics(),
                               *runner.last_pose)
        if _has(sink, "log_module"):
            self._log_modules(runner, states, action, perception)

    def _log_modules(self, runner, states, action, perception) -> None:
        agent = runner.agent
        beliefs = perception.beliefs()
        for i, m in enumerate(MODULES):
            if m not in agent.active:
                self.sink.log_module(m, active=False)
                continue
            s = int(states[m])
            mean, cov = beliefs.get(m, (None, None))
            if mean is not None and not np.all(np.isfinite(mean)):
                mean, cov = None, None
            self.sink.log_module(m, active=True, belief_mean=mean, belief_cov=cov,
                                 state_index=s, q_values=agent.q[i, s],
                                 r_hat=float(agent.r_hat[i, s, action]))

    def log_episode_row(self, episode: int, row: dict) -> None:
        flat = {k: float(v) for k, v in row.items()
                if isinstance(v, (int, float)) and not isinstance(v, bool) and k != "episode"}
        for group in ("normalised_rms_error", "mean_estimate_on_paid", "fixation_shares"):
            for m, v in row.get(group, {}).items():
                if v is not None and np.isfinite(v):
                    flat[f"{group}/{m}"] = float(v)
        for m in MODULES:
            flat[f"active/{m}"] = float(m in row["active"])
        if _has(self.sink, "log_episode"):
            self.sink.log_episode(episode, flat)
        else:
            self.sink.log_scalars({f"episode/{k}": v for k, v in flat.items()}, episode=episode)
