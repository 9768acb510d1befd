"""`walter scene view`: the recording holds the scene `walter scene build` writes (one box per
walkway piece, one cylinder per bend, each prop where the layout puts it in its template's
colour, the humanoid, top.png / ego.png / views.png pixel for pixel), the primitives' poses,
and serving like `walter replay` (a real port, ended by its PID)."""
from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import urllib.request
from pathlib import Path

import cv2
import numpy as np
import pytest

from tools import cli
from tools.recording.read import read_rrd

ROOT = Path(__file__).resolve().parents[2]
VIEW = ["--views", "3", "--view-steps", "12"]   # a short walk: 3 frames over 12 steps


def _decode(blob) -> np.ndarray:
    """RGB pixels of a PNG blob read back from the recording."""
    img = cv2.imdecode(np.asarray(blob, np.uint8).ravel(), cv2.IMREAD_COLOR)
    assert img is not None
    return img[..., ::-1]


def _png_file(path: Path) -> np.ndarray:
    return cv2.imread(str(path))[..., ::-1]


@pytest.fixture(scope="module")
def winding(tmp_path_factory):
    """`scene build` and `scene view` of the winding preset (orange cans, violet bollards
    coloured through a material, bends) with one seed: (build folder, recording)."""
    root = tmp_path_factory.mktemp("scene_view")
    args = ["winding", "--seed", "7", *VIEW]
    assert cli.main(["scene", "build", *args, "--out", str(root / "build")]) == 0
    assert cli.main(["scene", "view", *args, "--no-serve", "--out", str(root / "view")]) == 0
    assert sorted(p.name for p in (root / "view").iterdir() if not p.name.startswith(".")) == \
        ["scene.rrd"]
    return root / "build", read_rrd(root / "view" / "scene.rrd")


def _static(rec, entity: str, component: str) -> np.ndarray:
    _, rows = rec.values(entity, component, None)
    assert len(rows) == 1, (entity, component, len(rows))
    return np.asarray(rows[0])


def test_walkway_is_one_box_per_piece_and_a_cylinder_per_bend(winding):
    build, rec = winding
    layout = json.loads((build / "layout.json").read_text())
    c = np.asarray(layout["centerline"])
    d = np.diff(c, axis=0)
    centres = _static(rec, "world/scene/walkway/box", "Boxes3D:centers")
    half = _static(rec, "world/scene/walkway/box", "Boxes3D:half_sizes")
    assert len(centres) == len(c) - 1 > 10
    np.testing.assert_allclose(centres[:, :2], (c[:-1] + c[1:]) / 2, atol=1e-5)
    np.testing.assert_allclose(half[:, 0], np.linalg.norm(d, axis=1) / 2, rtol=1e-5)
    np.testing.assert_allclose(half[:, 1], layout["width_m"] / 2, rtol=1e-6)
    # each box turned by its piece's heading: q = (0, 0, sin(yaw/2), cos(yaw/2)), up to sign
    q = _static(rec, "world/scene/walkway/box", "Boxes3D:quaternions")
    yaw = np.arctan2(d[:, 1], d[:, 0])
    want = np.stack([0 * yaw, 0 * yaw, np.sin(yaw / 2), np.cos(yaw / 2)], axis=1)
    np.testing.assert_allclose(np.abs(np.sum(q * want, axis=1)), 1.0, atol=1e-5)
    turns = np.abs(np.angle(np.exp(1j * np.diff(yaw))))
    bends = _static(rec, "world/scene/walkway/cylinder", "Cylinders3D:centers")
    assert len(bends) == int(np.sum(turns > 1e-6)) > 0
    np.testing.assert_allclose(bends[:, :2], c[1:-1][turns > 1e-6], atol=1e-5)
    grey = _static(rec, "world/scene/walkway/box", "Boxes3D:colors")
    assert np.all(grey == grey[0])


def _rgba32(rgba) -> int:
    r, g, b, a = (int(round(v * 255)) for v in rgba)
    return (r << 24) | (g << 16) | (b << 8) | a


def test_every_prop_is_where_the_layout_puts_it_in_its_template_colour(winding):
    build, rec = winding
    layout = json.loads((build / "layout.json").read_text())
    for kind, rgba, radius, height in (("litter", (0.95, 0.50, 0.05, 1), 0.15, 0.35),
                                       ("obstacle", (0.50, 0.15, 0.90, 1), 0.20, 0.90)):
        xy = np.asarray(layout[f"{kind}_xy"])
        found = sorted(int(p.split("/")[4]) for p in rec.entity_paths()
                       if p.startswith(f"/world/scene/{kind}/"))
        assert found == list(range(len(xy))) and len(xy) >= 30
        for i, (x, y) in enumerate(xy):
            entity = f"world/scene/{kind}/{i}/cylinder"
            np.testing.assert_allclose(_static(rec, entity, "Cylinders3D:centers"),
                                       [[x, y, height / 2]], atol=1e-5)
            np.testing.assert_allclose(_static(rec, entity, "Cylinders3D:radii"), [radius], rtol=1e-6)
            np.testing.assert_allclose(_static(rec, entity, "Cylinders3D:lengths"), [height], rtol=1e-6)
            # the obstacle's violet comes from its material (geom rgba left at the default)
            got = int(_static(rec, entity, "Cylinders3D:colors")[0])
            np.testing.assert_allclose([(got >> k) & 255 for k in (24, 16, 8, 0)],
                                       np.asarray(rgba) * 255, atol=1)


