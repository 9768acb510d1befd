"""`walter replay`: input checks, --episode filtering, viewer command; `walter bench sink`."""
import socket
import subprocess
import time
import urllib.request

import numpy as np
import pytest

from tools import cli
from tools.recording.viewer import (resolve_recording, start_viewer, stop_viewer, viewer_command,
                              web_url, write_episode)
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
    web = viewer_command([run_dir / "run.rrd"], web=True, port=9877, web_port=9091)
    assert web[1:] == ["--serve-web", "--bind", "127.0.0.1", "--port", "9877",
                       "--web-viewer-port", "9091", str(run_dir / "run.rrd")]
    native = viewer_command([run_dir / "run.rrd"], web=False, port=1, web_port=2)
    assert native[1:] == [str(run_dir / "run.rrd")]
    assert web_url(9877, 9091) == \
        "http://127.0.0.1:9091/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9877%2Fproxy"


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
