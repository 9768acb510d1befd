"""`walter replay`: input checks, --episode filtering, viewer command, ports, the printed
URL, Ctrl-C, screenshots; `walter bench sink`."""
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from tools import cli
from tools.recording.viewer import (check_ports_free, resolve_recording, ssh_forward,
                                    start_viewer, stop_viewer, url_host, viewer_command, web_url,
                                    write_episode)
from tools.bench.demo import run_demo
from tools.recording.sink import RerunSink
from tools.recording.read import read_rrd


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    with RerunSink(out / "run.rrd", image_every=4) as sink:
        run_demo(sink, n_steps=30, steps_per_episode=10, seed=3)
    return out


def test_resolve_recording_accepts_dir_and_file(run_dir):
    assert resolve_recording(run_dir) == run_dir / "run.rrd"
    assert resolve_recording(run_dir / "run.rrd") == run_dir / "run.rrd"


def _write(path, data: bytes):
    path.write_bytes(data)
    return path


def _mkdir(path):
    path.mkdir()
    return path


@pytest.mark.parametrize("make, message", [
    (lambda p: p / "missing.rrd", "no such run folder"),
    (lambda p: _mkdir(p / "empty"), "has no run.rrd"),
    (lambda p: _write(p / "x.txt", b"hi"), "not an .rrd"),
    (lambda p: _write(p / "bad.rrd", b"\x00" * 64), "not a readable"),
])
def test_bad_input_is_a_one_line_error(tmp_path, capsys, make, message):
    target = make(tmp_path)
    with pytest.raises(ValueError, match=message):
        resolve_recording(target)
    assert cli.main(["replay", str(target)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("walter replay: error:") and "\n" not in err and message in err


def test_episode_filter_keeps_only_that_episode(run_dir, tmp_path):
    rrd, rbl = write_episode(run_dir / "run.rrd", 1, tmp_path)
    assert rbl.suffix == ".rbl" and rbl.stat().st_size > 0
    rec = read_rrd(rrd)
    t, _ = rec.scalars("reward/G", "step")
    np.testing.assert_array_equal(t, np.arange(10, 20))
    t_ep, _ = rec.scalars("reward/G", "episode")
    assert set(t_ep.tolist()) == {1}
    t_img, _ = rec.values("world/avatar/head/eye/image", "EncodedImage:blob")
    np.testing.assert_array_equal(t_img, [12, 16])
    assert rec.row_counts("world/scene/walkway")["step"] == 1
    assert rec.text("config"), "static data is kept"
    assert rec.values("world/avatar/head/eye", "Pinhole:resolution", None)[1]
    with pytest.raises(ValueError, match="no rows"):
        write_episode(run_dir / "run.rrd", 7, tmp_path)


def test_viewer_command_and_url(run_dir):
    web = viewer_command([run_dir / "run.rrd"], web=True, bind="127.0.0.1", port=9877,
                         web_port=9091)
    assert web[1:] == ["--serve-web", "--bind", "127.0.0.1", "--port", "9877",
                       "--web-viewer-port", "9091", str(run_dir / "run.rrd")]
    native = viewer_command([run_dir / "run.rrd"], web=False, port=1, web_port=2)
    assert native[1:] == [str(run_dir / "run.rrd")]
    assert web_url(9877, 9091) == \
        "http://127.0.0.1:9091/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9877%2Fproxy"
    assert web_url(1, 2, url_host("::1")) == "http://[::1]:2/?url=rerun%2Bhttp%3A%2F%2F%5B%3A%3A1%5D%3A1%2Fproxy"
    assert url_host("0.0.0.0") == socket.gethostname()
    assert ssh_forward(9876, 9090, "me@box") == "ssh -L 9090:127.0.0.1:9090 -L 9876:127.0.0.1:9876 me@box"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_web_viewer_serves_the_recording(run_dir):
    port, web_port = _free_port(), _free_port()
    cmd = viewer_command([run_dir / "run.rrd"], web=True, port=port, web_port=web_port)
    proc = start_viewer(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline, page = time.monotonic() + 30, None
        while time.monotonic() < deadline and page is None:
            try:
                page = urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=2).read()
            except OSError:
                time.sleep(0.3)
        assert page is not None and b"<html" in page.lower()
    finally:
        stop_viewer(proc)
    assert proc.poll() is not None
    # nothing of the viewer is left listening
    with pytest.raises(OSError):
        urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=2)


@pytest.mark.render
def test_bench_sink_prints_ratios(capsys):
    assert cli.main(["bench", "sink", "--steps", "20", "--image-every", "2"]) == 0
    out = capsys.readouterr().out
    assert "baseline" in out and "x baseline" in out and "MB per 1000 steps" in out


@pytest.mark.parametrize("argv, message", [
    (["--bind", "localhost"], "--bind 'localhost': not an IP address"),
    (["--port", "0"], "--port 0: must be in 1..65535"),
    (["--port", "9000", "--web-port", "9000", "--web"], "must differ"),
    (["--url", "http://127.0.0.1:1/"], "only with --screenshot"),
    (["--screenshot", "x.jpg"], "must end in .png"),
    (["--screenshot", "/no/such/dir/x.png"], "does not exist"),
    (["--screenshot", "x.png", "--size", "big"], "--size 'big': must be WIDTHxHEIGHT"),
])
def test_bad_options_are_one_line_errors(run_dir, capsys, argv, message):
    assert cli.main(["replay", str(run_dir), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err


def test_replay_needs_a_run_or_a_url(capsys):
    assert cli.main(["replay"]) == 2
    assert "give RUN_DIR|FILE.rrd" in capsys.readouterr().err


def test_taken_port_is_a_one_line_error_before_starting(run_dir, capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(ValueError, match=f"--web-port {port}: 127.0.0.1:{port} is already in use"):
            check_ports_free("127.0.0.1", {"--port": _free_port(), "--web-port": port})
        t0 = time.monotonic()
        assert cli.main(["replay", str(run_dir), "--web", "--port", str(port)]) == 2
        assert time.monotonic() - t0 < 5, "checked before the viewer was started"
    err = capsys.readouterr().err.strip()
    assert err == (f"walter replay: error: --port {port}: 127.0.0.1:{port} is already in use "
                   "(another viewer?); choose free ports with --port and --web-port")


def _read_until(stream, needle: str, timeout_s: float) -> str:
    """Lines of ``stream`` up to the one containing ``needle`` (os.read on a pipe)."""
    deadline, text = time.monotonic() + timeout_s, ""
    os.set_blocking(stream.fileno(), False)
    while needle not in text:
        if time.monotonic() > deadline:
            raise AssertionError(f"no {needle!r} within {timeout_s} s; got {text!r}")
        try:
            chunk = os.read(stream.fileno(), 65536)
        except BlockingIOError:
            chunk = None
        if chunk:
            text += chunk.decode()
        else:
            time.sleep(0.2)
    return text


@pytest.mark.slow
def test_replay_prints_the_url_once_and_stops_on_ctrl_c(run_dir):
    port, web_port = _free_port(), _free_port()
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}
    env.pop("DISPLAY", None), env.pop("WAYLAND_DISPLAY", None), env.pop("RUST_LOG", None)
    proc = subprocess.Popen([sys.executable, "-m", "tools", "replay", str(run_dir), "--episode", "1",
                             "--port", str(port), "--web-port", str(web_port)],
                            cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        out = _read_until(proc.stdout, "Ctrl-C stops the viewer", 90)
        url = web_url(port, web_port)
        assert out.count(url) == 1, out
        assert "run.rrd, episode 1 only" in out
        assert ssh_forward(port, web_port, "USER@THIS_HOST") in out
        assert b"<html" in urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=5).read().lower()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0
    assert "walter replay: stopped the viewer" in stderr.decode()
    assert "web-viewer" not in (out + stdout.decode() + stderr.decode()), "Rerun's banner is silenced"
    with pytest.raises(OSError):  # nothing of the viewer is left listening
        urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=2)


def test_screenshot_without_a_browser_is_one_line(run_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))   # no chromium on this PATH
    monkeypatch.delenv("WALTER_CHROMIUM", raising=False)
    out = tmp_path / "shot.png"
    assert cli.main(["replay", str(run_dir), "--screenshot", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("walter replay: error: no Chromium browser found") and "\n" not in err
    assert not out.exists()


_CHROMIUM = any(shutil.which(b) for b in ("chromium", "chromium-browser", "google-chrome"))


@pytest.mark.slow
@pytest.mark.skipif(not _CHROMIUM and not os.environ.get("CI"),
                    reason="no chromium on PATH (apt-get install chromium; .ci/run installs it)")
def test_screenshot_of_a_tiny_recording_is_not_blank(run_dir, tmp_path, capsys):
    import cv2

    from tools.recording.screenshot import TOP_BAR_PX, page_contrast

    out = tmp_path / "shot.png"
    assert cli.main(["replay", str(run_dir), "--screenshot", str(out), "--size", "1024x640",
                     "--wait-s", "240"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    img = cv2.imread(str(out))
    assert img.shape == (640, 1024, 3)
    # the viewer's loading screen has contrast ~6, a drawn layout ~30
    assert page_contrast(out.read_bytes()) > 15, "the viewer drew no views"
    body = img[TOP_BAR_PX:]
    assert len(np.unique(body.reshape(-1, 3), axis=0)) > 50
