"""walter eval-gaze: a tiny comparison run writes gaze.json and the two figures."""
import json

import cv2
import numpy as np
import pytest

from tools.cli.main import main


def _policy(tmp_path, name="policy", seed=0):
    d = tmp_path / name
    d.mkdir()
    q = np.random.default_rng(seed).uniform(0, 1, (3, 441, 5))
    np.savez(d / "checkpoint.npz", q=q)
    return d


@pytest.mark.render
def test_eval_gaze_tiny_run(tmp_path, capsys):
    out = tmp_path / "eval"
    runs = [_policy(tmp_path, "a", 0), _policy(tmp_path, "b", 1)]
    status = main(["eval-gaze", "--policies", ",".join(map(str, runs)), "--episodes", "1",
                   "--seeds", "0,1", "--growth", "0,2", "--episode-steps", "12",
                   "--fixation-frames", "4", "--out", str(out)])
    assert status == 0
    text = capsys.readouterr().out
    assert "reward per step" in text and "pooled over all policies" in text
    assert f"walter replay {out}  " in text
    summary = json.loads((out / "gaze.json").read_text())
    assert summary["swept"] == "growth" and summary["levels"] == ["0", "2"]
    assert summary["policies"] == [str(r) for r in runs]
    from tools.experiments.eval_gaze import EVAL_GAZE_HORIZON
    assert summary["config"]["gaze_horizon"] == EVAL_GAZE_HORIZON == 4
    res = summary["results"]
    assert set(res) == {"0", "2"}
    for level, block in res.items():
        assert set(block) == {"uncertainty", "round-robin", "random"}
        for sched, entry in block.items():
            for k in ("reward_per_step", "litter_per_episode", "obstacle_hits_per_episode",
                      "on_walkway_fraction"):
                assert set(entry[k]) == {"mean", "ci95"} and np.isfinite(entry[k]["mean"])
            assert entry["n_episodes"] == 4  # 2 policies x 2 seeds x 1 episode, pooled
            assert sum(entry["fixation_share"].values()) == pytest.approx(1.0)
            assert all(0.0 <= v <= 1.0 for v in entry["state_error_share"].values())
            assert set(entry["state_error_share"]) == {"litter", "obstacle", "walkway"}
            # Eq. 11 vs realised losses: only where belief samples were drawn (privileged)
            assert ("loss_calibration" in entry) == (sched == "uncertainty")
            for c in entry.get("loss_calibration", {}).values():
                assert c["eq11"] >= 0 and c["realised"] >= 0
            for run in summary["per_policy"]:
                assert summary["per_policy"][run][level][sched]["n_episodes"] == 2
        # 12 steps over 3 modules in turn: exactly a third each
        assert block["round-robin"]["fixation_share"] == pytest.approx(
            {"litter": 1 / 3, "obstacle": 1 / 3, "walkway": 1 / 3})
        # the pooled paired difference is the mean over both policies' pairs
        eps = summary["episodes"][level]
        diffs = [u["reward_per_step"] - r["reward_per_step"]
                 for u, r in zip(eps["uncertainty"], eps["random"])]
        assert block["random"]["uncertainty_minus_this_reward_per_step"]["mean"] == pytest.approx(
            np.mean(diffs))
        per = [summary["per_policy"][run][level]["random"]["uncertainty_minus_this_reward_per_step"]
               ["mean"] for run in summary["policies"]]
        assert np.mean(per) == pytest.approx(np.mean(diffs))
    for name in ("fig3b.png", "beliefs.png", "fixations.png"):
        img = cv2.imread(str(out / name))
        assert img is not None and img.std() > 10
    sheet = cv2.imread(str(out / "fixations.png"))
    assert sheet.shape[1] == 4 * 256  # four 2x-scaled 128-px views per row
    from tools.recording.read import read_rrd
    episodes = summary["episodes"]
    rec = read_rrd(out / "run.rrd")
    x, y = rec.scalars("gaze/growth_2/random/reward_per_step", timeline="episode")
    assert len(x) == 4
    np.testing.assert_allclose(y, [e["reward_per_step"] for e in episodes["2"]["random"]])


