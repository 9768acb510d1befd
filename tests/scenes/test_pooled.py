"""The pooled sidewalk (compiled once, props moved) renders what the per-episode scene renders."""
import numpy as np
import pytest

from avatar.camera import EgoCamera, apply_fast_render_settings
from avatar.walker import Avatar
from scenes import make_env
from scenes.pooled import HIDDEN_Z_M, PooledScene
from scenes.spec import load_spec

pytestmark = pytest.mark.render


def _geoms(physics):
    m = physics.model
    return {m.id2name(i, "geom"): i for i in range(m.ngeom) if m.id2name(i, "geom")}


@pytest.mark.parametrize("preset", ["default", "turns", "curved"])
def test_pooled_scene_matches_a_freshly_built_one(preset):
    env = make_env(preset, seed=0)
    scene = PooledScene(load_spec(preset), Avatar())
    apply_fast_render_settings(scene.physics.model)
    ego = EgoCamera(scene.physics, scene.avatar)
    for seed in range(3):
        env.random_state.seed(seed)
        env.reset()   # recompiles: a new model
        ref, layout = env.physics, env.task.arena.layout
        apply_fast_render_settings(ref.model)
        scene.set_layout(layout)
        ego.reload_model()
        pooled = scene.physics
        a, b = _geoms(ref), _geoms(pooled)
        for name, i in a.items():
            if name == "avatar_footprint" or name.startswith("walker/"):
                continue   # (the walker is posed below)
            assert np.array_equal(ref.data.geom_xpos[i], pooled.data.geom_xpos[b[name]]), name
            assert np.array_equal(ref.data.geom_xmat[i], pooled.data.geom_xmat[b[name]]), name
            assert np.array_equal(ref.model.geom_size[i], pooled.model.geom_size[b[name]]), name
        spare = [n for n in b if n not in a]
        assert spare and all(pooled.data.geom_xpos[b[n], 2] <= HIDDEN_Z_M + 0.3 for n in spare)
        avatar = env.task.avatar
        scene.avatar.set_state(pooled, xy=avatar._xy, heading_rad=avatar._heading_rad,
                               phase=0.3, amplitude=1.0, gaze_target=np.array([5.0, 1.0, 0.2]))
        avatar.set_state(ref, xy=avatar._xy, heading_rad=avatar._heading_rad, phase=0.3,
                         amplitude=1.0, gaze_target=np.array([5.0, 1.0, 0.2]))
        ref_ego = EgoCamera(ref, avatar)
        assert np.array_equal(ref_ego.render(), ego.render())
        ref_ego.close()
    ego.close()
