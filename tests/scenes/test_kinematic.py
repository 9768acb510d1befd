"""The MuJoCo-free walkway world (scenes.kinematic): props as discs, rewards, ground truth."""
import dataclasses
import math

import numpy as np
import pytest

from avatar.walker import AvatarConfig
from modules.constants import MODULES
from scenes import layout as layout_lib
from scenes.kinematic import (KinematicWalkway, UnsupportedProp, nearest_objects, prop_discs,
                              support_reason, _project)
from scenes.spec import load_spec
from scenes.task import TaskConfig

SPEC = load_spec("small")


def _template(tmp_path, body: str):
    path = tmp_path / "prop.xml"
    path.write_text(f"<mujoco><worldbody>{body}</worldbody></mujoco>")
    return path


def test_prop_discs_of_the_shipped_template():
    discs = prop_discs(SPEC.templates["litter"])
    np.testing.assert_array_equal(discs.offsets, [[0.0, 0.0]])
    np.testing.assert_array_equal(discs.radii, [0.2])


def test_prop_discs_nested_bodies_spheres_and_unreachable_geoms(tmp_path):
    path = _template(tmp_path, '<body pos="0.1 0 0"><geom type="cylinder" size="0.1 0.2" '
                     'pos="0 0.2 0.2"/><geom type="sphere" size="0.05" pos="0 0 1"/>'
                     '<geom type="cylinder" size="0.3 0.1" pos="0 0 2.5"/></body>')
    discs = prop_discs(path)
    np.testing.assert_allclose(discs.offsets, [[0.1, 0.2], [0.1, 0.0]])
    np.testing.assert_allclose(discs.radii, [0.1, 0.05])   # the one at 2.4-2.6 m cannot touch


@pytest.mark.parametrize("body, why", [
    ('<geom type="box" size="0.1 0.1 0.1"/>', "box"),
    ('<geom type="cylinder" size="0.1 0.2" euler="90 0 0"/>', "euler"),
    ('<geom type="capsule" fromto="0 0 0 1 0 0" size="0.1"/>', "fromto"),
    ('<geom class="x" type="cylinder" size="0.1 0.2"/>', "class"),
])
def test_prop_discs_refuses_what_is_not_a_vertical_disc(tmp_path, body, why):
    with pytest.raises(UnsupportedProp, match=why):
        prop_discs(_template(tmp_path, body))
    spec = dataclasses.replace(SPEC, templates={**SPEC.templates, "obstacle": tmp_path / "prop.xml"})
    assert why in support_reason(spec)


def test_batched_truth_is_bit_identical_to_scenes_layout():
    rng = np.random.default_rng(0)
    layouts = [layout_lib.generate_layout(load_spec("turns").layout, np.random.default_rng(s))
               for s in range(3)]
    for _ in range(40):
        xy = np.array([lay.start_xy + rng.uniform([-2, -4], [120, 4]) for lay in layouts])
        heading = rng.uniform(-math.pi, math.pi, 3)
        present = [rng.random(len(lay.litter_xy)) < 0.7 for lay in layouts]
        pts = np.zeros((3, 40, 2)); mask = np.zeros((3, 40), bool)
        for b, lay in enumerate(layouts):
            pts[b, :len(lay.litter_xy)] = lay.litter_xy
            mask[b, :len(lay.litter_xy)] = present[b]
        for field in (math.pi, math.pi / 2):
            got = nearest_objects(xy, heading, pts[:, None], mask[:, None], field)[:, 0]
            for b, lay in enumerate(layouts):
                want = layout_lib.nearest_object(xy[b], heading[b], lay.litter_xy, present[b], field)
                assert (got[b, 0], got[b, 1]) == want[:2]
        dist, offset, j, t_raw = _project(np.stack([lay.centerline for lay in layouts]), xy)
        for b, lay in enumerate(layouts):
            d1, o1, j1, t1 = layout_lib._project(lay.centerline, xy[b][None])
            assert (dist[b], offset[b], j[b], t_raw[b]) == (d1[0], o1[0], j1[0], t1[0])


def test_batched_objects_are_bit_identical_to_egocentric_objects():
    """KinematicWalkway.objects (every present object, the foveal source) equals
    scenes.layout.egocentric_objects per run, as MujocoWorld.objects computes it."""
    world = KinematicWalkway(load_spec("turns"), TaskConfig(), AvatarConfig())
    rng = np.random.default_rng(1)
    world.reset([rng.integers(0, 2**32, 4).astype(np.uint32) for _ in range(3)], [MODULES] * 3)
    for t in range(60):
        xy, heading = world.pose()
        for b, lay in enumerate(world.layouts):
            litter, obstacle = world.objects()[b]
            present = world.litter_present[b, :len(lay.litter_xy)]
            want_l = layout_lib.egocentric_objects(xy[b], float(heading[b]), lay.litter_xy, present)
            want_o = layout_lib.egocentric_objects(xy[b], float(heading[b]), lay.obstacle_xy)
            assert np.array_equal(litter, want_l) and np.array_equal(obstacle, want_o)
        world.step(rng.integers(0, 5, 3) if t % 4 else np.full(3, 2))


def _world(task=TaskConfig(), spec=SPEC):
    return KinematicWalkway(spec, task, AvatarConfig())


