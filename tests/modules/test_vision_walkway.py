"""Walkway routine on real MuJoCo renders with known offset and relative heading."""
import numpy as np

from modules.frames import wrap_angle
import pytest
from vision_scenes import Pose, SceneRenderer, scene_xml

from modules import discretize as dz
from modules.vision import WalkwayRoutine, WalkwayRoutineConfig
from modules.vision.walkway import _drop_specks, signed_distance

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def scene():
    s = SceneRenderer(scene_xml([(4.0, 0.3), (9.0, -0.9)], [(6.0, 1.0)]), height=96, width=128)
    yield s
    s.close()


def _measure(scene, pose, **kw):
    rgb = scene.render(pose)
    pos, rot = pose.camera_in_ground()
    return WalkwayRoutine().measure(rgb, scene.intrinsics, pos, rot, **kw)


@pytest.mark.parametrize("y_m, heading_deg", [(0.0, 0.0), (0.5, 17.0), (-0.8, -30.0),
                                              (0.9, -45.0), (-2.5, 55.0), (1.6, -20.0)])
def test_offset_and_heading_of_an_offset_turned_avatar(scene, y_m, heading_deg):
    """Walkway centre line y = 0 along +x: offset = y (left positive), heading = yaw."""
    pose = Pose(x_m=1.0, y_m=y_m, heading_rad=np.deg2rad(heading_deg), roll_deg=1.0, yaw_deg=3.0)
    m = _measure(scene, pose)
    assert m.seen
    assert abs(m.value[0] - y_m) < 0.05
    assert abs(np.rad2deg(m.value[1]) - heading_deg) < 1.0
    assert abs(dz.offset_bin(m.value[0]) - dz.offset_bin(y_m)) <= 1
    assert abs(dz.heading_bin(m.value[1]) - dz.heading_bin(np.deg2rad(heading_deg))) <= 1
    assert abs(m.extras["width_m"] - 2.0) < 0.1
    assert np.all(np.linalg.eigvalsh(m.covariance) > 0)


def test_higher_resolution_and_other_width():
    scene = SceneRenderer(scene_xml(walkway_width_m=3.0, walkway_y_m=0.5), height=120, width=160)
    try:
        pose = Pose(y_m=-0.4, heading_rad=np.deg2rad(12.0))
        rgb = scene.render(pose)
    finally:
        scene.close()
    pos, rot = pose.camera_in_ground()
    m = WalkwayRoutine(WalkwayRoutineConfig(width_m=3.0)).measure(rgb, scene.intrinsics, pos, rot)
    assert abs(m.value[0] - (-0.9)) < 0.05 and abs(np.rad2deg(m.value[1]) - 12.0) < 1.0


def test_only_one_edge_visible(scene):
    """Standing beside the walkway, turned so that only its near edge is in view."""
    pose = Pose(y_m=-3.0, heading_rad=np.deg2rad(-35.0))
    m = _measure(scene, pose)
    assert m.seen and min(m.extras["n_left"], m.extras["n_right"]) < 3 and "one_edge" in m.flags
    assert "far_edges" in m.flags  # the near edge starts beyond max_edge_range_m
    assert abs(m.value[0] - (-3.0)) < 0.25 and abs(np.rad2deg(m.value[1]) + 35.0) < 2.0


def test_nothing_in_view(scene):
    pose = Pose(y_m=4.0, heading_rad=np.deg2rad(90.0))  # looking away from the walkway
    m = _measure(scene, pose)
    assert not m.seen and np.isnan(m.value).all()


def test_heading_prior_selects_the_direction_branch(scene):
    """Seen from the image alone, walking along -x looks like walking along +x."""
    pose = Pose(y_m=0.4, heading_rad=np.deg2rad(170.0))
    m0 = _measure(scene, pose)
    m1 = _measure(scene, pose, heading_prior_rad=np.pi)
    assert abs(np.rad2deg(m0.value[1]) - (-10.0)) < 1.0 and abs(m0.value[0] + 0.4) < 0.05
    assert abs(np.rad2deg(wrap_angle(m1.value[1] - np.deg2rad(170.0)))) < 1.0
    assert abs(m1.value[0] - 0.4) < 0.05


