"""Scene, avatar, gaze, image and module entities, read back from the .rrd with rrd_read."""
import cv2
import numpy as np
import pytest

from tools.recording.agent import covariance_ellipse
from tools.bench.demo import PARENT, intrinsics, look_at_R, run_demo, stick_figure, synthetic_image
from tools.recording.sink import RerunSink
from tools.recording.read import read_rrd

EXPECTED_PATHS = {
    "/world", "/world/scene/walkway", "/world/scene/ground", "/world/scene/litter/0",
    "/world/scene/obstacle/0", "/world/avatar/skeleton", "/world/avatar/trajectory",
    "/world/avatar/heading", "/world/avatar/head/eye", "/world/avatar/head/eye/image",
    "/world/gaze", "/reward/G", "/reward/individual/litter", "/action/index",
    "/action/heading_change_deg", "/episode/return_G", "/config",
    *(f"/modules/{m}/{leaf}" for m in ("litter", "obstacle", "walkway")
      for leaf in ("active", "state_index", "q_values", "q_bars", "r_hat", "belief/ellipse",
                   "belief/mean")),
    "/modules/litter/belief/distance_m", "/modules/walkway/belief/offset_m",
}


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    path = tmp_path_factory.mktemp("demo") / "run.rrd"
    with RerunSink(path, image_every=3) as sink:
        run_demo(sink, n_steps=40, steps_per_episode=20, seed=1)
    return read_rrd(path)


def test_entity_paths_and_counts_per_timeline(demo):
    assert EXPECTED_PATHS <= set(demo.entity_paths())
    for path in ("world/avatar/skeleton", "world/gaze", "reward/G", "modules/obstacle/q_values"):
        assert {k: demo.row_counts(path)[k] for k in ("step", "episode", "sim_time")} == \
            {"step": 40, "episode": 40, "sim_time": 40}, path
    assert demo.row_counts("world/scene/walkway")["step"] == 2  # one scene per episode
    t, traj = demo.values("world/avatar/trajectory", "LineStrips3D:strips")
    sizes = {int(ti): np.asarray(tr).reshape(-1, 3).shape[0] for ti, tr in zip(t, traj)}
    assert sizes[19] > 2 and sizes[20] == 0 and sizes[21] == 2, "path restarts per episode"
    t, ret = demo.scalars("episode/return_G", "episode")
    np.testing.assert_array_equal(t, [0, 1])
    assert demo.blueprints, "default blueprint saved into the recording"


def test_image_cadence_is_honoured(demo):
    t, blobs = demo.values("world/avatar/head/eye/image", "EncodedImage:blob")
    np.testing.assert_array_equal(t, np.arange(0, 40, 3))
    t_bars, _ = demo.values("modules/litter/q_bars", "BarChart:values")
    np.testing.assert_array_equal(t_bars, np.arange(0, 40, 3))
    # the eye's pose is logged every step so the frustum follows the gaze
    assert demo.row_counts("world/avatar/head/eye")["step"] == 40
    img = cv2.imdecode(blobs[0].astype(np.uint8).ravel(), cv2.IMREAD_COLOR)
    assert img.shape == (96, 128, 3)


def test_gaze_ray_starts_at_head_and_ends_at_target(tmp_path):
    rng = np.random.default_rng(2)
    heads, targets = rng.normal(size=(6, 3)), rng.normal(size=(6, 3))
    with RerunSink(tmp_path / "run.rrd", blueprint=None) as sink:
        for t in range(6):
            sink.set_time(step=t)
            sink.log_gaze(heads[t], targets[t], ("litter", "obstacle", "walkway")[t % 3])
    rec = read_rrd(tmp_path / "run.rrd")
    t, strips = rec.values("world/gaze", "LineStrips3D:strips")
    np.testing.assert_array_equal(t, np.arange(6))
    for i, strip in enumerate(strips):
        strip = np.asarray(strip).reshape(-1, 3)
        assert strip.shape == (2, 3)
        np.testing.assert_allclose(strip[0], heads[i], atol=1e-6)
        np.testing.assert_allclose(strip[-1], targets[i], atol=1e-6)
    _, colors = rec.values("world/gaze", "LineStrips3D:colors")
    assert len({int(c.ravel()[0]) for c in colors}) == 3, "one colour per fixated module"


