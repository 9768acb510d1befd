"""Colour classes derived from a scene's colours (modules.vision.appearance), and the
refusal of colours the routines cannot separate (issue 17)."""
import cv2
import numpy as np
import pytest

from modules.errors import UserError
from modules.vision.appearance import (Look, check_separable, hsv, hue_distance,
                                       hue_interval, object_class, vision_config,
                                       walkway_class)
from modules.vision.objects import ObjectRoutine

GRASS = Look(rgba=(0.25, 0.50, 0.20, 1.0), label="ground.xml")
WALKWAY = Look(rgba=(0.62, 0.62, 0.60, 1.0), label="walkway.xml")
MAGENTA = Look(rgba=(0.85, 0.10, 0.75, 1.0), label="litter.xml", radius_m=0.2, height_m=0.5)
BLUE = Look(rgba=(0.10, 0.35, 0.95, 1.0), label="obstacle.xml", radius_m=0.2, height_m=0.5)


def _pixel_hsv(rgb) -> np.ndarray:
    px = (np.asarray(rgb) * 255).round().astype(np.uint8)[None, None]
    return cv2.cvtColor(px, cv2.COLOR_RGB2HSV)[0, 0]


@pytest.mark.parametrize("rgb", [(0.85, 0.10, 0.75), (0.10, 0.35, 0.95), (0.25, 0.5, 0.2),
                                 (0.9, 0.1, 0.1), (0.95, 0.5, 0.05)])
def test_hsv_matches_opencv(rgb):
    assert np.allclose(hsv(rgb), _pixel_hsv(rgb), atol=1.0)


def test_hand_computed_hue_and_interval():
    # orange (1, 0.5, 0): hue 30 deg = 15 OpenCV units, saturation 1, value 1
    assert np.allclose(hsv((1.0, 0.5, 0.0)), (15.0, 255.0, 255.0))
    assert hue_distance(175, 5) == 10 and hue_distance(10, 100) == 90
    assert hue_interval(154, 12) == (142, 166)
    assert hue_interval(0, 12) == (168, 12)   # red wraps past 180


def test_default_colours_give_the_classes_the_routines_were_tuned_on():
    cfg = vision_config({"litter": MAGENTA, "obstacle": BLUE}, GRASS, WALKWAY, 2.0)
    assert (cfg.litter.hue_min, cfg.litter.hue_max) == (142, 166)      # rendered ~154
    assert (cfg.obstacle.hue_min, cfg.obstacle.hue_max) == (99, 123)   # rendered ~111
    assert 100 <= cfg.obstacle.sat_min <= 140 and cfg.obstacle.sat_min > hsv((0.62, 0.78, 0.95))[1]
    assert (cfg.walkway.grass_hue_min, cfg.walkway.grass_hue_max) == (35, 75)
    assert cfg.walkway.width_m == 2.0


def test_size_comes_from_the_look():
    cfg = object_class("obstacle", Look(rgba=(0.5, 0.15, 0.9, 1), label="x", radius_m=0.3,
                                        height_m=0.9))
    assert (cfg.radius_m, cfg.height_m) == (0.3, 0.9)


def test_red_class_wraps_and_masks_both_ends_of_the_hue_circle():
    cfg = object_class("litter", Look(rgba=(0.9, 0.1, 0.1, 1), label="red.xml"))
    assert cfg.hue_min > cfg.hue_max
    img = np.zeros((1, 4, 3), np.uint8)
    img[0] = [[230, 20, 40], [230, 40, 20], [30, 200, 30], [40, 40, 230]]  # red-, red+, green, blue
    mask = ObjectRoutine(cfg).mask(cv2.cvtColor(img, cv2.COLOR_RGB2HSV))
    assert mask[0].tolist() == [255, 255, 0, 0]


def test_shading_keeps_a_derived_class():
    # a darker shade (diffuse light x 0.35) of the colour is still inside its class
    for look in (MAGENTA, BLUE, Look(rgba=(0.95, 0.5, 0.05, 1), label="orange")):
        cfg = object_class("litter", look)
        shaded = np.clip(np.asarray(look.rgba[:3]) * 0.35, 0, 1)
        img = (shaded * 255).round().astype(np.uint8)[None, None]
        assert ObjectRoutine(cfg).mask(cv2.cvtColor(img, cv2.COLOR_RGB2HSV))[0, 0] == 255


@pytest.mark.parametrize("litter, obstacle, walkway, needle", [
    ((0.30, 0.60, 0.15), (0.10, 0.35, 0.95), None, "cannot be told from the grass"),
    ((0.95, 0.85, 0.10), (0.10, 0.35, 0.95), None, "cannot be told from the grass"),  # yellow
    ((0.85, 0.10, 0.75), (0.60, 0.60, 0.62), None, "too grey"),
    ((0.20, 0.02, 0.15), (0.10, 0.35, 0.95), None, "too dark"),
    ((0.15, 0.45, 0.95), (0.10, 0.35, 0.95), None, "cannot be told from the obstacle"),
    ((0.85, 0.10, 0.75), (0.10, 0.35, 0.95), (0.7, 0.2, 0.2), "grey walkway"),
])
def test_unseparable_colours_are_refused_naming_template_colour_and_reason(
        litter, obstacle, walkway, needle):
    props = {"litter": Look(rgba=(*litter, 1.0), label="my_litter.xml"),
             "obstacle": Look(rgba=(*obstacle, 1.0), label="my_obstacle.xml")}
    way = WALKWAY if walkway is None else Look(rgba=(*walkway, 1.0), label="my_walkway.xml")
    with pytest.raises(UserError, match=needle) as info:
        check_separable(props, GRASS, way)
    msg = str(info.value)
    assert "\n" not in msg and "rgba (" in msg and "hue" in msg
    assert msg.split(":")[0] in {"my_litter.xml", "my_obstacle.xml", "my_walkway.xml"}


def test_novel_colours_are_accepted():
    props = {"litter": Look(rgba=(0.95, 0.5, 0.05, 1), label="a"),    # orange
             "obstacle": Look(rgba=(0.5, 0.15, 0.9, 1), label="b")}   # violet
    cfg = vision_config(props, GRASS, WALKWAY, 3.0)
    assert cfg.walkway.width_m == 3.0
    assert walkway_class(GRASS, WALKWAY, 3.0) == cfg.walkway