@pytest.mark.parametrize("argv, needle", [
    (["--schedulers", "uncertainty,fovea"], "schedulers="),
    (["--schedulers", "clairvoyant,round-robin", "--perception", "rendered"], "clairvoyant"),
    (["--noise", "-1"], "noise="),
    (["--min-visits", "-1"], "min_visits="),
    (["--noise", "0,1", "--growth", "1,2"], "sweep one of them"),
    (["--policies", "/nonexistent/a,/nonexistent/b"], "no checkpoint.npz"),
    (["--policy", "/nonexistent/run"], "no checkpoint.npz"),
])
def test_eval_gaze_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, argv, needle):
    out = tmp_path / "never"
    assert main(["eval-gaze", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.render
def test_eval_gaze_trains_a_policy_without_one(tmp_path):
    out = tmp_path / "eval"
    assert main(["eval-gaze", "--train-episodes", "1", "--episodes", "1", "--seeds", "0",
                 "--noise", "0.5,1", "--growth", "1", "--episode-steps", "9", "--schedulers", "uncertainty,random",
                 "--expectation", "mean", "--fixation-frames", "4", "--out", str(out)]) == 0
    summary = json.loads((out / "gaze.json").read_text())
    assert summary["policy"] == str(out / "policy")
    assert (out / "policy" / "checkpoint.npz").is_file()
    assert summary["swept"] == "noise" and set(summary["results"]) == {"0.5", "1"}
    assert set(summary["results"]["1"]) == {"uncertainty", "random"}


def _episode(r):
    """One episode's metrics row with reward per step r (what summarise pairs)."""
    return {"reward_per_step": r, "litter_per_episode": 1.0, "obstacle_hits_per_episode": 0.0,
            "on_walkway_fraction": 1.0, "fixations": {"litter": 1, "obstacle": 1, "walkway": 1},
            "state_errors": {"litter": 0.0, "obstacle": 1 / 3, "walkway": 1.0}, "gaze_losses": {},
            "bins_off": {"litter": 0.0, "obstacle": 1 / 3, "walkway": 2.0},
            "steps": 3}


def test_state_error_share_is_pooled_over_steps_and_printed():
    from tools.cli.eval_gaze import format_table
    from tools.experiments.eval_gaze import EvalGazeConfig, summarise
    cfg = EvalGazeConfig(growth=(1.0,), schedulers=("uncertainty", "round-robin"))
    long = {**_episode(1.0), "steps": 6, "fixations": {"litter": 6, "obstacle": 0, "walkway": 0},
            "state_errors": {"litter": 0.5, "obstacle": 0.0, "walkway": 0.0},
            "bins_off": {"litter": 1.0, "obstacle": 0.0, "walkway": 0.0}}
    rows = {("1", "uncertainty"): [_episode(1.0), long], ("1", "round-robin"): [_episode(1.0)] * 2}
    block = summarise(rows, cfg)["1"]
    # 3 steps (0, 1, 3 wrong) + 6 steps (3, 0, 0 wrong) = 3/9, 1/9, 3/9
    assert block["uncertainty"]["state_error_share"] == pytest.approx(
        {"litter": 3 / 9, "obstacle": 1 / 9, "walkway": 3 / 9})
    # 3 steps (0, 1, 6 bins off) + 6 steps (6, 0, 0) = 6/9, 1/9, 6/9
    assert block["uncertainty"]["state_bins_off"] == pytest.approx(
        {"litter": 6 / 9, "obstacle": 1 / 9, "walkway": 6 / 9})
    assert block["uncertainty"]["fixation_share"] == pytest.approx(
        {"litter": 7 / 9, "obstacle": 1 / 9, "walkway": 1 / 9})
    text = format_table({"results": summarise(rows, cfg), "swept": "growth", "policies": ["a"]})
    lines = text.splitlines()
    assert "belief state wrong" in lines[-4] and "litter / obstacle / walkway" in lines[-4]
    assert lines[-3].split() == ["growth", "scheduler", "fixated", "wrong", "state", "bins", "off"]
    assert lines[-2].split() == ["1", "uncertainty", "0.78", "/", "0.11", "/", "0.11",
                                 "0.33", "/", "0.11", "/", "0.33", "0.67", "/", "0.11", "/", "0.67"]
    assert lines[-1].split()[:2] == ["1", "round-robin"]


def test_summarise_pairs_every_scheduler_with_uncertainty_and_clairvoyant():
    from tools.experiments.eval_gaze import EvalGazeConfig, summarise
    cfg = EvalGazeConfig(growth=(1.0,), schedulers=("uncertainty", "round-robin", "clairvoyant"))
    rows = {("1", "uncertainty"): [_episode(1.0), _episode(2.0)], ("1", "round-robin"): [_episode(1.5), _episode(1.5)],
            ("1", "clairvoyant"): [_episode(2.0), _episode(3.0)]}
    block = summarise(rows, cfg)["1"]
    # paired over the same two scenes: U - RR = (-0.5, +0.5), C - RR = (+0.5, +1.5), U - C = -1
    assert block["round-robin"]["uncertainty_minus_this_reward_per_step"]["mean"] == pytest.approx(0.0)
    assert block["round-robin"]["clairvoyant_minus_this_reward_per_step"]["mean"] == pytest.approx(1.0)
    assert block["clairvoyant"]["uncertainty_minus_this_reward_per_step"]["mean"] == pytest.approx(-1.0)
    assert "clairvoyant_minus_this_reward_per_step" not in block["clairvoyant"]
    # only the pairs paired_columns shows: C - U is -(U - C), RR - U and RR - C likewise
    assert "clairvoyant_minus_this_reward_per_step" not in block["uncertainty"]
    assert "round-robin_minus_this_reward_per_step" not in block["uncertainty"]
    assert "round-robin_minus_this_reward_per_step" not in block["clairvoyant"]


def test_summarise_pairs_round_robin_with_random():
    from tools.experiments.eval_gaze import EvalGazeConfig, summarise
    cfg = EvalGazeConfig(growth=(1.0,), schedulers=("round-robin", "random"))
    rows = {("1", "round-robin"): [_episode(1.5), _episode(2.0), _episode(1.0)],
            ("1", "random"): [_episode(1.0), _episode(1.0), _episode(1.5)]}
    d = summarise(rows, cfg)["1"]["random"]["round-robin_minus_this_reward_per_step"]
    # paired RR - random = (0.5, 1.0, -0.5): mean 1/3, s.d. 0.7638, t(0.975, 2) = 4.3027
    assert d["mean"] == pytest.approx(1 / 3)
    assert d["ci95"] == pytest.approx(4.302653 * 0.763763 / 3 ** 0.5, rel=1e-5)


def test_printed_table_has_the_clairvoyant_pairs_when_it_ran():
    from tools.cli.eval_gaze import format_table
    from tools.experiments.eval_gaze import EvalGazeConfig, summarise

    for scheds, cols in [(("uncertainty", "round-robin"), ["U - round-robin"]),
                         (("uncertainty", "round-robin", "random"),
                          ["U - round-robin", "U - random", "RR - random"]),
                         (("uncertainty", "round-robin", "clairvoyant"),
                          ["U - round-robin", "U - clairvoyant", "C - round-robin"])]:
        cfg = EvalGazeConfig(growth=(1.0,), schedulers=scheds)
        rows = {("1", s): [_episode(1.0 + k), _episode(2.0 + k)] for k, s in enumerate(scheds)}
        text = format_table({"results": summarise(rows, cfg), "swept": "growth",
                             "policies": ["a"]})
        head, row = text.splitlines()[1:3]
        assert [c for c in ("U - round-robin", "U - random", "U - clairvoyant",
                            "C - round-robin", "C - uncertainty", "RR - random",
                            "RR - uncertainty") if c in head] == cols
        assert row.count("±") == len(scheds) + len(cols)
    # C - round-robin: clairvoyant (3, 4) minus round-robin (2, 3) = +1
    assert "+1.0000 ± 0.0000" in row


def test_paired_columns_are_u_then_c_then_rr_minus_x_without_reversed_pairs():
    from tools.experiments.eval_gaze import paired_columns
    assert paired_columns(["uncertainty", "round-robin", "random"]) == [
        ("uncertainty", "round-robin"), ("uncertainty", "random"), ("round-robin", "random")]
    assert paired_columns(["uncertainty", "round-robin", "clairvoyant"]) == [
        ("uncertainty", "round-robin"), ("uncertainty", "clairvoyant"),
        ("clairvoyant", "round-robin")]
    assert paired_columns(["round-robin", "random", "walkway-only"]) == [
        ("round-robin", "random"), ("round-robin", "walkway-only")]
    assert paired_columns(["random", "walkway-only"]) == []


def test_eq11_prices_the_learned_tables_and_the_walker_acts_on_the_raw_ones(tmp_path):
    from modules.perception.gaze import learned_tables
    from tools.experiments.eval_gaze import FixedPolicy, PolicyTables, load_policy

    rng = np.random.default_rng(0)
    q = rng.uniform(0, 10, (3, 441, 5))
    visits = rng.integers(0, 40, (3, 441, 5))
    d = tmp_path / "run"
    d.mkdir()
    np.savez(d / "checkpoint.npz", q=q, visits=visits)
    tables = load_policy(d)
    assert tables.q == pytest.approx(q) and tables.visits == pytest.approx(visits)
    assert tables.priced(20) == pytest.approx(learned_tables(q, visits, 20))
    assert tables.priced(0) == pytest.approx(q)
    assert PolicyTables(q).priced(20) is q   # no visits table: priced raw
    # action 3 is the raw tables' best everywhere, action 0 the priced tables'
    raw = np.zeros((3, 441, 5))
    raw[..., 3] = 1.0
    priced = np.zeros((3, 441, 5))
    priced[..., 0] = 1.0
    policy = FixedPolicy(raw, 1e-3, priced)
    states = {"litter": 7, "obstacle": 8, "walkway": 9}
    assert {policy.act(states, np.random.default_rng(k)) for k in range(5)} == {3}
    assert policy.gaze_tables()["obstacle"] == pytest.approx(priced[1])   # what Eq. 11 reads
    assert policy.q_tables()["obstacle"] == pytest.approx(raw[1])        # what it acts on
    from tools.experiments.worlds import PolicyList
    batch = PolicyList([policy, FixedPolicy(raw, 1e-3)])
    assert batch.q_batch()[0] == pytest.approx(priced) and batch.q_batch()[1] == pytest.approx(raw)


@pytest.mark.parametrize("visits,needle", [
    (np.ones((3, 441, 4)), "visits has shape"),
    (-np.ones((3, 441, 5)), "visits has shape"),
])
def test_bad_visits_table_is_a_user_error(tmp_path, visits, needle):
    from modules.errors import UserError
    from tools.experiments.eval_gaze import load_policy

    d = tmp_path / "run"
    d.mkdir()
    np.savez(d / "checkpoint.npz", q=np.zeros((3, 441, 5)), visits=visits)
    with pytest.raises(UserError, match=needle):
        load_policy(d)
