"""The Rerun sink (rerun-sdk 0.41); ``tools/recording/`` is the only package of walter that
imports ``rerun`` (tests/test_import_rules.py).

Callers hand it plain numpy arrays and dicts; it turns them into Rerun entities on the
timelines ``step`` (decision step, sequence), ``episode`` (sequence) and ``sim_time``
(simulated seconds, duration). Every sink owns its own ``rr.RecordingStream`` (never the
global one), so several recordings can be written from one process.

The recording is written to a temporary file beside ``path`` (``.NAME.XXXX.tmp``) and
renamed onto ``path`` when the sink closes — also when the ``with`` block ends by an
exception or Ctrl-C, and at interpreter exit — after a flush and a disconnect, so the file
footer is written and the recording stays readable. :meth:`RerunSink.discard` instead
drops the temporary file and leaves ``path`` untouched. A process killed by SIGKILL leaves
its temporary file behind (run folders remove such files when next opened,
``tools.experiments.io.open_run_dir``).

    with RerunSink(run_dir / "run.rrd", image_every=5) as sink:
        sink.log_config(dataclasses.asdict(cfg))
        sink.log_curves("gridworld/oracle", "episode", np.arange(n), {"reward_per_step": r})
        sink.log_scalars({"reward/G": g}, step=t, episode=e)
"""
from __future__ import annotations

import dataclasses
import datetime
import json
import os
import tempfile
import weakref
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import rerun as rr

from tools.recording.agent import AgentLogging
from tools.recording.world import WorldLogging

TIMELINES = ("step", "episode", "sim_time")
"""Timeline names used by every walter recording."""


class ScalarBuffer:
    """Per-step scalars collected in memory and sent as columns (``rr.send_columns``).

    One ``rr.log`` costs ~30 µs; a step logs ~20 scalars. Buffering them and sending
    each entity's rows in one column batch makes a scalar cost ~1 µs. ``max_rows``
    (~50 steps) bounds how far scalars lag behind the rest of a live recording.
    """

    def __init__(self, rec: rr.RecordingStream, max_rows: int = 1024) -> None:
        self.rec = rec
        self.max_rows = max_rows
        self._rows: dict[str, list[tuple]] = {}
        self._n = 0

    def add(self, path: str, value: float | np.ndarray, time: Mapping[str, float | int]) -> None:
        """Queue ``value`` (a number, or a (k,) array for k series) at ``time``."""
        key = (time.get("step"), time.get("episode"), time.get("sim_time"))
        self._rows.setdefault(path, []).append((key, value))
        self._n += 1
        if self._n >= self.max_rows:
            self.flush()

    def flush(self) -> None:
        """Send every queued row (one ``send_columns`` per entity and timeline set)."""
        rows, self._rows, self._n = self._rows, {}, 0
        for path, entries in rows.items():
            groups: dict[tuple, list] = {}
            for key, value in entries:
                groups.setdefault(tuple(k is None for k in key), []).append((key, value))
            for missing, group in groups.items():
                indexes = []
                for j, name in enumerate(TIMELINES):
                    if not missing[j]:
                        indexes.append(_time_column(name, np.array([g[0][j] for g in group])))
                values = np.array([g[1] for g in group], dtype=np.float64)
                if indexes:
                    self.rec.send_columns(path, indexes=indexes,
                                          columns=rr.Scalars.columns(scalars=values))
                else:  # no time set at all: log the last value statically
                    self.rec.log(path, rr.Scalars(values[-1]), static=True)


def _finalize(rec: rr.RecordingStream, buffer: ScalarBuffer, tmp: Path, path: Path) -> None:
    """Send queued scalars, flush and disconnect ``rec`` (writes the footer), then rename
    ``tmp`` onto ``path``.

    A module-level function (not a method) so ``weakref.finalize`` can call it at exit
    without keeping the sink alive.
    """
    try:
        buffer.flush()
        rec.flush()
    finally:
        rec.disconnect()
        if tmp.exists():
            os.replace(tmp, path)


def _time_column(index_name: str, index_values: np.ndarray) -> rr.TimeColumn:
    """A ``rr.TimeColumn``: ``sim_time`` as a duration in seconds, others as sequences."""
    if index_name == "sim_time":
        return rr.TimeColumn(index_name, duration=np.asarray(index_values, dtype=np.float64))
    values = np.asarray(index_values)
    if not np.issubdtype(values.dtype, np.integer):
        if not np.all(np.equal(np.mod(values, 1), 0)):
            raise ValueError(f"index_values for {index_name!r}: must be integers, got {values[:5]!r}")
        values = values.astype(np.int64)
    return rr.TimeColumn(index_name, sequence=values)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _to_jsonable(config: Any) -> Any:
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return dataclasses.asdict(config)
    return config


