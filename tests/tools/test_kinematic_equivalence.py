"""The MuJoCo-free training path equals the MuJoCo reference, bit for bit.

Reference: ``MujocoWorld`` (dm_control scene, ``mj_geomDistance`` intersections, truth
read from the physics) + the scalar perception classes + ``ModularAgent``. Fast path:
``KinematicWorld`` + ``PerceptionBatch`` + ``AgentBatch``. 20 full episodes over every
task set (2 or 3 of the 3 modules) in privileged and truth perception: the root
trajectory, rewards, module states, actions, fixations, behaviour rows and every learned
table must be identical (no tolerance: the fast path replays the reference's arithmetic).
"""
import numpy as np
import pytest

from modules.agent import ModularAgent
from modules.agent_batch import AgentBatch
from tools.experiments import runstate as ts
from tools.experiments.episode import EpisodeRunner
from tools.experiments.train import TrainConfig, episode_setup

CASES = {  # name: (config, episodes)
    "privileged": (TrainConfig(perception="privileged", seed=13, episodes=12,
                               rewards="litter=3,obstacle=0.6,walkway=1.2"), 12),
    "truth-turns-ahead": (TrainConfig(perception="truth", learner="variance", scene="turns",
                                      object_field_deg=90.0, seed=14, episodes=8), 8),
    # arcs and a U-turn: the exact arc truth and on-walkway test on both paths
    "truth-curved": (TrainConfig(perception="truth", scene="curved", seed=15, episodes=8), 8),
}


def _play(cfg, episodes, *, reference: bool):
    agent = ModularAgent(cfg.agent, ts.init_generator(cfg.seed))
    steps = []
    runner = EpisodeRunner(cfg.scene, cfg.task_config, world="mujoco" if reference else "auto",
                           perception="scalar" if reference else "auto",
                           on_step=lambda r: steps.append(
                               (r.avatar_xy.copy(), r.heading_rad, r.G, r.individual, r.states,
                                r.action, r.heading_change_deg, r.perception.fixated,
                                r.litter_removed, r.obstacles_hit, r.on_walkway)))
    policy = agent if reference else AgentBatch([agent])
    rows = []
    try:
        for e in range(episodes):
            rows.append(runner.run_episodes([episode_setup(cfg, agent, e)], policy)[0])
            if not reference:
                policy.write_back()
    finally:
        runner.close()
    return agent.state_dict(), rows, steps


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_kinematic_path_equals_mujoco_reference(case):
    cfg, episodes = CASES[case]
    ref_tables, ref_rows, ref_steps = _play(cfg, episodes, reference=True)
    tables, rows, steps = _play(cfg, episodes, reference=False)
    assert len(steps) == len(ref_steps) == episodes * cfg.episode_steps
    for t, (a, b) in enumerate(zip(ref_steps, steps)):
        assert np.array_equal(a[0], b[0]), f"step {t}: root xy"
        assert a[1:] == b[1:], f"step {t}"
    assert rows == ref_rows
    assert ref_tables.keys() == tables.keys()
    for key in ref_tables:
        assert np.array_equal(ref_tables[key], tables[key]), key
    # the episodes cover every task set and the rewards that make them differ
    assert {tuple(r["active"]) for r in rows} == {("litter", "obstacle"), ("litter", "walkway"),
                                                ("obstacle", "walkway"),
                                                ("litter", "obstacle", "walkway")}
    assert sum(r["litter_collected"] for r in rows) > 0
    assert sum(r["obstacle_hit_steps"] for r in rows) > 0
