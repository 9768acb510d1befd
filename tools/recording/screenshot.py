"""Screenshot of a recording in the Rerun web viewer, taken by headless Chromium.

    walter replay RUN --screenshot OUT.png [--wait-s 300] [--size 1600x900]

Serves ``RUN.rrd`` with ``rerun --serve-web`` on 127.0.0.1 (as ``walter replay --web``),
starts Debian's ``chromium`` headless with software WebGL (SwiftShader), drives it over
the DevTools protocol (``websockets``), waits until the viewer has loaded the data and
two screenshots 10 s apart agree (at most ``--wait-s``), and saves the last one. Chromium's one-shot ``--screenshot`` flag
catches only the loading screen, hence the protocol.
"""
from __future__ import annotations

import asyncio
import base64
import json
import shutil
import socket
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np

from tools.recording.viewer import resolve_recording, start_viewer, stop_viewer, viewer_command, web_url
from tools.experiments.io import write_bytes
from modules.errors import UserError


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_http(url: str, timeout_s: float) -> bytes:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return urllib.request.urlopen(url, timeout=2).read()
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.3)


async def _capture(ws_url: str, url: str, width: int, height: int, wait_s: float,
                   min_wait_s: float = 60.0) -> bytes:
    import websockets

    async with websockets.connect(ws_url, max_size=64 * 2**20) as ws:
        ids = iter(range(1, 1_000_000))

        async def call(method: str, **params):
            msg_id = next(ids)
            await ws.send(json.dumps({"id": msg_id, "method": method, "params": params}))
            while True:
                reply = json.loads(await ws.recv())
                if reply.get("id") == msg_id:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply.get("result", {})

        await call("Emulation.setDeviceMetricsOverride", width=width, height=height,
                   deviceScaleFactor=1, mobile=False)
        await call("Page.navigate", url=url)
        # The software-rendered viewer ingests and decodes slowly: poll until three frames
        # 10 s apart (below the top bar, whose latency counter always ticks) agree.
        start, previous, stable = time.monotonic(), None, 0
        while True:
            await asyncio.sleep(10.0)
            png = base64.b64decode((await call("Page.captureScreenshot", format="png"))["data"])
            frame = _frame_below_top_bar(png)
            same = previous is not None and np.abs(frame - previous).mean() < 0.2
            stable = stable + 1 if same else 0
            elapsed = time.monotonic() - start
            if (stable >= 2 and elapsed >= min_wait_s) or elapsed >= wait_s:
                return png
            previous = frame


def _frame_below_top_bar(png: bytes) -> np.ndarray:
    import cv2

    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE)
    return img[40:].astype(np.float32)


def screenshot(rrd: Path, out: Path, *, width: int = 1600, height: int = 900,
               wait_s: float = 300.0, extra_files: list[Path] = ()) -> None:
    """Serve ``rrd`` (and e.g. a ``.rbl`` layout) in the web viewer; save a PNG to ``out``."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise UserError("chromium not found: apt-get install chromium")
    port, web_port, cdp_port = _free_port(), _free_port(), _free_port()
    server = start_viewer(viewer_command([rrd, *extra_files], web=True, port=port,
                                         web_port=web_port),
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    browser = None
    try:
        _wait_http(f"http://127.0.0.1:{web_port}/", 60)
        with tempfile.TemporaryDirectory(prefix="walter-chromium-") as profile:
            browser = start_viewer(
                [chromium, "--headless=new", "--no-sandbox", f"--user-data-dir={profile}",
                 f"--remote-debugging-port={cdp_port}", f"--window-size={width},{height}",
                 "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                 "--ignore-gpu-blocklist", "about:blank"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            targets = json.loads(_wait_http(f"http://127.0.0.1:{cdp_port}/json/list", 60))
            page = next(t for t in targets if t.get("type") == "page")
            png = asyncio.run(_capture(page["webSocketDebuggerUrl"], web_url(port, web_port),
                                       width, height, wait_s))
    finally:
        if browser is not None:
            stop_viewer(browser)
        stop_viewer(server)
    write_bytes(out, png)


def _eye_behind_avatar(rrd: Path) -> tuple:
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


def take_screenshot(run, out, *, width: int = 1600, height: int = 900, wait_s: float = 300.0,
                    eye=None) -> Path:
    """Save what the web viewer shows of ``run`` (a run folder or .rrd) as PNG ``out``.

    ``eye``: ((x, y, z), (tx, ty, tz)) of the 3-D view camera, world frame; None = behind
    the avatar's last position. Raises ``UserError`` when no chromium is installed.
    """
    if shutil.which("chromium") is None and shutil.which("chromium-browser") is None:
        raise UserError("--screenshot: no chromium on PATH (Debian: apt-get install chromium)")
    rrd = resolve_recording(run)
    from tools.recording.blueprint import default_blueprint
    from tools.recording.read import read_rrd

    eye = _eye_behind_avatar(rrd) if eye is None else eye
    with tempfile.TemporaryDirectory(prefix="walter-shot-") as tmp:
        rbl = Path(tmp) / "shot.rbl"  # the default layout, its time cursor on the last step
        default_blueprint(follow=True, eye=eye, compact=True).save(read_rrd(rrd).application_id, rbl)
        screenshot(rrd, Path(out), width=width, height=height, wait_s=wait_s, extra_files=[rbl])
    return Path(out)
