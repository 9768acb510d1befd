"""The Rerun viewer of ``walter replay``: find the recording, cut one episode, serve it.

The native viewer (``rerun FILES``) or the web viewer + gRPC data server
(``rerun --serve-web --bind B --port P --web-viewer-port W FILES``), started in its own
process group so that :func:`stop_viewer` ends all of it. Rerun's INFO banner (which
prints the URL itself, with ``localhost``) is silenced with ``RUST_LOG=warn``, so the
caller prints the one URL; warnings and errors still reach the terminal. Silent: the
CLI (``tools/cli/replay.py``) does the printing.
"""
from __future__ import annotations

import errno
import importlib.util
import ipaddress
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
import warnings
from pathlib import Path
from urllib.parse import quote

from modules.errors import UserError

DEFAULT_BIND = "127.0.0.1"
DEFAULT_PORT = 9876
"""gRPC port of the data server (rerun's default)."""
DEFAULT_WEB_PORT = 9090
"""HTTP port of the web viewer page (rerun's default)."""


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
    from tools.recording.read import read_rrd

    read_rrd(path)  # raises a one-line ValueError when corrupt
    return path


def write_episode(src: Path, episode: int, dst_dir: Path) -> list[Path]:
    """Write episode ``episode`` of ``src`` into ``dst_dir``; returns the files to open
    (the filtered ``.rrd``: rows whose ``episode`` timeline equals ``episode`` plus all
    static data, and walter's default blueprint ``.rbl``)."""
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


def check_bind(bind: str) -> str:
    """``bind`` if it is an IP address (127.0.0.1, 0.0.0.0, ::1, …); else a UserError."""
    try:
        ipaddress.ip_address(bind)
    except ValueError:
        raise UserError(f"--bind {bind!r}: not an IP address (127.0.0.1 = this machine only, "
                        "0.0.0.0 = every interface)") from None
    return bind


def url_host(bind: str) -> str:
    """The host a browser uses for a server bound to ``bind``: the machine's name for a
    wildcard bind (0.0.0.0, ::), else the address itself (IPv6 in brackets)."""
    ip = ipaddress.ip_address(bind)
    if ip.is_unspecified:
        return socket.gethostname()
    return f"[{bind}]" if ip.version == 6 else bind


def web_url(port: int, web_port: int, host: str = DEFAULT_BIND) -> str:
    """The web viewer's page with the data server's address in ``?url=``."""
    proxy = f"rerun+http://{host}:{port}/proxy"
    return f"http://{host}:{web_port}/?url={quote(proxy, safe='')}"


def ssh_forward(port: int, web_port: int, host: str = "HOST") -> str:
    """The ``ssh -L`` line that makes a viewer on ``host``'s 127.0.0.1 reachable under
    the same URL on the computer running ssh (both ports forwarded, same numbers)."""
    return f"ssh -L {web_port}:127.0.0.1:{web_port} -L {port}:127.0.0.1:{port} {host}"


def check_ports_free(bind: str, ports: dict[str, int]) -> None:
    """UserError (one line, naming the option) if a port of ``{option: port}`` cannot be
    bound on ``bind`` — taken by another program, or ``bind`` not on this machine."""
    if len(set(ports.values())) < len(ports):
        raise UserError(f"{', '.join(f'{k} {v}' for k, v in ports.items())}: must differ")
    family = socket.AF_INET6 if ipaddress.ip_address(bind).version == 6 else socket.AF_INET
    for option, port in ports.items():
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server does
            try:
                s.bind((bind, port))
            except OSError as exc:
                if exc.errno == errno.EADDRINUSE:
                    raise UserError(f"{option} {port}: {bind}:{port} is already in use (another "
                                    "viewer?); choose free ports with --port and --web-port") from None
                raise UserError(f"--bind {bind}: cannot listen there ({exc.strerror})") from None


def rerun_executable() -> str:
    """The rerun viewer binary shipped in rerun-sdk (not the ``rerun`` launcher script,
    which runs it as a child that a ``terminate()`` of the launcher would orphan)."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        exe = Path(spec.origin).with_name("rerun")
        if exe.is_file() and os.access(exe, os.X_OK):
            return str(exe)
    return shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


def viewer_command(files: list[Path], *, web: bool, bind: str = DEFAULT_BIND,
                   port: int = DEFAULT_PORT, web_port: int = DEFAULT_WEB_PORT) -> list[str]:
    """The ``rerun`` CLI call showing ``files`` (native viewer, or web viewer + server)."""
    exe = rerun_executable()
    if not web:
        return [exe, *map(str, files)]
    return [exe, "--serve-web", "--bind", bind, "--port", str(port),
            "--web-viewer-port", str(web_port), *map(str, files)]


def start_viewer(cmd: list[str], **popen_kwargs) -> subprocess.Popen:
    """Start ``cmd`` in its own process group, so :func:`stop_viewer` ends all of it;
    Rerun's INFO log (its banner) is off unless ``RUST_LOG`` is set."""
    env = {"RUST_LOG": "warn", **os.environ, **popen_kwargs.pop("env", {})}
    return subprocess.Popen(cmd, start_new_session=True, env=env, **popen_kwargs)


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


def wait_http(url: str, timeout_s: float, proc: subprocess.Popen | None = None) -> bytes:
    """Body of ``url`` once it answers; OSError after ``timeout_s`` or, if ``proc``
    (the server) exits first, a RuntimeError with its exit status."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return urllib.request.urlopen(url, timeout=2).read()
        except OSError:
            if proc is not None and proc.poll() is not None:
                raise RuntimeError(f"the viewer exited with status {proc.returncode}") from None
            if time.monotonic() > deadline:
                raise
            time.sleep(0.3)
