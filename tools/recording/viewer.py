"""The Rerun viewer for walter recordings: find a run's ``run.rrd``, cut one episode out
of it, and start / stop the native or web viewer (the ``rerun`` binary of rerun-sdk).

``--episode N`` writes a temporary recording holding only episode N (rows whose
``episode`` timeline equals N, plus all static data) with walter's default layout.
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import warnings
from pathlib import Path
from urllib.parse import quote

from modules.errors import UserError


def resolve_recording(run: str | os.PathLike) -> Path:
    """``RUN_DIR`` → ``RUN_DIR/run.rrd``; check that the file is a readable recording."""
    path = Path(run)
    if path.is_dir():
        path = path / "run.rrd"
        if not path.is_file():
            raise UserError(f"{str(run)!r}: run folder has no run.rrd")
    elif not path.exists():
        raise UserError(f"{str(run)!r}: no such run folder or .rrd file")
    if path.suffix != ".rrd":
        raise UserError(f"{str(path)!r}: not an .rrd file")
    from tools.recording.read import read_rrd   # rerun: imported only when replaying
    read_rrd(path)  # raises a one-line ValueError when corrupt
    return path


def write_episode(src: Path, episode: int, dst_dir: Path) -> list[Path]:
    """Write episode ``episode`` of ``src`` into ``dst_dir``; returns the files to open
    (the filtered ``.rrd`` and walter's default blueprint ``.rbl``)."""
    import pyarrow.compute as pc
    import rerun as rr

    from tools.recording.blueprint import default_blueprint

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = rr.chunk.RrdReader(src)
        store = reader.recordings()[0]
        chunks, kept_rows = [], 0
        for chunk in reader.stream().to_chunks():
            if chunk.is_static:
                chunks.append(chunk)
                continue
            if "episode" not in chunk.timeline_names:
                continue
            batch = chunk.to_record_batch()
            batch = batch.filter(pc.equal(batch.column("episode"), episode))
            if batch.num_rows:
                kept_rows += batch.num_rows
                chunks.extend(rr.chunk.Chunk.from_record_batch(batch, entity_path=chunk.entity_path))
    if kept_rows == 0:
        raise UserError(f"--episode {episode}: {str(src)!r} has no rows in that episode")
    rrd = dst_dir / f"{src.stem}.episode{episode}.rrd"
    rr.chunk.LazyChunkStream.from_iter(chunks).write_rrd(
        rrd, application_id=store.application_id, recording_id=store.recording_id)
    rbl = dst_dir / "walter.rbl"
    default_blueprint().save(store.application_id, rbl)
    return [rrd, rbl]


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def web_url(port: int, web_port: int) -> str:
    proxy = f"rerun+http://127.0.0.1:{port}/proxy"
    return f"http://127.0.0.1:{web_port}/?url={quote(proxy, safe='')}"


def rerun_executable() -> str:
    """The rerun viewer binary shipped in rerun-sdk (not the ``rerun`` launcher script,
    which runs it as a child that a ``terminate()`` of the launcher would orphan)."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        exe = Path(spec.origin).with_name("rerun")
        if exe.is_file() and os.access(exe, os.X_OK):
            return str(exe)
    return shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


def start_viewer(cmd: list[str], **popen_kwargs) -> subprocess.Popen:
    """Start ``cmd`` in its own process group, so :func:`stop_viewer` ends all of it."""
    return subprocess.Popen(cmd, start_new_session=True, **popen_kwargs)


def stop_viewer(proc: subprocess.Popen, timeout_s: float = 10.0) -> None:
    """End the viewer's process group: SIGTERM, then SIGKILL if it lingers."""
    if proc.poll() is not None:
        return
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=timeout_s)
            return
        except subprocess.TimeoutExpired:
            continue


def viewer_command(files: list[Path], *, web: bool, port: int, web_port: int) -> list[str]:
    """The ``rerun`` CLI call showing ``files`` (native viewer, or web viewer + server)."""
    exe = rerun_executable()
    if not web:
        return [exe, *map(str, files)]
    return [exe, "--serve-web", "--bind", "127.0.0.1", "--port", str(port),
            "--web-viewer-port", str(web_port), *map(str, files)]


