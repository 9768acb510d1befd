"""Litter / obstacle routine on real MuJoCo renders with known ground truth."""
import numpy as np
import pytest
from vision_scenes import Pose, SceneRenderer, scene_xml

from modules import discretize as dz
from modules.vision import LITTER, OBSTACLE, ObjectRoutine, ObjectRoutineConfig

pytestmark = pytest.mark.render


def _measure(litter=(), obstacles=(), pose=Pose(), kind="litter", size=(96, 128), depth=False):
    scene = SceneRenderer(scene_xml(litter, obstacles), height=size[0], width=size[1])
    try:
        out = scene.render(pose, depth=depth)
    finally:
        scene.close()
    rgb, z = out if depth else (out, None)
    routine = ObjectRoutine(LITTER if kind == "litter" else OBSTACLE)
    pos, rot = pose.camera_in_ground()
    return routine, rgb, z, scene.intrinsics, pos, rot


def _truth(pose, xy):
    d, a = pose.egocentric([xy])
    return d[0], a[0]


@pytest.mark.parametrize("kind", ["litter", "obstacle"])
@pytest.mark.parametrize("xy", [(2.0, 0.0), (4.0, 1.0), (6.5, -2.0), (9.0, 0.5)])
def test_single_object_distance_angle_and_bins(kind, xy):
    pose = Pose(x_m=0.0, y_m=0.0, heading_rad=0.0)
    args = ([xy], []) if kind == "litter" else ([], [xy])
    routine, rgb, _, intr, pos, rot = _measure(*args, pose=pose, kind=kind)
    m = routine.measure(rgb, intr, pos, rot)
    d, a = _truth(pose, xy)
    assert m.seen and not m.flags
    assert abs(m.value[0] - d) < 0.05 * d
    assert abs(np.rad2deg(m.value[1] - a)) < 1.5
    assert abs(dz.distance_bin(m.value[0]) - dz.distance_bin(d)) <= 1
    assert abs(dz.angle_bin(m.value[1]) - dz.angle_bin(a)) <= 1
    np.testing.assert_allclose(m.ground_xy, [d * np.cos(a), d * np.sin(a)], atol=0.05 * d)


def test_colours_are_not_confused_and_nothing_in_view():
    routine, rgb, _, intr, pos, rot = _measure([(3.0, 0.0)], [], kind="obstacle")
    assert not routine.measure(rgb, intr, pos, rot).seen  # only litter in the scene
    assert ObjectRoutine(LITTER).measure(rgb, intr, pos, rot).seen
    # objects behind the avatar and far beside it: nothing in view
    routine, rgb, _, intr, pos, rot = _measure([(-3.0, 0.0), (0.5, 6.0)], [(-1.0, -1.0)])
    m = routine.measure(rgb, intr, pos, rot)
    assert not m.seen and np.isnan(m.value).all() and np.isinf(np.diag(m.covariance)).all()


def test_covariance_grows_with_distance():
    routine, rgb, _, intr, pos, rot = _measure([(2.0, 0.0), (8.0, 1.5)])
    near, far = sorted(routine.detect_all(rgb, intr, pos, rot), key=lambda m: m.value[0])
    assert far.covariance[0, 0] > 4 * near.covariance[0, 0]
    assert np.all(np.linalg.eigvalsh(near.covariance) > 0)


def test_object_right_in_front_of_the_feet():
    """Base below the bottom image border: the top face gives the distance."""
    pose = Pose()
    for xy in [(1.0, 0.0), (1.1, 0.2)]:
        routine, rgb, _, intr, pos, rot = _measure([xy], pose=pose)
        assert rgb[-1, :, 0].max() > 150  # magenta reaches the bottom row
        m = routine.measure(rgb, intr, pos, rot)
        d, a = _truth(pose, xy)
        assert m.seen and "border_bottom" in m.flags and "top_rim" in m.flags
        assert abs(m.value[0] - d) < 0.1
        assert abs(np.rad2deg(m.value[1] - a)) < 3.0


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_partially_visible_at_the_side_border(side):
    pose = Pose()
    xy = (3.0, side * 3.3)  # centre about 47.7 deg off axis: the blob is cut by the border
    routine, rgb, _, intr, pos, rot = _measure([xy], pose=pose)
    m = routine.measure(rgb, intr, pos, rot)
    d, a = _truth(pose, xy)
    assert m.seen and ("border_left" if side > 0 else "border_right") in m.flags
    assert abs(m.value[0] - d) < 0.1 * d
    assert abs(np.rad2deg(m.value[1] - a)) < 3.0
    # the border-cut estimate is less certain in angle than a centred object at that range
    _, rgb2, _, _, _, _ = _measure([(d, 0.0)], pose=pose)
    centred = routine.measure(rgb2, intr, pos, rot)
    assert m.covariance[1, 1] > centred.covariance[1, 1]


def test_two_objects_at_similar_distance_pick_the_nearest():
    pose = Pose()
    a_xy, b_xy = (4.0, 1.0), (4.3, -1.0)
    routine, rgb, _, intr, pos, rot = _measure([a_xy, b_xy], pose=pose)
    dets = routine.detect_all(rgb, intr, pos, rot)
    assert len(dets) == 2
    m = routine.measure(rgb, intr, pos, rot)
    d, a = _truth(pose, a_xy)
    assert abs(m.value[0] - d) < 0.2 and abs(np.rad2deg(m.value[1] - a)) < 1.5


