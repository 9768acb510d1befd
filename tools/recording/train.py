"""Rerun logging of ``walter train`` through ``tools.recording.sink.RerunSink``.

Every episode's metrics go to ``episode/<metric>`` on the ``episode`` timeline. Step
data (scene, avatar, gaze ray, egocentric image, modules, action, rewards) is logged
only for the episodes ``records(e)`` selects (``record_every``: episode 0 and every
k-th), to keep paper-scale recordings small. The ``step`` timeline counts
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
    """A ``TrainSink`` writing ``out/run.rrd``."""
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


class TrainSink:
    """Adapter from the episode loop (``tools.experiments.episode``) to ``RerunSink``:
    ``begin_episode(EpisodeStart)``, ``log_step(StepRecord)``, ``log_episode_row``."""

    def __init__(self, sink, config: dict) -> None:
        self.sink = sink
        self.every = int(config["record_every"])
        self.steps = int(config["episode_steps"])
        self.step_s = 0.3

    def records(self, episode: int) -> bool:
        return self.every > 0 and episode % self.every == 0

    def close(self) -> None:
        self.sink.close()

    def begin_episode(self, start) -> None:
        sink, layout = self.sink, start.layout
        self.step_s, self._parents = start.step_s, start.skeleton_parents
        sink.set_time(step=start.step, episode=start.episode, sim_time_s=start.step * self.step_s)
        sink.log_scene(layout.centerline, layout.width_m, layout.litter_xy,
                       layout.obstacle_xy, object_radius_m=layout.object_radius_m)

    def log_step(self, record) -> None:
        sink, step = self.sink, record.step
        sink.set_time(step=step, sim_time_s=(step + 1) * self.step_s)
        sink.log_rewards(record.G, record.individual)
        sink.log_action(record.action, record.heading_change_deg)
        for i in record.litter_removed:
            sink.log_litter_removed(i)
        sink.log_avatar(record.body_xyz, self._parents, record.avatar_xy, record.heading_rad,
                        episode=record.episode)
        ps = record.perception
        if ps.target_world_xyz is not None:
            sink.log_gaze(record.head_xyz, np.asarray(ps.target_world_xyz, float), ps.fixated)
        if record.frame is not None and sink.wants_image(step):
            # the frame the perception saw this step, posed where the eye was then
            rgb, intrinsics, cam_pos, cam_rot = record.frame
            sink.log_ego_image(step, rgb, intrinsics, cam_pos, cam_rot)
        self._log_modules(record)

    def _log_modules(self, record) -> None:
        for m in MODULES:
            if m not in record.q_tables:
                self.sink.log_module(m, active=False)
                continue
            s = int(record.states[m])
            mean, cov = record.beliefs.get(m, (None, None))
            if mean is not None and not np.all(np.isfinite(mean)):
                mean, cov = None, None
            r_hat = (record.r_hat or {}).get(m)
            self.sink.log_module(m, active=True, belief_mean=mean, belief_cov=cov,
                                 state_index=s, q_values=record.q_tables[m][s], r_hat=r_hat)

    def log_episode_row(self, episode: int, row: dict) -> None:
        flat = {k: float(v) for k, v in row.items()
                if isinstance(v, (int, float)) and not isinstance(v, bool) and k != "episode"}
        for group in ("normalised_rms_error", "mean_estimate_on_paid", "fixation_shares"):
            for m, v in row.get(group, {}).items():
                if v is not None and np.isfinite(v):
                    flat[f"{group}/{m}"] = float(v)
        for m in MODULES:
            flat[f"active/{m}"] = float(m in row["active"])
        self.sink.log_episode(episode, flat)
