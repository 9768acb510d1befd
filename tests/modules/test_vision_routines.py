"""VisualRoutines bundle and the annotation helper on a rendered frame."""
import cv2
import numpy as np
import pytest
from vision_scenes import Pose, SceneRenderer, scene_xml

from modules.vision import VisualRoutines, annotate, contact_sheet, state_text
from modules.vision.draw import text_strip_px


@pytest.fixture(scope="module")
def frame():
    scene = SceneRenderer(scene_xml([(3.0, 0.4)], [(5.0, -0.8)]))
    pose = Pose(y_m=0.3, heading_rad=0.1)
    try:
        rgb = scene.render(pose)
    finally:
        scene.close()
    return rgb, scene.intrinsics, *pose.camera_in_ground()


@pytest.mark.render
def test_measure_all_equals_single_routines(frame):
    rgb, intr, pos, rot = frame
    v = VisualRoutines()
    all_ = v.measure_all(rgb, intr, pos, rot)
    assert set(all_) == {"litter", "obstacle", "walkway"} and all(m.seen for m in all_.values())
    for name, m in all_.items():
        np.testing.assert_array_equal(m.value, v.measure(name, rgb, intr, pos, rot).value)
    with pytest.raises(ValueError, match="name="):
        v.measure("predator", rgb, intr, pos, rot)


@pytest.mark.render
def test_annotate_draws_and_upscales(frame):
    rgb, intr, pos, rot = frame
    ms = VisualRoutines().measure_all(rgb, intr, pos, rot)
    img = annotate(rgb, ms, scale=3)
    plain = cv2.resize(rgb, None, fx=3, fy=3, interpolation=cv2.INTER_NEAREST)
    strip = text_strip_px(3)
    assert img.shape == (strip + 288, 384, 3) and img.dtype == np.uint8
    assert (img[strip:] != plain).any(axis=2).mean() > 0.005, "boxes and edges on the image"
    # the labels sit on a dark strip (readable over a light sky): dark background, bright text
    top = img[:strip].astype(int)
    assert np.median(top) < 40 and top.max() > 200
    assert "s" in state_text("litter", ms["litter"]) and "not seen" in state_text(
        "litter", type(ms["litter"]).not_seen())


def test_contact_sheet_grid():
    tiles = [np.full((4, 6, 3), k, np.uint8) for k in range(5)]
    sheet = contact_sheet(tiles, cols=2)
    assert sheet.shape == (12, 12, 3)
    assert sheet[0, 6, 0] == 1 and sheet[8, 0, 0] == 4 and sheet[8, 6, 0] == 0
    with pytest.raises(ValueError, match="tile shapes"):
        contact_sheet([tiles[0], np.zeros((2, 2, 3), np.uint8)])
