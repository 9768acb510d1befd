"""Rendered perception on the pooled scene equals the per-episode MuJoCo scene, frame for frame."""
import numpy as np
import pytest

from modules.agent import ModularAgent
from tools.experiments import runstate as ts
from tools.experiments.episode import EpisodeRunner
from tools.experiments.train import TrainConfig, episode_setup

pytestmark = [pytest.mark.render, pytest.mark.slow]


def _play(cfg, world, episodes):
    agent = ModularAgent(cfg.agent, ts.init_generator(cfg.seed))
    steps = []
    runner = EpisodeRunner(cfg.scene, cfg.task_config, world=world,
                           perception="scalar" if world == "mujoco" else "auto",
                           on_step=lambda r: steps.append(
        (r.perception.image.copy(), r.avatar_xy.copy(), r.states, r.action, r.G,
         r.perception.fixated, r.litter_removed, r.perception.searched, r.perception.outcome,
        r.perception.target_ground_xyz.tolist())))
    try:
        rows = [runner.run_episode(episode_setup(cfg, agent, e), agent) for e in range(episodes)]
    finally:
        runner.close()
    return agent.state_dict(), rows, steps


@pytest.mark.parametrize("scene, episodes", [("default", 2), ("turns", 1)])
def test_rendered_world_equals_mujoco_world(scene, episodes):
    cfg = TrainConfig(perception="rendered", episode_steps=30, seed=5, scene=scene)
    ref, fast = _play(cfg, "mujoco", episodes), _play(cfg, "auto", episodes)
    assert len(ref[2]) == len(fast[2]) == episodes * 30
    for t, (a, b) in enumerate(zip(ref[2], fast[2])):
        assert np.array_equal(a[0], b[0]), f"frame {t}"
        assert np.array_equal(a[1], b[1]) and a[2:] == b[2:], f"step {t}"
    assert ref[1] == fast[1]
    for key in ref[0]:
        assert np.array_equal(ref[0][key], fast[0][key]), key


@pytest.mark.parametrize("perception", ["auto", "scalar"])
def test_rendered_perception_measures_with_the_scenes_colour_classes(perception):
    """Both perception paths get the runner's routines (the 'winding' scene's orange cans),
    not the default classes."""
    cfg = TrainConfig(perception="rendered", episode_steps=2, seed=1, scene="winding")
    agent = ModularAgent(cfg.agent, ts.init_generator(cfg.seed))
    runner = EpisodeRunner(cfg.scene, cfg.task_config, perception=perception)
    try:
        _, _, model = runner.begin([episode_setup(cfg, agent, 0)])
        models = model.models if perception == "scalar" else [model]
        assert all(m.vision is runner.vision for m in models)
        assert (runner.vision.config.litter.hue_min, runner.vision.config.litter.hue_max) == (3, 27)
    finally:
        runner.close()