def test_edge_lines_project_onto_the_image(scene):
    pose = Pose()
    m = _measure(scene, pose)
    lines = m.extras["edge_lines_px"]
    assert lines.shape == (2, 8, 2) and np.isfinite(lines).all()
    # the left edge appears left of the right edge near the feet
    assert lines[0, 0, 0] < lines[1, 0, 0]


def test_input_validation():
    with pytest.raises(ValueError, match="max_edge_points"):
        WalkwayRoutineConfig(min_edge_points=10, max_edge_points=5)
    with pytest.raises(ValueError, match="min_blob_px=-1"):
        WalkwayRoutineConfig(min_blob_px=-1)
    with pytest.raises(ValueError, match="max_width_error_m=0"):
        WalkwayRoutineConfig(max_width_error_m=0)
    with pytest.raises(ValueError, match="uint8"):
        WalkwayRoutine().measure(np.zeros((4, 4, 3), np.float32), {}, np.zeros(3), np.eye(3))


def test_walkway_end_in_view_does_not_bias_the_fit():
    scene = SceneRenderer(scene_xml(walkway_end_x_m=6.0), height=96, width=128)
    try:
        pose = Pose(y_m=0.3, heading_rad=np.deg2rad(10.0))
        rgb = scene.render(pose)
    finally:
        scene.close()
    centre = rgb[30:40, 60:68].astype(int)
    assert (centre[..., 1] > centre[..., 0] + 30).all()  # grass beyond the end, mid-image
    pos, rot = pose.camera_in_ground()
    m = WalkwayRoutine().measure(rgb, scene.intrinsics, pos, rot)
    assert abs(m.value[0] - 0.3) < 0.05 and abs(np.rad2deg(m.value[1]) - 10.0) < 1.0
    assert m.extras["n_left"] + m.extras["n_right"] < m.extras["n_edge_points"]  # end dropped


ARC_R = 8.0


@pytest.fixture(scope="module")
def arc_scene():
    s = SceneRenderer(scene_xml(walkway_arc_radius_m=ARC_R), height=96, width=128)
    yield s
    s.close()


@pytest.mark.parametrize("alpha_deg, r, h_deg", [(0.0, 8.0, 0.0), (20.0, 7.5, 10.0),
                                                 (45.0, 8.6, -15.0), (90.0, 8.3, 5.0),
                                                 (120.0, 7.2, -8.0)])
def test_offset_and_heading_on_an_arc(arc_scene, alpha_deg, r, h_deg):
    """A left circle of radius 8 m about (0, 8): the avatar at radius r, alpha along it,
    turned h from the local tangent. Truth (scenes.layout's definitions): offset = R - r,
    heading = h. The parallel-line fit (max_curvature_per_m = 0) is degrees off here."""
    a = np.deg2rad(alpha_deg)
    pose = Pose(x_m=r * np.sin(a), y_m=ARC_R - r * np.cos(a), heading_rad=a + np.deg2rad(h_deg))
    rgb = arc_scene.render(pose)
    pos, rot = pose.camera_in_ground()
    m = WalkwayRoutine().measure(rgb, arc_scene.intrinsics, pos, rot)
    assert m.seen
    assert abs(m.value[0] - (ARC_R - r)) < 0.05
    assert abs(np.rad2deg(m.value[1]) - h_deg) < 1.0
    assert abs(m.extras["curvature_per_m"] - 1 / r) < 0.03
    straight = WalkwayRoutine(WalkwayRoutineConfig(max_curvature_per_m=0.0)).measure(
        rgb, arc_scene.intrinsics, pos, rot)
    assert abs(np.rad2deg(straight.value[1]) - h_deg) > 5.0


