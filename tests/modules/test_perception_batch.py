"""PerceptionBatch (B runs at once) is bit-identical to the scalar perception of each run."""
import math

import numpy as np
import pytest

from avatar.walker import AvatarConfig
from modules.constants import ACTIONS_DEG, MODULES, OBJECT_TRUTH_KEYS
from modules.perception import PerceptionConfig, make_perception
from modules.discretize import (angle_edges, distance_edges, heading_edges, object_state,
                                offset_edges, walkway_state)
from modules.perception.batch import PerceptionBatch, _states
from scenes.kinematic import KinematicWalkway
from scenes.spec import load_spec
from scenes.task import TaskConfig

ACTIVE = [("litter", "obstacle"), ("litter", "walkway"), ("obstacle", "walkway"), MODULES,
          MODULES, ("litter", "walkway")]


def _truths(steps: int, seed: int = 0):
    """(steps, B, 3, 2) ground truth along random walks, the (steps, B) actions, and per
    step the B (litter, obstacle) polar arrays of every present object (foveal source)."""
    world = KinematicWalkway(load_spec("default"), TaskConfig(), AvatarConfig())
    rng = np.random.default_rng(seed)
    world.reset([rng.integers(0, 2**32, 4).astype(np.uint32) for _ in ACTIVE], ACTIVE)
    truths, actions, objects = [], [], []
    for t in range(steps):
        truths.append(world.truth())
        objects.append(world.objects())
        acts = rng.integers(0, 5, len(ACTIVE)) if t % 3 else np.full(len(ACTIVE), 2)
        actions.append(acts)
        world.step(acts)
    return np.array(truths), np.array(actions), objects


def _truth_dict(truths, objects, t, b):
    """Run b's scalar truth at step t: the module states and the per-class object arrays."""
    out = {m: truths[t, b, i] for i, m in enumerate(MODULES)}
    out.update({OBJECT_TRUTH_KEYS[m]: objects[t][b][i] for i, m in enumerate(MODULES[:2])})
    return out


def _play(cfg, runs, truths, actions, q, seeds, objects):
    """Scalar perception of the chosen runs: per step (fixated, states, beliefs, losses)."""
    out = []
    for b in runs:
        p = make_perception(cfg, np.random.default_rng(seeds[b]))
        p.reset(ACTIVE[b], {m: truths[0, b, i] for i, m in enumerate(MODULES) if m in ACTIVE[b]})
        steps = []
        for t in range(len(truths)):
            ps = p.step({m: q[b, i] for i, m in enumerate(MODULES) if m in ACTIVE[b]},
                        truth=_truth_dict(truths, objects, t, b))
            steps.append((ps.fixated, p.states(), p.beliefs(), ps.losses,
                          None if ps.measurement is None else ps.measurement.value,
                          ps.searched, ps.outcome,
                          getattr(p, "identity", lambda: {})()))
            p.predict_motion(math.radians(ACTIONS_DEG[actions[t, b]]), 0.39)
        out.append(steps)
    return out


def _play_batch(cfg, runs, truths, actions, q, seeds, objects):
    batch = PerceptionBatch(cfg, [np.random.default_rng(seeds[b]) for b in runs])
    batch.reset(np.array([[m in ACTIVE[b] for m in MODULES] for b in runs]), truths[0, runs])
    out = [[] for _ in runs]
    for t in range(len(truths)):
        step = batch.step(q[runs], truth=truths[t, runs], objects=[objects[t][b] for b in runs])
        states = batch.states()
        for k, b in enumerate(runs):
            rec = step.record(k)
            out[k].append((rec.fixated, {m: int(states[k, i]) for i, m in enumerate(MODULES)
                                         if m in ACTIVE[b]}, batch.beliefs(k), rec.losses,
                           None if rec.measurement is None else rec.measurement.value,
                           rec.searched, rec.outcome,
                           batch.identity(k) if cfg.mode != "truth" else {}))
        batch.predict_motion(np.radians(np.asarray(ACTIONS_DEG)[actions[t, runs]]), 0.39)
    return out


def _assert_same(a, b):
    for sa, sb in zip(a, b):
        assert sa[0] == sb[0] and sa[1] == sb[1] and sa[3] == sb[3]
        assert sa[5:] == sb[5:]   # searched, outcome, identity hazard p_other
        assert (sa[4] is None) == (sb[4] is None)
        if sa[4] is not None:
            assert np.array_equal(sa[4], sb[4], equal_nan=True)
        for m in sa[2]:
            assert np.array_equal(sa[2][m][0], sb[2][m][0]) and np.array_equal(sa[2][m][1], sb[2][m][1])