def test_overlapping_objects_merged_blob_reports_the_near_one():
    pose = Pose()
    near_xy, far_xy = (3.5, 0.0), (4.2, 0.38)  # overlap in the image: one blob
    routine, rgb, _, intr, pos, rot = _measure([near_xy, far_xy], pose=pose)
    dets = routine.detect_all(rgb, intr, pos, rot)
    assert len(dets) == 1 and "merged" in dets[0].flags
    d, a = _truth(pose, near_xy)
    assert abs(dets[0].value[0] - d) < 0.15 and abs(np.rad2deg(dets[0].value[1] - a)) < 1.5


def test_turned_rolled_camera_and_higher_resolution():
    pose = Pose(x_m=1.0, y_m=-0.5, heading_rad=0.4, yaw_deg=8.0, roll_deg=2.5, pitch_deg=24.0)
    xy = (5.0, 2.0)
    routine, rgb, _, intr, pos, rot = _measure([], [xy], pose=pose, kind="obstacle", size=(120, 160))
    m = routine.measure(rgb, intr, pos, rot)
    d, a = _truth(pose, xy)
    assert abs(m.value[0] - d) < 0.05 * d and abs(np.rad2deg(m.value[1] - a)) < 1.0


def test_depth_option_agrees_with_truth():
    pose = Pose()
    xy = (7.0, -1.0)
    routine, rgb, z, intr, pos, rot = _measure([xy], pose=pose, depth=True)
    m = routine.measure(rgb, intr, pos, rot, depth=z)
    d, a = _truth(pose, xy)
    assert "depth" in m.flags
    assert abs(m.value[0] - d) < 0.1 and abs(np.rad2deg(m.value[1] - a)) < 1.0


def test_input_validation():
    routine = ObjectRoutine()
    intr = {"fx": 50.0, "fy": 50.0, "cx": 64.0, "cy": 48.0, "width": 128, "height": 96}
    with pytest.raises(ValueError, match="uint8"):
        routine.measure(np.zeros((96, 128, 3)), intr, np.zeros(3), np.eye(3))
    with pytest.raises(ValueError, match="must match"):
        routine.measure(np.zeros((10, 10, 3), np.uint8), intr, np.zeros(3), np.eye(3))
    with pytest.raises(ValueError, match="hue_min"):
        ObjectRoutineConfig(hue_min=200)


def _render(xml, pose, size=(96, 128)):
    scene = SceneRenderer(xml, height=size[0], width=size[1])
    try:
        return scene.render(pose), scene.intrinsics
    finally:
        scene.close()


def test_saturated_blue_sky_is_not_an_obstacle():
    pose = Pose(pitch_deg=5.0)  # lots of sky in view
    sky = ((0.15, 0.35, 0.90), (0.20, 0.40, 0.95))
    rgb, intr = _render(scene_xml([], [], sky_rgb=sky), pose)
    pos, rot = pose.camera_in_ground()
    assert ObjectRoutine(OBSTACLE).mask(__import__("cv2").cvtColor(rgb, 41)).any()  # sky matches
    assert not ObjectRoutine(OBSTACLE).measure(rgb, intr, pos, rot).seen  # but is above the horizon
    rgb, intr = _render(scene_xml([], [(6.0, 0.5)], sky_rgb=sky), pose)
    m = ObjectRoutine(OBSTACLE).measure(rgb, intr, pos, rot)
    d, a = _truth(pose, (6.0, 0.5))
    assert m.seen and abs(m.value[0] - d) < 0.3 and abs(np.rad2deg(m.value[1] - a)) < 1.5


@pytest.mark.parametrize("light_scale", [0.5, 1.6])
def test_dim_and_bright_lighting(light_scale):
    pose = Pose()
    xy_l, xy_o = (3.0, -0.6), (7.0, 1.2)
    rgb, intr = _render(scene_xml([xy_l], [xy_o], light_scale=light_scale), pose)
    pos, rot = pose.camera_in_ground()
    for cfg, xy in ((LITTER, xy_l), (OBSTACLE, xy_o)):
        m = ObjectRoutine(cfg).measure(rgb, intr, pos, rot)
        d, a = _truth(pose, xy)
        assert m.seen and abs(m.value[0] - d) < 0.05 * d and abs(np.rad2deg(m.value[1] - a)) < 1.5


def test_bottom_cut_blob_does_not_hide_a_nearer_whole_object():
    """Head turned left and down (fixating): an object behind-left is cut by the bottom
    border, the nearest one is fully in view (a regression seen in the real scenes)."""
    pose = Pose(cam_offset=(0.0, 0.0, 1.88), pitch_deg=47.2, yaw_deg=59.4)
    near_xy, cut_xy = (0.69, 0.30), (-0.8, 0.6)
    routine, rgb, _, intr, pos, rot = _measure([], [near_xy, cut_xy], pose=pose, kind="obstacle")
    flags = [m.flags for m in routine.detect_all(rgb, intr, pos, rot)]
    assert any("border_bottom" in f for f in flags) and any("border_bottom" not in f for f in flags)
    m = routine.measure(rgb, intr, pos, rot)
    d, a = _truth(pose, near_xy)
    assert abs(m.value[0] - d) < 0.05 and abs(np.rad2deg(m.value[1] - a)) < 3.0
