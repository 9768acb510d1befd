"""AgentBatch (B agents in lock-step) is bit-identical to ModularAgent, run by run."""
import numpy as np
import pytest

from modules.agent import AgentConfig, ModularAgent
from modules.agent_batch import AgentBatch
from modules.constants import MODULES

ACTIVE = [("litter", "obstacle"), MODULES, ("obstacle", "walkway"), ("litter", "walkway")]


def _agents(learner, seeds):
    cfg = AgentConfig(learner=learner, tau_decay_episodes=3.0)
    return [ModularAgent(cfg, np.random.default_rng(s)) for s in seeds]


def _inputs(rng):
    states = rng.integers(0, 441, (len(ACTIVE), 3))
    states[:, :] = np.where(rng.random((len(ACTIVE), 3)) < 0.3, rng.integers(0, 5, (len(ACTIVE), 3)),
                            states)   # revisit a few states so credit state accumulates
    rewards = rng.choice([0.0, 1.0, 4.0, 0.8], (len(ACTIVE), 3))
    return states, rewards


@pytest.mark.parametrize("learner", ["beta=0.1", "variance", "oracle", "naive"])
@pytest.mark.parametrize("random_headings", [False, True])
def test_batch_equals_single_agents(learner, random_headings):
    single, batched = _agents(learner, range(4)), _agents(learner, range(4))
    batch = AgentBatch(batched, random_headings=random_headings)
    rng = np.random.default_rng(5)
    for episode in range(3):
        for b, agent in enumerate(single + batched):
            agent.begin_episode(episode + (b % 4 == 1), ACTIVE[(b + episode) % 4])
        batch.begin_episode()
        rngs_s = [np.random.default_rng([episode, b]) for b in range(4)]
        rngs_b = [np.random.default_rng([episode, b]) for b in range(4)]
        states, rewards = _inputs(rng)
        for t in range(60):
            masked = np.where(batch.active, states, -1)
            actions = batch.act(masked, rngs_b)
            for b, agent in enumerate(single):
                st = {m: int(states[b, i]) for i, m in enumerate(MODULES) if m in agent.active}
                a = (int(rngs_s[b].integers(5)) if random_headings else agent.act(st, rngs_s[b]))
                assert a == actions[b]
            next_states, rewards = _inputs(rng)
            next_masked = np.where(batch.active, next_states, -1)
            next_actions = batch.act(next_masked, rngs_b)
            G = np.where(batch.active, rewards, 0.0).sum(axis=1)
            batch.learn(masked, actions, G, rewards, next_masked, next_actions)
            for b, agent in enumerate(single):
                st = {m: int(states[b, i]) for i, m in enumerate(MODULES) if m in agent.active}
                nx = {m: int(next_states[b, i]) for i, m in enumerate(MODULES) if m in agent.active}
                a2 = (int(rngs_s[b].integers(5)) if random_headings else agent.act(nx, rngs_s[b]))
                assert a2 == next_actions[b]
                agent.learn(st, int(actions[b]), float(G[b]), dict(zip(MODULES, rewards[b])), nx, a2)
            states = next_states
        batch.write_back()
        for a, b in zip(single, batched):
            sa, sb = a.state_dict(), b.state_dict()
            assert sa.keys() == sb.keys()
            for k in sa:
                assert np.array_equal(sa[k], sb[k]), k


def test_read_agents_restores_a_saved_state():
    agents = _agents("variance", [1, 2])
    batch = AgentBatch(agents)
    saved = agents[1].state_dict()
    batch.q[1] += 1.0
    batch.rule.sigma_sq[1] *= 0.5
    batch.read_agents()
    batch.write_back()
    for k, v in agents[1].state_dict().items():
        assert np.array_equal(v, saved[k]), k


def test_the_gaze_prices_learned_pairs_only_and_acting_is_unchanged():
    from modules.perception.gaze import learned_tables
    agents = _agents("beta=0.1", range(3))
    rng = np.random.default_rng(9)
    for a in agents:
        a.visits[...] = rng.integers(0, 40, a.visits.shape)
    plain = AgentBatch(agents)
    priced = AgentBatch(agents, gaze_min_visits=20)
    assert plain.q_batch() is plain.q
    np.testing.assert_array_equal(priced.q_batch(), learned_tables(priced.q, priced.visits, 20))
    assert not np.array_equal(priced.q_batch(), priced.q)
    for batch in (plain, priced):
        for a in agents:
            a.begin_episode(0, ACTIVE[0])
        batch.begin_episode()
    tables = priced.gaze_tables(1)
    assert set(tables) == set(ACTIVE[0])
    for m, t in tables.items():
        np.testing.assert_array_equal(t, priced.q_batch()[1, MODULES.index(m)])
    states = rng.integers(0, 441, (3, 3))
    states[:, 2] = -1   # walkway inactive
    acts = [b.act(states, [np.random.default_rng(k) for k in range(3)]) for b in (plain, priced)]
    np.testing.assert_array_equal(*acts)   # the walker acts on the raw Q either way
    with pytest.raises(ValueError, match="gaze_min_visits"):
        AgentBatch(agents, gaze_min_visits=-1)