def test_signed_distance_hand_computed():
    """The circle through the origin along +x with curvature 0.25 (centre (0, 4)): the
    centre is 4 m left, (0, -1) 1 m right, (4, 4) on the circle; kappa = 0 is n.p."""
    p = np.array([[0.0, 4.0 - 1e-9], [0.0, -1.0], [4.0, 4.0], [3.0, 2.0]])
    d, grad = signed_distance(p, 0.0, 0.25)
    np.testing.assert_allclose(d[:3], [4.0, -1.0, 0.0], atol=1e-8)
    assert d[3] == pytest.approx(4.0 - np.hypot(3.0, 2.0))
    np.testing.assert_allclose(grad[1], [0.0, 1.0])
    np.testing.assert_allclose(grad[2], [-1.0, 0.0], atol=1e-12)
    d0, _ = signed_distance(p, 0.3, 0.0)
    np.testing.assert_allclose(d0, -p[:, 0] * np.sin(0.3) + p[:, 1] * np.cos(0.3))


def test_distance_derivatives_match_finite_differences():
    from modules.vision.walkway import distance_derivatives

    p = np.random.default_rng(0).uniform(-6, 6, (50, 2))
    for theta, kappa in ((0.0, 0.0), (0.4, 0.12), (-1.2, -0.2)):
        d_theta, d_kappa = distance_derivatives(p, theta, kappa)
        h = 1e-6
        num_t = (signed_distance(p, theta + h, kappa)[0] - signed_distance(p, theta - h, kappa)[0]) / (2 * h)
        num_k = (signed_distance(p, theta, kappa + h)[0] - signed_distance(p, theta, kappa - h)[0]) / (2 * h)
        np.testing.assert_allclose(d_theta, num_t, atol=1e-6)
        np.testing.assert_allclose(d_kappa, num_k, atol=1e-5)


# 0.74 m left of the centre line, heading -4 deg, looking 31 deg down: a rendered
# walkway-only episode (policy seed 1, scene 305) at step 79, where one grey pixel in the
# grass by the feet (the walker's wrist site, which the eye camera drew then) turned the
# fit to -78 deg and the walkway belief to its mirror image for the rest of the episode
# (docs/gaze.md)
EDGE_POSE = Pose(y_m=0.74, heading_rad=np.deg2rad(-4.0), cam_offset=(0.0, 0.0, 1.869),
                 pitch_deg=31.2, yaw_deg=0.7)


def _speck_frame(scene, u, v):
    rgb = scene.render(EDGE_POSE).copy()
    assert rgb[v, u, 1] > rgb[v, u, 0] + 30   # grass there
    rgb[v, u] = (89, 89, 89)
    return rgb


@pytest.mark.parametrize("u, v", [(30, 91), (20, 90)])
def test_a_grey_speck_in_the_grass_does_not_turn_the_fit(scene, u, v):
    rgb = _speck_frame(scene, u, v)
    pos, rot = EDGE_POSE.camera_in_ground()
    kept = WalkwayRoutine(WalkwayRoutineConfig(min_blob_px=0, max_width_error_m=1e9)).measure(
        rgb, scene.intrinsics, pos, rot)
    assert abs(np.rad2deg(kept.value[1]) + 4.0) > 30.0   # the speck alone turns it
    m = WalkwayRoutine().measure(rgb, scene.intrinsics, pos, rot)
    assert abs(m.value[0] - 0.74) < 0.05 and abs(np.rad2deg(m.value[1]) + 4.0) < 1.0


def test_a_fit_with_an_implausible_width_is_refused(scene):
    """Mislabelled edges collapse the width; such a fit is not seen rather than trusted."""
    rgb = _speck_frame(scene, 30, 91)
    pos, rot = EDGE_POSE.camera_in_ground()
    m = WalkwayRoutine(WalkwayRoutineConfig(min_blob_px=0)).measure(rgb, scene.intrinsics, pos,
                                                                     rot)
    assert not m.seen and m.extras["refused"] == "width" and abs(m.extras["width_m"] - 2.0) > 0.6
    assert np.isnan(m.value).all()


def test_drop_specks_removes_components_below_the_size():
    mask = np.zeros((8, 8), bool)
    mask[0, 0] = mask[1, 1] = mask[2, 2] = True      # 3 pixels, 8-connected: dropped
    mask[5:7, 5:7] = True                            # 4 pixels: kept
    out = _drop_specks(mask, 4)
    assert not out[:3, :3].any() and out[5:7, 5:7].all() and out.sum() == 4
    assert _drop_specks(mask, 0) is mask and _drop_specks(mask, 3).sum() == 7