def _play_both(cfg, n_steps, *, truth_seed, q_seed, seed0):
    """Every ACTIVE run on the scalar and the batch path; asserts they agree step for step
    and returns the batch path's steps."""
    truths, actions, objects = _truths(n_steps, seed=truth_seed)
    q = np.random.default_rng(q_seed).uniform(0, 10, (len(ACTIVE), 3, 441, 5))
    seeds = [seed0 + b for b in range(len(ACTIVE))]
    runs = list(range(len(ACTIVE)))
    scalar = _play(cfg, runs, truths, actions, q, seeds, objects)
    batch = _play_batch(cfg, runs, truths, actions, q, seeds, objects)
    for a, b in zip(scalar, batch):
        _assert_same(a, b)
    return batch


@pytest.mark.parametrize("mode, gaze, expectation", [
    ("privileged", "uncertainty", "samples"), ("privileged", "uncertainty", "mean"),
    ("privileged", "round-robin", "samples"), ("privileged", "random", "samples"),
    ("privileged", "clairvoyant", "samples"), ("truth", "uncertainty", "samples")])
def test_batch_equals_scalar_perception_bit_for_bit(mode, gaze, expectation):
    cfg = PerceptionConfig(mode=mode, gaze=gaze, expectation=expectation, noise=1.5,
                           growth=1.7)
    batch = _play_both(cfg, 120, truth_seed=0, q_seed=1, seed0=100)
    if mode == "privileged":
        fixated = {s[0] for run in batch for s in run}
        assert fixated == set(MODULES)
        reacquired = sum(s[0] == "litter" for run in batch for s in run)
        assert reacquired > 10
        # the foveal mechanism is exercised: searches, every outcome, identity hazards
        assert {s[6] for run in batch for s in run} >= {"acquired", "fused", "missed"}
        assert sum(s[5] for run in batch for s in run) > 10
        assert len({p for run in batch for s in run for p in s[7].values()}) > 50


def test_a_gaze_horizon_prices_grown_beliefs_on_both_paths_and_only_for_eq11():
    def fixations(gaze, horizon):
        cfg = PerceptionConfig(mode="privileged", gaze=gaze, noise=1.5, growth=1.7,
                               gaze_horizon=horizon)
        return [[s[0] for s in run] for run in _play_both(cfg, 80, truth_seed=2, q_seed=4,
                                                          seed0=70)]
    assert fixations("uncertainty", 4) != fixations("uncertainty", 1)
    assert fixations("clairvoyant", 4) == fixations("clairvoyant", 1)   # it ignores it


def test_the_gain_price_is_the_same_on_both_paths_and_eq11_at_horizon_1():
    def fixations(horizon, price):
        cfg = PerceptionConfig(mode="privileged", noise=1.5, growth=1.7, gaze_horizon=horizon,
                               gaze_price=price)
        return [[s[0] for s in run] for run in _play_both(cfg, 80, truth_seed=2, q_seed=4,
                                                          seed0=70)]
    assert fixations(1, "gain") == fixations(1, "loss")
    assert fixations(4, "gain") != fixations(4, "loss")


def test_walkway_only_fixates_the_walkway_and_leaves_objects_unseen():
    cfg = PerceptionConfig(mode="privileged", gaze="walkway-only", noise=1.5, growth=1.7)
    batch = _play_both(cfg, 60, truth_seed=5, q_seed=3, seed0=50)
    for b, run in enumerate(batch):
        want = "walkway" if "walkway" in ACTIVE[b] else ACTIVE[b][0]
        assert {s[0] for s in run} == {want}
        if want == "walkway":   # the object trackers are never measured: they keep the prior
            for m in set(ACTIVE[b]) - {"walkway"}:
                assert all(np.array_equal(s[2][m][0], run[0][2][m][0])
                           and np.array_equal(s[2][m][1], run[0][2][m][1]) for s in run)
                assert np.trace(run[0][2][m][1]) > 1.0   # ... a wide one


def test_a_run_does_not_depend_on_its_batch():
    cfg = PerceptionConfig(mode="privileged")
    truths, actions, objects = _truths(60, seed=3)
    q = np.random.default_rng(2).uniform(0, 10, (len(ACTIVE), 3, 441, 5))
    seeds = [7 * b for b in range(len(ACTIVE))]
    together = _play_batch(cfg, list(range(len(ACTIVE))), truths, actions, q, seeds, objects)
    alone = _play_batch(cfg, [3], truths, actions, q, seeds, objects)
    _assert_same(together[3], alone[0])