@dataclasses.dataclass(frozen=True, kw_only=True)
class RecordingConfig:
    """What a run's ``run.rrd`` keeps (pass to :meth:`RerunSink.from_config`)."""

    image_every: int = 5
    """Keep the egocentric JPEG only every k-th decision step (1 = every step); a 96x128
    frame is ~2.5 KB, the rest of a step ~2.6 KB."""
    jpeg_quality: int = 75
    """JPEG quality of the recorded egocentric images, 1..100."""

    def __post_init__(self) -> None:
        if isinstance(self.image_every, bool) or int(self.image_every) != self.image_every \
                or self.image_every < 1:
            raise ValueError(f"image_every={self.image_every!r}: must be an integer >= 1")
        if isinstance(self.jpeg_quality, bool) or int(self.jpeg_quality) != self.jpeg_quality \
                or not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality={self.jpeg_quality!r}: must be an integer in 1..100")


class RerunSink(WorldLogging, AgentLogging):
    """Records one walter run into a ``.rrd`` file; use it as a context manager.

    Time is set with :meth:`set_time` (or the ``step=``/``episode=`` arguments of some
    methods); every ``log_*`` call records at the current time. ``step`` is the global
    decision-step counter of the run (it does not restart with an episode). The scene,
    avatar, gaze and image methods come from :class:`tools.recording.world.WorldLogging`,
    the module, action, reward and episode methods from
    :class:`tools.recording.agent.AgentLogging`.

    Args:
        path: the final ``.rrd`` path; its folder must exist.
        application_id: Rerun application id (groups recordings in the viewer).
        recording_id: Rerun recording id; a random one when None.
        image_every: log the egocentric image only every ``image_every``-th step (>= 1).
        jpeg_quality: JPEG quality (1..100) of the egocentric images.
        blueprint: a ``rerun.blueprint.Blueprint`` saved into the recording as its default
            layout; ``"default"`` builds walter's default layout; None sends none.
        flush_tick_s: the SDK batches rows into chunks for up to this long (or 8 MiB)
            before writing; a hard kill (SIGKILL) loses at most that much.
        run_styles: log a run's constant styles and labels (avatar, gaze, reward notes)
            up front; False for a recording that is not of a run (``walter scene view``).
    """

    def __init__(self, path: str | os.PathLike, *, application_id: str = "walter",
                 recording_id: str | None = None, image_every: int = 5,
                 jpeg_quality: int = 75, blueprint: Any = "default",
                 flush_tick_s: float = 10.0, run_styles: bool = True) -> None:
        path = Path(path)
        if path.suffix != ".rrd":
            raise ValueError(f"path={str(path)!r}: must end in .rrd")
        if not path.parent.is_dir():
            raise ValueError(f"path={str(path)!r}: folder {str(path.parent)!r} does not exist")
        config = RecordingConfig(image_every=image_every, jpeg_quality=jpeg_quality)
        if not flush_tick_s > 0:
            raise ValueError(f"flush_tick_s={flush_tick_s!r}: must be > 0")
        self.path = path
        self.image_every = config.image_every
        self.jpeg_quality = config.jpeg_quality
        self._time: dict[str, float | int] = {}
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a run.rrd is a normal file
        self._tmp = Path(tmp)
        # Few large chunks: each chunk carries ~2 KB of schema, and the default 200 ms
        # flush tick of a slow (rendered) run would make one chunk per entity per tick.
        batcher = rr.ChunkBatcherConfig(flush_tick=datetime.timedelta(seconds=flush_tick_s),
                                        flush_num_bytes=8 * 2**20)
        self.rec = rr.RecordingStream(application_id, recording_id=recording_id,
                                      batcher_config=batcher)
        # Wall-clock timelines make recordings non-reproducible and larger; walter has its own.
        self.rec.set_log_time_enabled(False)
        self.rec.set_log_tick_enabled(False)
        if isinstance(blueprint, str) and blueprint == "default":
            from tools.recording.blueprint import default_blueprint
            blueprint = default_blueprint()
        self.rec.save(self._tmp, default_blueprint=blueprint)
        self._scalars = ScalarBuffer(self.rec)
        self._finalizer = weakref.finalize(self, _finalize, self.rec, self._scalars,
                                           self._tmp, self.path)
        self._init_world(styles=run_styles)
        self._init_agent(labels=run_styles)

    @classmethod
    def from_config(cls, path: str | os.PathLike, config: RecordingConfig,
                    **kwargs: Any) -> "RerunSink":
        """A sink with ``config``'s image cadence and quality; ``kwargs`` as ``__init__``."""
        return cls(path, image_every=config.image_every, jpeg_quality=config.jpeg_quality,
                   **kwargs)

    # --- lifetime -------------------------------------------------------------------
    def __enter__(self) -> "RerunSink":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return not self._finalizer.alive

    def close(self) -> None:
        """Flush, write the footer and rename the file onto ``path``; idempotent."""
        self._finalizer()

    def discard(self) -> None:
        """Stop recording and delete the temporary file, leaving ``path`` as it was (an
        earlier file there stays intact); idempotent, and a no-op after :meth:`close`."""
        if self._finalizer.detach() is None:
            return
        try:
            self.rec.disconnect()
        finally:
            self._tmp.unlink(missing_ok=True)

    def flush(self) -> None:
        """Push everything logged so far to the (temporary) file."""
        self._scalars.flush()
        self.rec.flush()

    # --- time -----------------------------------------------------------------------
    def set_time(self, *, step: int | None = None, episode: int | None = None,
                 sim_time_s: float | None = None) -> None:
        """Set the current time on the given timelines; the others keep their value."""
        if step is not None:
            self.rec.set_time("step", sequence=int(step))
            self._time["step"] = int(step)
        if episode is not None:
            self.rec.set_time("episode", sequence=int(episode))
            self._time["episode"] = int(episode)
        if sim_time_s is not None:
            self.rec.set_time("sim_time", duration=float(sim_time_s))
            self._time["sim_time"] = float(sim_time_s)

    @property
    def current_step(self) -> int | None:
        """The last ``step`` given to ``set_time`` (None before the first)."""
        return self._time.get("step")

    # --- generic data ---------------------------------------------------------------
    def log_config(self, config: Mapping[str, Any] | Any, entity_path: str = "config") -> None:
        """Log the whole run config (a dict or dataclass) once, as a static JSON document."""
        from tools.experiments.io import jsonable  # noqa: PLC0415  (strict: NaN as null)

        text = json.dumps(jsonable(_to_jsonable(config)), indent=2, sort_keys=True,
                          default=str, allow_nan=False)
        self.rec.log(entity_path, rr.TextDocument(f"```json\n{text}\n```",
                                                  media_type=rr.MediaType.MARKDOWN), static=True)

    def log_curves(self, entity_path: str, index_name: str, index_values: np.ndarray,
                   series: Mapping[str, np.ndarray]) -> None:
        """Send whole time series at once (``rr.send_columns``).

        Args:
            entity_path: parent path; series ``name`` goes to ``f"{entity_path}/{name}"``.
            index_name: the timeline, e.g. ``"episode"``, ``"step"`` or ``"sim_time"`` (s).
            index_values: (n,) integers (seconds for ``sim_time``).
            series: name -> (n,) float values (NaN = no value shown).
        """
        index_values = np.asarray(index_values)
        if index_values.ndim != 1:
            raise ValueError(f"index_values: must be 1-D, got shape {index_values.shape}")
        for name, values in series.items():
            values = np.asarray(values, dtype=np.float64)
            if values.shape != index_values.shape:
                raise ValueError(f"series {name!r}: shape {values.shape} must equal "
                                 f"index_values shape {index_values.shape}")
            path = f"{entity_path.rstrip('/')}/{name}"
            self.rec.log(path, rr.SeriesLines(names=name.rsplit("/", 1)[-1]), static=True)
            self.rec.send_columns(path, indexes=[_time_column(index_name, index_values)],
                                  columns=rr.Scalars.columns(scalars=values))

    def log_scalars(self, values: Mapping[str, float] | None = None, *, step: int | None = None,
                    episode: int | None = None, sim_time_s: float | None = None,
                    **named_values: float) -> None:
        """Log one scalar per entity at the given (or current) time.

        ``values`` maps entity paths (may contain ``/``, e.g. ``"reward/G"``) to numbers;
        keyword arguments add more entities named by the keyword.
        """
        self.set_time(step=step, episode=episode, sim_time_s=sim_time_s)
        merged = dict(values or {})
        merged.update(named_values)
        for path, value in merged.items():
            self._scalars.add(path, float(value), self._time)
