"""``walter replay RUN_DIR|FILE.rrd``: show a recorded run in the Rerun viewer.

Opens the native viewer when a display exists (``DISPLAY`` / ``WAYLAND_DISPLAY``),
otherwise (or with ``--web``) serves the web viewer on 127.0.0.1 and prints its URL.
``--episode N`` first writes a temporary recording holding only episode N (rows whose
``episode`` timeline equals N, plus all static data) with walter's default layout.
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path
from urllib.parse import quote
from modules.errors import UserError



def register(sub) -> None:
    parser = sub.add_parser("replay", help="show a run's Rerun recording (native or web viewer)",
                            description="Show a recorded run: the native Rerun viewer where a "
                                        "display exists, otherwise the web viewer on 127.0.0.1 "
                                        "(its URL is printed).")
    parser.add_argument("run", metavar="RUN_DIR|FILE.rrd",
                        help="a run folder (its run.rrd is shown) or an .rrd file")
    parser.add_argument("--episode", type=int, default=None, metavar="N",
                        help="show only episode N (0-based)")
    parser.add_argument("--web", action="store_true",
                        help="serve the web viewer even if a display exists")
    parser.add_argument("--port", type=int, default=9876,
                        help="gRPC port of the web viewer's data server (default 9876)")
    parser.add_argument("--web-port", type=int, default=9090,
                        help="HTTP port of the web viewer (default 9090)")
    parser.set_defaults(func=run)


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


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _stop_on_signals() -> dict:
    """Make SIGINT and SIGTERM end the wait (even where a shell ignored SIGINT), so the
    viewer's process group is always stopped; returns the previous handlers."""
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, _interrupt)
    return previous


def run(args) -> int:
    for name in ("port", "web_port"):
        if not 1 <= getattr(args, name) <= 65535:
            raise UserError(f"--{name.replace('_', '-')} {getattr(args, name)}: must be in 1..65535")
    if args.episode is not None and args.episode < 0:
        raise UserError(f"--episode {args.episode}: must be >= 0")
    path = resolve_recording(args.run)
    web = args.web or not has_display()
    with tempfile.TemporaryDirectory(prefix="walter-replay-") as tmp:
        files = [path] if args.episode is None else write_episode(path, args.episode, Path(tmp))
        cmd = viewer_command(files, web=web, port=args.port, web_port=args.web_port)
        if web:
            print(f"walter replay: serving {path} on {web_url(args.port, args.web_port)} "
                  "(Ctrl-C to stop)", flush=True)
        proc = start_viewer(cmd)
        previous = _stop_on_signals()
        try:
            return proc.wait()
        except KeyboardInterrupt:
            return 0
        finally:
            stop_viewer(proc)
            for sig, handler in previous.items():
                signal.signal(sig, handler)
