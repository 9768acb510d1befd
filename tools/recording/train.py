"""Rerun logging of ``walter train`` through ``tools.recording.sink.RerunSink``.

Step data (scene, avatar, gaze ray, egocentric image, modules, action, rewards) is logged
only for the episodes ``records(e)`` selects (``record_every``: episode 0 and every k-th),
to keep paper-scale recordings small. The ``step`` timeline counts decision steps over
the whole run (episode * episode_steps + t). Every episode's metrics (the summary.json
row) are on ``episode/<metric>`` over the ``episode`` timeline.

Recordings are never lost (README "What is guaranteed"):

* each recorded episode is written to its own file ``.recording/episode-NNNNNN.rrd`` in
  the run folder, through a temp file that is renamed only once the episode is complete
  (an interrupted episode's partial steps are dropped with its temp file);
* when the sink closes (end of run, Ctrl-C, SIGTERM, an error) ``run.rrd`` is rebuilt in a
  temp file from the previous ``run.rrd`` (its step data before the first new episode),
  the episode files and the episode metrics of the rows, and renamed onto ``run.rrd``;
  only then are the episode files removed. Until that rename the earlier ``run.rrd``
  stays as it was.
* after ``kill -9`` the episode files of the episodes the checkpoint holds stay (the
  others are replayed by ``--resume`` and removed), so the next ``--resume`` recovers every
  recorded episode.
"""
from __future__ import annotations

import contextlib
import re
import warnings
from pathlib import Path

import numpy as np

from modules.constants import MODULES

SEGMENTS = ".recording"
"""Hidden folder of a run holding the episode files not yet merged into run.rrd."""
APPLICATION_ID = "walter_train"
_SEGMENT = re.compile(r"^episode-(\d{6,})\.rrd$")


def segment_path(out: Path, episode: int) -> Path:
    return out / SEGMENTS / f"episode-{episode:06d}.rrd"


def segments(out: Path) -> dict[int, Path]:
    """{episode: file} of the complete episode files in ``out/.recording``."""
    folder = out / SEGMENTS
    found = {}
    if folder.is_dir():
        for p in folder.iterdir():
            m = _SEGMENT.match(p.name)
            if m and p.is_file():
                found[int(m.group(1))] = p
    return dict(sorted(found.items()))


def check_recording(out: Path) -> None:
    """``UserError`` unless ``out/run.rrd`` (if any) is a readable recording: resuming must
    not fail at its end, when the earlier recording is merged (a read-only check)."""
    import rerun as rr  # noqa: PLC0415

    from modules.errors import UserError  # noqa: PLC0415

    path = out / "run.rrd"
    if not path.exists():
        return
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            readable = bool(rr.chunk.RrdReader(path).recordings())
    except (RuntimeError, OSError, ValueError) as exc:
        readable, why = False, " ".join(str(exc).split())[:120]
    else:
        why = "holds no recording"
    if not readable:
        raise UserError(f"--resume {str(out)!r}: run.rrd is not a readable Rerun recording "
                        f"({why}); move it away to resume without the episodes it holds")


def open_sink(out: Path, config: dict, *, rows: list[dict]) -> "TrainSink":
    """A ``TrainSink`` for the run in ``out`` whose first ``len(rows)`` episodes are done;
    ``rows`` is the run's own list of summary rows, which the caller keeps appending (the
    recording's episode metrics are made from it when the sink closes).

    Call it while holding the run folder's lock: it removes temp files of a killed writer
    in ``out/.recording`` and the episode files of episodes at or after ``len(rows)``
    (they are replayed).
    """
    folder = out / SEGMENTS
    folder.mkdir(exist_ok=True)
    for p in folder.glob(".*.tmp"):
        p.unlink()
    for episode, path in segments(out).items():
        if episode >= len(rows):
            path.unlink()
    return TrainSink(out, config, rows)


class TrainSink:
    """Adapter from the episode loop (``tools.experiments.episode``) to ``RerunSink``:
    ``records(episode)``, ``begin_episode(EpisodeStart)``, ``log_step(StepRecord)``,
    ``log_episode_row(episode, row)`` once an episode is complete, ``close()``. ``rows`` is
    the run's list of summary rows (shared, not copied: the caller appends to it)."""

    def __init__(self, out: Path, config: dict, rows: list[dict]) -> None:
        self.out, self.config = Path(out), config
        self.rows = rows
        self.every = int(config["record_every"])
        self.steps = int(config["episode_steps"])
        self.step_s = 0.3
        self.sink = None        # the open episode file's RerunSink
        self._episode: int | None = None
        self._closed = False

    def records(self, episode: int) -> bool:
        return self.every > 0 and episode % self.every == 0

    @property
    def recording_id(self) -> str:
        return f"walter-train-seed{self.config['seed']}"

    def begin_episode(self, start) -> None:
        from tools.recording.sink import RerunSink  # noqa: PLC0415

        self._drop_open_episode()
        self.sink = RerunSink(segment_path(self.out, start.episode),
                              application_id=APPLICATION_ID, recording_id=self.recording_id,
                              image_every=self.config["image_every"], blueprint=None)
        self._episode = start.episode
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
        """Episode ``episode`` is complete: commit its episode file (its metrics come from
        the run's rows when the sink closes)."""
        del row
        if self.sink is not None and self._episode == episode:
            self.sink.close()
            self.sink, self._episode = None, None

    def _drop_open_episode(self) -> None:
        if self.sink is not None:
            self.sink.discard()
            self.sink, self._episode = None, None

    def close(self) -> None:
        """Drop an unfinished episode and rebuild ``run.rrd`` (see module docstring)."""
        if self._closed:
            return
        self._drop_open_episode()
        merge_run(self.out, self.config, self.rows, recording_id=self.recording_id)
        self._closed = True