def test_reset_draws_the_layout_the_arena_would():
    seed = np.array([1, 2, 3, 4], np.uint32)
    world = _world()
    layout = world.reset([seed], [MODULES])[0]
    state = np.random.RandomState(seed)
    want = layout_lib.generate_layout(SPEC.layout, np.random.default_rng(state.randint(0, 2**32, 4)))
    np.testing.assert_array_equal(layout.litter_xy, want.litter_xy)
    np.testing.assert_array_equal(world.pose()[0][0], want.start_xy)


def test_touching_litter_pays_once_and_removes_it_obstacles_pay_per_step():
    rewards = TaskConfig(litter_reward=3.0, obstacle_reward=0.5, walkway_reward=0.25)
    world = _world(rewards)
    world.reset([np.zeros(4, np.uint32)] * 2, [("litter", "obstacle"), MODULES])
    xy = world.xy.copy()
    heading = world.heading.copy()
    ahead = xy + 0.39 * np.stack([np.cos(heading), np.sin(heading)], 1)   # this step's end
    world.litter_xy[:, 0] = ahead[0]
    world.obstacle_xy[:, 0] = ahead[0] + [0.0, 0.43]   # 0.43 m beside it: < 0.25 + 0.2
    world._set_discs()
    world._rngs = [np.random.default_rng(0)] * 2   # (the noise moves the path by ~mm)
    out = world.step([2, 2])
    assert out.litter_hit[:, 0].all() and not world.litter_present[:, 0].any()
    assert out.obstacle_hit[:, 0].all()
    np.testing.assert_array_equal(out.rewards[:, :2], [[3.0, 0.0], [3.0, 0.0]])
    assert out.on_walkway.all() and (out.rewards[:, 2] == 0.25).all()
    np.testing.assert_array_equal(out.G, [3.0, 3.25])   # Eq. 12: only the active modules
    again = world.step([2, 2])
    assert not again.litter_hit.any() and (again.rewards[:, 0] == 0).all()
    assert out.hits(0) == {"litter": [0], "obstacle": [0]}


def test_walkway_truth_at_bends_is_scenes_layouts():
    """Around every bend vertex (both sides, where the nearest point is the vertex on the
    outer side) the walkway truth is ``scenes.layout.walkway_pose``'s, bit for bit."""
    world = _world(spec=load_spec("turns"))
    setup = [np.array([7, 8, 9, s], np.uint32) for s in range(3)]
    layouts = world.reset(setup, [MODULES] * 3)
    rng = np.random.default_rng(4)
    at_vertex = 0
    for vertex in range(1, len(layouts[0].centerline) - 1):
        for _ in range(30):
            xy = np.array([lay.centerline[vertex] + rng.uniform(-1.5, 1.5, 2) for lay in layouts])
            heading = rng.uniform(-math.pi, math.pi, 3)
            world.xy, world._body_heading, world._truth = xy, heading, None
            world._projection = _project(world._centerline, xy, world._segments)
            _, _, j, t = world._projection
            at_vertex += int((((t >= 1) & (j == vertex - 1)) | ((t <= 0) & (j == vertex))).sum())
            truth = world.truth()
            for b, lay in enumerate(layouts):
                assert tuple(truth[b, 2]) == layout_lib.walkway_pose(lay.centerline, xy[b], heading[b])
    assert at_vertex > 10   # the bend case is exercised


def test_set_pose_and_given_noise_replay_a_run_and_shared_layouts_agree():
    """``start`` on given layouts, ``set_pose`` and ``step(..., noise_deg)`` (the irl
    sampler's calls) replay a run bit for bit, also when runs share one layout (curved:
    the arcs' truth is computed once per layout for all its runs)."""
    spec = load_spec("curved")
    layouts = [layout_lib.generate_layout(spec.layout, np.random.default_rng(s)) for s in (1, 2)]
    run, replay = _world(spec=spec), _world(spec=spec)
    run.start(layouts, [MODULES] * 2)
    replay.start([layouts[0], layouts[1], layouts[0]], [MODULES] * 3)
    rng = np.random.default_rng(3)
    picked = 0
    for _ in range(150):
        truth, xy, heading, present = run.truth(), run.xy.copy(), run.heading.copy(), run.litter_present.copy()
        replay.set_pose(xy[[0, 1, 0]], heading[[0, 1, 0]], present[[0, 1, 0]])
        np.testing.assert_array_equal(replay.truth(), truth[[0, 1, 0]])
        for b in range(2):   # the walkway truth is scenes.layout's own
            want = layouts[b].walkway_pose(xy[b], run.pose()[1][b])
            assert tuple(truth[b, 2]) == want
        # seek the nearest litter (so pick-ups are replayed too), with noise
        actions = np.argmin(np.abs(np.radians(run.task_config.actions_deg)[None]
                                   - truth[:, 0, 1, None]), axis=1)
        noise = rng.normal(0.0, 3.0, 2)
        out = run.step(actions, noise)
        again = replay.step(actions[[0, 1, 0]], noise[[0, 1, 0]])
        np.testing.assert_array_equal(again.rewards, out.rewards[[0, 1, 0]])
        np.testing.assert_array_equal(again.path, out.path[[0, 1, 0]])
        picked += int(out.litter_hit.sum())
    assert picked >= 1   # a pick-up was replayed
    with pytest.raises(ValueError, match="noise_deg"):
        run.step([0, 0])
