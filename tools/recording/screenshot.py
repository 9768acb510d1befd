"""A PNG of a recording in the Rerun web viewer, taken by a headless Chromium.

``walter replay RUN --screenshot OUT.png`` serves the recording with the web viewer on
127.0.0.1 (free ports unless given), opens it in the system's Chromium (Debian's
``chromium``; no browser is downloaded) driven by Playwright with software WebGL
(SwiftShader), and saves the page once it has stopped changing: the viewer ingests and
decodes slowly without a GPU, so the page is captured every ``poll_s`` seconds until
``stable`` captures in a row agree below the top bar (whose latency counter always ticks)
and at least ``min_wait_s`` have passed, or ``wait_s`` has passed. Chromium's one-shot
``--screenshot`` flag catches only the loading screen, hence the browser automation.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from modules.errors import UserError
from tools.experiments.io import write_bytes
from tools.recording.viewer import (check_ports_free, start_viewer, stop_viewer, viewer_command,
                                    wait_http, web_url)

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
"""Executables looked for on PATH (``WALTER_CHROMIUM`` = a path overrides them)."""
CHROMIUM_ARGS = ("--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                 "--ignore-gpu-blocklist")
"""Root in a container needs ``--no-sandbox``; WebGL through SwiftShader needs the rest."""
TOP_BAR_PX = 40


def find_browser() -> str:
    """Path of a Chromium executable; UserError (one line) when there is none."""
    env = os.environ.get("WALTER_CHROMIUM")
    if env:
        if shutil.which(env) is None:
            raise UserError(f"WALTER_CHROMIUM={env!r}: not an executable")
        return shutil.which(env)
    for name in BROWSERS:
        path = shutil.which(name)
        if path is not None:
            return path
    raise UserError(f"no Chromium browser found (looked for {', '.join(BROWSERS)} on PATH); "
                    "install one with: apt-get install chromium")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _frame(png: bytes) -> np.ndarray:
    """Grey-level page below the top bar, float32 (H - 40, W)."""
    import cv2

    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE)
    return img[TOP_BAR_PX:].astype(np.float32)


def page_contrast(png: bytes) -> float:
    """Standard deviation of the grey levels below the top bar: ~6 for the viewer's
    loading screen, ~30 once views are drawn (0 for a blank page)."""
    return float(_frame(png).std())


def capture(url: str, *, width: int = 1600, height: int = 900, wait_s: float = 300.0,
            min_wait_s: float = 20.0, poll_s: float = 3.0, stable: int = 3) -> bytes:
    """PNG bytes of the page at ``url`` once it has settled (see the module docstring)."""
    browser_path = find_browser()
    try:
        from playwright.sync_api import Error as PlaywrightError
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise UserError("playwright is not installed (a dependency of walter): "
                        "pip install 'playwright>=1.50,<2'") from None

    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=browser_path, headless=True,
                                         args=list(CHROMIUM_ARGS))
            try:
                page = browser.new_page(viewport={"width": width, "height": height})
                page.goto(url, timeout=60_000)
                start, previous, agree = time.monotonic(), None, 0
                while True:
                    time.sleep(poll_s)
                    png = page.screenshot(type="png")
                    frame = _frame(png)
                    same = previous is not None and np.abs(frame - previous).mean() < 0.2
                    agree = agree + 1 if same else 0
                    elapsed = time.monotonic() - start
                    if (agree >= stable - 1 and elapsed >= min_wait_s) or elapsed >= wait_s:
                        return png
                    previous = frame
            finally:
                browser.close()
    except PlaywrightError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserError(f"browser {browser_path!r} failed: {first}") from None


@contextlib.contextmanager
def served(files: list[Path], *, bind: str = "127.0.0.1", port: int | None = None,
           web_port: int | None = None):
    """Serve ``files`` in the web viewer (free ports unless given); yields its URL."""
    port, web_port = port or free_port(), web_port or free_port()
    check_ports_free(bind, {"--port": port, "--web-port": web_port})
    server = start_viewer(viewer_command(files, web=True, bind=bind, port=port, web_port=web_port),
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_http(f"http://{bind}:{web_port}/", 60, server)
        yield web_url(port, web_port, bind)
    finally:
        stop_viewer(server)


def eye_behind_avatar(rrd: Path) -> tuple | None:
    """3-D camera behind, left of and above the avatar's last root, looking ahead."""
    from tools.recording.read import read_rrd

    _, strips = read_rrd(rrd).values("world/avatar/trajectory", "LineStrips3D:strips")
    if not strips:
        return None
    path = np.asarray(strips[-1], dtype=np.float64).reshape(-1, 3)
    root = path[-1, :2]
    forward = root - path[max(0, len(path) - 4), :2]
    forward /= max(np.linalg.norm(forward), 1e-9)
    left = np.array([-forward[1], forward[0]])
    position = np.append(root - 4.5 * forward + 2.0 * left, 3.0)
    target = np.append(root + 2.5 * forward, 0.6)
    return position.tolist(), target.tolist()


def screenshot(rrd: Path, out: Path, *, width: int = 1600, height: int = 900,
               wait_s: float = 300.0, min_wait_s: float = 20.0, eye: tuple | None = None,
               bind: str = "127.0.0.1", port: int | None = None,
               web_port: int | None = None) -> None:
    """Serve ``rrd`` with walter's layout (time cursor on the last step, 3-D camera
    ``eye`` = (position, target) or behind the avatar; a scene recording of ``walter
    scene view`` with its own layout, the camera behind the start) and write a PNG to
    ``out``."""
    from tools.recording import scene
    from tools.recording.blueprint import default_blueprint
    from tools.recording.read import read_rrd

    find_browser()  # no browser: one line before anything is started
    app = read_rrd(rrd).application_id
    if app == scene.APPLICATION_ID:   # a `walter scene view` recording: its own layout
        blueprint = scene.scene_blueprint(compact=True, eye=eye or scene.eye_behind_start(rrd))
    else:
        eye = eye_behind_avatar(rrd) if eye is None else eye
        blueprint = default_blueprint(follow=True, eye=eye, compact=True)
    with tempfile.TemporaryDirectory(prefix="walter-shot-") as tmp:
        rbl = Path(tmp) / "shot.rbl"
        blueprint.save(app, rbl)
        with served([rrd, rbl], bind=bind, port=port, web_port=web_port) as url:
            png = capture(url, width=width, height=height, wait_s=wait_s, min_wait_s=min_wait_s)
    write_bytes(out, png)
