"""``walter replay RUN_DIR|FILE.rrd``: show a recorded run in the Rerun viewer.

Opens the native viewer when a display exists (``DISPLAY`` / ``WAYLAND_DISPLAY``),
otherwise (or with ``--web``) serves the web viewer on ``--bind`` (127.0.0.1) and prints
its URL once, with the ``ssh -L`` line that opens it from another computer.
``--episode N`` first writes a temporary recording holding only episode N.
``--screenshot OUT.png`` saves a PNG of the web viewer taken by headless Chromium
instead (of RUN, or with ``--url`` of a viewer already being served).
The viewer itself lives in ``tools/recording/viewer.py``.
"""
from __future__ import annotations

import signal
import sys
import tempfile
from pathlib import Path

from modules.errors import UserError


def register(sub) -> None:
    parser = sub.add_parser(
        "replay", help="show a run's Rerun recording (native or web viewer, or a screenshot)",
        description="Show a recorded run: the native Rerun viewer where a display exists, "
                    "otherwise the web viewer on --bind (its URL and the ssh line to open it "
                    "from another computer are printed); --screenshot saves a PNG instead.")
    parser.add_argument("run", metavar="RUN_DIR|FILE.rrd", nargs="?",
                        help="a run folder (its run.rrd is shown) or an .rrd file")
    parser.add_argument("--episode", type=int, default=None, metavar="N",
                        help="show only episode N (0-based, as in summary.json)")
    add_viewer_options(parser, screenshot=True)
    parser.add_argument("--screenshot", default=None, metavar="OUT.png",
                        help="save a PNG of the web viewer (headless Chromium) and exit")
    parser.add_argument("--url", default=None,
                        help="with --screenshot: take it of the viewer already served at "
                             "this URL (e.g. through an ssh forward) instead of serving RUN")
    parser.add_argument("--wait-s", type=float, default=300.0,
                        help="with --screenshot: at most this many seconds for the viewer "
                             "to load and settle (default 300)")
    parser.add_argument("--size", default="1600x900", metavar="WxH",
                        help="with --screenshot: viewport in pixels (default 1600x900)")
    parser.set_defaults(func=run)


def add_viewer_options(parser, *, screenshot: bool = False) -> None:
    """--web, --bind, --port, --web-port (``walter replay``, ``walter scene view``)."""
    free = "; with --screenshot a free one" if screenshot else ""
    parser.add_argument("--web", action="store_true",
                        help="serve the web viewer even if a display exists")
    parser.add_argument("--bind", default=None, metavar="ADDR",
                        help="address the web viewer listens on (default 127.0.0.1: this "
                             "machine only, reach it from elsewhere with ssh -L; 0.0.0.0 "
                             "= every interface, anyone on the network can connect)")
    parser.add_argument("--port", type=int, default=None,
                        help=f"gRPC port of the web viewer's data server (default 9876{free})")
    parser.add_argument("--web-port", type=int, default=None,
                        help=f"HTTP port of the web viewer page (default 9090{free})")


def check_port_options(args) -> None:
    for name in ("port", "web_port"):
        value = getattr(args, name)
        if value is not None and not 1 <= value <= 65535:
            raise UserError(f"--{name.replace('_', '-')} {value}: must be in 1..65535")


def viewer_settings(args) -> tuple[bool, str, int, int]:
    """(web, bind, port, web_port) from the viewer options; with the web viewer, a
    one-line error now if a port is taken."""
    from tools.recording import viewer

    check_port_options(args)
    bind = viewer.check_bind(args.bind or viewer.DEFAULT_BIND)
    web = args.web or not viewer.has_display()
    port = args.port or viewer.DEFAULT_PORT
    web_port = args.web_port or viewer.DEFAULT_WEB_PORT
    if web:
        viewer.check_ports_free(bind, {"--port": port, "--web-port": web_port})
    return web, bind, port, web_port


def _check_args(args) -> None:
    check_port_options(args)
    if args.episode is not None and args.episode < 0:
        raise UserError(f"--episode {args.episode}: must be >= 0")
    if args.url is not None and args.screenshot is None:
        raise UserError(f"--url {args.url!r}: only with --screenshot")
    if (args.run is None) == (args.url is None):
        raise UserError("give RUN_DIR|FILE.rrd, or --screenshot OUT.png --url URL")
    if args.screenshot is not None and not args.screenshot.lower().endswith(".png"):
        raise UserError(f"--screenshot {args.screenshot!r}: must end in .png")
    if not args.wait_s > 0:
        raise UserError(f"--wait-s {args.wait_s}: must be > 0")


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserError(f"--size {text!r}: must be WIDTHxHEIGHT, e.g. 1600x900") from None
    if not (200 <= width <= 8000 and 200 <= height <= 8000):
        raise UserError(f"--size {text!r}: width and height must be in 200..8000")
    return width, height