def test_images_are_the_pixels_scene_build_writes(winding):
    build, rec = winding
    for entity, name in (("top", "top.png"), ("ego", "ego.png"), ("world/ego/image", "ego.png"),
                         ("views/sheet", "views.png")):
        got = _decode(_static(rec, entity, "EncodedImage:blob"))
        np.testing.assert_array_equal(got, _png_file(build / name))
    assert _decode(_static(rec, "ego", "EncodedImage:blob")).shape == (240, 320, 3)
    steps, frames = rec.values("world/walk/eye/image", "EncodedImage:blob")
    assert steps.tolist() == [0, 6, 12]
    assert all(_decode(f).shape == (96, 128, 3) for f in frames)
    _, tiles = rec.values("views/frame", "EncodedImage:blob")
    assert len(tiles) == 3
    # views.png is the three tiles side by side
    sheet = _png_file(build / "views.png")
    tile = _decode(tiles[0])
    np.testing.assert_array_equal(sheet[:tile.shape[0], :tile.shape[1]], tile)
    res = _static(rec, "world/ego", "Pinhole:resolution")
    assert res.ravel().tolist() == [320, 240]


def test_avatar_stands_at_the_start(winding):
    build, rec = winding
    layout = json.loads((build / "layout.json").read_text())
    origin = _static(rec, "world/avatar/start", "Arrows3D:origins").reshape(3)
    vector = _static(rec, "world/avatar/start", "Arrows3D:vectors").reshape(3)
    np.testing.assert_allclose(origin[:2], layout["start_xy"], atol=1e-6)
    h = layout["start_heading_rad"]
    # the body's heading noise turns it a little from the layout's start heading
    assert abs(math.remainder(math.atan2(vector[1], vector[0]) - h, 2 * math.pi)) < 0.3
    caps = _static(rec, "world/avatar/body/capsule", "Capsules3D:translations")
    assert len(caps) > 20
    assert np.linalg.norm(caps[:, :2].mean(0) - layout["start_xy"]) < 0.5
    assert 0 < caps[:, 2].min() and caps[:, 2].max() < 2.0
    eye = _static(rec, "world/ego", "Transform3D:translation").reshape(3)
    assert 1.3 < eye[2] < 1.9 and np.linalg.norm(eye[:2] - layout["start_xy"]) < 0.5


def test_primitives_poses_hand_computed(tmp_path):
    """A capsule rotated 90 deg about x (its axis along -y), half length 0.5 at (1, 2, 3):
    Rerun's capsule starts at (1, 2.5, 3) and runs 1 m, quaternion (sin 45, 0, 0, cos 45);
    a box turned 90 deg about z has quaternion (0, 0, sin 45, cos 45); a 2 x 1 plane is the
    quad of its corners; a mesh's vertices keep their (world) positions."""
    from tools.experiments.scene_views import Geoms
    from tools.recording.scene import log_geoms
    from tools.recording.sink import RerunSink

    rx = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)
    rz = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], float)
    one = dict(ids=np.array([0]), rgba=np.array([[1.0, 0.5, 0.0, 1.0]]))
    tri = (np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]], np.uint32))
    geoms = {
        "capsule": Geoms(type="capsule", size=np.array([[0.1, 0.5, 0]]),
                         position=np.array([[1., 2, 3]]), rotation=rx[None], **one),
        "box": Geoms(type="box", size=np.array([[1., 2, 3]]), position=np.zeros((1, 3)),
                     rotation=rz[None], **one),
        "plane": Geoms(type="plane", size=np.array([[2., 1, 0.1]]), position=np.zeros((1, 3)),
                       rotation=np.eye(3)[None], **one),
        "mesh": Geoms(type="mesh", size=np.zeros((1, 3)), position=np.zeros((1, 3)),
                      rotation=np.eye(3)[None], meshes=(tri,), **one),
    }
    with RerunSink(tmp_path / "g.rrd", blueprint=None, run_styles=False) as sink:
        log_geoms(sink.rec, "x", geoms)
    rec = read_rrd(tmp_path / "g.rrd")
    s45, c45 = math.sin(math.pi / 4), math.cos(math.pi / 4)
    np.testing.assert_allclose(_static(rec, "x/capsule", "Capsules3D:translations"), [[1, 2.5, 3]],
                               atol=1e-6)
    np.testing.assert_allclose(_static(rec, "x/capsule", "Capsules3D:lengths"), [1.0])
    np.testing.assert_allclose(_static(rec, "x/capsule", "Capsules3D:quaternions"),
                               [[s45, 0, 0, c45]], atol=1e-6)
    np.testing.assert_allclose(_static(rec, "x/box", "Boxes3D:quaternions"), [[0, 0, s45, c45]],
                               atol=1e-6)
    assert _static(rec, "x/box", "Boxes3D:colors").tolist() == [_rgba32((1.0, 0.5, 0.0, 1.0))]
    np.testing.assert_allclose(_static(rec, "x/plane", "Mesh3D:vertex_positions"),
                               [[-2, -1, 0], [2, -1, 0], [2, 1, 0], [-2, 1, 0]])
    np.testing.assert_allclose(_static(rec, "x/mesh", "Mesh3D:vertex_positions"), tri[0])
    assert _static(rec, "x/mesh", "Mesh3D:triangle_indices").tolist() == [[0, 1, 2]]