def test_ego_image_pose_pinhole_and_jpeg(tmp_path):
    rgb = synthetic_image(0)
    head, target = np.array([1.0, 2.0, 1.6]), np.array([5.0, 2.5, 0.25])
    cam_R = look_at_R(head, target)
    with RerunSink(tmp_path / "run.rrd", blueprint=None, image_every=2, jpeg_quality=90) as sink:
        for step in range(4):
            sink.log_ego_image(step, rgb, intrinsics(96, 128), head, cam_R)
    rec = read_rrd(tmp_path / "run.rrd")
    _, trans = rec.values("world/avatar/head/eye", "Transform3D:translation")
    np.testing.assert_allclose(trans[0].ravel(), head, atol=1e-6)
    _, mats = rec.values("world/avatar/head/eye", "Transform3D:mat3x3")
    np.testing.assert_allclose(mats[0].ravel(), cam_R.ravel(order="F"), atol=1e-6)  # column-major
    _, res = rec.values("world/avatar/head/eye", "Pinhole:resolution", None)
    np.testing.assert_allclose(res[0].ravel(), [128, 96])
    t, blobs = rec.values("world/avatar/head/eye/image", "EncodedImage:blob")
    np.testing.assert_array_equal(t, [0, 2])
    bgr = cv2.imdecode(blobs[0].astype(np.uint8).ravel(), cv2.IMREAD_COLOR)
    assert np.abs(bgr[:, :, ::-1].astype(int) - rgb).mean() < 6.0


def test_avatar_skeleton_segments_end_at_bodies(tmp_path):
    body = stick_figure(np.array([2.0, 1.0]), 0.3, phase=0.5)
    with RerunSink(tmp_path / "run.rrd", blueprint=None) as sink:
        for step in range(3):
            sink.set_time(step=step, episode=0)
            sink.log_avatar(body + [0.3 * step, 0, 0], PARENT, np.array([2.0 + 0.3 * step, 1.0]), 0.3)
    rec = read_rrd(tmp_path / "run.rrd")
    _, strips = rec.values("world/avatar/skeleton", "LineStrips3D:strips")
    segs = np.asarray(strips[0], dtype=np.float64).reshape(-1, 2, 3)
    assert len(segs) == int(np.sum(PARENT >= 0))
    child = np.flatnonzero(PARENT >= 0)
    np.testing.assert_allclose(segs[:, 1], body[child], atol=1e-5)
    np.testing.assert_allclose(segs[:, 0], body[PARENT[child]], atol=1e-5)
    t, traj = rec.values("world/avatar/trajectory", "LineStrips3D:strips")
    np.testing.assert_array_equal(t, [0, 1, 2])
    assert traj[0].size == 0, "one root is no path yet (hides a previous episode's path)"
    assert np.asarray(traj[-1]).reshape(-1, 3).shape == (3, 3)


def test_scene_litter_removal_and_regeneration_clear_objects(tmp_path):
    line = np.stack([np.linspace(0, 10, 11), np.zeros(11)], axis=1)
    with RerunSink(tmp_path / "run.rrd", blueprint=None) as sink:
        sink.set_time(step=0, episode=0)
        sink.log_scene(line, 2.0, np.array([[1, 1], [2, -1], [3, 0.5]]), np.array([[4, 0]]))
        sink.set_time(step=5)
        sink.log_litter_removed(1)
        sink.set_time(step=10, episode=1)
        sink.log_scene(line, 2.0, np.array([[1, 1]]), np.zeros((0, 2)))
    rec = read_rrd(tmp_path / "run.rrd")
    t, _ = rec.values("world/scene/litter/1", "Clear:is_recursive")
    np.testing.assert_array_equal(t, [5, 10])
    t, _ = rec.values("world/scene/litter/2", "Clear:is_recursive")
    np.testing.assert_array_equal(t, [10])
    t, _ = rec.values("world/scene/obstacle/0", "Clear:is_recursive")
    np.testing.assert_array_equal(t, [10])
    assert rec.values("world/scene/litter/0", "Clear:is_recursive")[0].size == 0
    _, centers = rec.values("world/scene/litter/2", "Cylinders3D:centers")
    np.testing.assert_allclose(np.asarray(centers[0]).ravel(), [3, 0.5, 0.25])


