"""Foveal perception: the window, identity uncertainty and Eq. 11 on the resulting beliefs."""
import numpy as np
import pytest

from modules.discretize import object_state
from modules.perception.core import Perception, PerceptionConfig
from modules.perception.fovea import angle_from_line_of_sight, field_coverage, foveal_nearest
from modules.perception.gaze import UncertaintyGaze
from modules.perception.tracking import ObjectTracker, TrackerConfig, polar_to_xy
from modules.perception.measurement import Measurement

Q0 = {m: np.zeros((441, 5)) for m in ("litter", "obstacle", "walkway")}


def _xy(d, a):
    return np.array([d * np.cos(a), d * np.sin(a)])


def test_angle_from_line_of_sight_by_hand():
    # eye at 1.5 m looking at a ground point 1.5 m ahead: 45 deg down; a point straight
    # below the eye is 45 deg off the line of sight; one 1.5 m left of the target:
    # cos = (1.5, 1.5, -1.5).(1, 0, -1) / (1.5 sqrt 3 sqrt 2) = sqrt(2/3) -> 35.26 deg
    off = angle_from_line_of_sight([0, 0, 1.5], [1.5, 0, 0], [[1.5, 0, 0], [0, 0, 0], [1.5, 1.5, 0]])
    np.testing.assert_allclose(np.rad2deg(off), [0.0, 45.0, np.rad2deg(np.arccos(np.sqrt(2 / 3)))],
                               atol=1e-9)
    assert field_coverage(np.deg2rad(10), np.deg2rad(50)) == pytest.approx(0.2)


def test_foveal_nearest_only_inside_window_and_field():
    polar = np.array([[2.0, 0.6], [6.0, 0.02], [4.0, -0.9]])  # near but 34 deg left; ahead; outside
    target = [6.0, 0.0, 0.25]
    kw = dict(eye_height_m=1.55, fovea_rad=np.deg2rad(10), field_rad=np.deg2rad(50))
    assert foveal_nearest(polar, target, **kw) == 1          # not the nearest overall (0)
    assert foveal_nearest(polar, [2 * np.cos(0.6), 2 * np.sin(0.6), 0.25], **kw) == 0
    assert foveal_nearest(polar, [4 * np.cos(-0.9), 4 * np.sin(-0.9), 0.25], **kw) == -1  # field
    assert foveal_nearest(np.zeros((0, 2)), target, **kw) == -1


@pytest.mark.parametrize("seed", range(5))
def test_an_object_outside_the_foveal_window_is_never_measured(seed):
    """Done-when: whatever the gaze does, every measured object lay inside the window
    around the line of sight, and a tracked target with nothing in the window is lost."""
    rng = np.random.default_rng(seed)
    cfg = PerceptionConfig(gaze="random", noise=0.0)
    p = Perception(cfg, rng=np.random.default_rng(seed))
    p.reset(("litter", "obstacle"))
    fovea = np.deg2rad(cfg.fovea_deg)
    n_seen = 0
    for _ in range(60):
        truth = {k: np.column_stack([rng.uniform(0.5, 15, 8), rng.uniform(-np.pi, np.pi, 8)])
                 for k in ("litter_objects", "obstacle_objects")}
        ps = p.step(Q0, truth=truth)
        key = f"{ps.fixated}_objects"
        if ps.measurement.seen:
            n_seen += 1
            i = int(np.argmin(np.abs(truth[key][:, 0] - ps.measurement.value[0])))
            point = [*_xy(*truth[key][i]), 0.25]
            off = angle_from_line_of_sight([0, 0, cfg.eye_height_m], ps.target_ground_xyz, [point])
            assert off[0] <= fovea + 1e-9
        else:  # nothing of that class inside the window
            assert foveal_nearest(truth[key], ps.target_ground_xyz, eye_height_m=cfg.eye_height_m,
                                  fovea_rad=fovea, field_rad=np.deg2rad(50)) == -1
        p.predict_motion(0.0, 0.0)
    assert n_seen > 10
    # a tracked target whose only object lies 40 deg off the line of sight: not measured
    p = Perception(PerceptionConfig(gaze="round-robin"), rng=np.random.default_rng(0))
    p.reset(("obstacle",))
    p.trackers["obstacle"].reset(_xy(5.0, 0.0), np.eye(2) * 0.01)
    ps = p.step(Q0, truth={"obstacle_objects": np.array([[5.0, np.deg2rad(40)]])})
    assert not ps.searched and not ps.measurement.seen and ps.outcome == "missed"
    assert p.trackers["obstacle"].lost


@pytest.mark.render
def test_rendered_routine_measures_only_inside_the_window():
    from vision_scenes import Pose, SceneRenderer, scene_xml

    from modules.vision import LITTER, ObjectRoutine

    pose = Pose()  # camera looks straight ahead, pitched 20 deg down
    near, far = (2.5, 1.6), (6.0, 0.0)  # near: 33 deg left of the optical axis
    scene = SceneRenderer(scene_xml([near, far], []), height=96, width=128)
    try:
        rgb = scene.render(pose)
        intr = scene.intrinsics
    finally:
        scene.close()
    pos, rot = pose.camera_in_ground()
    routine = ObjectRoutine(LITTER)
    whole = routine.measure(rgb, intr, pos, rot)
    fovea = routine.measure(rgb, intr, pos, rot, fovea_rad=np.deg2rad(12))
    d_near, d_far = np.hypot(*near), np.hypot(*far)
    assert abs(whole.value[0] - d_near) < 0.3     # the whole frame: the nearest
    assert abs(fovea.value[0] - d_far) < 0.5      # the window: only the one near the axis
    assert routine.foveal_angle(fovea, pos, rot) < np.deg2rad(12)
    narrow = routine.measure(rgb, intr, pos, rot, fovea_rad=np.deg2rad(2))
    assert not narrow.seen  # the far object's centre is ~3 deg below the axis


