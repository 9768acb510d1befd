"""Run folders and file output: atomic writes, strict JSON, locked and protected folders.

* Files are written atomically: a temp file ``.NAME.XXXX.tmp`` in the same folder, then
  ``os.replace``; a failing write leaves the old file untouched.
* JSON is strict (RFC 8259): NaN and ±Infinity are written as ``null``, numpy scalars
  and arrays as numbers and lists. :func:`dumps` / :func:`write_json` are the one writer.
* A run folder is opened with :func:`open_run_dir`: a folder that already holds files is
  refused unless the caller resumes it or forces a fresh start, and a lock
  (``fcntl.flock`` on ``.walter.lock``, held for the run's lifetime and released by the
  kernel when the process ends, also by ``kill -9``) makes a second writer fail at once.
  Stale temp files of a killed writer are removed once the lock is held.
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import shutil
import signal
import tempfile
import threading
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np

from modules.errors import UserError

LOCK_NAME = ".walter.lock"
"""The lock file of a run folder (ignored when deciding whether a folder is empty)."""


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    On any exception the temporary file is removed and ``path`` is left untouched.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; outputs are ordinary files
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    write_bytes(path, text.encode())


# --- strict JSON ------------------------------------------------------------------------
def jsonable(obj: Any) -> Any:
    """``obj`` with every non-finite float as None, numpy scalars/arrays as Python
    numbers/lists and tuples as lists (dict keys become strings, as ``json`` does)."""
    if isinstance(obj, dict):
        return {(k if isinstance(k, str) else str(k)): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        value = float(obj)
        return value if math.isfinite(value) else None
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON text of ``obj`` (see :func:`jsonable`); ``kwargs`` go to ``json.dumps``."""
    return json.dumps(jsonable(obj), allow_nan=False, **kwargs)


def write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as strict, indented JSON, atomically."""
    write_text(path, dumps(obj, indent=2) + "\n")


def read_json(path: str | os.PathLike, what: str) -> Any:
    """Parse the JSON file ``path``; ``UserError`` naming ``what`` and the file otherwise."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise UserError(f"{what}: {str(path)!r} does not exist") from None
    except OSError as exc:
        raise UserError(f"{what}: {str(path)!r}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise UserError(f"{what}: {str(path)!r} is not UTF-8 text (byte {exc.start})") from None
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise UserError(f"{what}: {str(path)!r} is not valid JSON (line {exc.lineno} "
                        f"column {exc.colno}: {exc.msg})") from None
    except ValueError as exc:
        raise UserError(f"{what}: {str(path)!r} is not strict JSON ({exc})") from None


def _reject_constant(name: str):
    raise ValueError(f"{name} is not JSON; write null")


# --- run folders ------------------------------------------------------------------------
class RunDir:
    """An output folder this process holds (an exclusive ``flock`` on its lock file).

    ``path`` is the folder. The lock lasts until :meth:`close` (or the end of a ``with``
    block, or the process); closing twice is harmless.
    """

    def __init__(self, path: Path, fd: int) -> None:
        self.path, self._fd = path, fd

    def __enter__(self) -> "RunDir":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __truediv__(self, name: str) -> Path:
        return self.path / name

    def close(self) -> None:
        """Release the lock (the lock file stays, empty)."""
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, 0)
            os.close(self._fd)
            self._fd = None


def _entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name != LOCK_NAME)


def _shown(names: list[str]) -> str:
    return ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")


def check_out_path(out: str | os.PathLike, *, option: str = "--out") -> Path:
    """``out`` as a Path; ``UserError`` if it is empty text or names a non-folder."""
    if not str(out).strip():
        raise UserError(f"{option} {str(out)!r}: must name a folder")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise UserError(f"{option} {str(out)!r}: exists and is not a folder")
    return path