def run(args) -> int:
    _check_args(args)
    from tools.recording import viewer

    bind = viewer.check_bind(args.bind or viewer.DEFAULT_BIND)
    if args.screenshot is not None:
        return _screenshot(args, bind)
    path = viewer.resolve_recording(args.run)
    web, bind, port, web_port = viewer_settings(args)
    what = f"{path}" + ("" if args.episode is None else f", episode {args.episode} only")
    with tempfile.TemporaryDirectory(prefix="walter-replay-") as tmp:
        files = [path] if args.episode is None else viewer.write_episode(path, args.episode, Path(tmp))
        return serve(files, what, web=web, bind=bind, port=port, web_port=web_port)


def serve(files: list[Path], what: str, *, web: bool, bind: str, port: int, web_port: int,
          prog: str = "walter replay") -> int:
    """Show ``files`` in the native viewer (``web`` False) or serve the web viewer and print
    its URL once; wait until the viewer exits or Ctrl-C / SIGTERM, then end its process
    group. ``what`` names the recording in the messages, ``prog`` the command. The caller
    has checked the ports (``viewer.check_ports_free``)."""
    from tools.recording import viewer

    cmd = viewer.viewer_command(files, web=web, bind=bind, port=port, web_port=web_port)
    proc = viewer.start_viewer(cmd)
    previous = _stop_on_signals()
    try:
        if web:
            try:
                viewer.wait_http(f"http://{bind}:{web_port}/", 60, proc)
            except (OSError, RuntimeError) as exc:
                raise UserError(f"the web viewer did not start ({exc})") from None
            _print_web(what, bind, port, web_port, prog)
        else:
            print(f"{prog}: showing {what} in the Rerun viewer (Ctrl-C to stop)", flush=True)
        status = proc.wait()
        if status != 0:
            print(f"{prog}: the viewer exited with status {status}", file=sys.stderr)
        return status
    except KeyboardInterrupt:
        print(f"\n{prog}: stopped the viewer", file=sys.stderr, flush=True)
        return 0
    finally:
        viewer.stop_viewer(proc)
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _print_web(what: str, bind: str, port: int, web_port: int, prog: str) -> None:
    from tools.recording import viewer

    url = viewer.web_url(port, web_port, viewer.url_host(bind))
    lines = [f"{prog}: serving {what} in the Rerun web viewer", "", f"  {url}", ""]
    if bind in ("127.0.0.1", "::1"):
        lines += ["From another computer: forward both ports, then open the same URL there:",
                  f"  {viewer.ssh_forward(port, web_port, 'USER@THIS_HOST')}", ""]
    else:
        lines += [f"Listening on {bind}: anyone who can reach this machine can open it.", ""]
    lines.append("Ctrl-C stops the viewer.")
    print("\n".join(lines), flush=True)


def _screenshot(args, bind: str) -> int:
    from tools.recording import screenshot as shot

    width, height = _size(args.size)
    out = Path(args.screenshot)
    if not out.parent.is_dir():
        raise UserError(f"--screenshot {args.screenshot!r}: folder {str(out.parent)!r} does not exist")
    if args.url is not None:
        from tools.experiments.io import write_bytes

        shot.find_browser()
        write_bytes(out, shot.capture(args.url, width=width, height=height, wait_s=args.wait_s))
        print(f"walter replay: wrote {out} (of {args.url})")
        return 0
    from tools.recording import viewer

    path = viewer.resolve_recording(args.run)
    shot.find_browser()  # no browser: one line before the episode is cut
    with tempfile.TemporaryDirectory(prefix="walter-replay-") as tmp:
        rrd = path if args.episode is None else viewer.write_episode(path, args.episode, Path(tmp))[0]
        shot.screenshot(rrd, out, width=width, height=height, wait_s=args.wait_s, bind=bind,
                        port=args.port, web_port=args.web_port)
    what = "" if args.episode is None else f", episode {args.episode}"
    print(f"walter replay: wrote {out} (screenshot of {path}{what})")
    return 0


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _stop_on_signals() -> dict:
    """Make SIGINT and SIGTERM end the wait (even where a shell ignored SIGINT), so the
    viewer's process group is always stopped; returns the previous handlers."""
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, _interrupt)
    return previous