def test_identity_hazard_grows_unattended_and_a_fixation_clears_its_share():
    """Done-when: the chance that another object became the nearest grows while walking."""
    tr = ObjectTracker()
    tr.reset(_xy(8.0, 0.1), np.eye(2) * 0.01)
    assert tr.p_other == 0.0
    p = [tr.p_other]
    for _ in range(5):
        tr.predict(0.0, 0.39)
        p.append(tr.p_other)
    assert np.all(np.diff(p) > 0)
    # hand-computed: 5 steps x 0.39 m x 2 d sin(50 deg), d = the distance after step k
    x0, y0 = _xy(8.0, 0.1)
    d = np.hypot(x0 - 0.39 * np.arange(1, 6), y0)
    area = np.sum(0.39 * 2 * d * np.sin(np.deg2rad(50)))
    assert tr.unknown_area_m2 == pytest.approx(area, rel=1e-6)
    assert p[-1] == pytest.approx(1 - np.exp(-TrackerConfig().object_density_per_m2 * area))
    before = tr.unknown_area_m2
    m = Measurement(value=np.array(tr.polar()), covariance=np.diag([0.01, 1e-4]), seen=True)
    assert tr.observe(m, coverage=0.25, searched=False) == "fused"
    assert tr.unknown_area_m2 == pytest.approx(0.75 * before)
    assert tr.observe(m, coverage=0.25, searched=True) == "fused"
    assert tr.unknown_area_m2 == 0.0  # a search inspected the whole field


def test_identity_switch_reacquires_the_nearer_object():
    """Done-when: a nearer object found by the fixation replaces the track, not fused."""
    tr = ObjectTracker()
    tr.reset(_xy(6.0, 0.0), np.eye(2) * 0.01)
    for _ in range(4):
        tr.predict(0.0, 0.39)
    closer = np.array([2.5, 0.15])
    m = Measurement(value=closer, covariance=np.diag([0.01, 1e-4]), seen=True)
    assert tr.observe(m, coverage=0.2, searched=True) == "acquired"
    assert tr.reacquisitions == 1
    np.testing.assert_allclose(tr.mean, polar_to_xy(closer, m.covariance)[0], atol=1e-9)


def test_eq11_sees_identity_uncertainty():
    """Same Gaussian belief, larger p_other: a larger Eq. 11 loss (samples from the closer
    region fall in states whose best action differs)."""
    rng = np.random.default_rng(3)
    q = np.zeros((441, 5))
    far = object_state(np.array([7.0]), np.array([0.0]))[0]
    q[:, 0] = 1.0            # near objects: turn right
    q[far] = [0, 0, 1, 0, 0]  # the tracked object's state: go straight
    losses = []
    for area in (0.0, 3.0, 10.0):  # p_other 0, 0.16, 0.45
        tr = ObjectTracker()
        tr.reset(_xy(7.0, 0.0), np.eye(2) * 1e-6)
        tr.unknown_area_m2 = area
        gaze = UncertaintyGaze(n_samples=400)
        gaze.choose(["obstacle"], {"obstacle": tr}, {"obstacle": q},
                    {"obstacle": lambda s: object_state(s[:, 0], s[:, 1])}, rng)
        losses.append(gaze.last_losses["obstacle"])
    assert losses[0] == pytest.approx(0.0, abs=1e-9)
    assert losses[0] < losses[1] < losses[2]


def test_eq11_prefers_the_module_whose_uncertainty_costs_the_most_reward():
    """Done-when: equally uncertain beliefs; one module's best action changes across its
    belief, the other's Q differs between states only by a constant (uncertainty costs
    nothing): Eq. 11 fixates the first."""
    rng = np.random.default_rng(4)
    costly, flat = np.zeros((441, 5)), np.zeros((441, 5))
    d = np.repeat(np.arange(21), 21)  # distance bin of each state
    costly[d < 8, 0] = 2.0   # near: turn right
    costly[d >= 8, 4] = 2.0  # far: turn left
    flat[:] = d[:, None].astype(float)  # depends on the state, never on the action
    trackers = {}
    for name in ("litter", "obstacle"):
        trackers[name] = ObjectTracker()
        trackers[name].reset(_xy(2.5, 0.0), np.eye(2) * 1.0)  # straddles 2.4 m (bin 8)
    fns = {n: (lambda s: object_state(s[:, 0], s[:, 1])) for n in trackers}
    for q in ({"litter": costly, "obstacle": flat}, {"litter": flat, "obstacle": costly}):
        gaze = UncertaintyGaze(n_samples=256)
        pick = gaze.choose(list(trackers), trackers, q, fns, rng)
        expensive = "litter" if q["litter"] is costly else "obstacle"
        assert pick == expensive
        assert gaze.last_losses[expensive] > 0.3 and gaze.last_losses[
            "obstacle" if expensive == "litter" else "litter"] == pytest.approx(0.0, abs=1e-9)


def test_egocentric_objects_of_the_present_ones_by_hand():
    from scenes.layout import egocentric_objects

    objs = np.array([[3.0, 1.0], [1.0, 4.0], [0.0, 0.0]])
    # avatar at (1, 1) heading +90 deg: (3, 1) lies 2 m to its right, (1, 4) 3 m ahead
    polar = egocentric_objects(np.array([1.0, 1.0]), np.pi / 2, objs, np.array([True, True, False]))
    np.testing.assert_allclose(polar, [[2.0, -np.pi / 2], [3.0, 0.0]], atol=1e-12)
    assert egocentric_objects(np.zeros(2), 0.0, objs).shape == (3, 2)
