"""walter irl's world is the fast path's (tools.experiments.irl_world on scenes.kinematic):
sampled poses get scenes.layout's truth — on arcs the arc's, not the chord's —, and the
estimated module models behave as the walkway's geometry says."""
import math

import numpy as np
import pytest

from avatar.kinematics import body_heading
from modules.constants import MODULES, N_ACTIONS
from modules.discretize import object_state, walkway_state
from modules.errors import UserError
from scenes import fastlayout
from scenes import layout as lay
from tools.experiments import irl_world
from tools.experiments.irl_world import ModelConfig, estimate_models


def _posed_world(preset: str, k: int = 60, seed: int = 0):
    """A world on 2 layouts of ``preset`` with k sampled poses each (all litter present)."""
    spec = irl_world.scene_spec(preset)
    rng = np.random.default_rng(seed)
    layouts = [fastlayout.generate_layout(spec.layout, rng) for _ in range(2)]
    xy, heading = irl_world.sample_poses(layouts, ModelConfig(poses_per_layout=k), rng,
                                         spec.layout.length_m)
    world = irl_world.make_world(spec)
    world.start([la for la in layouts for _ in range(k)], [MODULES] * (2 * k))
    world.set_pose(xy.reshape(-1, 2), heading.reshape(-1))
    return world, layouts, xy.reshape(-1, 2), heading.reshape(-1)


