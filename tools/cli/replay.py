"""``walter replay RUN_DIR|FILE.rrd``: show a recorded run in the Rerun viewer.

Opens the native viewer when a display exists (``DISPLAY`` / ``WAYLAND_DISPLAY``),
otherwise (or with ``--web``) serves the web viewer on 127.0.0.1 and prints its URL;
``--screenshot OUT.png`` instead saves what the web viewer shows (headless Chromium).
The viewer itself is ``tools.recording.viewer``.
"""
from __future__ import annotations

import signal
import tempfile
from pathlib import Path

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
    parser.add_argument("--screenshot", metavar="OUT.png", default=None,
                        help="save what the web viewer shows as PNG instead of serving it "
                             "(headless Debian chromium; waits until the view settles)")
    parser.add_argument("--wait-s", type=float, default=300.0,
                        help="--screenshot: at most this many seconds to load and settle")
    parser.add_argument("--size", default="1600x900",
                        help="--screenshot: viewport WIDTHxHEIGHT in pixels (default 1600x900)")
    parser.set_defaults(func=run)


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
    from tools.recording.viewer import (has_display, resolve_recording, start_viewer,  # noqa: PLC0415
                                        stop_viewer, viewer_command, web_url, write_episode)

    if args.screenshot is not None:
        return _screenshot(args)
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


def _screenshot(args) -> int:
    from tools.recording.screenshot import take_screenshot  # noqa: PLC0415

    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise UserError(f"--size {args.size!r}: expected WIDTHxHEIGHT, e.g. 1600x900") from None
    if not (16 <= width <= 8192 and 16 <= height <= 8192 and args.wait_s > 0):
        raise UserError(f"--size {args.size!r} / --wait-s {args.wait_s}: size in 16..8192, "
                        "wait > 0")
    print(f"wrote {take_screenshot(args.run, args.screenshot, width=width, height=height, wait_s=args.wait_s)}")
    return 0