def episode_metrics(row: dict) -> dict[str, float]:
    """The numbers of a summary row logged on ``episode/<metric>`` (finite values only)."""
    flat = {k: float(v) for k, v in row.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool) and k != "episode"
            and np.isfinite(v)}
    for group in ("normalised_rms_error", "mean_estimate_on_paid", "fixation_shares"):
        for m, v in (row.get(group) or {}).items():
            if isinstance(v, (int, float)) and np.isfinite(v):
                flat[f"{group}/{m}"] = float(v)
    for m in MODULES:
        flat[f"active/{m}"] = float(m in row["active"])
    return flat


def merge_run(out: Path, config: dict, rows: list[dict], *, recording_id: str) -> None:
    """Rebuild ``out/run.rrd`` from the earlier run.rrd, the episode files and ``rows``
    (atomically; the episode files are removed afterwards). See the module docstring."""
    from tools.recording.sink import RerunSink  # noqa: PLC0415

    path, done = out / "run.rrd", len(rows)
    parts = {e: p for e, p in segments(out).items() if e < done}
    cutoff = min([done, *parts])
    merged = RerunSink(path, application_id=APPLICATION_ID, recording_id=recording_id,
                       image_every=config["image_every"])
    try:
        merged.log_config(config)
        seen_static: set[str] = set()
        if path.is_file():
            try:
                earlier = list(_earlier_chunks(path, cutoff))
            except (RuntimeError, OSError) as exc:   # unreadable: keep it, never drop it
                keep = _aside(path)
                warnings.warn(f"{path} is not readable ({exc}); kept as {keep.name}, the new "
                              "run.rrd holds the episodes recorded since")
                earlier = []
            _send(merged, earlier, seen_static)
        for part in parts.values():
            _send(merged, _chunks(part), seen_static)
        _log_metrics(merged, rows)
    except BaseException:
        merged.discard()
        raise
    merged.close()
    for part in segments(out).values():   # merged, or beyond the rows (replayed on resume)
        part.unlink()
    with contextlib.suppress(OSError):   # only if empty
        (out / SEGMENTS).rmdir()


def _aside(path: Path) -> Path:
    """Rename ``path`` to a free ``run.before-resume[.N].rrd`` beside it."""
    for n in range(1000):
        keep = path.with_name("run.before-resume" + (f".{n}" if n else "") + ".rrd")
        if not keep.exists():
            path.rename(keep)
            return keep
    raise FileExistsError(f"{path}: no free name to keep it under")


def _chunks(path: Path):
    import rerun as rr  # noqa: PLC0415 (tools/recording may import rerun)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # files without a footer are read all the same
        return rr.chunk.RrdReader(path).stream().to_chunks()


def _earlier_chunks(path: Path, cutoff: int):
    """Chunks of the earlier run.rrd to keep: step data of episodes before ``cutoff``
    (config and episode metrics are logged afresh)."""
    import pyarrow.compute as pc  # noqa: PLC0415
    import rerun as rr  # noqa: PLC0415

    for chunk in _chunks(path):
        entity = chunk.entity_path
        if entity == "/config" or entity.startswith("/episode/"):
            continue
        if chunk.is_static or "episode" not in chunk.timeline_names:
            yield chunk
            continue
        batch = chunk.to_record_batch()
        episodes = batch.column("episode")
        if pc.max(episodes).as_py() is not None and pc.max(episodes).as_py() < cutoff:
            yield chunk
            continue
        batch = batch.filter(pc.less(episodes, cutoff))
        if batch.num_rows:
            yield from rr.chunk.Chunk.from_record_batch(batch, entity_path=entity)


def _send(sink, chunks, seen_static: set[str]) -> None:
    """Send ``chunks`` into ``sink``; static chunks only for entities not seen yet (each
    episode file repeats the constant styles)."""
    keep = []
    for chunk in chunks:
        if chunk.is_static:
            if chunk.entity_path in seen_static:
                continue
            seen_static.add(chunk.entity_path)
        keep.append(chunk)
    if keep:
        sink.rec.send_chunks(keep)


def _log_metrics(sink, rows: list[dict]) -> None:
    """``episode/<metric>`` of every row, one column batch per metric."""
    series: dict[str, tuple[list[int], list[float]]] = {}
    for e, row in enumerate(rows):
        for name, value in episode_metrics(row).items():
            idx, vals = series.setdefault(name, ([], []))
            idx.append(e)
            vals.append(value)
    for name, (idx, vals) in series.items():
        sink.log_curves("episode", "episode", np.asarray(idx), {name: np.asarray(vals)})