def test_same_seed_same_recording(tmp_path):
    paths = []
    for name in ("a", "b"):
        assert cli.main(["scene", "view", "small", "--views", "0", "--no-serve", "--out",
                         str(tmp_path / name)]) == 0
        paths.append(tmp_path / name / "scene.rrd")
    a, b = read_rrd(paths[0]), read_rrd(paths[1])
    assert a.recording_id == b.recording_id == "walter-scene-small-seed3"
    assert a.entity_paths() == b.entity_paths()
    for entity in ("world/scene/walkway/box", "world/scene/litter/0/cylinder"):
        for comp in a.components(entity):
            _, ra = a.values(entity, comp, None)
            _, rb = b.values(entity, comp, None)
            assert [r.tolist() for r in ra] == [r.tolist() for r in rb]
    assert "views/sheet" not in " ".join(a.entity_paths())   # --views 0: no walk
    assert not any(p.startswith("/world/walk") for p in a.entity_paths())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_scene_view_serves_and_stops_by_pid(tmp_path):
    from test_rerun_replay import _read_until  # same folder (pytest's rootdir-less import)
    from tools.recording.viewer import ssh_forward, web_url

    port, web_port = _free_port(), _free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("DISPLAY", None), env.pop("WAYLAND_DISPLAY", None), env.pop("RUST_LOG", None)
    out = tmp_path / "v"
    proc = subprocess.Popen([sys.executable, "-m", "tools", "scene", "view", "small", "--views", "2",
                             "--view-steps", "4", "--out", str(out), "--port", str(port),
                             "--web-port", str(web_port)],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        text = _read_until(proc.stdout, "Ctrl-C stops the viewer", 120)
        assert text.count(web_url(port, web_port)) == 1, text
        assert f"walter scene view: serving {out / 'scene.rrd'}, small.toml seed 3" in text
        assert ssh_forward(port, web_port, "USER@THIS_HOST") in text
        page = urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=5).read()
        assert b"<html" in page.lower()
        with socket.create_connection(("127.0.0.1", port), timeout=5):
            pass   # the data server listens too
        assert read_rrd(out / "scene.rrd").row_counts("world/scene/walkway/box") == {"static": 1}
        os.kill(proc.pid, signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stderr.decode()
    assert "walter scene view: stopped the viewer" in stderr.decode()
    for p in (web_port, port):   # nothing of the viewer is left listening
        with pytest.raises(OSError):
            socket.create_connection(("127.0.0.1", p), timeout=2).close()


def test_replay_screenshot_of_a_scene_uses_the_scene_layout(winding, tmp_path, monkeypatch):
    """`walter replay scene.rrd --screenshot` lays a scene recording out as `scene view`
    does (3-D camera behind the start, looking along the walkway), not as a train run."""
    from tools.recording import scene, screenshot

    build, rec = winding
    layout = json.loads((build / "layout.json").read_text())
    calls = []
    real = scene.scene_blueprint

    def spy(**kwargs):
        calls.append(kwargs)
        return real(**kwargs)

    monkeypatch.setattr(scene, "scene_blueprint", spy)
    monkeypatch.setattr(screenshot, "find_browser", lambda: "chromium")
    monkeypatch.setattr(screenshot, "capture", lambda url, **kw: b"png")
    served = []

    class Served:
        def __init__(self, files, **kw):
            served.append(files)

        def __enter__(self):
            return "http://127.0.0.1:1/"

        def __exit__(self, *exc):
            return False

    monkeypatch.setattr(screenshot, "served", Served)
    screenshot.screenshot(rec.path, tmp_path / "shot.png")
    assert (tmp_path / "shot.png").read_bytes() == b"png"
    assert len(calls) == 1 and calls[0]["compact"] is True
    position, target = (np.asarray(v) for v in calls[0]["eye"])
    start = np.asarray(layout["start_xy"])
    forward = (target[:2] - start) / np.linalg.norm(target[:2] - start)
    assert np.dot(position[:2] - start, forward) < -3 and position[2] > 2   # behind, above
    assert served[0][0] == rec.path and served[0][1].suffix == ".rbl"
