"""``walter scene build``: self-contained scene.xml that plain MuJoCo loads, top/ego images."""
import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import mujoco
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
LITTER = np.array([0.85, 0.10, 0.75])
OBSTACLE = np.array([0.10, 0.35, 0.95])


def _colour_fraction(img, rgb, tol=0.25):
    """Fraction of pixels whose chromaticity matches rgb (lighting changes brightness)."""
    x = img.reshape(-1, 3).astype(float) / 255.0
    norm = x / (np.linalg.norm(x, axis=1, keepdims=True) + 1e-6)
    ref = rgb / np.linalg.norm(rgb)
    return float(np.mean((norm @ ref > 1 - tol / 10) & (x.max(axis=1) > 0.15)))


@pytest.mark.render
def test_build_small_scene(tmp_path):
    out = tmp_path / "scene"
    res = subprocess.run([sys.executable, "-m", "tools", "scene", "build", "small", "--out",
                          str(out)], cwd=ROOT, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert res.returncode == 0, res.stderr
    model = mujoco.MjModel.from_xml_path(str(out / "scene.xml"))
    layout = json.loads((out / "layout.json").read_text())
    names = [model.body(i).name for i in range(model.nbody)]
    assert sum("litter" in n for n in names) == len(layout["litter_xy"])
    assert sum("obstacle" in n for n in names) == len(layout["obstacle_xy"])
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    root = data.xpos[model.body("walker/").id]
    assert root[:2] == pytest.approx(layout["start_xy"], abs=0.05) and 0.8 < root[2] < 1.3

    top = cv2.imread(str(out / "top.png"))[..., ::-1]
    ego = cv2.imread(str(out / "ego.png"))[..., ::-1]
    assert top.std() > 10 and ego.std() > 10  # not a blank frame
    assert _colour_fraction(top, LITTER) > 0 and _colour_fraction(top, OBSTACLE) > 0
    # ego view: walkway grey in the lower middle, sky on top, no walker body (skin colours)
    bottom = ego[-ego.shape[0] // 4:, ego.shape[1] // 3: 2 * ego.shape[1] // 3].reshape(-1, 3)
    assert np.all(np.abs(bottom.astype(int) - bottom.mean(axis=0)).max(axis=1) < 40)
    assert np.ptp(bottom.mean(axis=0)) < 15  # grey: r ~ g ~ b
    assert ego[0, :, 2].mean() > ego[0, :, 0].mean()  # sky is blue-ish


@pytest.mark.render
def test_ego_image_observation_shows_walkway_without_body():
    from scenes import make_env
    from scenes.task import TaskConfig

    env = make_env("small", seed=0, task_config=TaskConfig(ego_image=True, episode_steps=3,
                                                          image_width=64, image_height=48))
    frames = [env.reset().observation["ego_image"]]
    frames += [env.step(2).observation["ego_image"] for _ in range(2)]
    assert all(f.shape == (48, 64, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[2])  # the view moves with the avatar
    bottom = frames[2][-8:, 24:40].reshape(-1, 3).astype(int)
    assert np.ptp(bottom.mean(axis=0)) < 15  # grey walkway right ahead, no body parts
    env.close()


WINDING = """description = "3 m pieces, 20 deg turns, orange cans (issue 17)"
[walkway]
length_m = 60.0
segment_length_m = 3.0
max_turn_deg = 20.0
max_heading_deg = 80.0
[objects]
litter_count = [8, 10]
obstacle_count = [8, 10]
[templates]
litter = "templates/litter_can.xml"
"""


@pytest.mark.render
def test_winding_scene_builds_with_a_metric_top_view_and_views(tmp_path):
    """The issue-17 probe (3 m pieces, 20 deg turns: top.png used to overflow the
    framebuffer) builds; top.png's scale is the metric one the scale bar states (object
    centroids on the first strip are where layout.json puts them); views.png holds the
    annotated frames."""
    from scenes.export import _STRIP_WIDTH_PX, _strip_windows
    from scenes.layout import Layout

    spec = tmp_path / "winding.toml"
    spec.write_text(WINDING)
    out = tmp_path / "scene"
    res = subprocess.run([sys.executable, "-m", "tools", "scene", "build", str(spec), "--out",
                          str(out), "--views", "4", "--view-steps", "30"], cwd=ROOT,
                         capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert res.returncode == 0, res.stderr
    lay = json.loads((out / "layout.json").read_text())
    layout = Layout(centerline=np.array(lay["centerline"]), width_m=lay["width_m"],
                    litter_xy=np.array(lay["litter_xy"]).reshape(-1, 2),
                    obstacle_xy=np.array(lay["obstacle_xy"]).reshape(-1, 2),
                    object_radius_m=lay["object_radius_m"], start_xy=np.array(lay["start_xy"]),
                    start_heading=lay["start_heading_rad"])
    windows, strip_m = _strip_windows(layout, 30.0)
    top = cv2.imread(str(out / "top.png"))
    px_per_m = _STRIP_WIDTH_PX / strip_m
    centre, _ = windows[0]
    height = int(round((top.shape[0] - 4 * (len(windows) - 1)) / len(windows)))
    strip = cv2.cvtColor(top[:height], cv2.COLOR_BGR2HSV)
    n, _, stats, cents = cv2.connectedComponentsWithStats(
        cv2.inRange(strip, (99, 125, 40), (123, 255, 255)))  # the blue obstacles
    found = cents[1:][stats[1:, cv2.CC_STAT_AREA] > 50]
    expect = np.c_[(layout.obstacle_xy[:, 0] - centre[0]) * px_per_m + _STRIP_WIDTH_PX / 2,
                   height / 2 - (layout.obstacle_xy[:, 1] - centre[1]) * px_per_m]
    inside = expect[(expect[:, 0] > 20) & (expect[:, 0] < _STRIP_WIDTH_PX - 20)
                    & (expect[:, 1] > 20) & (expect[:, 1] < height - 20)]
    assert len(inside) >= 2 and len(found) >= len(inside)
    err = np.min(np.linalg.norm(inside[:, None] - found[None], axis=2), axis=1)
    assert err.max() < 0.1 * px_per_m  # within 10 cm
    views = cv2.imread(str(out / "views.png"))
    assert views is not None and views.shape[1] == 4 * 3 * 128 and views.std() > 10