@pytest.mark.parametrize("preset", ["default", "turns", "curved"])
def test_sampled_poses_get_the_layouts_own_truth(preset):
    world, layouts, xy, heading = _posed_world(preset)
    truth, states = world.truth(), irl_world.states_of(world.truth())
    reported = body_heading(heading)   # the heading MuJoCo reports
    on = world.on_walkway()
    for i in range(len(xy)):
        layout = layouts[i // 60]
        d, a, _ = lay.nearest_object(xy[i], reported[i], layout.litter_xy)
        assert tuple(truth[i, 0]) == (d, a)
        d, a, _ = lay.nearest_object(xy[i], reported[i], layout.obstacle_xy)
        assert tuple(truth[i, 1]) == (d, a)
        assert tuple(truth[i, 2]) == layout.walkway_pose(xy[i], reported[i])
        assert on[i] == layout.on_walkway(xy[i])
    np.testing.assert_array_equal(states[:, 0], object_state(truth[:, 0, 0], truth[:, 0, 1]))
    np.testing.assert_array_equal(states[:, 2], walkway_state(truth[:, 2, 0], truth[:, 2, 1]))
    assert on.any() and not on.all()


def test_a_pose_on_an_arc_gets_the_arcs_heading_not_the_chords():
    """Poses along the curved preset's U-turn, 1 m left of the centre line, facing along the
    arc's tangent there: walkway truth (offset 1 m, heading 0) — the chord through the
    arc's vertices would be off by up to half a chord's turn (3 deg)."""
    spec = irl_world.scene_spec("curved")
    layout = fastlayout.generate_layout(spec.layout, np.random.default_rng(0))
    along = np.linspace(21.5, 39.5, 37)          # inside the U-turn (21 .. 39.85 m)
    xy, tangent = lay.point_at(layout.centerline, along, 1.0, layout.curvature)
    world = irl_world.make_world(spec)
    world.start([layout] * len(along), [MODULES] * len(along))
    world.set_pose(xy, tangent)
    truth = world.truth()
    np.testing.assert_allclose(truth[:, 2, 0], 1.0, atol=1e-9)
    np.testing.assert_allclose(truth[:, 2, 1], 0.0, atol=1e-9)
    chord = np.array([lay.walkway_pose(layout.centerline, p, h)[1] for p, h in zip(xy, tangent)])
    assert np.degrees(np.abs(chord)).max() > 2.0   # what the chord alone would say


def test_sampled_poses_follow_the_arcs():
    """sample_poses places poses by the arcs: offset and relative heading are what was drawn."""
    spec = irl_world.scene_spec("curved")
    layout = fastlayout.generate_layout(spec.layout, np.random.default_rng(0))
    cfg = ModelConfig(poses_per_layout=200, offset_range_m=3.0)
    xy, heading = irl_world.sample_poses([layout], cfg, np.random.default_rng(5), spec.layout.length_m)
    rng = np.random.default_rng(5)   # the same draws, replayed
    along, offset = rng.uniform(0, spec.layout.length_m, 200), rng.uniform(-3.0, 3.0, 200)
    relative = rng.uniform(-math.pi, math.pi, 200)
    inside = (along > 7) & (along < 140)   # away from the walkway's two ends
    for i in np.flatnonzero(inside & (np.abs(offset) < 2.5)):   # inside the tightest radius
        o, h = layout.walkway_pose(xy[0, i], heading[0, i])
        assert o == pytest.approx(offset[i], abs=1e-9)
        assert h == pytest.approx(float(np.angle(np.exp(1j * relative[i]))), abs=1e-9)


def test_props_the_world_cannot_simulate_are_one_line_errors(tmp_path):
    box = tmp_path / "box.xml"
    box.write_text('<mujoco><worldbody><geom name="shape" type="box" size="0.1 0.1 0.1"/></worldbody></mujoco>')
    scene = tmp_path / "boxes.toml"
    scene.write_text(f'[templates]\nlitter = "{box}"\n')
    with pytest.raises(UserError, match="cannot be simulated without MuJoCo"):
        irl_world.scene_spec(str(scene))


@pytest.fixture(scope="module")
def small_models():
    return estimate_models(irl_world.scene_spec("default"),
                           ModelConfig(layouts=6, poses_per_layout=1500, seed=3))


def test_models_are_seeded_and_normalised(small_models):
    spec = irl_world.scene_spec("default")
    again = estimate_models(spec, ModelConfig(layouts=6, poses_per_layout=1500, seed=3))
    other = estimate_models(spec, ModelConfig(layouts=6, poses_per_layout=1500, seed=4))
    for m, model in small_models.items():
        np.testing.assert_array_equal(model.transitions, again[m].transitions)
        np.testing.assert_allclose(model.transitions.sum(-1), 1.0)
        assert model.transitions.shape == (441, N_ACTIONS, 441)
        assert not np.array_equal(model.counts, other[m].counts)


def test_models_follow_the_geometry(small_models):
    centre = 10  # the angle / heading bin straight ahead
    litter, obstacle, walk = (small_models[m] for m in ("litter", "obstacle", "walkway"))
    # an object 0.36-0.84 m straight ahead (distance bins 2, 3) is within the 0.45 m reach
    # of the path whatever the action: litter picked up, obstacle hit
    reach = [d * 21 + centre for d in (2, 3)]
    assert all(litter.counts[s, 0] > 0 for s in reach)
    assert all((litter.reward[s] >= 0.9).all() for s in reach)
    assert all((obstacle.reward[s] <= 0.1).all() for s in reach if obstacle.counts[s, 0])
    # 1.5-1.9 m ahead (bin 6): out of reach this step, whatever the action
    s6 = 6 * 21 + centre
    assert (obstacle.reward[s6] == 1.0).all() and (litter.reward[s6] == 0.0).all()
    # walkway: centred and aligned stays on it; 1.8-2 m to the side (offset bin 0) is off it
    assert (walk.reward[centre * 21 + centre] == 1.0).all()
    assert (walk.reward[0 * 21 + centre] == 0.0).all()
    # an object 1.9-2.4 m straight ahead (bin 7) gets nearer (a smaller bin) when walking on
    assert litter.counts[7 * 21 + centre, 2] >= 5
    assert litter.transitions[7 * 21 + centre, 2, : 7 * 21].sum() > 0.5


def test_curved_models_use_the_cups_reach():
    """The curved preset's litter is a cup of radius 0.12 m (its template's disc), so the
    footprint reaches 0.25 + 0.12 = 0.37 m, not the default props' 0.45 m. Straight ahead,
    a 0.39 m step ends max(0, d - 0.39) from an object d away: distance bin 2 (0.36-0.58 m)
    is always picked up, bin 3 (0.58-0.84 m) only below ~0.76 m (with 0.45 m: always)."""
    models = estimate_models(irl_world.scene_spec("curved"), ModelConfig(
        layouts=2, poses_per_layout=4000, offset_range_m=2.0, seed=1))
    litter = models["litter"]

    def ahead(distance_bin):   # (samples, mean unit reward) straight ahead, any action
        s = distance_bin * 21 + 10
        n = litter.counts[s].sum()
        return n, (litter.reward[s] * litter.counts[s]).sum() / max(n, 1)

    (n2, r2), (n3, r3) = ahead(2), ahead(3)
    assert n2 >= 5 and r2 == 1.0
    assert n3 >= 10 and 0.3 < r3 < 0.9