def test_fused_states_equal_modules_discretize_on_edges_and_extremes():
    rng = np.random.default_rng(4)
    edges = np.r_[distance_edges()[:-1], angle_edges(), offset_edges(), heading_edges()]
    special = np.r_[edges, np.nextafter(edges, np.inf), np.nextafter(edges, -np.inf),
                    np.pi, -np.pi, 3 * np.pi, -2.5 * np.pi, 0.0, 50.0, np.inf]
    values = np.concatenate([rng.choice(special, (600, 2)), rng.uniform(-8, 25, (600, 2))])
    values[:, 0] = np.where(values[:, 0] == -np.inf, 0.0, values[:, 0])
    values[:, 1] = np.where(np.isfinite(values[:, 1]), values[:, 1], 1.0)   # angles are finite
    samples = np.broadcast_to(values[:, None, :], (len(values), 3, 2)).copy()
    samples[:, 2, :][~np.isfinite(samples[:, 2, :])] = 0.0   # offsets and headings are finite
    got = _states(samples.transpose(1, 0, 2)[None])[0]          # (3, n)
    want_obj = object_state(np.maximum(samples[:, 0, 0], 0.0), samples[:, 0, 1])
    want_walk = walkway_state(samples[:, 2, 0], samples[:, 2, 1])
    assert np.array_equal(got[0], want_obj) and np.array_equal(got[1], want_obj)
    assert np.array_equal(got[2], want_walk)


def test_the_batch_starts_every_episode_lost_and_finds_its_targets_by_looking():
    """No episode starts from the truth on the fast path either (Done-when): after reset
    every tracker is its prior whatever the truth, and a module's first measurement is an
    acquisition."""
    cfg = PerceptionConfig(mode="privileged")
    truths, actions, objects = _truths(30, seed=5)
    batch = PerceptionBatch(cfg, [np.random.default_rng(b) for b in range(len(ACTIVE))])
    batch.reset(np.array([[m in a for m in MODULES] for a in ACTIVE]), truths[0])
    t = cfg.tracker_config()
    prior = {"litter": t.prior_xy_m, "obstacle": t.prior_xy_m, "walkway": (0.0, 0.0)}
    for b, active in enumerate(ACTIVE):
        beliefs = batch.beliefs(b)
        assert set(beliefs) == set(active)
        for m, (mean, _) in beliefs.items():
            assert np.array_equal(mean, prior[m])
        assert all(p > 0.99 for p in batch.identity(b).values())
    first = {}
    q = np.random.default_rng(0).uniform(0, 10, (len(ACTIVE), 3, 441, 5))
    for step in range(len(truths)):
        rec = batch.step(q, truth=truths[step], objects=objects[step])
        for b in range(len(ACTIVE)):
            r = rec.record(b)
            if r.measurement.seen:
                first.setdefault((b, r.fixated), r.outcome)
        batch.predict_motion(np.radians(np.asarray(ACTIONS_DEG)[actions[step]]), 0.39)
    assert len(first) >= len(ACTIVE) and set(first.values()) == {"acquired"}


def test_each_sampling_scheduler_reports_both_eq11_and_realised_losses():
    # step 0: every tracker starts lost, so uncertainty and clairvoyant gaze draw the same
    # belief samples; each reports the other's choice values besides its own
    truths, _, objects = _truths(1)
    q = np.random.default_rng(2).uniform(0, 10, (len(ACTIVE), 3, 441, 5))
    active = np.array([[m in a for m in MODULES] for a in ACTIVE])
    steps = {}
    for gaze in ("uncertainty", "clairvoyant"):
        batch = PerceptionBatch(PerceptionConfig(mode="privileged", gaze=gaze),
                                [np.random.default_rng(100 + b) for b in range(len(ACTIVE))])
        batch.reset(active, truths[0])
        steps[gaze] = batch.step(q, truth=truths[0], objects=objects[0])
    u, c = steps["uncertainty"], steps["clairvoyant"]
    for b in range(len(ACTIVE)):
        for i in np.flatnonzero(active[b]):
            assert u.eq11_losses[b, i] == u.record(b).losses[MODULES[i]]
            assert c.realised_losses[b, i] == c.record(b).losses[MODULES[i]]
            assert u.realised_losses[b, i] == c.realised_losses[b, i]
            assert u.eq11_losses[b, i] == c.eq11_losses[b, i]
        assert np.isnan(u.eq11_losses[b, ~active[b]]).all()
    assert np.nanmax(u.eq11_losses) > 0 and np.nanmax(c.realised_losses) > 0
    rr = PerceptionBatch(PerceptionConfig(mode="privileged", gaze="round-robin"),
                         [np.random.default_rng(b) for b in range(len(ACTIVE))])
    rr.reset(active, truths[0])
    step = rr.step(q, truth=truths[0], objects=objects[0])
    assert step.eq11_losses is None and step.realised_losses is None