def check_new_run_dir(out: str | os.PathLike, *, option: str = "--out", force: bool = False,
                      hint: str = "") -> Path:
    """Read-only check that ``out`` may receive a new run: a folder path that is absent,
    empty, or (with ``force``) anything. Touches nothing."""
    path = check_out_path(out, option=option)
    if path.is_dir() and not force:
        names = _entries(path)
        if names:
            raise UserError(f"{option} {str(out)!r}: not empty (holds {_shown(names)}); a run "
                            f"folder is never overwritten: {hint or ''}pass --force to replace "
                            f"its outputs, or choose another {option}")
    return path


def open_run_dir(out: str | os.PathLike, *, option: str = "--out", resume: bool = False,
                 force: bool = False, outputs: Iterable[str] = (), hint: str = "") -> RunDir:
    """Create (if needed), lock and return the run folder ``out``.

    A folder holding anything but its lock file is refused (``UserError``, nothing
    touched) unless ``resume`` (continue the run in it) or ``force`` (start afresh: the
    files and folders named in ``outputs`` are removed once the lock is held). A folder
    locked by another live process is refused at once, naming its pid. Stale temp files
    (``.*.tmp``) of a killed writer are removed. ``hint`` is put before the --force advice.
    """
    path = check_new_run_dir(out, option=option, force=force or resume, hint=hint)
    if resume and not path.is_dir():
        raise UserError(f"{option} {str(out)!r}: no such run folder")
    created = not path.exists()
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        if created and path.is_dir():
            with contextlib.suppress(OSError):
                path.rmdir()
        raise UserError(f"{option} {str(out)!r}: not writable ({exc.strerror or exc})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.read(fd, 64).decode(errors="replace").strip()
        os.close(fd)
        who = f"pid {holder}" if holder.isdigit() else "another process"
        raise UserError(f"{option} {str(out)!r}: in use by another walter run ({who} holds "
                        f"{LOCK_NAME}); wait for it to end or choose another {option}") from None
    run_dir = RunDir(path, fd)
    try:
        if not (resume or force):   # a writer may have finished between the check and the lock
            check_new_run_dir(path, option=option, hint=hint)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        remove_stale_temp_files(path)
        if force:
            for name in outputs:
                remove_path(path / name)
    except BaseException:
        run_dir.close()
        raise
    return run_dir


def remove_path(path: Path) -> None:
    """Remove a file or a folder tree if it exists."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()


def remove_stale_temp_files(folder: Path) -> list[str]:
    """Delete ``.*.tmp`` temp files left in ``folder`` by a killed writer (call only while
    holding the folder's lock); returns their names."""
    gone = []
    for p in folder.glob(".*.tmp"):
        if p.is_file():
            p.unlink()
            gone.append(p.name)
    return gone


@contextlib.contextmanager
def open_bench_dir(out: str | os.PathLike | None, *, force: bool = False) -> Iterator[RunDir | None]:
    """``walter bench … --out DIR``: the folder of ``bench.json`` opened (and locked) like a
    run folder by :func:`open_run_dir` — a non-empty one is refused unless ``force``, which
    replaces its bench.json; yields None when no ``--out`` was given."""
    if out is None:
        yield None
        return
    with open_run_dir(out, force=force, outputs=("bench.json",)) as run_dir:
        yield run_dir


def prepare_out_dir(out: str | os.PathLike) -> Path:
    """Check that ``out`` is (or can be made) a writable folder, creating it — with no lock
    and no protection of the files in it. Run folders are opened with :func:`open_run_dir`
    and benchmark folders with :func:`open_bench_dir`; only the parent folder of a single
    output file (``walter irl synth``, which refuses an existing file itself) uses this one."""
    out = check_out_path(out)
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".probe.")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        if created and out.exists():
            with contextlib.suppress(OSError):
                out.rmdir()
        raise UserError(f"--out {str(out)!r}: not writable ({exc.strerror or exc})") from None
    return out


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises KeyboardInterrupt in the main thread, so a run ends
    as after Ctrl-C (its state written, its run folder closed and its temp files removed).
    Elsewhere than in the main thread (where signal handlers cannot be set) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