def test_module_rewards_and_episode_entities(tmp_path):
    q = np.array([0.1, -0.2, 0.3, 0.0, 0.5])
    with RerunSink(tmp_path / "run.rrd", blueprint=None, image_every=2) as sink:
        for step in range(4):
            sink.set_time(step=step, episode=0)
            sink.log_module("litter", active=True, belief_mean=np.array([2.0, 0.1]),
                            belief_cov=np.diag([0.04, 0.01]), state_index=17, q_values=q + step,
                            r_hat=0.25)
            sink.log_module("obstacle", active=False)
            sink.log_action(3, 7.9)
            sink.log_rewards(1.0, {"litter": 1.0, "obstacle": 0.0})
        sink.log_episode(0, {"return_G": 4.0, "litter_collected": 4, "name": "skipped"})
    rec = read_rrd(tmp_path / "run.rrd")
    t, qs = rec.scalars("modules/litter/q_values")
    np.testing.assert_allclose(qs, q + np.arange(4)[:, None])
    assert rec.scalars("modules/obstacle/active")[1].tolist() == [0, 0, 0, 0]
    assert rec.scalars("modules/litter/state_index")[1].tolist() == [17] * 4
    _, names = rec.values("reward/individual/litter", "SeriesLines:names", None)
    assert "evaluation only" in str(names[0])
    assert "evaluation only" in rec.text("reward/individual")
    t, ret = rec.scalars("episode/return_G", "episode")
    assert t.tolist() == [0] and ret.tolist() == [4.0]
    assert "/episode/name" not in rec.entity_paths()
    _, ellipse = rec.values("modules/litter/belief/ellipse", "LineStrips2D:strips")
    pts = np.asarray(ellipse[0], dtype=np.float64).reshape(-1, 2) - [2.0, 0.1]
    maha = np.sqrt(pts[:, 0] ** 2 / 0.04 + pts[:, 1] ** 2 / 0.01)
    np.testing.assert_allclose(maha, 2.0, rtol=1e-4)


def test_covariance_ellipse_rotated_and_rejects_bad_cov():
    cov = np.array([[0.5, 0.3], [0.3, 0.4]])
    pts = covariance_ellipse(np.zeros(2), cov, n_sigma=1.0)
    maha = np.einsum("ni,ij,nj->n", pts, np.linalg.inv(cov), pts)
    np.testing.assert_allclose(maha, 1.0, rtol=1e-9)
    with pytest.raises(ValueError, match="positive semi-definite"):
        covariance_ellipse(np.zeros(2), np.array([[1.0, 0], [0, -1.0]]))


def test_bad_inputs_raise_value_error(tmp_path):
    with RerunSink(tmp_path / "run.rrd", blueprint=None) as sink:
        with pytest.raises(ValueError, match="rgb"):
            sink.log_ego_image(0, np.zeros((4, 4), np.uint8), intrinsics(4, 4), np.zeros(3), np.eye(3))
        with pytest.raises(ValueError, match="head_xyz"):
            sink.log_gaze(np.zeros(2), np.zeros(3), "litter")
        with pytest.raises(ValueError, match="litter_xy"):
            sink.log_scene(np.zeros((3, 2)) + [[0, 0], [1, 0], [2, 0]], 2.0, np.zeros((3, 3)),
                           np.zeros((0, 2)))


def test_positional_calls_in_the_documented_order(tmp_path):
    """The call order the world and learning loop use (see the sink's docstrings)."""
    line = np.stack([np.linspace(0, 5, 6), np.zeros(6)], axis=1)
    with RerunSink(tmp_path / "run.rrd", blueprint=None) as sink:
        sink.set_time(step=0, episode=0)
        sink.log_scene(line, 2.0, np.array([[1.0, 0.5]]), np.array([[2.0, -0.5]]), 0.3, 0.6,
                       {"litter": (1, 0, 0, 1)})
        sink.log_module("walkway", True, np.array([0.2, -0.1]), np.eye(2) * 0.01, 3,
                        np.arange(5.0), 0.1)
    rec = read_rrd(tmp_path / "run.rrd")
    _, radii = rec.values("world/scene/litter/0", "Cylinders3D:radii")
    np.testing.assert_allclose(radii[0].ravel(), [0.3])
    _, centers = rec.values("world/scene/obstacle/0", "Cylinders3D:centers")
    np.testing.assert_allclose(np.asarray(centers[0]).ravel(), [2.0, -0.5, 0.3])
    assert rec.scalars("modules/walkway/belief/offset_m")[1].tolist() == [0.2]
