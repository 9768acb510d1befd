"""Read a ``.rrd`` recording back with Rerun's own Python API (``rr.chunk.RrdReader``).

Used by tests and tools to check what a run recorded:

    rec = read_rrd("run.rrd")
    rec.entity_paths()                      # ['/config', '/reward/G', ...]
    rec.row_counts("/reward/G")             # {'step': 325, 'episode': 325}
    t, g = rec.scalars("/reward/G", "step") # (n,) int64 times, (n,) float64 values
    t, pts = rec.values("/world/gaze", "LineStrips3D:strips", "step")

Entity paths are given with or without the leading ``/``. Bad input (missing file, not
an .rrd, corrupt) raises a one-line ``ValueError``.
"""
from __future__ import annotations

import os
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
from modules.errors import UserError

STATIC = "static"
"""Key of :meth:`Recording.row_counts` for rows logged ``static=True``."""


def _norm(entity_path: str) -> str:
    return "/" + entity_path.strip("/")


class Recording:
    """The chunks of one recording store of a ``.rrd`` file, indexed by entity path."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise UserError(f"{str(self.path)!r}: no such recording file")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # "no footer" files are still read by stream()
                reader = rr.chunk.RrdReader(self.path)
                recordings = reader.recordings()
                self.blueprints = reader.blueprints()
                chunks = reader.stream().to_chunks() if recordings else []
        except (RuntimeError, OSError) as exc:
            msg = " ".join(str(exc).split())
            raise UserError(f"{str(self.path)!r}: not a readable Rerun recording ({msg})") from None
        if not recordings:
            raise UserError(f"{str(self.path)!r}: holds no recording")
        self.store = recordings[0]
        self.chunks: dict[str, list[Any]] = defaultdict(list)
        for chunk in chunks:
            self.chunks[chunk.entity_path].append(chunk)

    @property
    def application_id(self) -> str:
        return self.store.application_id

    @property
    def recording_id(self) -> str:
        return self.store.recording_id

    def entity_paths(self, *, include_internal: bool = False) -> list[str]:
        """Sorted entity paths with data (``/__properties`` etc. only if asked)."""
        return sorted(p for p in self.chunks if include_internal or not p.startswith("/__"))

    def row_counts(self, entity_path: str) -> dict[str, int]:
        """Rows logged on ``entity_path`` per timeline (``"static"`` for static rows)."""
        counts: dict[str, int] = defaultdict(int)
        for chunk in self.chunks.get(_norm(entity_path), []):
            if chunk.is_static:
                counts[STATIC] += chunk.num_rows
            for name in chunk.timeline_names:
                counts[name] += chunk.num_rows
        return dict(counts)

    def components(self, entity_path: str) -> list[str]:
        """Component column names on ``entity_path``, e.g. ``"Scalars:scalars"``."""
        names: set[str] = set()
        for chunk in self.chunks.get(_norm(entity_path), []):
            batch = chunk.to_record_batch()
            for field in batch.schema:
                if b"rerun:component" in (field.metadata or {}):
                    names.add(field.name)
        return sorted(names)

    def values(self, entity_path: str, component: str,
               timeline: str | None = "step") -> tuple[np.ndarray, list[Any]]:
        """Rows of one component, sorted by time on ``timeline``.

        Returns ``(times, rows)``: ``times`` (n,) int64 (sequence) or float64 seconds
        (``sim_time``); ``rows`` a list of n numpy arrays (one batch per row; None where
        the row lacks the component). ``timeline=None`` returns the static rows with
        ``times`` all zero.
        """
        times, rows = [], []
        for chunk in self.chunks.get(_norm(entity_path), []):
            if timeline is None and not chunk.is_static:
                continue
            if timeline is not None and timeline not in chunk.timeline_names:
                continue
            batch = chunk.to_record_batch()
            if component not in batch.schema.names:
                continue
            col = batch.column(component).to_pylist()
            if timeline is None:
                t = [0] * len(col)
            else:
                t = _times_as_numbers(batch.column(timeline))
            times.extend(t)
            rows.extend(None if v is None else np.asarray(v) for v in col)
        order = np.argsort(np.asarray(times), kind="stable")
        times_arr = np.asarray(times)[order] if times else np.zeros(0, dtype=np.int64)
        return times_arr, [rows[i] for i in order]

    def scalars(self, entity_path: str, timeline: str = "step") -> tuple[np.ndarray, np.ndarray]:
        """``(times (n,), values)`` of a ``rr.Scalars`` entity: values (n,) float64, or
        (n, k) when each row holds k series (e.g. the 5 Q-values)."""
        times, rows = self.values(entity_path, "Scalars:scalars", timeline)
        keep = [i for i, r in enumerate(rows) if r is not None and r.size]
        if not keep:
            return times[:0], np.zeros(0)
        values = np.array([rows[i].ravel() for i in keep], dtype=np.float64).reshape(len(keep), -1)
        return times[keep], values[:, 0] if values.shape[1] == 1 else values

    def text(self, entity_path: str) -> str:
        """The text of a static ``rr.TextDocument`` (e.g. the config)."""
        _, rows = self.values(entity_path, "TextDocument:text", None)
        if not rows:
            raise KeyError(f"{entity_path!r}: no static TextDocument")
        return str(rows[-1].ravel()[0])


def _times_as_numbers(column) -> list[float | int]:
    """Index column → numbers: sequences as int, durations as float seconds."""
    import pyarrow as pa
    if pa.types.is_duration(column.type):
        ns = column.cast(pa.int64()).to_numpy(zero_copy_only=False)
        return list(ns.astype(np.float64) * 1e-9)
    return list(column.to_numpy(zero_copy_only=False))


def read_rrd(path: str | os.PathLike) -> Recording:
    """Open ``path`` and index its first recording store; see :class:`Recording`."""
    return Recording(path)
